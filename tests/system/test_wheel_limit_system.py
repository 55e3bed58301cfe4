"""System tier: the wheel speed limit (attitude.wheel_speed_max_rad_s) in the
coupled run: the wheels stay at the limit, the results report it, the coupled loop still never
fires outside the pointing limit, and the FMU and core back ends agree cell for cell."""
import csv
from pathlib import Path

import pytest

from master.engine.run import run_scenario

pytestmark = pytest.mark.system

ROOT = Path(__file__).resolve().parents[2]
COUPLED = ROOT / "scenarios" / "paper_coupled.toml"
LIMIT = 60.0          # [rad/s] paper_coupled's wheels reach about 105 rad/s without a limit


def _cells(path):
    with open(path, newline="") as f:
        return list(csv.reader(f))


def test_limited_wheels_in_the_coupled_run(tmp_path):
    over = ["run.orbits=2", f"attitude.wheel_speed_max_rad_s={LIMIT}"]
    runs = {b: run_scenario(COUPLED, tmp_path / b, overrides=over, backend=b, progress=False, plot=False)
            for b in ("fmi", "core")}
    s = runs["fmi"]["summary"]
    assert LIMIT * 0.999 <= s["max_wheel_speed_rad_s"] <= LIMIT * 1.005, s
    assert s["rows_at_wheel_speed_limit"] > 10 and s["firings_above_limit"] == 0
    rows = _cells(tmp_path / "fmi" / "results.csv")
    head = rows[0]
    assert head[-6:] == ["wheel_speed[1]", "wheel_speed[2]", "wheel_speed[3]",
                         "wheel_torque_applied[1]", "wheel_torque_applied[2]", "wheel_torque_applied[3]"]
    # somewhere the applied torque is less than the controller's command: the cut is visible
    i_cmd, i_app = head.index("wheel_torque[2]"), head.index("wheel_torque_applied[2]")
    assert any(abs(float(r[i_app])) < abs(float(r[i_cmd])) - 1e-6 for r in rows[1:] if r[i_cmd])
    for name in ("results.csv", "events.csv"):
        assert _cells(tmp_path / "fmi" / name) == _cells(tmp_path / "core" / name), name


def test_no_limit_writes_no_wheel_columns(tmp_path):
    run_scenario(COUPLED, tmp_path / "r", overrides=["run.orbits=0.1"], progress=False, plot=False)
    assert "wheel_speed[1]" not in _cells(tmp_path / "r" / "results.csv")[0]
