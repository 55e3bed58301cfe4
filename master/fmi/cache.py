"""The user's cache: the master's compiled exchange library and, for an installed orbatt, the FMUs.

The cache folder is ``$ORBATT_CACHE`` (``$ORBATT_CACHE_DIR``, its older name, still works),
else the platform's user cache folder (Linux: ``$XDG_CACHE_HOME/orbatt``, else
``~/.cache/orbatt``; elsewhere ``platformdirs``'). Code is loaded from it (a shared library, the FMUs' binaries and
Python), so it must be this user's alone: :func:`private_dir` creates each folder with mode
0700 and refuses one that is a symbolic link, belongs to another user or is writable by its
group or by others (docs/security.md).

FMUs live in ``<cache>/fmus/<key>/`` (:func:`fmu_cache_dir`), the key made of the orbatt
version, the platform, the Python version and a digest of what they are built from; each FMU's stamp beside it records the SHA-256
of its sources (rebuilt when they change) and of the FMU file itself (checked before every
use: :mod:`master.fmi.build`).
"""
from __future__ import annotations

import hashlib
import os
import stat
import sys
import sysconfig
from pathlib import Path
from typing import Optional

from ..errors import BuildError

#: the environment variable naming the cache folder
ENV = "ORBATT_CACHE"
#: its older name, read when ENV is not set
OLD_ENV = "ORBATT_CACHE_DIR"


def cache_dir() -> Path:
    """The cache folder: ``$ORBATT_CACHE``, else ``$ORBATT_CACHE_DIR``, else the platform's user
    cache folder for orbatt (Linux: ``$XDG_CACHE_HOME/orbatt``, else ``~/.cache/orbatt``).

    Raises BuildError (one line) when none is known (no home folder and no variable set).
    """
    for name in (ENV, OLD_ENV):
        if os.environ.get(name):
            return Path(os.environ[name]).expanduser()
    if not sys.platform.startswith("linux"):       # macOS, Windows: the platform's own place
        import platformdirs
        return Path(platformdirs.user_cache_dir("orbatt", appauthor=False))
    try:                                            # the XDG base directories (platformdirs' answer on Linux)
        xdg = os.environ.get("XDG_CACHE_HOME", "")
        base = xdg if os.path.isabs(xdg) else str(Path.home() / ".cache")    # relative: ignored (XDG spec)
    except RuntimeError as exc:                     # no home folder known
        raise BuildError(f"no cache folder for orbatt ({exc}); set {ENV}") from None
    return Path(base) / "orbatt"


def fmu_cache_key() -> str:
    """The cache's FMU folder name: orbatt version, platform and Python (``0.2.0-linux-x86_64-py3.11``).

    The FMUs embed this Python's record (resources/orbatt-python.txt) and a binary compiled
    for this platform, so another Python or machine sharing the cache gets its own folder."""
    from ..version import __version__
    return f"{__version__}-{sysconfig.get_platform()}-py{sys.version_info[0]}.{sys.version_info[1]}"


def fmu_cache_dir(content: str = "") -> Path:
    """The folder of an installed orbatt's FMUs, ``<cache>/fmus/<key>[-<content>]`` (``content``: a
    digest of what the FMUs are built from), created private (:func:`private_dir`) with its
    parents in the cache. Raises BuildError (one line) when the cache is not this user's alone."""
    folder = cache_dir() / "fmus" / (fmu_cache_key() + (f"-{content}" if content else ""))
    for level in (folder.parent.parent, folder.parent, folder):
        private_dir(level, "orbatt runs no FMU from it")
    return folder


def not_private(st: os.stat_result, what: str) -> Optional[str]:
    """Why a file or folder with status ``st`` is not this user's alone (None when it is)."""
    if hasattr(os, "getuid") and st.st_uid != os.getuid():
        return f"{what} belongs to another user"
    if os.name != "nt" and st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):   # Windows: no such mode bits
        if st.st_mode & stat.S_ISVTX:        # /tmp and its kind: shared on purpose, chmod is no answer
            return (f"{what} is a shared folder, writable by others (set {ENV} to a folder of your own, "
                    f"e.g. {what}/orbatt-{os.environ.get('USER', 'me')})")
        return f"{what} is writable by group or others (chmod go-w {what})"
    return None


def private_dir(path: Path, refusal: str = "orbatt loads no library from it") -> None:
    """Create ``path`` (mode 0700) or check that it is a folder (not a symlink) of this user's that
    no one else can write to: code loaded from a folder others can write to, or through a link
    they can repoint, would run their code. Raises BuildError ending in ``refusal``."""
    path.mkdir(mode=0o700, parents=True, exist_ok=True)
    st = os.lstat(path)
    if not stat.S_ISDIR(st.st_mode):
        raise BuildError(f"{path} is a symbolic link or not a folder: {refusal}")
    problem = not_private(st, str(path))
    if problem:
        raise BuildError(f"{problem}: {refusal}")


def open_checked(path: Path) -> Optional[int]:
    """A file descriptor of ``path`` when it is a regular file (not a symlink) of this user's that
    no one else can write to; None when it is missing or is not."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0))
    except OSError:
        return None
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode) or not_private(st, str(path)):
        os.close(fd)
        return None
    return fd


def file_sha256(path: Path) -> str:
    """SHA-256 (hex) of the file at ``path``."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()
