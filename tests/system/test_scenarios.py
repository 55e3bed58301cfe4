"""System tier: every scenario end to end through the FMUs, against mission criteria.

The criteria are the paper's claims (SPEC §4): ideal-pointing guidance drives
the relative position to ≈0 in ≈14 orbits; the attitude controller converges;
the coupled system converges about an orbit after ideal pointing and never
fires with the pointing error above the limit.
"""
import csv
import json
import math
from pathlib import Path

import pytest

from master.engine.run import run_scenario
from once import once_per_session

# one xdist worker runs the module (--dist loadgroup): its shared runs are made once, no worker waits
pytestmark = [pytest.mark.system, pytest.mark.xdist_group("scenario_runs")]

ROOT = Path(__file__).resolve().parents[2]
SCEN = ROOT / "scenarios"
ALGORITHMS = ("paper", "fixed-step")


def _rows(out):
    with open(out / "results.csv", newline="") as f:
        return list(csv.DictReader(f))


def _events(out):
    with open(out / "events.csv", newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Each scenario run once per algorithm (once per session, whichever xdist worker asks first)."""
    cache = {}

    def get(name, algorithm="paper", overrides=()):
        key = (name, algorithm, tuple(overrides))
        if key not in cache:
            def run(folder):
                out = folder / "run"
                return run_scenario(SCEN / f"{name}.toml", out, algorithm=algorithm, overrides=overrides,
                                    progress=False, plot=False), out
            cache[key] = once_per_session(tmp_path_factory, ("tests/system/test_scenarios.py", *key), run)
        return cache[key]
    return get


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_guidance_only_converges_within_about_14_orbits(runs, algorithm):
    m, out = runs("paper_guidance_only", algorithm)
    s = m["summary"]
    assert m["finished"] and not m["interrupted"]
    assert s["convergence_orbit"] is not None and s["convergence_orbit"] <= 14.5, s
    assert s["final_rel_pos_m"] < 5.0
    # ideal pointing: no attitude columns are faked
    cols = _rows(out)[0].keys()
    assert "sigma[1]" not in cols and "pointing_error_deg" not in cols


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_attitude_only_converges(runs, algorithm):
    m, out = runs("paper_attitude_only", algorithm)
    last = _rows(out)[-1]
    sigma = [float(last[f"sigma[{k}]"]) for k in (1, 2, 3)]
    phi = 4 * math.atan(math.sqrt(sum(x * x for x in sigma)))
    assert phi < 1e-6
    assert float(last["attitude_error_deg"]) < 1e-4
    assert "rel_pos_radial_m" not in last


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_coupled_converges_about_an_orbit_after_ideal_pointing(runs, algorithm):
    m_ideal, _ = runs("paper_guidance_only", algorithm)
    m, out = runs("paper_coupled", algorithm)
    s, s0 = m["summary"], m_ideal["summary"]
    assert s["convergence_orbit"] is not None, s
    lag = s["convergence_orbit"] - s0["convergence_orbit"]
    assert -0.5 <= lag <= 1.5, (s["convergence_orbit"], s0["convergence_orbit"])
    assert s["final_rel_pos_m"] < 5.0


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_coupled_never_fires_above_the_pointing_limit(runs, algorithm):
    m, out = runs("paper_coupled", algorithm)
    limit = m["scenario"]["spacecraft"]["pointing_limit_deg"]
    fires = [e for e in _events(out) if e["event"] == "fire_start"]
    assert len(fires) > 50
    assert max(float(e["pointing_error_deg"]) for e in fires) <= limit
    assert m["summary"]["firings_above_limit"] == 0
    # every row that thrusts has the thruster axis within the limit of the command
    for r in _rows(out):
        if r.get("thrust_N") and float(r["thrust_N"]) > 0 and r["pointing_error_deg"]:
            assert float(r["pointing_error_deg"]) <= limit + 1e-9


def test_paper_algorithm_checks_before_every_firing(runs):
    m, out = runs("paper_coupled", "paper")
    ev = _events(out)
    for k, e in enumerate(ev):
        if e["event"] == "fire_start":
            assert ev[k - 1]["event"] == "check_pass" and ev[k - 1]["time"] == e["time"]
    assert m["summary"]["failed_checks"] == sum(e["event"] == "check_fail" for e in ev)


def test_both_algorithms_agree_on_the_coupled_scenario(runs):
    """Different thrust timing (bursts after a check vs gating every step), same mission:
    convergence orbits within 1 orbit and final positions within 5 m of each other."""
    (mp, _), (mf, _) = runs("paper_coupled", "paper"), runs("paper_coupled", "fixed-step")
    sp, sf = mp["summary"], mf["summary"]
    assert abs(sp["convergence_orbit"] - sf["convergence_orbit"]) < 1.0
    assert abs(sp["final_rel_pos_m"] - sf["final_rel_pos_m"]) < 5.0


def test_formation_maneuver_reaches_and_holds_its_slot(runs):
    m, out = runs("formation_maneuver", "paper")
    rows = [r for r in _rows(out) if r["rel_pos_radial_m"]]
    period = 2 * math.pi * math.sqrt((6823e3) ** 3 / 3.986004418e14)
    t_end = float(rows[-1]["time"])
    last_orbit = [r for r in rows if float(r["time"]) > t_end - period]
    along = [float(r["rel_pos_along_m"]) for r in last_orbit]
    cross = [float(r["rel_pos_cross_m"]) for r in last_orbit]
    radial = [float(r["rel_pos_radial_m"]) for r in last_orbit]
    assert abs(sum(along) / len(along) - 500.0) < 25.0
    assert abs(max(cross) - 200.0) < 25.0 and abs(min(cross) + 200.0) < 25.0
    assert max(abs(x) for x in radial) < 25.0
    assert m["summary"]["firings_above_limit"] == 0
    # distance to the slot (slot_error_m): from 1.5 km to within the scenario's 10 m, and staying
    slot = [float(r["slot_error_m"]) for r in rows]
    assert slot[0] > 1400.0 and max(float(r["slot_error_m"]) for r in last_orbit) < 10.0
    s = m["summary"]
    assert s["convergence_orbit"] is not None and s["final_slot_error_m"] < 10.0, s
    assert max(float(r["slot_error_m"]) for r in rows if float(r["time"]) >= s["convergence_time_s"]) < 10.0
    assert max(abs(x) for x in radial) < 1.0          # a free-flight slot: no radial excursions (5 m before)
    prev_orbit = [float(r["slot_error_m"]) for r in rows if t_end - 2 * period < float(r["time"]) <= t_end - period]
    assert max(float(r["slot_error_m"]) for r in last_orbit) < max(prev_orbit)
    # within 2 m over the whole last orbit, for no more dV than with the paper's gains (2.0073 m/s)
    assert max(float(r["slot_error_m"]) for r in last_orbit) <= 2.0
    assert s["delta_v_m_s"] <= 2.0073, s


def test_results_and_manifest_are_complete(runs):
    m, out = runs("paper_coupled", "paper")
    cols = list(_rows(out)[0].keys())
    for c in ["time", "rel_pos_radial_m", "rel_pos_along_m", "rel_pos_cross_m", "a_chaser_m", "a_target_m",
              "thrust_N", "thrust_dir_radial", "thrust_dir_along", "thrust_dir_cross", "slot_error_m",
              "h_wheel[1]", "sigma[1]", "sigma[2]", "sigma[3]", "omega[1]", "omega[2]", "omega[3]",
              "wheel_torque[1]", "wheel_torque[2]", "wheel_torque[3]", "pointing_error_deg"]:
        assert c in cols
    man = json.loads((out / "manifest.json").read_text())
    assert man["interrupted"] is False and man["finished"] is True
    assert set(man["fmus"]) == {"target", "chaser", "guidance", "attitude", "controller"}
    for info in man["fmus"].values():
        assert len(info["sha256"]) == 64 and info["guid"]
    assert man["versions"]["fmpy"] and man["start"] and man["end"]
    assert (out / "results.csv").stat().st_size < 5e6


def _csv_cells(path):
    with open(path, newline="") as f:
        return list(csv.reader(f))


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_fmi_and_direct_core_runs_are_identical(tmp_path, algorithm):
    """The FMUs add no physics: the same algorithm over the core gives the same numbers:
    every cell of results.csv and events.csv as written (header included; the CSV's printed
    digits) and every summary figure at full precision except the wall-clock speed."""
    over = ["run.orbits=1"]
    runs = {backend: run_scenario(SCEN / "paper_coupled.toml", tmp_path / backend, algorithm=algorithm,
                                  overrides=over, backend=backend, progress=False, plot=False)
            for backend in ("fmi", "core")}
    for name in ("results.csv", "events.csv"):
        fmi, core = _csv_cells(tmp_path / "fmi" / name), _csv_cells(tmp_path / "core" / name)
        assert len(fmi) > 2 and len(fmi) == len(core), (name, len(fmi), len(core))
        for k, (x, y) in enumerate(zip(fmi, core)):
            assert x == y, (name, k, [(c, p, q) for c, p, q in zip(fmi[0], x, y) if p != q])
    summaries = [{k: v for k, v in runs[b]["summary"].items() if k != "sim_seconds_per_wall_second"}
                 for b in ("fmi", "core")]
    assert summaries[0] == summaries[1]
    assert runs["fmi"]["events"] == runs["core"]["events"] and runs["fmi"]["rows"] == runs["core"]["rows"]


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_native_and_python_exchange_give_byte_identical_runs(tmp_path, algorithm, monkeypatch):
    """The master's C exchange (master/fmi/exchange.py) makes the same FMI calls as the Python
    path: results.csv and events.csv of the coupled scenario are byte-identical, and the
    manifest says which path ran."""
    from master.fmi import exchange
    paths = {}
    for way in ("native", "python"):
        monkeypatch.setenv(exchange.ENV, way)
        monkeypatch.setattr(exchange, "_loaded", None)
        m = run_scenario(SCEN / "paper_coupled.toml", tmp_path / way, algorithm=algorithm,
                         overrides=["run.orbits=0.5"], progress=False, plot=False)
        assert m["fmi_exchange"].startswith(way), m["fmi_exchange"]
        paths[way] = tmp_path / way
    for name in ("results.csv", "events.csv"):
        native, python = (paths[w] / name for w in ("native", "python"))
        assert native.read_bytes() == python.read_bytes(), name
    assert len((paths["native"] / "events.csv").read_text().splitlines()) > 10
