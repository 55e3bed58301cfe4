"""System tier: thruster errors (spacecraft.thruster_misalignment_deg, thrust_scale_error,
min_impulse_bit_N_s) in the coupled paper loop: the attitude check uses the
nominal axis (no firing above the pointing limit), the force the actual one; events.csv gives
each firing's commanded and actual ΔV, the angle of the actual ΔV from the nominal one is the
configured misalignment, |ΔV| is (1 + s) times the command, a firing below the minimum impulse
bit is not fired (and its impulse m|ΔV_cmd| is below the bit). The FMU and core back ends
agreeing byte for byte: tests/system/test_core_backend.py."""
import csv
from pathlib import Path

import numpy as np

import pytest

from master.engine.run import run_scenario
from master.output.plots import plot_run
from master.output.results import EVENT_COLUMNS, THRUST_EVENT_COLUMNS

pytestmark = pytest.mark.system

ROOT = Path(__file__).resolve().parents[2]
COUPLED = ROOT / "scenarios" / "paper_coupled.toml"
MIS_DEG, SCALE, I_MIN, MASS = 0.5, -0.02, 3.3, 100.0   # early firings command 3.7 N s, later less
ERRORS = [f"spacecraft.thruster_misalignment_deg={MIS_DEG}", "spacecraft.thruster_misalignment_azimuth_deg=30",
          f"spacecraft.thrust_scale_error={SCALE}", f"spacecraft.min_impulse_bit_N_s={I_MIN}"]


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("thruster")
    return tmp, {"fmi": run_scenario(COUPLED, tmp / "fmi", overrides=["run.orbits=0.3"] + ERRORS,
                                     progress=False, plot=False)}


def test_firings_carry_the_configured_errors(runs):
    tmp, m = runs
    with open(tmp / "fmi" / "events.csv", newline="") as f:
        assert next(csv.reader(f)) == EVENT_COLUMNS + THRUST_EVENT_COLUMNS
    ev = _rows(tmp / "fmi" / "events.csv")
    fired = [e for e in ev if e["event"] == "fire_start"]
    skipped = [e for e in ev if e["event"] == "min_impulse_skip"]
    assert len(fired) >= 2 and len(skipped) > 5, (len(fired), len(skipped))
    for e in fired:
        assert float(e["misalignment_deg"]) == pytest.approx(MIS_DEG, rel=1e-6)
        assert float(e["dv_m_s"]) == pytest.approx((1 + SCALE) * float(e["dv_cmd_m_s"]), rel=1e-8)
        assert MASS * float(e["dv_cmd_m_s"]) >= I_MIN
        # the actual ΔV is off the command by the pointing error and the misalignment at most
        assert float(e["thrust_error_deg"]) <= float(e["pointing_error_deg"]) + MIS_DEG + 1e-6
        # the recorded vectors against NumPy: their norms, the scale error, the angle (arccos)
        c = np.array([float(e[f"dv_cmd_N[{k}]"]) for k in (1, 2, 3)])
        a = np.array([float(e[f"dv_N[{k}]"]) for k in (1, 2, 3)])
        assert np.linalg.norm(c) == pytest.approx(float(e["dv_cmd_m_s"]), rel=1e-8)
        assert np.linalg.norm(a) == pytest.approx(float(e["dv_m_s"]), rel=1e-8)
        assert np.linalg.norm(a) / np.linalg.norm(c) == pytest.approx(1 + SCALE, rel=1e-8)
        cos = np.clip(a @ c / (np.linalg.norm(a) * np.linalg.norm(c)), -1.0, 1.0)
        assert np.degrees(np.arccos(cos)) == pytest.approx(float(e["thrust_error_deg"]), abs=1e-4)
    for e in skipped:
        assert MASS * float(e["dv_cmd_m_s"]) < I_MIN and float(e["dv_m_s"]) == 0.0
        assert e["thrust_error_deg"] == "" and e["misalignment_deg"] == ""
        assert all(float(e[f"dv_N[{k}]"]) == 0.0 for k in (1, 2, 3))
    s = m["fmi"]["summary"]
    assert s["firings"] == len(fired) and s["firings_below_min_impulse"] == len(skipped)
    assert s["firings_above_limit"] == 0         # the check on the nominal axis still holds
    assert s["delta_v_m_s"] == pytest.approx((1 + SCALE) * sum(float(e["dv_cmd_m_s"]) for e in fired), rel=1e-6)
    assert s["delta_v_commanded_m_s"] == pytest.approx(sum(float(e["dv_cmd_m_s"]) for e in fired + skipped),
                                                       rel=1e-6)
    # results.csv's thrust is the actual one: (1 + s) m |u| on the firing rows
    res = [r for r in _rows(tmp / "fmi" / "results.csv") if r["thrust_N"] and float(r["thrust_N"]) > 0]
    assert res and all(float(r["thrust_N"]) == pytest.approx((1 + SCALE) * MASS * float(r["accel_cmd_m_s2"]),
                                                             rel=1e-5) for r in res)


def test_no_errors_write_no_thrust_columns_and_no_figure(tmp_path, runs):
    m = run_scenario(COUPLED, tmp_path / "r", overrides=["run.orbits=0.05"], progress=False, plot=False)
    with open(tmp_path / "r" / "events.csv", newline="") as f:
        assert next(csv.reader(f)) == EVENT_COLUMNS
    assert "delta_v_commanded_m_s" not in m["summary"] and "min_impulse_skip" not in m["events"]
    assert "thruster_errors.png" not in {p.name for p in plot_run(tmp_path / "r")}
    assert "thruster_errors.png" in {p.name for p in plot_run(runs[0] / "fmi")}


def test_the_ssp_export_refuses_thruster_errors(tmp_path):
    """The SSP export is the fixed-step system (ThrustGate), which has no thruster errors: refused
    in one line rather than exported without them."""
    from master.errors import ScenarioError
    from master.interop.ssp import export_ssp
    with pytest.raises(ScenarioError, match=r"spacecraft\.thrust_scale_error = 0\.02: the SSP export") as exc:
        export_ssp(COUPLED, tmp_path / "x.ssp", overrides=["spacecraft.thrust_scale_error=0.02"])
    assert "\n" not in str(exc.value) and not (tmp_path / "x.ssp").exists()


def test_the_console_names_the_thruster_errors(tmp_path, capsys):
    from master.cli import main
    code = main(["run", str(COUPLED), "--out", str(tmp_path / "r"), "--no-plot", "--no-progress", "--backend", "core",
                 "--set", "run.orbits=0.3"] + [a for e in ERRORS for a in ("--set", e)])
    out = capsys.readouterr().out
    assert code in (0, None), out
    line = next(x for x in out.splitlines() if x.startswith("thruster errors: "))
    assert "firings below the minimum impulse bit not fired" in line and "° from the command" in line
