"""Run a simulation in a supervised child process: whatever kills it, the parent tells how and where.

The FMUs run in the host's process (pythonfmu, SPEC pitfalls): an FMU that
calls ``os._exit``, segfaults or hangs takes down or blocks whatever process
runs it. So ``orbatt run`` (and each sample of ``orbatt sweep``) runs the
simulation in a child process, ``python -m master.engine.supervise REQUEST``,
and the parent (this module's :func:`run_in_child`):

* starts the child by ``fork`` when this process runs one thread (the CLI): the
  child has every module the parent imported, so it starts in milliseconds
  instead of importing NumPy, fmpy and orbatt again; it is then what the
  spawned child would be (own session, ``TMPDIR``, signals at their defaults,
  its own exit functions only). A process with more threads (a Dask worker)
  spawns ``python -m master.engine.supervise``, where fork could copy a lock
  another thread holds;
* gives the child a private temporary folder (``TMPDIR``): the FMU extraction
  folders go there and the parent removes it, whatever happened;
* shares with it a small status record (:mod:`master.fmi.monitor`): the FMI
  function, FMU instance and simulated time of the child's current call,
  written by the child at each FMI call without a system call;
* watches it every :data:`POLL_S`: an FMI call that has not returned after
  ``fmi_timeout_s`` (scenario ``run.fmi_call_timeout_s``, CLI
  ``--fmi-timeout``) or a run longer than ``time_limit_s`` (campaigns: per
  sample) is killed (SIGKILL) and reported as :class:`~master.errors.FMUFault`
  naming the FMU, the call and the simulated time;
* forwards Ctrl-C (SIGINT) and SIGTERM to the child as one SIGINT (the run
  stops at its next communication point and writes its manifest); the
  child is in its own process group so that a terminal's Ctrl-C reaches it
  once, through the parent; a second Ctrl-C is forwarded too (the run stops at
  once), a third kills it;
* on the child's death by a signal or an exit code without a result, raises
  :class:`~master.errors.FMUFault` with how (signal, exit code) and where
  (instance, FMU file, FMI function, simulated time); :attr:`ChildEnd.info`
  has the same as a dict for the manifest (:func:`record_end`).

Exit codes: see :mod:`master.errors` and docs/output_folder.md.
"""
from __future__ import annotations

import atexit
import contextlib
import ctypes
import faulthandler
import importlib
import json
import math
import os
import pickle
import select
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import traceback
from pathlib import Path
from types import FrameType
from typing import Any, Callable, Literal, Mapping, Optional, Sequence, Union, cast

from ..config.mission import Mission
from ..errors import EXIT_INTERRUPTED, FMUFault, OrbattError, Terminated
from ..fmi import monitor
from ..fmi.archive import after_fork as archive_state_after_fork, new_extraction_dir
from ..output.folder import OutputFolder
from ..output.results import now
from .run import staged_run
from ..output.run_folder import EVENTS_CSV, FINISHED, RESULTS_CSV

#: [s] wall time between two looks of the parent at the child
POLL_S = 0.1
#: [s] default limit on one FMI call (scenario run.fmi_call_timeout_s, CLI --fmi-timeout)
FMI_CALL_TIMEOUT_S = 60.0
#: [s] how long a child gets to stop after a forwarded SIGINT/SIGTERM before it is killed
GRACE_S = 10.0


class ChildEnd:
    """How a supervised child ended: ``how`` is "ok", "error", "interrupted", "terminated",
    "signal", "exit", "fmi-timeout" or "time-limit"; ``info`` is the manifest record."""

    def __init__(self, how: str, returncode: Optional[int], info: dict[str, Any], value: Any = None,
                 error: Optional[BaseException] = None, writing: bool = True) -> None:
        self.how, self.returncode, self.info, self.value, self.error = how, returncode, info, value, error
        #: whether the child had begun writing into its output folder (its manifest must say how it ended)
        self.writing = writing


def _where(st: monitor.Status) -> tuple[Optional[str], Optional[str], Optional[str], float, bool]:
    """(instance, FMU file, FMI function, simulated time [s], inside a call) from a status record."""
    names = monitor.instance_names(st)
    inst, fmu = names[st.inst] if 0 <= st.inst < len(names) else (None, None)
    func = monitor.FUNCTIONS[st.func] if 0 <= st.func < len(monitor.FUNCTIONS) else None
    inside = bool(st.seq % 2)
    t = st.t_step if inside and func == "fmi2DoStep" else st.t
    return inst, fmu, func, float(t), inside


def _describe(st: monitor.Status) -> tuple[str, dict[str, Any]]:
    inst, fmu, func, t, inside = _where(st)
    if inst is None:
        return "before any FMU was loaded", {}
    what = f"FMU '{inst}' ({fmu})"
    info = {"fmu_instance": inst, "fmu_file": fmu, "fmi_function": func, "simulated_time_s": t,
            "inside_fmi_call": inside}
    if inside:
        return f"in {func} of {what} at t = {t:.6g} s", info
    return f"outside any FMI call (the last was {func} of {what}, simulated time {t:.6g} s)", info


def _signal_name(num: int) -> str:
    try:
        return signal.Signals(num).name
    except ValueError:
        return f"signal {num}"


class _Forwarder:
    """SIGINT/SIGTERM in the parent → SIGINT to the child (then SIGKILL on the third)."""

    def __init__(self, proc: Union[subprocess.Popen[bytes], _ForkedChild]) -> None:
        self.proc, self.count, self.terminated = proc, 0, False
        self.first: Optional[float] = None
        self._old: dict[int, Any] = {}

    def __enter__(self) -> _Forwarder:
        if threading.current_thread() is threading.main_thread():
            for s in (signal.SIGINT, signal.SIGTERM):
                self._old[s] = signal.signal(s, self._handler)
        return self

    def _handler(self, signum: int, frame: Optional[FrameType]) -> None:
        self.count += 1
        self.terminated |= signum == signal.SIGTERM
        self.first = self.first or time.monotonic()
        with contextlib.suppress(ProcessLookupError):
            self.proc.send_signal(signal.SIGINT if self.count < 3 else signal.SIGKILL)

    def __exit__(self, *exc: object) -> Literal[False]:
        for s, old in self._old.items():
            signal.signal(s, old)
        return False


def run_in_child(target: str, args: Sequence[Any] = (), kwargs: Optional[Mapping[str, Any]] = None,
                 fmi_timeout_s: float = FMI_CALL_TIMEOUT_S, time_limit_s: Optional[float] = None,
                 start: str = "auto") -> ChildEnd:
    """Call ``target(*args, **kwargs)`` ("package.module:function") in a supervised child process.

    Returns a :class:`ChildEnd`; ``value`` is the target's return value when ``how`` is "ok".
    ``fmi_timeout_s`` [s] limits one FMI call, ``time_limit_s`` [s] the whole call (None: no limit).
    ``start``: "fork", "spawn" (``python -m master.engine.supervise``) or "auto" (fork when this
    process runs one thread and can fork, else spawn).
    """
    if start == "auto":
        start = "fork" if hasattr(os, "fork") and threading.active_count() == 1 else "spawn"
    # the child's TMPDIR: an owned temporary folder (master.fmi.archive), so that one left by a
    # supervisor that was itself killed (e.g. a Dask worker) is removed by the next orbatt process
    work = new_extraction_dir()
    try:
        mm, st = monitor.open_status(work / "status", create=True)
        request = {"target": target, "args": tuple(args), "kwargs": dict(kwargs or {})}
        proc: Union[subprocess.Popen[bytes], _ForkedChild]
        if start == "fork":
            proc = _fork_child(work, request)
        else:
            with open(work / "request.pkl", "wb") as f:
                pickle.dump(request, f)
            env = dict(os.environ, TMPDIR=str(work), ORBATT_SUPERVISED="1")
            proc = subprocess.Popen([sys.executable, "-m", "master.engine.supervise", str(work)], env=env,
                                    start_new_session=True)
        try:
            with _Forwarder(proc) as fwd:
                killed = _watch(proc, st, fwd, fmi_timeout_s, time_limit_s)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        end = _outcome(proc.returncode, work / "result.pkl", st, killed, fwd, fmi_timeout_s, time_limit_s)
        del st
        mm.close()
        return end
    finally:
        shutil.rmtree(work, ignore_errors=True)


class _ForkedChild:
    """A child made by :func:`_fork_child`, with what the supervisor uses of subprocess.Popen:
    ``pid``, ``returncode`` (−N: killed by signal N), ``poll``, ``wait``, ``send_signal``, ``kill``."""

    def __init__(self, pid: int) -> None:
        self.pid = pid
        self.returncode: Optional[int] = None
        try:                              # readable when the child has ended (Linux ≥ 5.3)
            self._fd: Optional[int] = os.pidfd_open(pid)
        except (AttributeError, OSError):
            self._fd = None

    def poll(self) -> Optional[int]:
        if self.returncode is None:
            pid, status = os.waitpid(self.pid, os.WNOHANG)
            if pid:
                self._ended(status)
        return self.returncode

    def wait(self, timeout: Optional[float] = None) -> int:
        if self.returncode is not None:
            return self.returncode
        if timeout is None:
            self._ended(os.waitpid(self.pid, 0)[1])
            return cast(int, self.returncode)
        deadline, delay = time.monotonic() + timeout, 0.0005
        while self.poll() is None:
            left = deadline - time.monotonic()
            if left <= 0:
                raise subprocess.TimeoutExpired(f"child {self.pid}", timeout)
            if self._fd is not None:       # poll, not select: any fd number
                p = select.poll()
                p.register(self._fd, select.POLLIN)
                p.poll(max(1, math.ceil(left * 1000.0)))
            else:                          # as subprocess.Popen.wait: sleeps growing to 50 ms
                delay = min(delay * 2, left, 0.05)
                time.sleep(delay)
        return cast(int, self.returncode)

    def _ended(self, status: int) -> None:
        self.returncode = os.waitstatus_to_exitcode(status)
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def send_signal(self, sig: int) -> None:
        if self.returncode is None:
            os.kill(self.pid, sig)

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)


def _flush_all() -> None:
    """Flush Python's standard streams (the current ones and the originals) and C's stdio, so that
    nothing buffered before a fork is written by both processes."""
    for stream in (sys.stdout, sys.stderr, sys.__stdout__, sys.__stderr__):
        with contextlib.suppress(Exception):
            if stream is not None:
                stream.flush()
    with contextlib.suppress(Exception):
        ctypes.CDLL(None).fflush(None)


def _fork_child(work: Path, request: dict[str, Any]) -> _ForkedChild:
    """Fork the child of ``request`` (one thread only: see the module's notes).

    Every catchable signal is blocked from before the fork until the child has its own
    handlers: one arriving in between (a terminal's Ctrl-C reaches the child too until its
    ``setsid``) would otherwise run the parent's handler in the child and raise into the
    parent's code there (its clean-up, its output folder)."""
    _flush_all()
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, signal.valid_signals())
    try:
        pid = os.fork()
    except BaseException:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)
        raise
    if pid:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)
        return _ForkedChild(pid)
    code, interrupted = 1, False
    try:                                   # the child: never returns into the parent's code
        os.setsid()
        os.environ.update(TMPDIR=str(work), ORBATT_SUPERVISED="1")
        tempfile.tempdir = None            # gettempdir() reads TMPDIR again
        archive_state_after_fork()
        # the streams of a new process: file descriptors 1 and 2 (the parent's may be in-memory
        # captures, e.g. pytest's); Python's fault handler only as the environment asks (a
        # spawned child inherits the environment, not the parent's -X options)
        sys.stdout, sys.stderr = sys.__stdout__, sys.__stderr__
        if faulthandler.is_enabled() and not os.environ.get("PYTHONFAULTHANDLER"):
            faulthandler.disable()
        _reset_signal_handlers()
        _clear_exit_functions()            # the parent's are the parent's (they would remove its files)
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)
        try:
            code = _child_run(work, request, exit_workaround=False)
        except SystemExit as exc:          # as a new interpreter's exit: None 0, an int itself, else 1
            code = _exit_status(exc)
        except KeyboardInterrupt:          # outside the run's own handling: die by SIGINT, as Python does
            interrupted = True
        _run_exit_functions()
    except BaseException:                  # a bug in the lines above: say it, exit 1
        with contextlib.suppress(BaseException):
            traceback.print_exc()
    finally:
        with contextlib.suppress(BaseException):
            _flush_all()
        if interrupted:
            with contextlib.suppress(BaseException):
                signal.signal(signal.SIGINT, signal.SIG_DFL)
                os.kill(os.getpid(), signal.SIGINT)
        os._exit(code)


def _reset_signal_handlers() -> None:
    """The signal handlers of a new Python: each one the parent set from Python back to the default
    (SIGINT: KeyboardInterrupt), an ignored one kept ignored (as exec keeps it)."""
    for num in signal.valid_signals():
        with contextlib.suppress(OSError, ValueError):
            handler = signal.getsignal(num)
            if callable(handler) and handler is not signal.default_int_handler:
                signal.signal(num, signal.default_int_handler if num == signal.SIGINT else signal.SIG_DFL)
    if signal.getsignal(signal.SIGINT) == signal.SIG_DFL:
        signal.signal(signal.SIGINT, signal.default_int_handler)


def _exit_status(exc: SystemExit) -> int:
    """The exit status of an interpreter ended by ``exc`` (sys.exit's rules)."""
    if exc.code is None:
        return 0
    if isinstance(exc.code, int):
        return exc.code & 0xFF
    with contextlib.suppress(Exception):
        print(exc.code, file=sys.stderr)
    return 1


def _watch(proc: Union[subprocess.Popen[bytes], _ForkedChild], st: monitor.Status, fwd: _Forwarder,
           fmi_timeout_s: float, time_limit_s: Optional[float]) -> Optional[str]:
    """Wait for the child; kill it on an FMI call timeout or the time limit. Returns why it was
    killed ("fmi-timeout", "time-limit", "grace") or None."""
    t0 = time.monotonic()
    last_seq, since = st.seq, t0
    while True:
        try:
            proc.wait(timeout=POLL_S)
            return None
        except subprocess.TimeoutExpired:
            pass
        now = time.monotonic()
        seq = st.seq
        if seq != last_seq:
            last_seq, since = seq, now
        why = None
        if fmi_timeout_s and seq % 2 and now - since > fmi_timeout_s:
            why = "fmi-timeout"
        elif time_limit_s and now - t0 > time_limit_s:
            why = "time-limit"
        elif fwd.first and now - fwd.first > GRACE_S:
            why = "grace"
        if why:
            proc.kill()
            proc.wait()
            return why


def _outcome(rc: Optional[int], result_file: Path, st: monitor.Status, killed: Optional[str], fwd: _Forwarder,
             fmi_timeout_s: float, time_limit_s: Optional[float]) -> ChildEnd:
    where, info = _describe(st)
    writing = st.phase == monitor.PHASE_WRITING
    result = None
    if result_file.is_file():
        with contextlib.suppress(Exception), open(result_file, "rb") as f:
            result = pickle.load(f)
    if killed == "fmi-timeout":
        info.update(ended="fmi-timeout", fmi_call_timeout_s=fmi_timeout_s)
        msg = f"{info.get('fmi_function')} of FMU '{info.get('fmu_instance')}' ({info.get('fmu_file')}) " \
              f"did not return within {fmi_timeout_s:g} s (at t = {info.get('simulated_time_s', 0):.6g} s); " \
              f"stopped it (limit: run.fmi_call_timeout_s or --fmi-timeout)"
        return ChildEnd("fmi-timeout", rc, dict(info, message=msg), error=FMUFault(msg), writing=writing)
    if killed == "time-limit":
        msg = f"the run did not end within its time limit of {time_limit_s:g} s; stopped it {where}"
        return ChildEnd("time-limit", rc, dict(info, ended="time-limit", time_limit_s=time_limit_s, message=msg),
                        error=FMUFault(msg), writing=writing)
    if result is not None and "value" in result:
        return ChildEnd("ok", rc, info, value=result["value"], writing=writing)
    if result is not None and "error" in result:
        exc = result["error"]
        how = "interrupted" if isinstance(exc, KeyboardInterrupt) else "error"
        if fwd.terminated and how == "interrupted":
            how = "terminated"
        if how == "error":       # the run's own error names what failed; the record is of the clean-up
            info = {}
        end = ChildEnd(how, rc, dict(info, ended=how, message=str(exc)), error=exc)
        end.writing = writing and how == "terminated"    # else the child's manifest says it all
        return end
    if rc is not None and rc < 0:
        name = _signal_name(-rc)
        how = f"was killed by {name}"
    else:
        name = None
        how = f"ended with exit code {rc} without a result"
    if fwd.count and killed == "grace":
        how += f" (it did not stop within {GRACE_S:g} s of the interruption)"
    msg = f"the simulation process {how} {where}"
    info.update(ended="signal" if name else "exit", signal=name, exit_code=rc, message=msg)
    return ChildEnd("signal" if name else "exit", rc, info, error=FMUFault(msg), writing=writing)


# ---------------------------------------------------------------- a run
def record_end(folder: OutputFolder, end: ChildEnd,
               names: Sequence[str] = (RESULTS_CSV, EVENTS_CSV)) -> Optional[dict[str, Any]]:
    """Make the manifest of an :class:`~master.output.folder.OutputFolder` say how the child ended.

    The child's last manifest is kept and completed (``finished`` false, ``error``,
    ``ended``: signal / exit code / FMU instance / FMI function / simulated time); when
    the child wrote none but created result files, a manifest listing them is written.
    Nothing is written when the child touched nothing.
    """
    try:
        man = json.loads(folder.read_bytes(folder.manifest))
    except (OSError, ValueError):
        man = None
    if not isinstance(man, dict) or man.get("start") is None:
        made = [n for n in names if folder.exists(n) and n not in folder.owned]
        if man is None and not made:
            return None
        man = {FINISHED: False, "start": None}
        folder.files.update(made)
        folder.owned.update(made)
    folder.files.update(n for n in man.get("files") or () if folder.exists(n))
    # the run had claimed these names before it began: existing now, the child wrote them
    folder.files.update(n for n in names if folder.exists(n))
    folder.owned.update(folder.files)
    man[FINISHED] = False
    man["interrupted"] = end.how in ("interrupted", "terminated")
    if man.get("error") is None and end.how not in ("interrupted",):
        man["error"] = end.info.get("message") or str(end.error)
    man["ended"] = {k: v for k, v in end.info.items() if k != "message"}
    man["ended"]["how"] = end.how
    if end.how in ("signal", "exit", "fmi-timeout", "time-limit", "terminated"):
        man["ended"]["results_kept_to_s"] = _last_time(folder)
    man["end"] = man.get("end") or now()
    folder.owned.add(folder.manifest)
    folder.write_manifest(man)
    return man


def _last_time(folder: OutputFolder, name: str = RESULTS_CSV) -> Optional[float]:
    """[s] time of the last complete row of results.csv (None when there is none)."""
    try:
        data = folder.read_bytes(name)
    except OSError:
        return None
    lines = data.split(b"\n")[1:-1]         # the last piece: empty or a partial line
    for line in reversed(lines):
        with contextlib.suppress(ValueError, IndexError):
            return float(line.split(b",", 1)[0])
    return None


def say_on_stderr(msg: str) -> None:
    """The child's notes (e.g. an FMU built on first use): one line on stderr, as the CLI's."""
    print(f"orbatt: {msg}", file=sys.stderr)


def run_mission_supervised(mission: Mission, out_dir: Union[str, Path], fmi_timeout_s: float = FMI_CALL_TIMEOUT_S,
                           time_limit_s: Optional[float] = None, report: Optional[Callable[[str], None]] = None,
                           within: Optional[Union[str, Path]] = None, **run_kwargs: Any) -> dict[str, Any]:
    """:func:`master.engine.run.run_mission` in a supervised child, the parent holding ``out_dir``'s lock.

    Parameters
    ----------
    mission : Mission
        Read and checked in the parent; the child runs it as it is (it reads no file).
    out_dir : path-like
        ``--out``.
    fmi_timeout_s : float
        [s] limit on one FMI call.
    time_limit_s : float, optional
        [s] limit on the whole run (campaigns: per sample).
    report : callable, optional
        One-line notes; the child prints its own on stderr.
    within : path-like, optional
        A campaign's folder that ``out_dir`` must stay inside.
    **run_kwargs
        ``fmu_overrides``, ``backend``, ``progress``, ``plot`` of :func:`~master.engine.run.run_mission`.

    Returns the manifest. Raises what the run raised (KeyboardInterrupt for an interrupted
    run, :class:`~master.errors.Terminated` after SIGTERM) or :class:`~master.errors.FMUFault`
    for a crash, an FMI call timeout or the time limit, after the manifest says how it ended.
    """
    def go(target: Path) -> dict[str, Any]:
        return _supervised(mission, target, fmi_timeout_s, time_limit_s, report, within, run_kwargs)
    # the parent holds the lock of --out (and of the staging folder beside it, staged_run)
    return staged_run(mission, out_dir, run_kwargs.get("plot", True), go, report, within)


def _supervised(mission: Mission, target: Path, fmi_timeout_s: float, time_limit_s: Optional[float],
                report: Optional[Callable[[str], None]], within: Optional[Union[str, Path]],
                run_kwargs: dict[str, Any]) -> dict[str, Any]:
    """The child's run into ``target`` (locked by the caller); the manifest says how it ended."""
    with OutputFolder(target, lock=False, report=report, within=within) as folder:
        end = run_in_child("master.engine.run:run_mission", (mission, str(target)),
                           dict(run_kwargs, lock=False, report=report and say_on_stderr),
                           fmi_timeout_s=fmi_timeout_s, time_limit_s=time_limit_s)
        if end.how == "ok":
            return cast(dict[str, Any], end.value)
        man = record_end(folder, end) if end.writing else None
    kept = (man or {}).get("ended", {}).get("results_kept_to_s")
    if kept is not None and end.how in ("signal", "exit", "fmi-timeout", "time-limit"):
        end.error = FMUFault(f"{end.error}; results up to t = {kept:.6g} s are kept in "
                             f"{Path(target) / 'results.csv'}")
    if end.how == "interrupted":
        raise KeyboardInterrupt
    if end.how == "terminated":
        raise Terminated()
    raise end.error or FMUFault(f"the simulation process ended ({end.how}) without saying why")


# ---------------------------------------------------------------- the child
def _release_pythonfmu_at_exit() -> None:
    """atexit: the pythonfmu 0.7 exit-time workaround, when this child has loaded the FMI wrapper
    (:func:`master.fmi.fmu.release_pythonfmu_states`; a core run does not import fmpy for it)."""
    fmu = sys.modules.get("master.fmi.fmu")
    if fmu is not None:
        fmu.release_pythonfmu_states()


def _clear_exit_functions() -> None:
    clear = getattr(atexit, "_clear", None)
    if clear is not None:
        clear()


def _run_exit_functions() -> None:
    run = getattr(atexit, "_run_exitfuncs", None)
    if run is not None:
        run()


def _drop_tracebacks(exc: BaseException) -> None:
    """The error without its tracebacks, nor those of the errors it carries (causes, contexts, an
    ExceptionGroup's members): the parent needs the messages, and a traceback pickled by a process
    that installed tblib's pickling (dask.distributed does) is unpickled into frames that keep the
    parent's objects alive."""
    seen: set[int] = set()
    todo: list[BaseException] = [exc]
    while todo:
        e = todo.pop()
        if id(e) in seen:
            continue
        seen.add(id(e))
        e.__traceback__ = None
        todo += [x for x in (e.__cause__, e.__context__) if x is not None]
        members = getattr(e, "exceptions", None)        # an ExceptionGroup's (Python ≥ 3.11)
        if isinstance(members, (tuple, list)):
            todo += [x for x in members if isinstance(x, BaseException)]


def _child_main(work_dir: str) -> int:
    """Entry of a spawned child: run the request of ``work_dir``/request.pkl; the exit code."""
    work = Path(work_dir)
    with open(work / "request.pkl", "rb") as f:
        req = pickle.load(f)
    return _child_run(work, req)


def _child_run(work: Path, req: dict[str, Any], exit_workaround: bool = True) -> int:
    """The child's work: run ``req`` ({"target", "args", "kwargs"}), write result.pkl; the exit code.

    ``exit_workaround``: register pythonfmu's exit-time workaround (a spawned child, which exits
    through C's exit handlers). A forked child ends by ``os._exit``, which runs none, so it needs
    none, and must not touch FMU binaries its parent had loaded."""
    if exit_workaround:
        atexit.register(_release_pythonfmu_at_exit)
    with contextlib.suppress(Exception):      # die with the parent (Linux)
        ctypes.CDLL(None).prctl(1, signal.SIGKILL)    # PR_SET_PDEATHSIG
    monitor.activate(work / "status")
    mod, _, fn = req["target"].partition(":")
    code = 0
    try:
        value = getattr(importlib.import_module(mod), fn)(*req["args"], **req["kwargs"])
        result = {"value": value}
    except KeyboardInterrupt:
        result, code = {"error": KeyboardInterrupt()}, EXIT_INTERRUPTED
    except OrbattError as exc:
        result, code = {"error": exc}, exc.exit_code
    except OSError as exc:             # a file that cannot be read or written (a full disk): name it
        name = f"{exc.filename}: " if exc.filename else ""
        result, code = {"error": OrbattError(f"{name}{exc.strerror or exc}")}, 1
    except Exception as exc:           # a bug: still a one-line message and an exit code
        result, code = {"error": OrbattError(f"internal error {type(exc).__name__}: {exc}")}, 1
    if "error" in result:
        _drop_tracebacks(result["error"])
    tmp = work / "result.pkl.tmp"
    try:
        with open(tmp, "wb") as f:
            pickle.dump(result, f)
    except Exception:                  # an unpicklable value: say so, not why
        with open(tmp, "wb") as f:
            pickle.dump({"error": OrbattError("internal error: result not transferable")}, f)
        code = code or 1
    os.replace(tmp, work / "result.pkl")
    return code


if __name__ == "__main__":
    sys.stdout.flush()
    sys.exit(_child_main(sys.argv[1]))
