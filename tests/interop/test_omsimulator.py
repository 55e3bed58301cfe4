"""OpenModelica's OMSimulator as a host: each FMU alone in its command-line program, and the
SSP export of ``paper_coupled`` in its Python API and in its command-line program under ``env -i``.

OMSimulator orders the FMUs by their declared output dependencies (``ModelStructure/Outputs``
``dependencies``, written from the registry's ``feeds``) and steps them Gauss-Seidel in that order,
which is our fixed-step algorithm's order: its results equal ``orbatt run --algorithm fixed-step``
to the precision of the two CSV files (ours: 6 decimals in metres, 10 digits in σ; OMSimulator's:
12 significant digits), at every common time. A false algebraic loop (outputs without
``dependencies`` depend on every input) is in its log as ``Alg. loop``; there must be none.

Skips, with the reason, where the build is absent (``../shared/tools/omsimulator``, or
``ORBATT_OMSIMULATOR``); fails instead under CI=true.
"""
import csv
import math
from pathlib import Path

import numpy as np
import pytest

from omsimulator_host import problems, read_result, require_omsimulator, run_api, run_cli
from master.interop.ssp import export_ssp
from once import once_per_session
from orbatt_core.interfaces import MODELS

pytestmark = [pytest.mark.interop, pytest.mark.xdist_group("omsimulator")]

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "scenarios" / "paper_coupled.toml"
ALONE_STOP, ALONE_STEP = 100.0, 0.5


def _half_ulp(x, digits):
    """Half a unit in the last place of ``x`` written with ``digits`` significant digits."""
    return 0.0 if x == 0.0 else 0.5 * 10.0 ** (math.floor(math.log10(abs(x))) - digits + 1)


def _vec(row, ix, name):
    return np.array([row[ix[f"{name}[{k}]"]] for k in (1, 2, 3)])


def agreement(oms_csv, ours_csv):
    """(common times, worst |Δ rel. position| / its bound, worst |Δσ| / its bound, worst |Δ rel| [m]).

    The bound at each time is the two files' rounding: ours 5e-7 m (6 decimals); OMSimulator's
    12 significant digits on each component of the two positions the relative position is taken
    from (the projection onto the target's O frame adds at most their sum); σ: 10 and 12 digits."""
    names, rows = read_result(oms_csv)
    # the Python API writes <system>.<instance>.<variable>, the command-line program <model>.<system>.<...>
    ix = {".".join(n.split(".")[-2:]): i for i, n in enumerate(names) if "." in n}
    with open(ours_csv, newline="") as f:
        ours = {float(r["time"]): r for r in csv.DictReader(f)}
    worst_rel = worst_sig = worst_m = 0.0
    common = sorted(set(ours) & set(rows))
    for t in common:
        r, o = rows[t], ours[t]
        rt, vt, rc = _vec(r, ix, "target.r"), _vec(r, ix, "target.v"), _vec(r, ix, "chaser.r")
        rh = rt / np.linalg.norm(rt)
        hh = np.cross(rt, vt)
        hh /= np.linalg.norm(hh)
        d = rc - rt
        rel = np.array([d @ rh, d @ np.cross(hh, rh), d @ hh])
        mine = np.array([float(o[k]) for k in ("rel_pos_radial_m", "rel_pos_along_m", "rel_pos_cross_m")])
        bound = 5e-7 + sum(_half_ulp(x, 12) for x in (*rc, *rt)) + 1e-9 * np.linalg.norm(d)
        worst_rel = max(worst_rel, float(np.abs(rel - mine).max()) / bound)
        worst_m = max(worst_m, float(np.abs(rel - mine).max()))
        s = _vec(r, ix, "attitude.sigma")
        so = np.array([float(o[f"sigma[{k}]"]) for k in (1, 2, 3)])
        for a, b in zip(s, so):
            worst_sig = max(worst_sig, abs(a - b) / (_half_ulp(b, 10) + _half_ulp(a, 12) + 1e-300))
    return len(common), worst_rel, worst_sig, worst_m


def coupled_runs(tmp_path_factory, orbits):
    """The SSP export of paper_coupled (``orbits`` orbits) in OMSimulator's Python API and its
    command-line program (env -i), and ours with --algorithm fixed-step; once per session."""
    def compute(tmp):
        from master.engine.run import run_scenario
        overrides = [f"run.orbits={orbits}", 'run.algorithm="fixed-step"']
        info = export_ssp(SCENARIO, tmp / "paper_coupled.ssp", overrides=overrides)
        man = run_scenario(SCENARIO, tmp / "ours", overrides=overrides, progress=False, plot=False)
        out = {"info": info, "ours": tmp / "ours" / "results.csv", "ours_wall": man["wall_time_s"]}
        rc, log, wall = run_api(info["path"], tmp / "api.csv", info["stop_time"], info["step_size"], tmp)
        out["api"] = (rc, log, wall, tmp / "api.csv")
        (tmp / "cli").mkdir()
        rc, log, wall = run_cli(info["path"], tmp / "cli" / "cli.csv", info["stop_time"], tmp / "cli")
        out["cli"] = (rc, log, wall, tmp / "cli" / "cli.csv")
        print(f"\nOMSimulator, paper_coupled {orbits} orbit(s), {info['n_steps']} steps of {info['step_size']} s: "
              f"Python API {out['api'][2]:.2f} s, command line {wall:.2f} s, ours {man['wall_time_s']:.2f} s")
        return out
    require_omsimulator()
    return once_per_session(tmp_path_factory, f"tests/interop/test_omsimulator.py {orbits}", compute)


def check_coupled(runs, min_common):
    for how in ("api", "cli"):
        rc, log, _, result = runs[how]
        assert rc == 0, (how, log[-2000:])
        assert not problems(log), (how, problems(log))
        assert "alg. loop" not in log.lower(), (how, [ln for ln in log.splitlines() if "loop" in ln.lower()])
        n, rel, sig, metres = agreement(result, runs["ours"])
        print(f"{how}: {n} common times, worst {metres:.3g} m ({rel:.2f} of the CSVs' rounding), "
              f"σ {sig:.2f} of its rounding")
        assert n >= min_common
        assert rel <= 1.0 and sig <= 1.0, (how, rel, sig, metres)


@pytest.fixture(scope="module")
def short_runs(tmp_path_factory, fmu_paths):
    return coupled_runs(tmp_path_factory, 0.02)           # 112 s: 11 rows of results.csv


@pytest.fixture(scope="module")
def orbit_runs(tmp_path_factory, fmu_paths):
    return coupled_runs(tmp_path_factory, 1.0)


def test_ssp_export_runs_in_omsimulator_as_ours_without_an_algebraic_loop(short_runs):
    check_coupled(short_runs, min_common=11)


def test_one_orbit_in_omsimulator_equals_orbatt_fixed_step(orbit_runs):
    check_coupled(orbit_runs, min_common=562)


@pytest.mark.parametrize("model", list(MODELS))
def test_each_fmu_alone_in_omsimulators_command_line_program(model, fmu_paths, tmp_path):
    out = tmp_path / f"{model}.csv"
    rc, log, _ = run_cli(fmu_paths[model], out, ALONE_STOP, tmp_path, step=ALONE_STEP)
    assert rc == 0, log[-2000:]
    assert not problems(log), problems(log)
    names, rows = read_result(out)
    assert min(rows) == 0.0 and max(rows) == ALONE_STOP
    assert len(rows) == round(ALONE_STOP / ALONE_STEP) + 1
    outputs = [p.name for p in MODELS[model].ports if p.causality == "output"]
    for name in outputs:                                # every output recorded, every value finite
        col = [n.rsplit(".", 1)[-1] for n in names].index(name)
        assert all(math.isfinite(r[col]) for r in rows.values()), name
