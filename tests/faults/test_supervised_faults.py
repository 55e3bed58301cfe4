"""Whatever kills or hangs the simulation, the results so far are kept,
the manifest says how and where it ended, nothing is left in the temp dir, nothing hangs."""
import json
import os
import signal
import subprocess
import sys
import time

import pytest

from fault_fmus import FAULT_T, ROOT, one_error_line, orbatt

pytestmark = pytest.mark.faults

RUN = ("run", "paper_guidance_only", "--set", "run.orbits=0.5", "--no-plot")


def _run_with(faulty_fmu, kind, out, tmp_path, *extra):
    tmp = tmp_path / "tmp"
    tmp.mkdir(exist_ok=True)
    t0 = time.monotonic()
    r = orbatt(*RUN, "--fmu", f"chaser={faulty_fmu(kind)}", "--out", out, *extra, env={"TMPDIR": str(tmp)})
    return r, time.monotonic() - t0, tmp


def _rows(out):
    lines = (out / "results.csv").read_text().splitlines()
    return [float(ln.split(",", 1)[0]) for ln in lines[1:]]


@pytest.mark.parametrize("kind, how", [("exit", "exit code 7"), ("segfault", "SIGSEGV")])
def test_a_crashing_fmu_keeps_the_results_and_an_honest_manifest(faulty_fmu, tmp_path, kind, how):
    out = tmp_path / "out"
    r, _, tmp = _run_with(faulty_fmu, kind, out, tmp_path)
    (line,) = one_error_line(r)
    assert r.returncode == 3
    for fragment in (how, "fmi2DoStep", "FMU 'chaser'", f"t = {FAULT_T:g} s", "results.csv"):
        assert fragment in line, (fragment, line)
    rows = _rows(out)
    assert rows and rows[-1] == FAULT_T           # every row up to the last communication point
    man = json.loads((out / "manifest.json").read_text())
    assert man["finished"] is False and how in man["error"]
    ended = man["ended"]
    assert ended["fmu_instance"] == "chaser" and ended["fmi_function"] == "fmi2DoStep"
    assert ended["simulated_time_s"] == FAULT_T and ended["results_kept_to_s"] == FAULT_T
    assert (ended["signal"] == "SIGSEGV") if kind == "segfault" else (ended["exit_code"] == 7)
    assert {"results.csv", "events.csv", "manifest.json"} <= set(man["files"])
    assert not list(tmp.iterdir())                # FMU extraction folders and the child's files removed


def test_an_fmu_that_sleeps_in_do_step_is_stopped_by_the_watchdog(faulty_fmu, tmp_path):
    out = tmp_path / "out"
    r, wall, tmp = _run_with(faulty_fmu, "sleep", out, tmp_path, "--fmi-timeout", "2")
    (line,) = one_error_line(r)
    assert r.returncode == 3 and wall < 30
    assert "fmi2DoStep" in line and "FMU 'chaser'" in line and "within 2 s" in line and "--fmi-timeout" in line
    man = json.loads((out / "manifest.json").read_text())
    assert man["ended"]["how"] == "fmi-timeout" and man["ended"]["simulated_time_s"] == FAULT_T
    assert _rows(out)[-1] == FAULT_T and not list(tmp.iterdir())


def test_the_scenario_sets_the_fmi_call_timeout(faulty_fmu, tmp_path):
    r, wall, _ = _run_with(faulty_fmu, "sleep", tmp_path / "out", tmp_path, "--set", "run.fmi_call_timeout_s=1.5")
    assert r.returncode == 3 and "within 1.5 s" in one_error_line(r)[0] and wall < 30


def test_an_fmu_that_hangs_in_initialisation_leaves_the_earlier_run_alone(faulty_fmu, tmp_path):
    out = tmp_path / "out"
    assert orbatt(*RUN, "--out", out).returncode == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    r, wall, _ = _run_with(faulty_fmu, "hang_init", out, tmp_path, "--fmi-timeout", "2")
    (line,) = one_error_line(r)
    assert r.returncode == 3 and wall < 30 and "fmi2ExitInitializationMode" in line and "chaser" in line
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


@pytest.mark.parametrize("kind, fragment", [("nan", "non-finite value nan for r[1]"),
                                            ("raise", "deliberate failure")])
def test_an_fmu_that_fails_is_one_line_and_exit_code_3(faulty_fmu, tmp_path, kind, fragment):
    out = tmp_path / "out"
    r, _, tmp = _run_with(faulty_fmu, kind, out, tmp_path)
    (line,) = one_error_line(r)
    assert r.returncode == 3 and fragment in line and "FMU 'chaser'" in line
    man = json.loads((out / "manifest.json").read_text())
    assert man["finished"] is False and fragment in man["error"] and _rows(out)
    assert not list(tmp.iterdir())


def test_an_fmu_without_resources_is_refused_before_it_is_loaded(faulty_fmu, tmp_path):
    out = tmp_path / "out"
    r, _, _ = _run_with(faulty_fmu, "no_resources", out, tmp_path)
    (line,) = one_error_line(r)
    assert r.returncode == 1 and "resources/" in line and "NoResources.fmu" in line
    assert not out.exists()
    c = orbatt("check", faulty_fmu("no_resources"))
    assert c.returncode == 1 and "resources/" in one_error_line(c)[0]


def test_sigterm_stops_the_run_at_a_communication_point_with_exit_code_143(tmp_path):
    out = tmp_path / "out"
    p = subprocess.Popen([sys.executable, "-m", "master.cli", "run", "paper_coupled", "--set", "run.orbits=2",
                          "--no-plot", "--out", str(out)], cwd=ROOT, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not (out / "results.csv").is_file() or len(_rows(out)) < 3:
        time.sleep(0.2)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 143, err
    assert "Traceback" not in err and "terminated" in err
    man = json.loads((out / "manifest.json").read_text())
    assert man["finished"] is False and man["interrupted"] is True and man["ended"]["how"] == "terminated"
    assert len(_rows(out)) >= 3 and not (out / ".orbatt.lock").exists()


def test_check_refuses_an_fmu_that_fails_or_hangs_in_initialisation(faulty_fmu):
    r = orbatt("check", faulty_fmu("init_error"))
    assert r.returncode == 1 and "initialising" in r.stdout and "OK" not in r.stdout
    t0 = time.monotonic()
    r = orbatt("check", faulty_fmu("hang_init"), "--fmi-timeout", "3")
    assert r.returncode == 1 and "did not end within 3 s" in r.stdout and time.monotonic() - t0 < 60
    assert "Traceback" not in r.stdout + r.stderr
    assert orbatt("check", faulty_fmu("good")).returncode == 0


def test_a_campaign_records_a_hung_sample_as_failed_and_goes_on(faulty_fmu, tmp_path):
    """Each sample runs through the same supervised path, with a per-sample time limit."""
    from master.campaign.sweep import run_sweep
    scen = tmp_path / "hung.toml"
    text = (ROOT / "scenarios" / "paper_guidance_only.toml").read_text()
    scen.write_text(text.replace("[run]", "[run]\nfmi_call_timeout_s = 600.0", 1)
                    + f'\n[fmus]\nchaser = "{faulty_fmu("sleep")}"\n')
    camp = tmp_path / "c.toml"
    camp.write_text(f'scenario = "{scen}"\nsamples = 2\nset = ["run.orbits=0.5"]\n'
                    '[dispersions]\n"guidance.k_n" = { values = [0.04, 0.05] }\n')
    out = tmp_path / "out"
    mine = out / "runs" / "0" / "my_notes.txt"
    mine.parent.mkdir(parents=True)
    mine.write_text("mine")
    res = run_sweep(camp, out, workers=1, progress=False, plot=False, sample_time_limit_s=4)
    assert res["ran"] == 2 and res["failed"] == 2
    rows = (out / "runs.csv").read_text().splitlines()[1:]
    assert len(rows) == 2 and all("time limit of 4 s" in r and "fmi2DoStep" in r for r in rows)
    assert mine.read_text() == "mine"                 # never deletes a runs/<i>/ tree it did not write
    man = json.loads((out / "runs" / "0" / "manifest.json").read_text())
    assert man["ended"]["how"] == "time-limit" and man["ended"]["fmu_instance"] == "chaser"
    assert "campaign.json" in json.loads((out / "campaign.json").read_text())["files"]
