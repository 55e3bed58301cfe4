"""The last good run survives a run that fails or is interrupted over it.

Truth: until a new run into ``--out`` has finished, the earlier run's files stay as they
were; the new run writes into ``<out>.unfinished`` beside it and its files are moved into
``--out`` when it has finished (replacing only the files orbatt wrote). An interrupted or
failed run leaves its results so far in ``<out>.unfinished``, and a line says so.
"""
import json
import signal
import subprocess
import time

import pytest

from master.output.folder import LOCK, RECORD
from test_kill_and_rerun import ORBATT, ROOT, _grown, _orbatt

pytestmark = pytest.mark.faults


def _snapshot(folder):
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


def _interrupt_when(args, ready, timeout=120.0):
    """Run ``orbatt *args``; once ``ready()``, send SIGINT (Ctrl-C); (exit code, stderr)."""
    proc = subprocess.Popen(ORBATT + [str(a) for a in args], cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    t0 = time.monotonic()
    try:
        while not ready():
            assert proc.poll() is None, f"orbatt ended before it was interrupted: {proc.stderr.read()}"
            assert time.monotonic() - t0 < timeout, "the run never got to the point where it is interrupted"
            time.sleep(0.02)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return proc.returncode, err


def test_ctrl_c_over_a_finished_run_keeps_it_and_the_next_run_replaces_it(tmp_path):
    out = tmp_path / "out"
    res = _orbatt("run", "paper_coupled", "--set", "run.orbits=0.2", "--out", out, "--no-progress")
    assert res.returncode == 0, res.stderr
    (out / "notes.txt").write_text("mine\n")
    before = _snapshot(out)
    assert "summary.png" in before and "results.csv" in before
    stage = tmp_path / "out.unfinished"
    code, err = _interrupt_when(["run", "paper_coupled", "--out", out, "--no-progress"],
                                _grown(stage / "results.csv", 100))
    assert code == 130, err
    assert _snapshot(out) == before                      # every CSV, figure and manifest as it was
    assert (f"orbatt: the earlier results in {out}/ are as they were; this run's results so far are in "
            f"{stage}/") in err.splitlines()
    partial = json.loads((stage / "manifest.json").read_text())
    assert partial["interrupted"] is True and partial["finished"] is False
    assert (stage / "results.csv").read_bytes().count(b"\n") >= 100
    assert not (out / LOCK).exists() and not (stage / LOCK).exists()
    # the next run that finishes replaces the earlier files (its own, the user's stays) and the staging folder goes
    res = _orbatt("run", "paper_coupled", "--set", "run.orbits=0.1", "--out", out, "--no-progress")
    assert res.returncode == 0, res.stderr
    assert not stage.exists()
    man = json.loads((out / "manifest.json").read_text())
    assert man["finished"] is True and man["scenario"]["run"]["orbits"] == 0.1
    assert all(p.startswith(str(out) + "/") for p in man["figures"]) and len(man["figures"]) == 11
    assert set(man["files"]) == set(before) - {"notes.txt"}
    assert (out / "results.csv").read_bytes() != before["results.csv"]
    assert (out / "notes.txt").read_text() == "mine\n"
    assert not (out / RECORD).exists() and not (out / LOCK).exists()


def test_a_run_that_fails_over_a_finished_one_keeps_it(tmp_path, monkeypatch):
    """An error while the run goes (a results row that cannot be written, after 10 rows)."""
    from master.engine.run import run_scenario
    from master.errors import OrbattError
    from master.output.results import Recorder
    scen = ROOT / "scenarios" / "paper_guidance_only.toml"
    out = tmp_path / "out"
    run_scenario(scen, out, overrides=["run.orbits=0.05"], progress=False, plot=False)
    before = _snapshot(out)
    row, calls, said = Recorder.row, [], []

    def failing(self, *a, **k):
        calls.append(1)
        if len(calls) > 10:
            raise OrbattError("results.csv: cannot write (No space left on device)")
        return row(self, *a, **k)
    monkeypatch.setattr(Recorder, "row", failing)
    with pytest.raises(OrbattError, match="No space left"):
        run_scenario(scen, out, overrides=["run.orbits=0.2"], progress=False, plot=False, report=said.append)
    assert _snapshot(out) == before
    stage = tmp_path / "out.unfinished"
    assert said[-1] == f"the earlier results in {out}/ are as they were; this run's results so far are in {stage}/"
    m = json.loads((stage / "manifest.json").read_text())
    assert m["finished"] is False and "No space left" in m["error"]
    assert (stage / "results.csv").read_bytes().count(b"\n") > 8


def test_a_users_file_where_the_rerun_writes_is_refused_before_it_runs(tmp_path):
    out = tmp_path / "out"
    res = _orbatt("run", "paper_guidance_only", "--set", "run.orbits=0.05", "--out", out, "--no-plot",
                  "--no-progress")
    assert res.returncode == 0, res.stderr
    before = _snapshot(out)
    (out / "summary.png").write_bytes(b"my figure")
    res = _orbatt("run", "paper_guidance_only", "--set", "run.orbits=0.05", "--out", out, "--no-progress")
    assert res.returncode == 1 and "summary.png: exists and was not written by orbatt" in res.stderr
    assert _snapshot(out) == {**before, "summary.png": b"my figure"}
    assert not (tmp_path / "out.unfinished").exists()


def test_a_formation_over_a_finished_formation_replaces_every_chaser_folder(tmp_path):
    out = tmp_path / "out"
    sets = ["--set", "run.orbits=0.03", "--no-plot", "--no-progress"]
    assert _orbatt("run", "formation_train4", "--out", out, *sets).returncode == 0
    first = {n: _snapshot(out / n) for n in ("aft1", "fwd2")}
    res = _orbatt("run", "formation_train4", "--out", out, "--set", "run.orbits=0.05", *sets[2:])
    assert res.returncode == 0, res.stderr
    assert not (tmp_path / "out.unfinished").exists()
    top = json.loads((out / "manifest.json").read_text())
    assert top["finished"] is True and top["formation"]["chasers"]["aft1"]["run"]["orbits"] == 0.05
    for n in ("aft1", "fwd2"):
        m = json.loads((out / n / "manifest.json").read_text())
        assert m["finished"] is True and set(m["files"]) == set(first[n])
        assert (out / n / "results.csv").read_bytes() != first[n]["results.csv"]


@pytest.mark.parametrize("earlier", [False, True])
def test_ctrl_c_while_drawing_says_which_figures_exist_and_how_to_draw_the_rest(tmp_path, monkeypatch, earlier):
    """The simulation finished, Ctrl-C came in the figures: the manifest says
    finished, figures_interrupted and the figures written (none here), the console how to draw them;
    over an earlier run, the finished results replace it."""
    import master.output.formation_plots as fp
    from master.engine.run import run_scenario
    scen = ROOT / "scenarios" / "paper_guidance_only.toml"
    out = tmp_path / "out"
    if earlier:
        run_scenario(scen, out, overrides=["run.orbits=0.05"], progress=False, plot=False)

    def ctrl_c(*a, **k):
        raise KeyboardInterrupt
    monkeypatch.setattr(fp, "plot_run", ctrl_c)
    said = []
    with pytest.raises(KeyboardInterrupt):
        run_scenario(scen, out, overrides=["run.orbits=0.1"], progress=False, plot=True, report=said.append)
    m = json.loads((out / "manifest.json").read_text())
    assert m["finished"] is True and m["scenario"]["run"]["orbits"] == 0.1
    assert m["figures_interrupted"] is True and m["figures"] == []
    assert "orbatt plot" in m["figures_note"]
    assert said[-1] == (f"the run finished; interrupted while drawing the figures (0 written): "
                        f"`orbatt plot {out}` draws them")
    assert not (tmp_path / "out.unfinished").exists()
    assert (out / "results.csv").is_file() and not (out / RECORD).exists() and not (out / LOCK).exists()
