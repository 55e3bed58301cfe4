"""Cross-master check: the coupled fixed-step paper scenario (1 orbit) in ecos, libcosim and our master.

ecos and libcosim run the SSP export (``master.interop.ssp``) in their own processes
(``python -m master.interop``, so the FMUs run the code shipped in them);
our master runs ``run_scenario(..., algorithm="fixed-step")`` with the same
FMU set (the ThrustGate FMU included), step and span.

Orderings (see docs/other_tools.md):

* ours — Gauss–Seidel: at t the guidance sees r(t), the gate u(t) and σ(t),
  the controller σ(t); the chaser's accel over [t, t+h] uses them.
* libcosim — Jacobi: every FMU steps from t with the inputs transferred
  after the previous step, so feedthrough is one step stale per FMU in a
  chain: the gate at t sees u from r(t-2h) and σ(t-h); the controller σ(t-h).
* ecos — the same Jacobi step, plus a pass after the transfer that sets the
  inputs and reads the outputs again at the same t (values not transferred
  until after the next step). Only the gate's sample instants see it: its
  sample at k·period is re-taken from those fresher inputs (u from r(t-h),
  σ(t)), so the held command and σ_ref differ slightly from libcosim's.

Measured (2 cores, this repository's FMUs, 1 orbit, 11,218 steps of 0.5 s):
ecos vs libcosim 0.88 m in relative position, median attitude difference
0.27° (max ≈ 5° during slews: slew rate × one step); ecos vs ours 0.69 m
(median 0.13°), libcosim vs ours 1.57 m (median 0.39°). The FMUs compute
their outputs when read in initialisation mode (PortSlave._preview), so the
Jacobi masters' first gate sample at t = 0 already sees the guidance command;
before that change it saw the start value 0 and the chaser coasted until
100 s (9–10 m apart after one orbit).
"""
import math
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("ecospy")
pytest.importorskip("libcosimpy")

from cross_helpers import compare, from_master, from_ours, run_other  # noqa: E402
from master.interop.ssp import export_ssp  # noqa: E402
from once import once_per_session  # noqa: E402

# one xdist worker runs the module (--dist loadgroup): its shared runs are made once, no worker waits
pytestmark = [pytest.mark.interop, pytest.mark.xdist_group("cross_master")]

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "scenarios" / "paper_coupled.toml"
ORBITS = 1.0
OVERRIDES = [f"run.orbits={ORBITS}", 'run.algorithm="fixed-step"']
EVERY = 20                      # record every 20 steps = 10 s, as results.csv
LIMIT = math.radians(5.0)


@pytest.fixture(scope="module")
def runs(tmp_path_factory, fmu_paths):
    def compute(tmp):
        from master.engine.run import run_scenario
        info = export_ssp(SCENARIO, tmp / "paper_coupled.ssp", overrides=OVERRIDES)
        res = {m: run_other(m, info["path"], tmp, EVERY) for m in ("ecos", "libcosim")}
        man = run_scenario(SCENARIO, tmp / "ours", overrides=OVERRIDES, progress=False, plot=False)
        walls = {m: r["wall_time_s"] for m, r in res.items()}
        walls["ours"] = man["wall_time_s"]
        print(f"\ncross-master, {info['n_steps']} steps of {info['step_size']} s: wall times "
              + ", ".join(f"{m} {w:.2f} s" for m, w in walls.items()))
        return {"ecos": from_master(res["ecos"]), "libcosim": from_master(res["libcosim"]),
                "ours": from_ours(tmp / "ours" / "results.csv"), "info": info}
    return once_per_session(tmp_path_factory, 'tests/interop/test_cross_master.py runs', compute)


def test_ecos_and_libcosim_agree(runs):
    c = compare(runs["ecos"], runs["libcosim"])
    print("ecos vs libcosim:", {k: round(v, 4) for k, v in c.items()})
    # 0.8 m measured: the held command of each 100 s sample differs by the guidance change over
    # one step (ecos samples from inputs one step fresher), |du/dt|·h·T per sample, ~1e-5 m/s each
    assert c["max_pos_m"] < 2.0
    # slews start one step apart at most: max ≈ slew rate × h (≈ 5°), typical far below
    assert c["median_att_deg"] < 1.0 and c["max_att_deg"] < 10.0
    assert abs(c["final_rel_a_m"] - c["final_rel_b_m"]) < 2.0


@pytest.mark.parametrize("master", ["ecos", "libcosim"])
def test_other_master_never_fires_outside_the_limit_and_closes_in(runs, master):
    rows = runs[master]
    fired = [r for r in rows.values() if r["firing"] == 1.0]
    assert len(fired) > 0.5 * len(rows)                 # the gate passes thrust most of the time
    assert max(r["eps"] for r in fired) <= LIMIT + 1e-12
    assert all(r["firing"] in (0.0, 1.0) for r in rows.values())
    t_end = max(rows)
    start = np.linalg.norm(rows[min(rows)]["rel"])
    assert start == pytest.approx(1980.0, abs=1.0)      # 2 km lead along the arc, SPEC §4
    assert np.linalg.norm(rows[t_end]["rel"]) < 1780.0  # ours: 1748 m after one orbit


@pytest.mark.parametrize("master", ["ecos", "libcosim"])
def test_other_master_vs_ours(runs, master):
    c = compare(runs[master], runs["ours"])
    print(f"{master} vs ours:", {k: round(v, 4) for k, v in c.items()})
    # one-step delays in every feedthrough chain of a Jacobi master (0.7 m / 1.6 m measured)
    assert c["max_pos_m"] < 15.0
    assert abs(c["final_rel_a_m"] - c["final_rel_b_m"]) < 15.0
    assert c["median_att_deg"] < 10.0


@pytest.mark.parametrize("master", ["ecos", "libcosim"])
def test_other_master_vs_ours_with_initialization_outputs(runs, master):
    c = compare(runs[master], runs["ours"])
    assert c["max_pos_m"] < 3.0 and c["median_att_deg"] < 1.0
