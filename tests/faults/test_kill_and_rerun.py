"""After ``kill -9`` of orbatt (the OOM killer, a lost SSH session) the folder can be reused.

Truth: the folder's guarantee (docs/output_folder.md): orbatt replaces the files it wrote
and nothing else. A run killed with SIGKILL cannot write its manifest at the end, so every
file it creates must be listed (in the manifest or in the folder's ownership record
``.orbatt.files``) before it is created. Each test kills a real ``orbatt`` process once its
results exist, then runs again into the same folder: exit 0, the files replaced, and a
user's own file left alone (or, under a name the run writes, refused).
"""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from master.output.folder import LOCK, RECORD, OutputFolder

pytestmark = pytest.mark.faults

ROOT = Path(__file__).resolve().parents[2]
ORBATT = [sys.executable, "-m", "master.cli"]


def _orbatt(*args, timeout=300):
    return subprocess.run(ORBATT + [str(a) for a in args], capture_output=True, text=True, cwd=ROOT,
                          timeout=timeout)


def _descendants(pid):
    """PIDs of every process below ``pid`` (from /proc)."""
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        try:
            kids = [int(k) for k in Path(f"/proc/{p}/task/{p}/children").read_text().split()]
        except OSError:
            kids = []
        out += kids
        todo += kids
    return out


def _gone(pids, timeout=30.0):
    """Wait until none of ``pids`` runs (killed with their parent) or fail."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        alive = []
        for p in pids:
            try:
                st = Path(f"/proc/{p}/stat").read_text()
            except OSError:
                continue
            if st.rsplit(")", 1)[1].split()[0] != "Z":
                alive.append(p)
        if not alive:
            return
        time.sleep(0.05)
    raise AssertionError(f"processes {alive} still run {timeout} s after their parent was killed")


def kill_when(args, ready, timeout=120.0):
    """Start ``orbatt *args``; once ``ready()`` is true, SIGKILL it; wait until its processes are gone."""
    proc = subprocess.Popen(ORBATT + [str(a) for a in args], cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    t0 = time.monotonic()
    try:
        while not ready():
            assert proc.poll() is None, f"orbatt ended before it was killed: {proc.stderr.read().decode()}"
            assert time.monotonic() - t0 < timeout, "the run never got to the point where it is killed"
            time.sleep(0.02)
        below = _descendants(proc.pid)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL
    _gone(below)


def _rows(path):
    return path.read_bytes().count(b"\n")


def _grown(path, min_rows=50):
    return lambda: path.is_file() and _rows(path) >= min_rows


def test_a_run_killed_with_sigkill_leaves_a_folder_the_next_run_reuses(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine\n")
    kill_when(["run", "paper_coupled", "--out", out, "--no-plot", "--no-progress"], _grown(out / "results.csv"))
    killed = (out / "results.csv").read_bytes()
    assert (out / LOCK).exists()                        # the dead run's lock, recovered below
    man = json.loads((out / "manifest.json").read_text())
    assert man["finished"] is False
    assert "results.csv" in set(man["files"]) | set(json.loads((out / RECORD).read_text())["files"])
    # a user's file under a name the next run writes is still refused (the record is no blanket)
    (out / "summary.png").write_bytes(b"my figure")
    res = _orbatt("run", "paper_coupled", "--out", out, "--set", "run.orbits=0.2", "--no-progress")
    assert res.returncode == 1, res.stderr
    assert "removed the stale lock" in res.stderr
    assert "summary.png: exists and was not written by orbatt" in res.stderr.strip().splitlines()[-1]
    assert (out / "results.csv").read_bytes() == killed   # refused before the folder was touched
    # without figures the rerun replaces the killed run's files
    res = _orbatt("run", "paper_coupled", "--out", out, "--set", "run.orbits=0.2", "--no-plot", "--no-progress")
    assert res.returncode == 0, res.stderr
    man = json.loads((out / "manifest.json").read_text())
    assert man["finished"] is True and {"results.csv", "events.csv"} <= set(man["files"])
    new = (out / "results.csv").read_bytes()
    assert new != killed and new.count(b"time,") == 1    # the rerun's own file, one header
    assert float(new.splitlines()[-1].split(b",")[0]) == pytest.approx(man["summary"]["simulated_time_s"])
    assert (out / "notes.txt").read_text() == "mine\n" and (out / "summary.png").read_bytes() == b"my figure"
    assert not (out / RECORD).exists() and not (out / LOCK).exists()


def test_a_formation_killed_with_sigkill_leaves_folders_the_next_run_reuses(tmp_path):
    out = tmp_path / "out"
    kill_when(["run", "formation_train4", "--out", out, "--no-plot", "--no-progress"],
              _grown(out / "fwd2" / "results.csv"))
    (out / "aft1" / "mine.txt").write_text("mine\n")
    res = _orbatt("run", "formation_train4", "--out", out, "--set", "run.orbits=0.1", "--no-plot", "--no-progress")
    assert res.returncode == 0, res.stderr
    for name in ("aft2", "aft1", "fwd1", "fwd2"):
        man = json.loads((out / name / "manifest.json").read_text())
        assert man["finished"] is True and {"results.csv", "events.csv"} <= set(man["files"]), name
        assert not (out / name / RECORD).exists()
    assert json.loads((out / "manifest.json").read_text())["finished"] is True
    assert (out / "aft1" / "mine.txt").read_text() == "mine\n"


CAMPAIGN = """
scenario = "{scenario}"
samples = 3
seed = 1
set = ["run.orbits=1.5"]
metrics = ["final_rel_pos_m", "delta_v_m_s"]
[dispersions]
"guidance.k_n" = {{ uniform = [0.03, 0.07] }}
"""


@pytest.mark.sweep
def test_a_campaign_killed_with_sigkill_leaves_a_folder_the_next_sweep_reuses(tmp_path):
    camp = tmp_path / "camp.toml"
    camp.write_text(CAMPAIGN.format(scenario=ROOT / "scenarios" / "paper_coupled.toml"))
    out = tmp_path / "out"

    def sample_running():
        return any(_grown(d / "results.csv", 20)() and not (d / "summary.csv").exists()
                   and not json.loads((d / "manifest.json").read_text() or "{}").get("finished")
                   for d in (out / "runs").glob("*")) if (out / "runs").is_dir() else False

    def ready():
        try:
            return sample_running()
        except (OSError, ValueError):
            return False
    kill_when(["sweep", camp, "--out", out, "--workers", "1", "--no-plot", "--no-progress"], ready)
    (out / "notes.txt").write_text("mine\n")
    res = _orbatt("sweep", camp, "--out", out, "--workers", "1", "--no-plot", "--no-progress")
    assert res.returncode == 0, res.stderr
    rows = (out / "runs.csv").read_text().splitlines()[1:]
    assert len(rows) == 3 and all(r.split(",")[1] == "ok" for r in rows), rows
    for d in (out / "runs").glob("*"):
        assert json.loads((d / "manifest.json").read_text())["finished"] is True, d
        assert not (d / RECORD).exists() and not (d / LOCK).exists()
    assert (out / "notes.txt").read_text() == "mine\n"


# ---------------------------------------------------------------- the record itself, without a kill
def test_every_file_is_in_the_record_before_a_manifest_lists_it(tmp_path):
    """What the next run sees at any moment of this one: a file just created, or just moved in,
    and not in the manifest yet, is orbatt's; once the manifest lists it the record is gone; a
    name the record never held stays the user's."""
    out = tmp_path / "out"
    with OutputFolder(out) as f:
        f.write_manifest({"scenario": {}, "start": 1, "finished": False})
        with f.create("results.csv") as fh:
            fh.write("time\n")
            with OutputFolder(out, lock=False) as nxt:          # the next run, were this one killed now
                assert "results.csv" in nxt.owned
        with f.staging() as stage:
            (stage / "fig.png").write_bytes(b"png")
            f.adopt(stage / "fig.png", "fig.png")
        (out / "user.png").write_bytes(b"mine")
        with OutputFolder(out, lock=False) as nxt:
            assert {"results.csv", "fig.png"} <= nxt.owned and "user.png" not in nxt.owned
        assert set(json.loads((out / RECORD).read_text())["files"]) == {"results.csv", "fig.png"}
        f.write_manifest({"scenario": {}, "start": 1, "finished": True})
        assert not (out / RECORD).exists()
    with OutputFolder(out, lock=False) as nxt:
        assert {"results.csv", "fig.png", "manifest.json"} == nxt.owned


def test_a_record_of_files_that_are_gone_is_removed_when_the_folder_closes(tmp_path):
    out = tmp_path / "out"
    with OutputFolder(out) as f:
        with f.create("results.csv") as fh:
            fh.write("time\n")
        assert (out / RECORD).exists()
        os.unlink(out / "results.csv")
    assert not (out / RECORD).exists()
