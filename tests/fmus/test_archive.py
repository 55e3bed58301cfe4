"""fmus tier: bounded, confined FMU extraction (master/fmi/archive.py, docs/security.md).

The hostile archives are built here, member by member (a small zip writer, so
that any name, attribute and raw deflate stream can be written): a zip bomb
made of a real FMU plus one member that inflates to 2.5 GiB of zeros from
2.6 MB (deflate blocks ended by a full flush are independent, so one
compressed 16 MiB block repeated is a valid stream), and members that would
land outside the extraction folder.
"""
import os
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import time
import zipfile
import zlib
from pathlib import Path

import pytest

from master.cli import main
from master.errors import FMUError
from master.fmi import archive
from master.fmi.archive import MAX_BYTES, check_archive, clean_stale, extract_fmu
from master.fmi.fmu import FMUInstance

# one xdist worker runs the module (--dist loadgroup): its module-scoped fixture is made once
pytestmark = [pytest.mark.fmus, pytest.mark.xdist_group("archive_bomb")]

ROOT = Path(__file__).resolve().parents[2]
BLOCK = 1 << 24                           # 16 MiB of zeros per repeated deflate block
BOMB_BLOCKS = 160                         # 2.5 GiB in all
S_IFLNK = 0o120000


def _deflate(data):
    c = zlib.compressobj(9, zlib.DEFLATED, -15)
    return c.compress(data) + c.flush()


def write_zip(dst, members):
    """Write a zip of ``members``: (name, raw bytes, crc, size, method, unix mode) each."""
    central, offset = [], 0
    with open(dst, "wb") as f:
        for name, raw, crc, size, method, mode in members:
            n = name.encode()
            f.write(struct.pack("<4sHHHHHLLLHH", b"PK\x03\x04", 20, 0, method, 0, 0x21, crc, len(raw), size,
                                len(n), 0) + n)
            f.write(raw)
            central.append(struct.pack("<4sHHHHHHLLLHHHHHLL", b"PK\x01\x02", 0x0314, 20, 0, method, 0, 0x21,
                                       crc, len(raw), size, len(n), 0, 0, 0, 0, mode << 16, offset) + n)
            offset += 30 + len(n) + len(raw)
        cd = b"".join(central)
        f.write(cd + struct.pack("<4sHHHHLLH", b"PK\x05\x06", 0, 0, len(members), len(members), len(cd),
                                 offset, 0))
    return dst


def members_of(fmu):
    """The members of a real FMU as write_zip tuples (deflated)."""
    with zipfile.ZipFile(fmu) as z:
        return [(i.filename, _deflate(z.read(i)), i.CRC, i.file_size, 8, 0o100644)
                for i in z.infolist() if not i.is_dir()]


def zeros_member(name, n_blocks, block=BLOCK):
    """A member inflating to n_blocks*block zero bytes from about n_blocks*block/1000 bytes."""
    c = zlib.compressobj(9, zlib.DEFLATED, -15)
    one = c.compress(bytes(block)) + c.flush(zlib.Z_FULL_FLUSH)
    crc, zero = 0, bytes(block)
    for _ in range(n_blocks):
        crc = zlib.crc32(zero, crc)
    return (name, one * n_blocks + b"\x03\x00", crc, n_blocks * block, 8, 0o100644)


@pytest.fixture
def private_tmp(tmp_path, monkeypatch):
    """tempfile's folder (where extractions go) moved into the test's own folder."""
    d = tmp_path / "tmp"
    d.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(d))
    monkeypatch.setenv("TMPDIR", str(d))
    return d


def _bytes_under(d):
    return sum(p.stat().st_size for p in Path(d).rglob("*") if p.is_file())


@pytest.fixture(scope="module")
def bomb(fmu_paths, tmp_path_factory):
    """KeplerOrbit.fmu plus resources/table.bin inflating to 2.5 GiB (> MAX_BYTES)."""
    dst = tmp_path_factory.mktemp("bomb") / "KeplerOrbit.fmu"
    write_zip(dst, members_of(fmu_paths["KeplerOrbit"]) + [zeros_member("resources/table.bin", BOMB_BLOCKS)])
    with zipfile.ZipFile(dst) as z:     # a valid archive (zeros_member's CRC: test_the_limit_can_be_raised)
        info = z.getinfo("resources/table.bin")
        assert info.file_size == BOMB_BLOCKS * BLOCK > MAX_BYTES
        with z.open(info) as f:
            assert f.read(BLOCK) == bytes(BLOCK)
    assert dst.stat().st_size < 4e6
    return dst


def test_zip_bomb_is_refused_before_anything_is_unpacked(bomb, private_tmp):
    t0 = time.perf_counter()
    with pytest.raises(FMUError) as e:
        FMUInstance(bomb, "chaser")
    dt = time.perf_counter() - t0
    msg = str(e.value)
    assert "\n" not in msg and str(bomb) in msg and "2.5 GiB" in msg and "limit of 2.0 GiB" in msg
    assert "ORBATT_FMU_MAX_BYTES=" in msg
    written = _bytes_under(private_tmp)
    print(f"zip bomb ({bomb.stat().st_size / 1e6:.1f} MB -> 2.5 GiB) refused in {dt * 1e3:.1f} ms, "
          f"{written} bytes written to the temp dir")
    assert written == 0 and not list(private_tmp.iterdir())
    assert dt < 2.0


def test_check_static_refuses_the_bomb_in_one_line(bomb, private_tmp, capsys):
    assert main(["check", "--static", str(bomb)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"orbatt: error: {bomb}: refused: its members unpack to 2.5 GiB")
    assert not list(private_tmp.iterdir())


def test_the_limit_can_be_raised(fmu_paths, tmp_path, private_tmp, monkeypatch):
    fmu = write_zip(tmp_path / "big.fmu", members_of(fmu_paths["KeplerOrbit"])
                    + [zeros_member("resources/table.bin", 2, block=1 << 20)])
    monkeypatch.setenv("ORBATT_FMU_MAX_BYTES", str(2 << 20))
    with pytest.raises(FMUError, match=r"unpack to 2\.\d MiB .*limit of 2\.0 MiB .*ORBATT_FMU_MAX_BYTES=\d+"):
        extract_fmu(fmu)
    monkeypatch.setenv("ORBATT_FMU_MAX_BYTES", str(3 << 20))
    d = extract_fmu(fmu)
    assert (d / "resources" / "table.bin").stat().st_size == 2 << 20
    assert (d / "modelDescription.xml").is_file()
    monkeypatch.setenv("ORBATT_FMU_MAX_BYTES", "lots")
    with pytest.raises(FMUError, match="ORBATT_FMU_MAX_BYTES='lots': not a number of bytes"):
        check_archive(fmu)


def test_member_count_limit(fmu_paths, private_tmp, monkeypatch):
    monkeypatch.setenv("ORBATT_FMU_MAX_MEMBERS", "10")
    with pytest.raises(FMUError, match=r"refused: \d+ archive members, above the limit of 10 .*"
                                       r"ORBATT_FMU_MAX_MEMBERS=\d+"):
        extract_fmu(fmu_paths["KeplerOrbit"])
    assert not list(private_tmp.iterdir())


@pytest.mark.parametrize("name, mode, why", [
    ("../outside.txt", 0o100644, "has a '..' component"),
    ("resources/../../outside.txt", 0o100644, "has a '..' component"),
    ("/tmp/outside.txt", 0o100644, "absolute path"),
    ("C:/outside.txt", 0o100644, "drive letter"),
    ("resources\\..\\outside.txt", 0o100644, "backslash"),
    ("resources/link", S_IFLNK | 0o777, "is a symbolic link"),
])
def test_members_leaving_the_folder_are_refused(fmu_paths, tmp_path, private_tmp, name, mode, why):
    data = b"/etc/passwd" if mode & S_IFLNK == S_IFLNK else b"written outside\n"
    fmu = write_zip(tmp_path / "evil.fmu", members_of(fmu_paths["KeplerOrbit"])
                    + [(name, data, zlib.crc32(data), len(data), 0, mode)])
    dest = tmp_path / "x" / "y"
    with pytest.raises(FMUError) as e:
        extract_fmu(fmu, dest)
    assert f"{fmu}: refused: archive member {name!r}" in str(e.value) and why in str(e.value)
    assert not dest.exists() and not (tmp_path / "x" / "outside.txt").exists()
    assert not list(private_tmp.iterdir())


def test_folder_removed_on_close_and_on_a_corrupt_member(fmu_paths, tmp_path, private_tmp):
    fmu = FMUInstance(fmu_paths["KeplerOrbit"], "target")
    d = fmu.unzip_dir
    assert d.parent == private_tmp and d.name.startswith(f"orbatt_fmu_{os.getpid()}_")
    assert (d / ".orbatt_owner").read_text().split()[0] == str(os.getpid())
    fmu.instantiate()
    fmu.close()
    assert not d.exists()
    bad = members_of(fmu_paths["KeplerOrbit"])
    name, raw, crc, size, method, mode = bad[-1]
    bad[-1] = (name, raw, crc ^ 1, size, method, mode)          # wrong CRC: detected after writing it
    corrupt = write_zip(tmp_path / "corrupt.fmu", bad)
    with pytest.raises(FMUError, match=rf"{corrupt}: cannot unpack: .*CRC"):
        extract_fmu(corrupt)
    assert not list(private_tmp.iterdir())


_EXTRACT_AND_DIE = """
import os, sys
from master.fmi.archive import extract_fmu
d = extract_fmu(sys.argv[1])
print(d, flush=True)
if sys.argv[2] == "kill":
    os.kill(os.getpid(), 9)     # no atexit, no close: the folder stays behind
"""


def _extract_in_child(fmu, how, tmp):
    r = subprocess.run([sys.executable, "-c", _EXTRACT_AND_DIE, str(fmu), how], capture_output=True, text=True,
                       cwd=ROOT, env=dict(os.environ, TMPDIR=str(tmp)), timeout=120)
    return Path(r.stdout.strip()), r.returncode


def test_stale_folders_of_dead_processes_are_cleaned(fmu_paths, private_tmp):
    fmu = fmu_paths["KeplerOrbit"]
    d, rc = _extract_in_child(fmu, "exit", private_tmp)
    assert rc == 0 and d.name.startswith("orbatt_fmu_") and not d.exists()      # removed at exit
    d, rc = _extract_in_child(fmu, "kill", private_tmp)
    assert rc == -signal.SIGKILL and (d / "modelDescription.xml").is_file()    # left behind by a kill
    mine = extract_fmu(fmu)                                  # a live process's folder (this one)
    dead_pid = int(d.name.split("_")[2])
    not_ours = [private_tmp / f"orbatt_fmu_{dead_pid}_noowner", private_tmp / "orbatt_fmu_abcdef",
                private_tmp / f"other_{dead_pid}_x"]
    for n in not_ours:
        n.mkdir()
    (not_ours[2] / ".orbatt_owner").write_text(f"{dead_pid}\n")
    assert clean_stale() == [d]
    assert not d.exists() and mine.is_dir() and all(n.is_dir() for n in not_ours)
    # the next process's first extraction does the same
    d2, rc = _extract_in_child(fmu, "kill", private_tmp)
    assert d2.is_dir()
    _, rc = _extract_in_child(fmu, "exit", private_tmp)
    assert rc == 0 and not d2.exists() and mine.is_dir() and all(n.is_dir() for n in not_ours)
    shutil.rmtree(mine)


def test_a_reused_pid_does_not_keep_a_folder(private_tmp):
    d = archive.new_extraction_dir()
    pid, start = (d / ".orbatt_owner").read_text().split()
    (d / ".orbatt_owner").write_text(f"{pid} {int(start) - 1}\n")   # this PID, another process's start
    assert clean_stale() == [d] and not d.exists()
