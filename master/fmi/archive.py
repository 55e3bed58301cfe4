"""Bounded, confined extraction of FMU archives (docs/security.md).

An FMU is a zip archive. Before anything of it is unpacked (or its
modelDescription.xml read), :func:`check_archive` reads the zip's central
directory only and refuses

* members whose total uncompressed size exceeds :data:`MAX_BYTES`
  (environment variable ``ORBATT_FMU_MAX_BYTES``), or more members than
  :data:`MAX_MEMBERS` (``ORBATT_FMU_MAX_MEMBERS``): limits no real FMU reaches
  (ours unpack to about 0.8 MB in 36 files), so a zip bomb is refused before
  a byte of it is written;
* member paths that would land outside the extraction folder: absolute paths,
  drive letters, backslashes, ``..`` components, and symbolic-link members.

:func:`extract_fmu` then unpacks member by member, never writing more than a
member's declared size (Python's :mod:`zipfile` stops there and checks the
CRC). A folder it creates is named ``orbatt_fmu_<pid>_<random>`` in the temp
dir and holds an owner file ``.orbatt_owner`` (PID and process start time); it
is removed when the FMU is closed, when extraction fails, and at the exit of
the process. Folders left by a process that died (killed, crashed) are removed
by :func:`clean_stale`, which the first extraction of every process calls: it
deletes only folders of that name pattern, owned by this user, whose owner
file names a process that no longer runs.
"""
import atexit
import os
import re
import shutil
import stat
import tempfile
import zipfile
import zlib
from pathlib import Path, PurePosixPath

from ..errors import FMUError

#: default limit of the members' total uncompressed size (bytes); ORBATT_FMU_MAX_BYTES overrides it
MAX_BYTES = 2 * 1024 ** 3
#: default limit of the number of members; ORBATT_FMU_MAX_MEMBERS overrides it
MAX_MEMBERS = 20_000
PREFIX = "orbatt_fmu_"
OWNER_FILE = ".orbatt_owner"
_NAME = re.compile(rf"^{PREFIX}(\d+)_[A-Za-z0-9_]+$")
_CHUNK = 1 << 20
_cleaned = False


def _limit(env, default):
    raw = os.environ.get(env, "").strip()
    if not raw:
        return default
    try:
        value = int(float(raw))
    except ValueError:
        raise FMUError(f"{env}={raw!r}: not a number of {'bytes' if 'BYTES' in env else 'members'}") from None
    if value < 1:
        raise FMUError(f"{env}={raw!r}: must be >= 1")
    return value


def _size(n):
    for unit, f in (("GiB", 1024 ** 3), ("MiB", 1024 ** 2), ("KiB", 1024)):
        if n >= f:
            return f"{n / f:.1f} {unit}"
    return f"{n} B"


def _bad_name(info):
    """Why a member's path is refused ('' when it is fine)."""
    name = info.filename
    if stat.S_ISLNK(info.external_attr >> 16):
        return "is a symbolic link"
    if "\\" in name or name.startswith("/") or re.match(r"^[A-Za-z]:", name) or "\0" in name:
        return "is an absolute path or has a drive letter or backslash"
    if ".." in PurePosixPath(name).parts:
        return "has a '..' component"
    return ""


def check_archive(path):
    """Refuse an FMU archive whose unpacking is unbounded or escapes its folder.

    Reads the zip's central directory only (nothing is decompressed).

    Parameters
    ----------
    path : path-like
        The .fmu file.

    Returns
    -------
    list of zipfile.ZipInfo
        The members, checked.

    Raises
    ------
    FMUError
        One line naming the file, what exceeds which limit and how to raise it,
        or the offending member.
    """
    path = Path(path)
    try:
        with zipfile.ZipFile(path) as z:
            infos = z.infolist()
    except (zipfile.BadZipFile, OSError, ValueError) as exc:
        raise FMUError(f"{path}: not a readable FMU (not a zip archive: {exc})") from None
    max_members = _limit("ORBATT_FMU_MAX_MEMBERS", MAX_MEMBERS)
    if len(infos) > max_members:
        raise FMUError(f"{path}: refused: {len(infos)} archive members, above the limit of {max_members} "
                       f"(if the FMU is genuine, raise it: ORBATT_FMU_MAX_MEMBERS={len(infos)})")
    total = sum(i.file_size for i in infos)
    max_bytes = _limit("ORBATT_FMU_MAX_BYTES", MAX_BYTES)
    if total > max_bytes:
        packed = sum(i.compress_size for i in infos)
        raise FMUError(f"{path}: refused: its members unpack to {_size(total)} ({_size(packed)} packed), "
                       f"above the limit of {_size(max_bytes)} (a zip bomb? if the FMU is genuine, raise "
                       f"the limit: ORBATT_FMU_MAX_BYTES={total})")
    for info in infos:
        why = _bad_name(info)
        if why:
            raise FMUError(f"{path}: refused: archive member {info.filename!r} {why} "
                           f"(members must stay inside the extraction folder)")
    return infos


# ---------------------------------------------------------------- extraction folders
def _start_time(pid):
    """The process's start time in clock ticks since boot (Linux /proc), or None if unknown."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            fields = f.read().rsplit(b")", 1)[1].split()
        return int(fields[19])
    except (OSError, IndexError, ValueError):
        return None


def _alive(pid, start_time):
    """False only when the process that wrote an owner file certainly no longer runs."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:       # runs, as another user
        return True
    except OSError:
        return True
    now = _start_time(pid)
    return start_time is None or now is None or now == start_time   # else: the PID was reused


def new_extraction_dir():
    """A new empty folder ``<tmp>/orbatt_fmu_<pid>_<random>`` with its owner file.

    Returns
    -------
    pathlib.Path
    """
    global _cleaned
    if not _cleaned:
        _cleaned = True
        clean_stale()
        atexit.register(_remove_own)
    pid = os.getpid()
    d = Path(tempfile.mkdtemp(prefix=f"{PREFIX}{pid}_"))
    (d / OWNER_FILE).write_text(f"{pid} {_start_time(pid) or ''}\n")
    return d


def after_fork():
    """In a forked child: forget the parent's clean-up state, so that the child's first
    :func:`new_extraction_dir` cleans and registers its own removal at exit, as a new process does."""
    global _cleaned
    _cleaned = False


def _owner(d):
    """(pid, start time) from an extraction folder's owner file, or None if it is not one of ours."""
    m = _NAME.match(d.name)
    try:
        if not m or d.is_symlink() or not d.is_dir() or d.stat().st_uid != os.getuid():
            return None
        parts = (d / OWNER_FILE).read_text().split()
        pid = int(parts[0])
        start = int(parts[1]) if len(parts) > 1 else None
    except (OSError, ValueError, IndexError):
        return None
    return (pid, start) if pid == int(m.group(1)) else None


def clean_stale(tmpdir=None):
    """Remove the extraction folders of orbatt processes that died; the list removed.

    Only folders named ``orbatt_fmu_<pid>_*`` owned by this user and holding an
    owner file of that PID are considered, and only those whose process no
    longer runs are removed (others' folders and live runs' are kept).
    """
    base = Path(tmpdir or tempfile.gettempdir())
    removed: list[Path] = []
    try:
        entries = list(base.iterdir())
    except OSError:
        return removed
    for d in entries:
        owner = _owner(d)
        if owner is not None and not _alive(*owner):
            shutil.rmtree(d, ignore_errors=True)
            removed.append(d)
    return removed


def _remove_own():
    """At exit: remove this process's extraction folders that are still there."""
    pid = os.getpid()
    for d in Path(tempfile.gettempdir()).glob(f"{PREFIX}{pid}_*"):
        if _owner(d) is not None and _owner(d)[0] == pid:
            shutil.rmtree(d, ignore_errors=True)


def extract_fmu(path, dest=None):
    """Check an FMU archive (:func:`check_archive`) and unpack it.

    Parameters
    ----------
    path : path-like
        The .fmu file.
    dest : path-like, optional
        Folder to unpack into; default a new :func:`new_extraction_dir`.
        A folder created here is removed again when unpacking fails.

    Returns
    -------
    pathlib.Path
        The folder holding the unpacked FMU.
    """
    path = Path(path)
    infos = check_archive(path)
    created = dest is None or not Path(dest).exists()
    d = new_extraction_dir() if dest is None else Path(dest)
    try:
        d.mkdir(parents=True, exist_ok=True)
        root = d.resolve()
        with zipfile.ZipFile(path) as z:
            for info in infos:
                target = (root / info.filename).resolve()
                if root != target and root not in target.parents:   # belt and braces to check_archive
                    raise FMUError(f"{path}: refused: archive member {info.filename!r} leaves the folder")
                if info.is_dir():
                    target.mkdir(parents=True, exist_ok=True)
                    continue
                target.parent.mkdir(parents=True, exist_ok=True)
                with z.open(info) as src, open(target, "wb") as dst:
                    shutil.copyfileobj(src, dst, _CHUNK)     # zipfile stops at the declared size
    except BaseException as exc:
        if created:
            shutil.rmtree(d, ignore_errors=True)
        if isinstance(exc, (zipfile.BadZipFile, EOFError, ValueError, zlib.error)):
            raise FMUError(f"{path}: cannot unpack: {exc}") from None
        if isinstance(exc, OSError):         # a full disk or a file size limit in the temporary folder
            raise FMUError(f"{path}: cannot unpack into {d}: {exc.strerror or exc}") from None
        raise
    return d
