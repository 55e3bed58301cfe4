"""System tier: the orbatt command line — help, bad input, interruption, figures.

Every bad input must give exit code 1 and one line naming the file, field,
FMU or variable, never a traceback.
"""
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.system

ROOT = Path(__file__).resolve().parents[2]
ORBATT = [sys.executable, "-m", "master.cli"]


def orbatt(*args, cwd=None, timeout=300):
    return subprocess.run(ORBATT + [str(a) for a in args], capture_output=True, text=True,
                          cwd=cwd or ROOT, timeout=timeout)


def one_line_error(res, *fragments):
    assert res.returncode == 1, (res.returncode, res.stdout, res.stderr)
    err = res.stderr.strip().splitlines()
    assert len(err) == 1, res.stderr
    assert "Traceback" not in res.stderr
    assert err[0].startswith("orbatt: error: ")
    for f in fragments:
        assert f in err[0], (f, err[0])
    return err[0]


def _documented_subcommands():
    """The subcommands of the "The command line" block of docs/cli.md (moved there from the
    README), in order."""
    text = (ROOT / "docs" / "cli.md").read_text()
    block = text.split("## The command line", 1)[1].split("```text", 1)[1].split("```", 1)[0]
    return [m.group(1) for m in re.finditer(r"^orbatt ([a-z][a-z-]*)", block, re.M)]


def test_help_lists_every_subcommand(capsys):
    """``orbatt --help`` lists exactly the subcommands the README documents, and each of
    them answers its own ``--help``."""
    documented = _documented_subcommands()
    assert len(documented) >= 6, documented
    res = orbatt("--help")
    assert res.returncode == 0
    listing = res.stdout.split("COMMAND\n", 1)[1].split("\n\n", 1)[0]
    listed = re.findall(r"^    ([a-z][a-z-]*)", listing, re.M)
    assert sorted(listed) == sorted(documented), (listed, documented)
    from master.cli import main
    for cmd in documented:
        with pytest.raises(SystemExit) as exc:
            main([cmd, "--help"])
        assert exc.value.code == 0, cmd
        assert capsys.readouterr().out.startswith(f"usage: orbatt {cmd} "), cmd
    res = orbatt("run", "--help")
    assert res.returncode == 0 and "--set" in res.stdout and "--fmu" in res.stdout


def test_malformed_toml_names_the_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\n[run\nmode = 1\n')
    one_line_error(orbatt("run", bad), str(bad), "malformed TOML")


def test_unknown_key_names_section_and_key(tmp_path):
    bad = tmp_path / "typo.toml"
    bad.write_text('[run]\nmdoe = "coupled"\n')
    one_line_error(orbatt("run", bad), "typo.toml", "[run]", "mdoe")


def test_wrong_type_names_the_field(tmp_path):
    bad = tmp_path / "type.toml"
    bad.write_text('[guidance]\nk_n = "fast"\n')
    one_line_error(orbatt("run", bad), "guidance.k_n", "expected a number")


@pytest.mark.parametrize("override, fragment", [
    ("target.a_km=6000", "target.a_km"),          # perigee inside the Earth
    ("target.e=1.2", "target.e"),                 # not elliptic
    ("chaser.da_m=-1e7", "chaser.da_m"),
    ("spacecraft.mass_kg=0", "spacecraft.mass_kg"),
    ("run.attitude_step_s=-1", "run.attitude_step_s"),
    ("guidance.nope=1", "nope"),
])
def test_non_physical_or_unknown_override_is_refused(override, fragment, tmp_path):
    one_line_error(orbatt("run", "paper_coupled", "--set", override, "--no-plot", "--out", tmp_path), fragment)


def test_missing_fmu_is_named(tmp_path):
    one_line_error(orbatt("run", "paper_coupled", "--fmu", "chaser=does_not_exist.fmu", "--out", tmp_path),
                   "does_not_exist.fmu")


def test_empty_scenario_is_refused(tmp_path):
    empty = tmp_path / "empty.toml"
    empty.write_text("")
    one_line_error(orbatt("run", empty, "--out", tmp_path), "empty.toml", "empty")


def test_unknown_scenario_name_lists_the_known_ones(tmp_path):
    one_line_error(orbatt("run", "paper_coupeld", "--out", tmp_path), "paper_coupeld", "paper_coupled")


def test_plot_of_a_folder_without_results_is_one_line(tmp_path):
    one_line_error(orbatt("plot", tmp_path / "nowhere"), "nowhere", "results.csv")


def test_suspicious_values_warn_but_run(tmp_path):
    res = orbatt("run", "paper_attitude_only", "--set", "run.orbits=2", "--set", "run.duration_s=20",
                 "--set", "run.attitude_step_s=2.0", "--no-plot", "--out", tmp_path)
    assert res.returncode == 0, res.stderr
    assert "run.orbits is ignored in attitude_only mode" in res.stderr
    assert "attitude_step_s = 2 s is longer than J_min/k2" in res.stderr
    man = json.loads((tmp_path / "manifest.json").read_text())
    assert len(man["warnings"]) == 2


def test_a_run_that_cannot_start_keeps_the_earlier_run(tmp_path):
    ok = orbatt("run", "paper_guidance_only", "--set", "run.orbits=0.2", "--out", tmp_path)
    assert ok.returncode == 0 and (tmp_path / "relative_position.png").is_file()
    before = {p.name: p.stat().st_mtime_ns for p in tmp_path.iterdir()}
    for bad in (["--set", "parameters.chaser.thrust_gain=2"], ["--fmu", "chaser=/nonexistent/x.fmu"],
                ["--fmu", f"chaser={ROOT / 'fmus' / 'WheelRigidBody.fmu'}"]):
        one_line_error(orbatt("run", "paper_guidance_only", *bad, "--out", tmp_path))
    assert {p.name: p.stat().st_mtime_ns for p in tmp_path.iterdir()} == before
    assert json.loads((tmp_path / "manifest.json").read_text())["finished"] is True


def test_a_run_whose_fmu_refuses_its_inputs_leaves_the_earlier_run_as_it_was(tmp_path):
    # the guidance at t = 0 is evaluated before the folder is touched
    ok = orbatt("run", "paper_guidance_only", "--set", "run.orbits=0.2", "--out", tmp_path)
    assert ok.returncode == 0
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    one_line_error(orbatt("run", "paper_guidance_only", "--set", "target.e=0", "--out", tmp_path),
                   "eccentricity")
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before
    assert json.loads((tmp_path / "manifest.json").read_text())["finished"] is True


@pytest.mark.parametrize("where", ["file", "proc"])
def test_an_unusable_out_folder_is_one_line(tmp_path, where):
    if where == "file":
        out = tmp_path / "a_file"
        out.write_text("x")
    else:
        out = Path("/proc/orbatt_cannot_write_here")
    one_line_error(orbatt("run", "paper_guidance_only", "--set", "run.orbits=0.1", "--out", out), "--out")


def test_fmu_in_the_wrong_role_is_refused_before_instantiation(tmp_path):
    fmu = ROOT / "fmus" / "LyapunovMRPController.fmu"
    line = one_line_error(orbatt("run", "paper_coupled", "--fmu", f"chaser={fmu}", "--out", tmp_path),
                          "chaser", "role 'orbit'", "accel[1]", "r[1]", "v[3]")
    assert not (tmp_path / "manifest.json").exists()    # refused before anything ran or was written
    assert line


def test_variable_that_does_not_exist_is_named(tmp_path):
    one_line_error(orbatt("run", "paper_coupled", "--set", "parameters.chaser.thrust_gain=2", "--out", tmp_path),
                   "parameters.chaser.thrust_gain", "KeplerOrbit.fmu")


def test_fmu_error_during_the_run_is_one_line(tmp_path):
    # a circular orbit is outside the guidance's range of validity (1/e terms)
    line = one_line_error(orbatt("run", "paper_guidance_only", "--set", "target.e=0", "--out", tmp_path,
                                 "--no-plot"), "FMU 'guidance'", "eccentricity")
    assert "NaN" not in line


def test_check_reports_role_and_validation():
    ok = orbatt("check", ROOT / "fmus" / "KeplerOrbit.fmu")
    assert ok.returncode == 0 and "best-matching role: orbit" in ok.stdout
    bad = orbatt("check", ROOT / "fmus" / "KeplerOrbit.fmu", "--role", "controller")
    assert bad.returncode == 1 and "missing variable(s) sigma[1]" in bad.stdout


def test_ctrl_c_keeps_results_and_marks_the_manifest(tmp_path):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    p = subprocess.Popen(ORBATT + ["run", "paper_coupled", "--out", str(tmp_path), "--no-plot"],
                         cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    res = tmp_path / "results.csv"
    # rows are written line by line: wait for well over 100 of them (about 250 bytes each)
    while time.time() < deadline and not (res.is_file() and res.stat().st_size > 40000):
        time.sleep(0.2)
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    assert p.returncode == 130, (out, err)
    assert "interrupted" in err and "Traceback" not in err
    man = json.loads((tmp_path / "manifest.json").read_text())
    assert man["interrupted"] is True and man["finished"] is False and man["end"]
    assert man["partial_summary"]["simulated_time_s"] > 0
    lines = res.read_text().splitlines()
    assert len(lines) > 100 and lines[0].startswith("time,")


def test_run_and_plot_write_the_figures(tmp_path):
    res = orbatt("run", "paper_coupled", "--set", "run.orbits=0.5", "--out", tmp_path)
    assert res.returncode == 0, res.stderr
    pngs = sorted(p.name for p in tmp_path.glob("*.png"))
    for name in ("rbar_vbar.png", "relative_position.png", "semi_major_axis.png", "thrust_magnitude.png",
                 "thrust_direction.png", "mrp.png", "body_rates.png",
                 "wheel_torques.png", "wheel_momentum.png", "pointing_error.png", "summary.png"):
        assert name in pngs
    for p in tmp_path.glob("*.png"):
        p.unlink()
    res = orbatt("plot", tmp_path)
    assert res.returncode == 0 and len(list(tmp_path.glob("*.png"))) == 11


def test_attitude_error_figure_draws_the_smallest_values(tmp_path):
    """No floor: the log axis of attitude_error.png reaches the smallest positive value written."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from master.output.plots import RunData, fig_attitude_error
    res = orbatt("run", "paper_attitude_only", "--no-plot", "--out", tmp_path)
    assert res.returncode == 0, res.stderr
    run = RunData.read(tmp_path)
    ae = run.col("attitude_error_deg")
    smallest = ae[ae > 0].min()
    assert smallest < 1e-13            # the controller drives Φ far below the old 1e-12° floor
    fig, _ = fig_attitude_error(run, plt)
    lo, _ = fig.axes[0].get_ylim()
    plt.close(fig)
    assert lo <= smallest


def test_time_cells_rounded_to_the_microsecond_and_convergence_tracked(tmp_path):
    """results.csv times have at most 6 decimals; the Recorder's convergence equals the one
    computed independently from the file (distance column against the threshold)."""
    import numpy as np
    from master.engine import run as run_mod
    from master.output.results import time_cell
    assert time_cell(7.9859135650173005) == "7.985914" and time_cell(0.0) == "0.0"
    assert abs(float(time_cell(89780.1234567)) - 89780.1234567) <= 5e-7
    got = {}

    class Spy(run_mod.Recorder):
        def __init__(self, *a, **k):
            super().__init__(*a, **k)
            got["rec"] = self
    orig, run_mod.Recorder = run_mod.Recorder, Spy
    try:
        run_mod.run_scenario(ROOT / "scenarios" / "paper_guidance_only.toml", tmp_path, progress=False,
                             plot=False)
    finally:
        run_mod.Recorder = orig
    lines = (tmp_path / "results.csv").read_text().splitlines()
    head = lines[0].split(",")
    rows = [dict(zip(head, ln.split(","))) for ln in lines[1:]]
    assert all(len(r["time"].partition(".")[2]) <= 6 for r in rows)
    orbit = [r for r in rows if r["slot_error_m"]]
    t = np.array([float(r["time"]) for r in orbit])
    d = np.array([float(r["slot_error_m"]) for r in orbit])
    above = np.nonzero(d >= 10.0)[0]
    expect = t[above[-1] + 1] if above[-1] + 1 < len(t) else None
    conv = got["rec"].convergence
    assert conv.time_s is not None and abs(conv.time_s - expect) <= 5e-7
    assert conv.final_slot_error_m == d[-1]
    rel = np.sqrt(sum(float(orbit[-1][c]) ** 2 for c in ("rel_pos_radial_m", "rel_pos_along_m", "rel_pos_cross_m")))
    assert conv.final_rel_pos_m == pytest.approx(rel, rel=0, abs=1e-12)


def test_help_describes_every_subcommand():
    from master.cli import make_parser
    sub = next(a for a in make_parser()._actions if a.dest == "command")
    for name, parser in sub.choices.items():
        assert parser.description, f"orbatt {name} --help has no description"


@pytest.mark.parametrize("argv, prog", [(["run", "paper_coupled", "--orbits", "2"], "orbatt run"),
                                        (["plot", "out", "--x"], "orbatt plot"),
                                        (["--bogus"], "orbatt")])
def test_a_mistyped_option_names_the_subcommands_help(argv, prog):
    """The README promises the sub-command's --help (it said `orbatt --help`)."""
    res = orbatt(*argv)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert res.stderr.strip().splitlines() == [
        f"{prog}: error: unrecognized arguments: {' '.join(argv[2:] if prog != 'orbatt' else argv)} "
        f"(see {prog} --help)"]


def test_a_formation_run_says_where_each_chasers_files_are(capsys):
    """The formation's folder holds its manifest and figures; results.csv and events.csv are
    in the chasers' folders, and the line says so."""
    from master.cli import _print_run
    out = Path("/tmp/out/f")
    summary = {"simulated_time_s": 10.0, "firings": 2, "delta_v_m_s": 0.1,
               "chasers": {n: {"final_slot_error_m": 1.0, "converged_below_m": 10.0, "convergence_orbit": None,
                               "firings": 1, "delta_v_m_s": 0.05} for n in ("aft1", "fwd1")}}
    _print_run(out, {"chasers": ["aft1", "fwd1"], "figures": ["x.png"], "summary": summary,
                     "wall_time_s": 1.0, "algorithm": "fixed-step"})
    first = capsys.readouterr().out.splitlines()[0]
    assert first == ("results in /tmp/out/f/: the formation's manifest.json and figures; each chaser's "
                     "results.csv, events.csv, manifest.json and figures in /tmp/out/f/<chaser>/ (aft1, fwd1)")
    _print_run(out, {"summary": summary, "wall_time_s": 1.0, "algorithm": "paper"})
    assert capsys.readouterr().out.splitlines()[0] == "results in /tmp/out/f/ (results.csv, events.csv, manifest.json)"


def test_the_figure_bar_names_whose_figures_it_draws(tmp_path, capsys):
    """Each chaser's figure bar carries the chaser's name (four bars of "figures 10/10" told
    nothing apart)."""
    from master.engine.run import run_scenario
    from master.output.plots import plot_run
    run_scenario(ROOT / "scenarios" / "paper_attitude_only.toml", tmp_path / "r", overrides=["run.duration_s=20"],
                 progress=False, plot=False)
    capsys.readouterr()
    plot_run(tmp_path / "r", progress=True, dest=tmp_path, label="aft2")
    assert "figures aft2" in capsys.readouterr().err
