"""The output folder of a run, a campaign or a figure set: what orbatt may touch there.

Guarantees (docs/output_folder.md):

* **one writer**: a lock file ``.orbatt.lock`` naming the holder's PID and host,
  created exclusively; a lock of a process that no longer runs (same host) is
  recovered with a one-line message, a live one refuses with one line;
* **only its own files**: the files orbatt wrote are listed in the folder's
  manifest (``files``); only those are removed or replaced. A file the new
  run would have to overwrite that is not in that list is refused with one
  line (:meth:`OutputFolder.claim`); every other file is left alone;
* **its own files even after a crash**: before orbatt creates a file that the
  folder's manifest does not list yet, it adds the name to the folder's
  ownership record ``.orbatt.files`` (renamed into place, so it is whole or
  absent); a manifest that lists the name takes over and the record is
  removed. After a ``kill -9`` (the OOM killer, a lost SSH session) the record
  still names every file the dead run created, so the next run into the
  folder counts them as orbatt's and replaces them, as it would after a
  clean end;
* **nothing outside**: every file is opened relative to the folder's
  descriptor with ``O_NOFOLLOW`` (a planted symlink is never followed), new
  files are created with ``O_EXCL``, and files written in one go go to a
  fresh temporary name and are renamed over the target atomically;
* **no litter**: temporary files and staging folders are removed on any
  failure (and a folder that orbatt created and left empty is removed).
"""
from __future__ import annotations

import contextlib
import errno
import json
import os
import secrets
import shutil
import socket
import stat
from pathlib import Path, PurePosixPath
from typing import IO, Any, Callable, Iterable, Iterator, Literal, Optional, Sequence, Union

from ..errors import OutputFolderError
from .run_folder import FINISHED, MANIFEST_JSON, RUN_FILES

LOCK = ".orbatt.lock"
#: the folder's ownership record: files orbatt created (or is about to create) that no manifest lists yet
RECORD = ".orbatt.files"
_OPEN_NEW = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)
_DIR = os.O_RDONLY | getattr(os, "O_DIRECTORY", 0) | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)
#: the files orbatt wrote next to a manifest of a release before the ``files`` list
LEGACY_FILES = {MANIFEST_JSON: RUN_FILES,
                "campaign.json": ("campaign.json", "runs.csv", "summary.csv")}
#: keys every manifest of such a release has (a JSON file without them is someone else's)
LEGACY_KEYS = {MANIFEST_JSON: ("scenario", "start", FINISHED), "campaign.json": ("campaign",)}


def _pid_alive(pid: int) -> bool:
    """True when a process ``pid`` runs on this host (also when it belongs to another user).

    A zombie (it has ended; its parent has not collected its exit status) is not alive: in a
    container whose first process does not reap orphans, a killed run stays a zombie for good.
    """
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            state = f.read().rsplit(b")", 1)[1].split()[0]      # after "pid (comm)"
    except (OSError, IndexError):
        return True                                           # no /proc: os.kill's answer
    return state != b"Z"


def _check_name(name: str) -> tuple[str, ...]:
    """A relative path inside the folder (no '..', no absolute path); returns its parts."""
    p = PurePosixPath(name)
    if p.is_absolute() or not p.parts or any(x in ("", ".", "..") for x in p.parts):
        raise ValueError(f"not a file name inside the output folder: {name!r}")
    return p.parts


def _output_names(names: Any) -> set[str]:
    """The names of a ``files`` list (of a manifest or the record) that can be orbatt's output files:
    inside the folder, and not the lock, the record or a staging folder."""
    out: set[str] = set()
    for name in names if isinstance(names, list) else ():
        try:
            parts = _check_name(str(name))
        except ValueError:
            continue
        if parts[0] not in (LOCK, RECORD) and not parts[0].startswith(".orbatt-stage-"):
            out.add(str(name))
    return out


class OutputFolder:
    """Context manager over one output folder (see the module docstring).

    Parameters
    ----------
    path : path-like
        The folder (created with its parents when missing).
    manifest : str
        Name of the manifest file whose ``files`` list says what orbatt wrote.
    lock : bool
        Take the folder's lock (False in a supervised child: its parent holds it).
    option : str
        How the user named the folder, for messages (e.g. ``--out``).
    report : callable, optional
        ``report(line)`` for notices (a recovered stale lock).
    within : path-like, optional
        The output folder this one is a sub-folder of: ``path`` must resolve inside it.
    """

    def __init__(self, path: Union[str, Path], manifest: str = MANIFEST_JSON, lock: bool = True,
                 option: str = "--out", report: Optional[Callable[[str], None]] = None,
                 within: Optional[Union[str, Path]] = None) -> None:
        self.path = Path(path)
        self.within = within
        self.manifest = manifest
        self.option = option
        self.report: Callable[[str], None] = report or (lambda line: None)
        self._want_lock = lock
        self._locked = False
        self._created = False
        self._made: list[Path] = []
        self._dfd: Optional[int] = None
        self._temps: set[str] = set()
        self.owned: set[str] = set()       # files the previous manifest (or the record) lists (orbatt's)
        self.files: set[str] = set()       # files orbatt's manifest will list now
        self._listed: set[str] = set()     # files the manifest in the folder lists (as far as this object knows)
        self._recorded: set[str] = set()   # files this object put in the ownership record (RECORD)
        self.manifest_problem: Optional[str] = None

    # ------------------------------------------------------------ open / close
    def __enter__(self) -> OutputFolder:
        self.open()
        return self

    def __exit__(self, *exc: object) -> Literal[False]:
        self.close()
        return False

    def open(self) -> OutputFolder:
        """Create the folder if needed, take the lock, read which files are orbatt's."""
        self._check_within()
        try:
            if not self.path.is_dir():
                # the folders made here, innermost first: removed again if left empty
                self._made = [p for p in (self.path, *self.path.parents) if not p.exists()]
                self.path.mkdir(parents=True)
                self._created = True
            self._dfd = os.open(self.path, _DIR & ~getattr(os, "O_NOFOLLOW", 0))
        except OSError as exc:
            raise OutputFolderError(f"{self.option} {self.path}: cannot use it as the output folder "
                                    f"({exc.strerror or exc})") from None
        try:
            if self._want_lock:
                self._lock()
            self.owned = self._previous_files()
            self._listed = set(self.owned)
            self.owned |= self._record_names()      # a run that died before its manifest listed them
            self.files = set(self.owned)
        except BaseException:
            self.close()
            raise
        return self

    def _check_within(self) -> None:
        """A sub-folder of another output folder (a formation's chaser, a campaign's sample) must
        stay inside it: a planted symlink on its path is refused before anything is created."""
        if self.within is None:
            return
        real, root = os.path.realpath(self.path), os.path.realpath(self.within)
        if real == root or os.path.commonpath([real, root]) != root:
            raise OutputFolderError(f"{self.path}: leads outside {self.within} (a symlink on its path); "
                                    f"orbatt writes only inside its output folder")

    def close(self) -> None:
        """Remove temporary files, release the lock, remove the folder if orbatt created it and it is empty."""
        if self._dfd is None:
            return
        for tmp in list(self._temps):
            self._unlink(tmp)
        self._temps.clear()
        with contextlib.suppress(OSError, OutputFolderError):
            self._prune_record()
        if self._locked:
            self._unlink(LOCK)
            self._locked = False
        os.close(self._dfd)
        self._dfd = None
        if self._created:
            for made in self._made:
                try:
                    made.rmdir()         # only when empty
                except OSError:
                    break

    # ------------------------------------------------------------ lock
    def _lock(self) -> None:
        me = f"{os.getpid()} {socket.gethostname()}\n"
        for attempt in (1, 2):
            try:
                fd = os.open(LOCK, _OPEN_NEW, 0o644, dir_fd=self._dfd)
            except FileExistsError:
                if attempt == 2 or not self._recover_stale_lock():
                    raise
                continue
            except OSError as exc:
                raise OutputFolderError(f"{self.option} {self.path}: cannot create the lock file "
                                        f"{LOCK} ({exc.strerror or exc})") from None
            with os.fdopen(fd, "w") as f:
                f.write(me)
            self._locked = True
            return

    def lock_holder(self) -> Optional[tuple[int, str]]:
        """(pid, host) named by the folder's lock file, or None (no lock or unreadable)."""
        try:
            fd = os.open(LOCK, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0), dir_fd=self._dfd)
        except OSError:
            return None
        with os.fdopen(fd) as f:
            parts = f.read(200).split()
        try:
            return int(parts[0]), (parts[1] if len(parts) > 1 else "")
        except (IndexError, ValueError):
            return None

    def _recover_stale_lock(self) -> bool:
        """True when the existing lock was stale and is gone now; raise when it is live."""
        holder = self.lock_holder()
        where = self.path / LOCK
        if holder is None:
            raise OutputFolderError(f"{self.option} {self.path}: locked by {where}, which names no "
                                    f"process; remove it if no orbatt writes to this folder")
        pid, host = holder
        if host and host != socket.gethostname():
            raise OutputFolderError(f"{self.option} {self.path}: in use by orbatt process {pid} on host "
                                    f"{host} (lock {where}); remove the lock if that process is gone")
        if _pid_alive(pid):
            raise OutputFolderError(f"{self.option} {self.path}: in use by orbatt process {pid} "
                                    f"(lock {where}); wait for it to end or use another {self.option}")
        # move it aside under a fresh name first: of two recovering processes only one succeeds
        aside = f"{LOCK}.stale.{secrets.token_hex(6)}"
        try:
            os.rename(LOCK, aside, src_dir_fd=self._dfd, dst_dir_fd=self._dfd)
        except FileNotFoundError:
            return True
        self._unlink(aside)
        self.report(f"{self.path}: removed the stale lock of orbatt process {pid}, which no longer runs")
        return True

    # ------------------------------------------------------------ ownership
    def _previous_files(self) -> set[str]:
        """Names the folder's manifest lists as written by orbatt (empty when there is none)."""
        try:
            text = self.read_bytes(self.manifest).decode("utf-8")
        except FileNotFoundError:
            return set()
        except (OSError, UnicodeDecodeError) as exc:
            self.manifest_problem = f"{self.path / self.manifest} cannot be read ({exc})"
            return set()
        try:
            data = json.loads(text)
        except (ValueError, RecursionError) as exc:
            self.manifest_problem = f"{self.path / self.manifest} is not valid JSON ({exc})"
            return set()
        files = data.get("files") if isinstance(data, dict) else None
        signature = LEGACY_KEYS.get(self.manifest, ())
        if files is None and not (isinstance(data, dict) and all(k in data for k in signature)):
            self.manifest_problem = (f"{self.path / self.manifest} is not a manifest orbatt wrote "
                                     f"(no files list, no {', '.join(signature or ('files',))})")
            return set()
        if files is None and self.manifest in LEGACY_FILES:
            # written before the files list: the fixed files and the figures the manifest lists
            files = list(LEGACY_FILES[self.manifest]) + [Path(p).name for p in data.get("figures") or ()]
        return _output_names(files)

    def _record_names(self) -> set[str]:
        """Names the folder's ownership record lists (empty when there is none or it is not one)."""
        try:
            data = json.loads(self.read_bytes(RECORD).decode("utf-8"))
        except (OSError, ValueError, RecursionError, OutputFolderError):
            return set()
        return _output_names(data.get("files") if isinstance(data, dict) else None)

    def _save_record(self, names: set[str]) -> None:
        """Write the ownership record listing ``names`` (renamed into place), or remove it when empty."""
        if not names:
            self._unlink(RECORD)
            return
        tmp = f"{RECORD}.{secrets.token_hex(6)}.tmp"
        fd = os.open(tmp, _OPEN_NEW, 0o644, dir_fd=self._dfd)
        self._temps.add(tmp)
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                json.dump({"files": sorted(names), "pid": os.getpid()}, f)
            os.replace(tmp, RECORD, src_dir_fd=self._dfd, dst_dir_fd=self._dfd)
        finally:
            self._unlink(tmp)
            self._temps.discard(tmp)

    def _record(self, name: str) -> None:
        """Put ``name`` in the ownership record before a file of that name appears (unless the folder's
        manifest lists it already): a run killed before its next manifest leaves it recognisable."""
        if name == self.manifest or name in self._listed or name in self._recorded:
            return
        self._recorded.add(name)
        self._save_record(self._record_names() | self._recorded)

    def _prune_record(self) -> None:
        """Keep in the ownership record only the files that exist and that the manifest does not list."""
        if not self._recorded and not self.exists(RECORD):
            return
        keep = {n for n in self._record_names() | self._recorded if n not in self._listed and self.exists(n)}
        self._recorded &= keep
        self._save_record(keep)

    def exists(self, name: str) -> bool:
        """True when ``name`` exists in the folder (a dangling symlink counts)."""
        try:
            self._lstat(name)
            return True
        except FileNotFoundError:
            return False

    def claim(self, names: Iterable[str]) -> None:
        """Refuse (one line) when any of ``names`` exists and is not orbatt's; call before writing."""
        for name in names:
            _check_name(name)
            if not self.exists(name):
                continue
            if stat.S_ISDIR(self._lstat(name).st_mode):    # orbatt's name or not: a folder is never replaced
                raise OutputFolderError(f"{self.path / name}: is a folder, where orbatt writes a file; "
                                        f"move it away or use another {self.option}")
            if name in self.owned:
                continue
            why = f" ({self.manifest_problem})" if self.manifest_problem else \
                f" (not in the files of {self.path / self.manifest})" if self.owned or self.exists(self.manifest) \
                else ""
            raise OutputFolderError(f"{self.path / name}: exists and was not written by orbatt{why}; "
                                    f"move it away or use another {self.option}")

    def clear(self, names: Optional[Iterable[str]] = None) -> None:
        """Remove the files of the previous run that orbatt wrote (all of them, or those in names)."""
        for name in sorted(self.owned if names is None else set(names) & self.owned):
            self._unlink(name)
            self.files.discard(name)
            if name == self.manifest:
                self._listed = set()        # no manifest lists anything now: new files go to the record
        if names is None:
            self.owned = set()

    # ------------------------------------------------------------ writing
    def create(self, name: str, mode: str = "w", **kw: Any) -> IO[Any]:
        """A new file ``name`` opened for writing (replacing orbatt's own file of that name).

        Created with O_EXCL | O_NOFOLLOW relative to the folder: never a file through a symlink.
        """
        self.claim([name])
        self._record(name)
        dfd, base = self._parent(name, create=True)
        try:
            self._unlink(base, dfd)
            fd = os.open(base, _OPEN_NEW, 0o666, dir_fd=dfd)
        finally:
            if dfd != self._dfd:
                os.close(dfd)
        self.files.add(name)
        self.owned.add(name)
        return os.fdopen(fd, mode, **kw)

    @contextlib.contextmanager
    def atomic(self, name: str, mode: str = "w", **kw: Any) -> Iterator[IO[Any]]:
        """Write ``name`` in one go: a fresh temporary file, renamed over ``name`` when the block ends."""
        self.claim([name])
        dfd, base = self._parent(name, create=True)
        tmp = f".{base}.{secrets.token_hex(6)}.tmp"
        rel = str(PurePosixPath(name).parent / tmp) if "/" in name else tmp
        try:
            fd = os.open(tmp, _OPEN_NEW, 0o666, dir_fd=dfd)
            self._temps.add(rel)
            with os.fdopen(fd, mode, **kw) as f:
                yield f
                f.flush()
                os.fsync(f.fileno())
            self._record(name)
            os.replace(tmp, base, src_dir_fd=dfd, dst_dir_fd=dfd)
            self._temps.discard(rel)
            self.files.add(name)
            self.owned.add(name)
        finally:
            if rel in self._temps:
                self._unlink(rel)
                self._temps.discard(rel)
            if dfd != self._dfd:
                os.close(dfd)

    def write_text(self, name: str, text: str) -> Path:
        """Write ``name`` atomically (:meth:`atomic`) with ``text`` in UTF-8; its path."""
        with self.atomic(name, "w", encoding="utf-8") as f:
            f.write(text)
        return self.path / name

    def write_manifest(self, data: dict[str, Any], name: Optional[str] = None) -> Path:
        """Write the manifest (JSON) with ``files`` = every file orbatt has in the folder now."""
        name = name or self.manifest
        data["files"] = sorted(self.files | {name})
        path = self.write_text(name, json.dumps(data, indent=2, default=str) + "\n")
        if name == self.manifest:
            self._listed = set(data["files"])
            self._prune_record()            # the manifest lists them now
        return path

    @contextlib.contextmanager
    def staging(self) -> Iterator[Path]:
        """A fresh private folder inside this one (mode 0700) whose files are moved in with
        :meth:`adopt`; it is removed when the block ends, whatever happens."""
        d = Path(self._mkdtemp())
        try:
            yield d
        finally:
            shutil.rmtree(d, ignore_errors=True)

    def adopt(self, src: Union[str, Path], name: str) -> Path:
        """Move file ``src`` (in a :meth:`staging` folder) to ``name`` in the folder, atomically."""
        self.claim([name])
        self._record(name)
        dfd, base = self._parent(name, create=True)
        try:
            os.replace(src, base, dst_dir_fd=dfd)
        finally:
            if dfd != self._dfd:
                os.close(dfd)
        self.files.add(name)
        self.owned.add(name)
        return self.path / name

    # ------------------------------------------------------------ reading
    def read_bytes(self, name: str) -> bytes:
        """The contents of ``name`` (never read through a symlink)."""
        dfd, base = self._parent(name)
        try:
            fd = os.open(base, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0), dir_fd=dfd)
        finally:
            if dfd != self._dfd:
                os.close(dfd)
        with os.fdopen(fd, "rb") as f:
            return f.read()

    # ------------------------------------------------------------ helpers
    def _mkdtemp(self) -> Path:
        for _ in range(100):
            name = f".orbatt-stage-{secrets.token_hex(6)}"
            try:
                os.mkdir(name, 0o700, dir_fd=self._dfd)
            except FileExistsError:
                continue
            self._temps.add(name)
            return self.path / name
        raise OutputFolderError(f"{self.path}: cannot create a staging folder")

    def _parent(self, name: str, create: bool = False) -> tuple[int, str]:
        """(descriptor of the folder holding ``name``, base name); sub-folders are never symlinks."""
        parts = _check_name(name)
        if self._dfd is None:
            raise OutputFolderError(f"{self.option} {self.path}: the output folder is not open")
        dfd = self._dfd
        for part in parts[:-1]:
            if create:
                with contextlib.suppress(FileExistsError):
                    os.mkdir(part, 0o777, dir_fd=dfd)
            try:
                nfd = os.open(part, _DIR, dir_fd=dfd)
            except OSError as exc:
                if dfd != self._dfd:
                    os.close(dfd)
                if exc.errno in (errno.ELOOP, errno.ENOTDIR):
                    raise OutputFolderError(f"{self.path / name}: {part} is not a folder orbatt may write "
                                            f"into (a symlink or a file)") from None
                raise
            if dfd != self._dfd:
                os.close(dfd)
            dfd = nfd
        return dfd, parts[-1]

    def _lstat(self, name: str) -> os.stat_result:
        dfd, base = self._parent(name)
        try:
            return os.stat(base, dir_fd=dfd, follow_symlinks=False)
        finally:
            if dfd != self._dfd:
                os.close(dfd)

    def _unlink(self, name: str, dfd: Optional[int] = None) -> None:
        """Remove a file (a symlink itself, never its target; a staging folder with its contents)."""
        if dfd is None:
            try:
                dfd_, base = self._parent(name)
            except (OSError, OutputFolderError):
                return
        else:
            dfd_, base = dfd, name
        try:
            st = os.stat(base, dir_fd=dfd_, follow_symlinks=False)
            if stat.S_ISDIR(st.st_mode):
                if base.startswith(".orbatt-stage-") and dfd_ == self._dfd:
                    shutil.rmtree(self.path / base, ignore_errors=True)   # ours, mode 0700
            else:
                os.unlink(base, dir_fd=dfd_)
        except FileNotFoundError:
            pass
        finally:
            if dfd is None and dfd_ != self._dfd:
                os.close(dfd_)


def write_figures(folder: OutputFolder, draw: Callable[[Path], Iterable[Union[str, Path]]]) -> list[str]:
    """Draw figures with ``draw(dest) -> [paths]`` into a staging folder, then move each into
    ``folder`` (refusing, before any is moved, a name that exists and is not orbatt's).
    Returns the names written."""
    with folder.staging() as stage:
        paths = [Path(p) for p in draw(stage)]
        names = [p.name for p in paths]
        folder.claim(names)
        for p in paths:
            folder.adopt(p, p.name)
    return names


def unfinished_path(out: Union[str, Path]) -> Path:
    """Where a run into ``out`` that holds an earlier run's results writes until it has finished:
    the folder ``<out>.unfinished`` beside it (an output folder of its own, with the same rules)."""
    p = Path(out)
    if p.name in ("", ".", ".."):
        p = p.resolve()
    return p.with_name(p.name + ".unfinished")


def publish(stage: OutputFolder, dest: OutputFolder, subfolders: Sequence[str] = ()) -> None:
    """Move a finished run's files from the open staging folder ``stage`` into the open folder
    ``dest``, replacing the earlier run's files there (only those orbatt wrote).

    ``subfolders`` are a formation's chaser folders (each an output folder of its own, in both).
    Every name is claimed in ``dest`` before anything is moved or removed (a file of the user's
    refuses the move with one line, and the earlier results stay). Paths into the staging folder
    in the manifests (``figures``) are rewritten to ``dest``; each manifest is written last, the
    top one after the chasers'. Emptied chaser folders of the staging folder are removed.
    """
    pairs: list[tuple[OutputFolder, OutputFolder]] = []
    with contextlib.ExitStack() as stack:
        for sub in ("", *subfolders):
            src = stage if not sub else stack.enter_context(OutputFolder(stage.path / sub, lock=False))
            dst = dest if not sub else stack.enter_context(OutputFolder(
                dest.path / sub, lock=False, within=dest.path, option=f"--out (chaser {sub})"))
            src.owned = src._previous_files()       # what the run wrote there (its manifest's files)
            src.files, src._listed = set(src.owned), set(src.owned)
            dst.claim(sorted(src.files | {src.manifest}))
            pairs.append((src, dst))
        for src, dst in reversed(pairs):
            data = moved_paths(json.loads(src.read_bytes(src.manifest)), stage.path, dest.path)
            dst.clear()
            for name in sorted(src.files - {src.manifest}):
                dst.adopt(src.path / name, name)
            dst.write_manifest(data)
            src.clear([src.manifest])
            src._unlink(RECORD)
    for sub in subfolders:
        with contextlib.suppress(OSError):
            (stage.path / sub).rmdir()


def moved_paths(manifest: dict[str, Any], old: Union[str, Path], new: Union[str, Path]) -> dict[str, Any]:
    """``manifest`` with its ``figures`` paths under folder ``old`` moved to folder ``new``."""
    o, n = str(old), str(new)
    if isinstance(manifest.get("figures"), list):
        manifest["figures"] = [n + str(p)[len(o):] if str(p) == o or str(p).startswith(o + os.sep) else p
                               for p in manifest["figures"]]
    return manifest
