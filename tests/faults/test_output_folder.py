"""Output folder faults: orbatt removes or replaces only files it wrote, one writer per folder,
nothing written outside the folder (no symlink followed), no temporary litter."""
import hashlib
import json
import os
import subprocess
import sys

import pytest

from fault_fmus import ROOT, one_error_line, orbatt
from master.errors import OutputFolderError
from master.output.folder import LOCK, OutputFolder

pytestmark = pytest.mark.faults

QUICK = ("run", "paper_guidance_only", "--set", "run.orbits=0.2")


def _digests(folder):
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir()) if p.is_file()}


def _litter(folder):
    return [p.name for p in folder.iterdir() if p.name.endswith(".tmp") or p.name.startswith(".orbatt")]


def test_a_users_own_files_survive_runs_with_and_without_figures(tmp_path):
    (tmp_path / "my_picture.png").write_bytes(b"mine")
    (tmp_path / "notes.txt").write_text("mine")
    for extra in (("--no-plot",), ()):
        r = orbatt(*QUICK, "--out", tmp_path, *extra)
        assert r.returncode == 0, r.stderr
    assert (tmp_path / "my_picture.png").read_bytes() == b"mine"
    assert (tmp_path / "notes.txt").read_text() == "mine"
    man = json.loads((tmp_path / "manifest.json").read_text())
    assert "my_picture.png" not in man["files"] and "results.csv" in man["files"]
    assert "relative_position.png" in man["files"]
    assert not _litter(tmp_path)


def test_a_file_the_run_would_overwrite_that_orbatt_did_not_write_is_refused(tmp_path):
    (tmp_path / "results.csv").write_text("my own data\n")
    r = orbatt(*QUICK, "--out", tmp_path, "--no-plot")
    lines = one_error_line(r)
    assert r.returncode == 1 and len(lines) == 1 and "results.csv" in lines[0] and "not written by orbatt" in lines[0]
    assert (tmp_path / "results.csv").read_text() == "my own data\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results.csv"]


def test_a_figure_name_held_by_a_users_file_is_refused_before_the_run(tmp_path):
    (tmp_path / "relative_position.png").write_bytes(b"mine")
    r = orbatt(*QUICK, "--out", tmp_path)
    assert r.returncode == 1 and "relative_position.png" in one_error_line(r)[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["relative_position.png"]


@pytest.mark.parametrize("bad", [("--set", "run.algorithm=fixed-step", "--set", "run.guidance_period_s=33"),
                                 ("--set", "target.e=0")])
def test_a_check_that_fails_on_the_inputs_leaves_the_earlier_run_as_it_was(tmp_path, bad):
    assert orbatt(*QUICK, "--out", tmp_path).returncode == 0
    before = _digests(tmp_path)
    r = orbatt(*QUICK, *bad, "--out", tmp_path)
    assert r.returncode == 1 and len(one_error_line(r)) == 1
    assert _digests(tmp_path) == before


def test_a_live_lock_refuses_a_second_writer_naming_the_pid(tmp_path):
    with OutputFolder(tmp_path):
        r = orbatt(*QUICK, "--out", tmp_path, "--no-plot")
        (line,) = one_error_line(r)
        assert r.returncode == 1 and str(os.getpid()) in line and "in use" in line
        assert not (tmp_path / "results.csv").exists()
        with pytest.raises(OutputFolderError, match=str(os.getpid())):
            OutputFolder(tmp_path).open()
    assert not (tmp_path / LOCK).exists()


def test_a_stale_lock_of_a_dead_process_is_recovered_with_a_message(tmp_path):
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    import socket
    (tmp_path / LOCK).write_text(f"{p.pid} {socket.gethostname()}\n")
    r = orbatt(*QUICK, "--out", tmp_path, "--no-plot")
    assert r.returncode == 0, r.stderr
    assert f"stale lock of orbatt process {p.pid}" in r.stderr
    assert not (tmp_path / LOCK).exists()


def test_planted_symlinks_are_never_followed(tmp_path):
    out, outside = tmp_path / "out", tmp_path / "outside.txt"
    outside.write_text("precious")
    assert orbatt(*QUICK, "--out", out, "--no-plot").returncode == 0
    # the names a careless or hostile neighbour would plant: an old temp name and orbatt's own files
    for name in ("manifest.json.tmp", "results.csv", "events.csv"):
        (out / name).unlink(missing_ok=True)
        (out / name).symlink_to(outside)
    r = orbatt(*QUICK, "--out", out, "--no-plot")
    assert r.returncode == 0, r.stderr
    assert outside.read_text() == "precious"
    assert not (out / "results.csv").is_symlink() and (out / "results.csv").stat().st_size > 100
    assert _litter(out) == ["manifest.json.tmp"] and (out / "manifest.json.tmp").is_symlink()   # not orbatt's


def test_atomic_writes_leave_no_temporary_file_after_a_failure(tmp_path):
    with OutputFolder(tmp_path) as f:
        with pytest.raises(RuntimeError):
            with f.atomic("manifest.json") as fh:
                fh.write("half")
                raise RuntimeError("disk gone")
        assert not (tmp_path / "manifest.json").exists()
        assert [p.name for p in tmp_path.iterdir()] == [LOCK]
    assert not tmp_path.exists() or not any(tmp_path.iterdir())


def test_a_folder_orbatt_created_for_a_refused_run_is_removed(tmp_path):
    out = tmp_path / "new"
    r = orbatt(*QUICK, "--set", "target.e=0", "--out", out)
    assert r.returncode == 1 and not out.exists()


def test_plot_replaces_only_its_own_figures(tmp_path):
    assert orbatt(*QUICK, "--out", tmp_path, "--no-plot").returncode == 0
    (tmp_path / "semi_major_axis.png").write_bytes(b"mine")
    r = orbatt("plot", tmp_path)
    assert r.returncode == 1 and "semi_major_axis.png" in one_error_line(r)[0]
    assert (tmp_path / "semi_major_axis.png").read_bytes() == b"mine"
    (tmp_path / "semi_major_axis.png").unlink()
    assert orbatt("plot", tmp_path).returncode == 0
    man = json.loads((tmp_path / "manifest.json").read_text())
    assert "semi_major_axis.png" in man["files"] and man["finished"] is True
    assert orbatt("plot", tmp_path).returncode == 0          # its own figures: replaced
    assert not _litter(tmp_path)


def test_export_ssp_never_replaces_an_input_fmu_or_a_foreign_file(tmp_path):
    import shutil
    fmu = tmp_path / "my.fmu"
    shutil.copy(ROOT / "fmus" / "KeplerOrbit.fmu", fmu)
    digest = hashlib.sha256(fmu.read_bytes()).hexdigest()
    for extra in ((), ("--force",)):
        r = orbatt("export-ssp", "paper_coupled", fmu, "--fmu", f"chaser={fmu}", *extra)
        assert r.returncode == 1 and "an input of the export" in one_error_line(r)[0]
    assert hashlib.sha256(fmu.read_bytes()).hexdigest() == digest
    other = tmp_path / "other.ssp"
    other.write_text("not mine to replace")
    r = orbatt("export-ssp", "paper_coupled", other)
    assert r.returncode == 1 and "--force" in one_error_line(r)[0] and other.read_text() == "not mine to replace"
    assert orbatt("export-ssp", "paper_coupled", other, "--force").returncode == 0
    assert orbatt("export-ssp", "paper_coupled", other).returncode == 0      # its own archive: replaced
    assert sorted(p.name for p in tmp_path.iterdir()) == ["my.fmu", "other.ssp"]
