"""Cross-master check, N = 2: an exported two-chaser fixed-step formation in ecos, libcosim and ours.

The archive (``export_ssp`` of a ``[[chasers]]`` file) holds one coupled system per
chaser, instances ``<chaser>.<instance>`` (ThrustGate included), with each
chaser's own parameter sets; ecos and libcosim run it in their own processes
(``python -m master.interop``), our master runs the formation with
``--algorithm fixed-step``. The orderings are those of test_cross_master.py (Jacobi
there, Gauss–Seidel here), so each chaser must agree within the single-chaser
export's tolerances, and must not agree with the other chaser (the two are
hundreds of metres apart: a system wired or parametrised across chasers fails).
In each master a chaser of the pair gives exactly the values of the same chaser's
scenario exported alone (its components see only their own connections), so the
pair agrees with our master exactly as each chaser's single-chaser export does.

Measured (0.25 orbit, 2,805 steps of 0.5 s, every 20 steps): ecos vs ours 0.08 m
(near) / 0.16 m (far) at most, libcosim vs ours 0.20 / 0.34 m, ecos vs libcosim
0.12 / 0.19 m; median attitude differences 0.5°–2.8°. The attitude medians are
larger than test_cross_master.py's 1-orbit figures because a quarter orbit is
mostly the first slews: the single-chaser export of paper_coupled over the same
0.25 orbit gives 1.06° (ecos) / 1.69° (libcosim) median, 0.14 / 0.28 m.
"""
import math
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("ecospy")
pytest.importorskip("libcosimpy")

from cross_helpers import compare, from_master, from_ours, run_other  # noqa: E402
from master.config.mission import load_mission  # noqa: E402
from master.interop.ssp import export_ssp  # noqa: E402
from formation_cases import TWO_CHASERS  # noqa: E402
from once import once_per_session  # noqa: E402

# one xdist worker runs the module (--dist loadgroup): its shared runs are made once, no worker waits
pytestmark = [pytest.mark.interop, pytest.mark.xdist_group("cross_master_formation")]

ROOT = Path(__file__).resolve().parents[2]
CHASERS = TWO_CHASERS
NAMES = ("near", "far")
OVERRIDES = ["run.orbits=0.25", 'run.algorithm="fixed-step"']     # 2,805 steps of 0.5 s
EVERY = 20
LIMIT = math.radians(5.0)


@pytest.fixture(scope="module")
def runs(tmp_path_factory, fmu_paths):
    def compute(tmp):
        from master.engine.run import run_scenario
        scenario = tmp / "pair.toml"
        scenario.write_text((ROOT / "scenarios" / "paper_coupled.toml").read_text() + CHASERS)
        info = export_ssp(scenario, tmp / "pair.ssp", overrides=OVERRIDES)
        assert len(info["fmus"]) == 12 and "far.gate" in info["fmus"]
        res = {m: run_other(m, info["path"], tmp, EVERY) for m in ("ecos", "libcosim")}
        man = run_scenario(scenario, tmp / "ours", overrides=OVERRIDES, progress=False, plot=False)
        assert man["finished"] and man["algorithm"] == "fixed-step"
        out = {m: {n: from_master(r, f"{n}.") for n in NAMES} for m, r in res.items()}
        out["ours"] = {n: from_ours(tmp / "ours" / n / "results.csv") for n in NAMES}
        out["raw"] = res
        out["alone"] = {}
        for name, sc in load_mission(scenario, OVERRIDES).chasers:
            alone = export_ssp(sc, tmp / f"{name}.ssp")["path"]
            for m in ("ecos", "libcosim"):
                (tmp / f"{m}_{name}").mkdir()
                out["alone"][m, name] = run_other(m, alone, tmp / f"{m}_{name}", EVERY)
        return out
    return once_per_session(tmp_path_factory, 'tests/interop/test_cross_master_formation.py runs', compute)


@pytest.mark.parametrize("master", ["ecos", "libcosim"])
@pytest.mark.parametrize("name", NAMES)
def test_each_chaser_of_the_export_equals_its_own_export(runs, master, name):
    pair, alone = runs["raw"][master], runs["alone"][master, name]
    assert pair["time"] == alone["time"] and len(alone["time"]) > 100
    cols = [pair["names"].index(f"{name}.{n}") for n in alone["names"]]
    assert [[row[j] for j in cols] for row in pair["values"]] == alone["values"]


@pytest.mark.parametrize("name", NAMES)
def test_ecos_and_libcosim_agree_per_chaser(runs, name):
    c = compare(runs["ecos"][name], runs["libcosim"][name])
    print(f"{name}: ecos vs libcosim:", {k: round(v, 4) for k, v in c.items()})
    assert c["max_pos_m"] < 2.0                                   # single-chaser export: 0.88 m
    assert c["median_att_deg"] < 3.0 and c["max_att_deg"] < 10.0   # 0.5° / 1.2° measured


@pytest.mark.parametrize("master", ["ecos", "libcosim"])
@pytest.mark.parametrize("name", NAMES)
def test_other_master_vs_ours_per_chaser(runs, master, name):
    c = compare(runs[master][name], runs["ours"][name])
    print(f"{name}: {master} vs ours:", {k: round(v, 4) for k, v in c.items()})
    assert c["max_pos_m"] < 3.0                                   # the single-chaser tolerance
    assert c["median_att_deg"] < 3.0      # 0.9-2.8° measured; paper_coupled alone, same span: 1.1-1.7°
    rows = runs[master][name]
    fired = [r for r in rows.values() if r["firing"] == 1.0]
    assert fired and max(r["eps"] for r in fired) <= LIMIT + 1e-12


@pytest.mark.parametrize("master", ["ecos", "libcosim", "ours"])
def test_the_chasers_are_distinct(runs, master):
    """Each chaser's variables are its own: the two trajectories stay hundreds of metres apart."""
    c = compare(runs[master]["near"], runs[master]["far"])
    assert c["max_pos_m"] > 500.0
    a, b = runs[master]["near"], runs[master]["far"]
    t0 = min(a)
    assert np.linalg.norm(a[t0]["rel"]) == pytest.approx(792.0, abs=10.0)     # 0.8 km lead on the arc
    assert np.linalg.norm(b[t0]["rel"]) == pytest.approx(1485.0, abs=30.0)    # 1.5 km behind, δi
