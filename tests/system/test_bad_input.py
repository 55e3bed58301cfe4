"""System tier: physical nonsense, endless runs and tampered FMUs through the orbatt command line.

Each case must end with exit code 1 and one line naming the key (or the FMU
file) and the allowed range (or the expected and actual hash); values refused
when the scenario is read must leave ``--out`` untouched.
"""
import csv
import shutil
from pathlib import Path

import pytest

from master.config.scenario import load_scenario
from master.config.work import estimate_work
from test_cli import ROOT, one_line_error, orbatt

pytestmark = pytest.mark.system

AT_LOAD = [  # scenario, --set values, fragments of the message
    ("paper_coupled", ["controller.k2_N_m_s=-2"], ["controller.k2_N_m_s", "must be > 0 N.m.s"]),
    ("paper_coupled", ["controller.k1_N_m=-1"], ["controller.k1_N_m", "must be > 0 N.m"]),
    ("paper_coupled", ["guidance.k_n=-0.05"], ["guidance.k_n", "must be >= 0"]),
    ("paper_coupled", ["attitude.wheel_axis=[[1,0,0],[0,1,0],[0,0.5,1]]"], ["attitude.wheel_axis", "column 2"]),
    ("paper_coupled", ["target.mu_m3_s2=3.986e14", "target.a_km=6000"], ["target.a_km", "inside the Earth"]),
    ("paper_coupled", ["target.mu_m3_s2=3.986e14", "target.a_km=-7000"], ["target.a_km", "must be > 0 km"]),
    # metres typed into km: refused by its key, not by the step budget
    ("paper_coupled", ["target.a_km=6823000"], ["target.a_km (from --set)", "beyond the Moon's distance (384400 km)",
                                                "a_km is in km"]),
    ("paper_coupled", ["chaser.da_m=6823000000"], ["chaser.da_m (from --set)", "beyond the Moon's distance"]),
    ("paper_guidance_only", ["parameters.target.mu=-3.986e14"], ["parameters.target.mu", "must be > 0 m3/s2"]),
    ("paper_coupled", ["run.orbits=1e9"], ["run.orbits = 1e+09", "above run.max_steps", "--set run.max_steps="]),
    ("paper_coupled", ["run.record_interval_s=1e-9"], ["run.record_interval_s = 1e-09", "run.max_steps"]),
    ("paper_coupled", ["run.max_slew_s=1e-9"], ["run.max_slew_s = 1e-09", "run.max_steps"]),
    ("paper_attitude_only", ["run.duration_s=1e12"], ["run.duration_s = 1e+12", "run.max_steps"]),
    ("paper_coupled", ['run.algorithm="fixed-step"', "run.guidance_period_s=100.3"],
     ["run.guidance_period_s", "whole multiple of run.attitude_step_s"]),
    ("paper_coupled", ["fmus.chaser=KeplerOrbit@sha256:beef"], ["fmus.chaser", "64 hex digits"]),
]


@pytest.mark.parametrize("scenario, sets, fragments", AT_LOAD, ids=[s[-1] for _, s, _ in AT_LOAD])
def test_refused_when_read_and_out_untouched(scenario, sets, fragments, tmp_path):
    out = tmp_path / "out"
    args = [a for s in sets for a in ("--set", s)]
    one_line_error(orbatt("run", scenario, *args, "--no-plot", "--out", out), *fragments)
    assert not out.exists()


def test_fmu_checks_its_own_parameters(tmp_path):
    """An FMU given as a file is not checked when the scenario is read: the FMU refuses the value itself."""
    fmu = ROOT / "fmus" / "LyapunovMRPController.fmu"
    scen = tmp_path / "own.toml"
    scen.write_text(f'[run]\norbits = 0.01\n[fmus]\ncontroller = "{fmu}"\n[parameters.controller]\nk2 = -2.0\n')
    one_line_error(orbatt("run", scen, "--no-plot", "--out", tmp_path / "out"),
                   "LyapunovMRPController 'controller'", "k2 must be > 0 N.m.s, got -2.0")


def _pinned_run(tmp_path):
    pin = tmp_path / "pinned.toml"
    res = orbatt("run", "paper_guidance_only", "--set", "run.orbits=0.05", "--no-plot", "--out", tmp_path / "a",
                 "--pin", pin)
    assert res.returncode == 0, res.stderr
    return pin


def test_pinned_copy_repeats_the_run_and_refuses_a_changed_fmu(tmp_path):
    pin = _pinned_run(tmp_path)
    again = orbatt("run", pin, "--no-plot", "--out", tmp_path / "b")
    assert again.returncode == 0, again.stderr
    assert (tmp_path / "a" / "results.csv").read_bytes() == (tmp_path / "b" / "results.csv").read_bytes()
    # the same scenario on a copy of the guidance FMU with one byte appended
    text = pin.read_text()
    line = next(x for x in text.splitlines() if x.startswith("guidance = "))
    path, digest = line.split('"')[1].split("@sha256:")
    mine = tmp_path / "guidance.fmu"
    shutil.copyfile(path, mine)
    with open(mine, "ab") as f:
        f.write(b"\0")
    tampered = tmp_path / "tampered.toml"
    tampered.write_text(text.replace(path, str(mine)))
    one_line_error(orbatt("run", tampered, "--no-plot", "--out", tmp_path / "c"),
                   "fmus.guidance", str(mine), f"expected {digest}", "actual ", "SHA-256 mismatch")
    assert not (tmp_path / "c" / "manifest.json").exists()
    one_line_error(orbatt("run", "paper_guidance_only", "--fmu", f"guidance={mine}@sha256:{digest}",
                          "--no-plot", "--out", tmp_path / "d"), "--fmu guidance", f"expected {digest}")
    one_line_error(orbatt("run", "paper_guidance_only", "--pin", pin, "--out", tmp_path / "e"),
                   "--pin", "exists")


def test_work_estimate_bounds_what_a_run_writes(tmp_path):
    sets = ["run.orbits=0.1"]
    sc = load_scenario(ROOT / "scenarios" / "paper_coupled.toml", sets)
    w = estimate_work(sc)
    res = orbatt("run", "paper_coupled", "--set", sets[0], "--no-plot", "--out", tmp_path)
    assert res.returncode == 0, res.stderr
    with open(tmp_path / "results.csv", newline="") as f:
        rows = sum(1 for _ in csv.reader(f)) - 1
    with open(tmp_path / "events.csv", newline="") as f:
        events = sum(1 for _ in csv.reader(f)) - 1
    size = sum((tmp_path / n).stat().st_size for n in ("results.csv", "events.csv"))
    assert rows <= w.rows and events <= w.events and size <= w.bytes
    assert w.rows <= 100 * rows                    # an upper bound, not a wild one


def test_a_pointing_limit_no_check_passes_is_warned_on_console_and_in_manifest(tmp_path):
    """Radians typed into degrees (0.0873 for 5 deg): the first 200 checks all fail; a warning says so
    as the run goes (the paper's limit gives none)."""
    import json
    for limit, warned in ((0.0873, True), (5.0, False)):
        out = tmp_path / str(limit)
        res = orbatt("run", "paper_coupled", "--set", "run.orbits=0.05", "--set",
                     f"spacecraft.pointing_limit_deg={limit}", "--no-plot", "--no-progress", "--out", out)
        assert res.returncode == 0, res.stderr
        lines = [ln for ln in res.stderr.splitlines() if "attitude checks passed" in ln]
        m = json.loads((out / "manifest.json").read_text())
        if warned:
            assert len(lines) == 1 and lines[0].startswith("orbatt: warning: ")
            assert ("spacecraft.pointing_limit_deg = 0.0873 deg: none of the first 200 attitude checks passed"
                    in lines[0]) and "(in radians? 0.0873 rad is 5 deg)" in lines[0]
            assert lines[0][len("orbatt: warning: "):] in m["warnings"]
            assert m["summary"]["firings"] == 0
        else:
            assert lines == [] and m["summary"]["firings"] > 0
