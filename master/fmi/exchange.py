"""A fixed sequence of FMI calls made at every communication step: one C call, or from Python.

The attitude loop of the paper's algorithm makes 180,000 steps in 16 orbits, each
the same six calls on two FMUs (:class:`master.engine.fmi_system.FMIAttitudeLoop`).
An :class:`Exchange` is built once from :meth:`~Exchange.link` (fmi2GetReal of
outputs into a preallocated array, fmi2SetReal of the same array into inputs) and
:meth:`~Exchange.step` (fmi2DoStep); :meth:`Exchange.run` then makes all the calls
of one step:

* **native** — by one call into ``native/exchange.c`` (compiled on first use with the
  system C compiler, cached in the user's cache folder, see :func:`library`), which
  makes the same FMI calls, in the same order, on the same arrays, with the same
  checks, and marks them in the supervisor's call record exactly as
  :func:`master.fmi.monitor.wrap` does;
* **python** — by :meth:`master.fmi.fmu.FMUInstance.link` and
  :meth:`~master.fmi.fmu.FMUInstance.do_step`, when there is no C compiler, when the
  library cannot be built or loaded, or when ``ORBATT_EXCHANGE=python``.

Both raise the same errors for the same faults (a failed status, an error the FMU
logged while computing outputs, a non-finite output) and give bit-identical values:
the calls and the arrays are the same. ``ORBATT_EXCHANGE=native`` makes a missing
library an error instead of a fallback (the tests use it).
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import sys
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Optional, Sequence

from ..errors import BuildError, OrbattError
from . import monitor
from .cache import cache_dir, open_checked, private_dir
from .ccompiler import COMMON_FLAGS, compile_shared, find_compiler

if TYPE_CHECKING:
    from .fmu import FMUInstance

SOURCE = Path(__file__).parent / "native" / "exchange.c"
ENV = "ORBATT_EXCHANGE"
_GET, _SET, _STEP = 0, 1, 2                                 # exchange.c OP_*
_STOP_STATUS, _STOP_LOGGED_ERROR, _STOP_NONFINITE = 1, 2, 3  # exchange.c STOP_*


def segment_step(t0: float, h: float, j: int, n: int, t1: float) -> tuple[float, float]:
    """(t_j, h_j) [s] of step j of a segment of n steps of h from t0 to t1: t0 + j·h, and h but for
    the last step (j = n − 1), t1 − t_j. The one place the master computes them (exchange.c's
    orbatt_exchange_steps computes the same, operation for operation)."""
    tj = t0 + j * h
    return tj, (h if j < n - 1 else t1 - tj)


class _Steps(ctypes.Structure):
    """``orbatt_steps`` of exchange.c."""
    _fields_ = [("ops", ctypes.c_void_p), ("count", ctypes.c_int32), ("tail", ctypes.c_int32),
                ("mon", ctypes.c_void_p), ("stop", ctypes.c_void_p), ("at", ctypes.c_void_p)]


class _Op(ctypes.Structure):
    """``orbatt_op`` of exchange.c."""
    _fields_ = [("kind", ctypes.c_int32), ("marked", ctypes.c_int32), ("function", ctypes.c_void_p),
                ("component", ctypes.c_void_p), ("vr", ctypes.c_void_p), ("n", ctypes.c_size_t),
                ("values", ctypes.c_void_p), ("errors", ctypes.c_void_p), ("what", ctypes.c_int64)]


def _private_dir(path: Path) -> None:
    """The cache folder ``path``, created private or checked (:func:`master.fmi.cache.private_dir`)."""
    private_dir(path)


def _key() -> str:
    parts = [SOURCE.read_bytes(), " ".join(COMMON_FLAGS).encode(), str(find_compiler()).encode(),
             sys.platform.encode(), os.uname().machine.encode() if hasattr(os, "uname") else b""]
    return hashlib.sha256(b"\0".join(parts)).hexdigest()[:16]


_open_checked = open_checked


def _build(folder: Path, out: Path) -> None:
    """Compile into a fresh folder inside ``folder`` and rename over ``out`` (atomic: a concurrent
    build of the same file, or a link planted under that name, is replaced, never followed)."""
    with tempfile.TemporaryDirectory(prefix=".build-", dir=folder) as tmp:
        built = Path(tmp) / out.name
        compile_shared(SOURCE, built, "the master's exchange library")
        os.replace(built, out)


def library_path() -> Path:
    """The compiled library for this source, compiler and platform (built here when missing).

    Raises BuildError (one line) when it cannot be built.
    """
    folder = cache_dir()
    _private_dir(folder)
    out = folder / f"exchange-{_key()}.so"
    fd = _open_checked(out)
    if fd is None:
        _build(folder, out)
    else:
        os.close(fd)
    return out


def _load(path: Path) -> Any:
    """The library at ``path`` once it is checked private; built again, once, when it is not or
    cannot be loaded. Loaded by its name: the folder is this user's alone (``_private_dir``), so
    no one else can point the name elsewhere between the check and the load."""
    for attempt in (1, 2):
        fd = _open_checked(path)
        if fd is None:
            if attempt == 2:
                raise BuildError(f"{path} is not a private regular file after building it")
            _build(path.parent, path)
            continue
        os.close(fd)
        try:
            # PyDLL, not CDLL: the calling thread keeps the GIL through the step's FMI calls, so a
            # pythonfmu slave's PyGILState_Ensure (fmu_sources/native/lifecycle.c, pythonfmu's
            # C++ layer) finds it held instead of taking it back from ctypes six times a step
            # (ctypes docs: PyDLL "does not release the GIL during the function call")
            return ctypes.PyDLL(str(path))
        except OSError:
            if attempt == 2:
                raise
            _build(path.parent, path)           # a damaged file: build it again, once
    raise AssertionError("unreachable")


_loaded: Optional[tuple[Any, str]] = None
_steps_fn: Any = None           # orbatt_exchange_steps, of the library of _loaded's function


def library() -> tuple[Any, str]:
    """(the function ``orbatt_exchange_run`` or None, a one-line note saying which path runs), per process.

    Raises OrbattError when ``ORBATT_EXCHANGE=native`` and the library cannot be had.
    """
    global _loaded, _steps_fn
    if _loaded is None:
        want = os.environ.get(ENV, "").strip().lower()
        if want not in ("", "native", "python"):
            raise OrbattError(f"{ENV}={want!r}: expected 'native' or 'python'")
        if want == "python":
            _loaded = (None, f"python ({ENV}=python)")
        else:
            try:
                path = library_path()
                lib = _load(path)
                fn, steps = lib["orbatt_exchange_run"], lib["orbatt_exchange_steps"]
            except (BuildError, OSError, AttributeError) as exc:
                if want == "native":
                    raise OrbattError(f"{ENV}=native: the exchange library cannot be used: {exc}") from None
                _loaded = (None, f"python (the native exchange is unavailable: {exc})")
            else:
                fn.restype = ctypes.c_int
                fn.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_int, ctypes.c_double,
                               ctypes.c_double, ctypes.c_void_p, ctypes.c_void_p]
                steps.restype = ctypes.c_int
                steps.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_double, ctypes.c_double,
                                  ctypes.c_int64, ctypes.c_int64, ctypes.c_int64, ctypes.c_double]
                _loaded = (fn, f"native ({path.name}, from master/fmi/native/exchange.c)")
                _steps_fn = steps
    return _loaded


class Exchange:
    """The FMI calls of one communication step, in order, over preallocated arrays.

    Build with :meth:`link` and :meth:`step`, then call :meth:`run` at every step.
    ``native=None`` takes the native path when :func:`library` has it.
    """

    def __init__(self, native: Optional[bool] = None) -> None:
        fn, self.note = library()
        self.native = fn is not None if native is None else (native and fn is not None)
        if not self.native and native is False:
            self.note = "python (asked for)"
        self._fn = fn
        self._plan: list[tuple[int, FMUInstance, Sequence[str], Any]] = []
        self._python: list[tuple[Callable[..., Any], bool]] = []
        self._tail: list[tuple[int, FMUInstance, Sequence[str], Any]] = []     # once after run_steps
        self._python_tail: list[Callable[[], Any]] = []
        self._steppers: list[FMUInstance] = []
        self.run: Callable[[float, float], None] = self._not_built
        #: ``run_steps(t0, h, k, k_end, n, t1)``: :meth:`run` for steps k .. k_end − 1 of a segment
        #: of n steps from t0 to t1 [s] (step j from t0 + j·h, of h; the last, j = n − 1, of
        #: t1 − (t0 + j·h)): the algorithms' steps between two recorded rows (one C call natively)
        self.run_steps: Callable[[float, float, int, int, int, float], None] = self._not_built_steps
        self.c_call: Optional[tuple[Any, tuple[Any, ...], tuple[Any, ...]]] = None
        self.c_steps: Optional[tuple[Any, int]] = None

    def _not_built(self, t: float, h: float) -> None:
        raise RuntimeError("Exchange.run before Exchange.build")

    def _not_built_steps(self, t0: float, h: float, k: int, k_end: int, n: int, t1: float) -> None:
        raise RuntimeError("Exchange.run_steps before Exchange.build")

    def link(self, src: FMUInstance, names: Sequence[str], dst: FMUInstance, dst_names: Sequence[str]) -> Any:
        """fmi2GetReal of ``names`` of ``src`` into an array, then fmi2SetReal of its first
        ``len(dst_names)`` values into ``dst_names`` of ``dst``. Returns the Python path's
        transfer function (:meth:`~master.fmi.fmu.FMUInstance.link`, for a one-off transfer
        outside :meth:`run`); its ``buffer`` holds the outputs after each :meth:`run`."""
        transfer = src.link(names, dst, dst_names)
        buf = transfer.buffer
        self._plan.append((_GET, src, list(names), (transfer.vr, buf)))
        n, vr, _ = dst._arrays(dst_names)
        self._plan.append((_SET, dst, list(dst_names), (vr, buf, n.value)))
        self._python.append((transfer, False))
        return transfer

    def put(self, fmu: FMUInstance, names: Sequence[str]) -> Any:
        """fmi2SetReal of ``names`` of ``fmu`` from an array the caller fills before each
        :meth:`run`; returns that array."""
        n, vr, buf = fmu._arrays(names)
        setter = fmu.setter(names)
        self._plan.append((_SET, fmu, list(names), (vr, buf, n.value)))
        self._python.append((lambda: setter(buf), False))
        return buf

    def take(self, fmu: FMUInstance, names: Sequence[str]) -> Any:
        """fmi2GetReal of ``names`` of ``fmu`` into an array (checked as by
        :meth:`~master.fmi.fmu.FMUInstance.getter`); returns that array."""
        get_values, buf, vr = fmu._reader(names)
        self._plan.append((_GET, fmu, list(names), (vr, buf)))
        self._python.append((get_values, False))
        return buf

    def after(self, fmu: FMUInstance, names: Sequence[str]) -> Any:
        """fmi2GetReal of ``names`` of ``fmu`` into an array, as :meth:`take`, once after the last
        step of each :meth:`run_steps` (not in :meth:`run`); returns that array."""
        get_values, buf, vr = fmu._reader(names)
        self._tail.append((_GET, fmu, list(names), (vr, buf)))
        self._python_tail.append(get_values)
        return buf

    def step(self, fmu: FMUInstance) -> None:
        """fmi2DoStep(t, h) of ``fmu``."""
        self._plan.append((_STEP, fmu, (), None))
        self._python.append((fmu.do_step, True))
        self._steppers.append(fmu)

    def build(self) -> Exchange:
        """Fix the sequence; :meth:`run` is ready after this (once: the C operations are built
        for this one run function)."""
        if self.run != self._not_built:
            raise RuntimeError("Exchange.build called twice")
        self.run = self._native_run() if self.native else self._python_run()
        if not self.native:
            self.run_steps = self._python_steps(self.run, tuple(self._python_tail))
        return self

    # ------------------------------------------------------------ the two paths
    def _python_run(self) -> Callable[[float, float], None]:
        calls = tuple(self._python)

        def run(t: float, h: float) -> None:
            for fn, timed in calls:
                if timed:
                    fn(t, h)
                else:
                    fn()
        return run

    @staticmethod
    def _python_steps(run: Callable[[float, float], None], tail: Sequence[Callable[[], Any]]
                      ) -> Callable[[float, float, int, int, int, float], None]:
        def run_steps(t0: float, h: float, k: int, k_end: int, n: int, t1: float) -> None:
            if k >= k_end:
                return
            for j in range(k, k_end):
                run(*segment_step(t0, h, j, n, t1))
            for get in tail:
                get()
        return run_steps

    def _native_run(self) -> Callable[[float, float], None]:
        plan = self._plan + self._tail
        ops = (_Op * len(plan))()
        st = monitor.active()
        keep: list[Any] = [ops, st]      # st: the record's mapping stays while C writes to it
        for op, (kind, fmu, names, arrays) in zip(ops, plan):
            fast = fmu._fast
            op.kind, op.component = kind, fmu._c
            op.marked = int(st is not None and fmu._mon >= 0)     # as monitor.wrap: marked when registered
            if kind == _STEP:
                op.function, func = ctypes.cast(fast.do_step, ctypes.c_void_p).value, "fmi2DoStep"
            else:
                vr, buf = arrays[0], arrays[1]
                op.vr, op.values = ctypes.addressof(vr), ctypes.addressof(buf)
                op.n = len(vr) if kind == _GET else arrays[2]
                keep += [vr, buf]
                if kind == _GET:
                    op.function, func = ctypes.cast(fast.get_real, ctypes.c_void_p).value, "fmi2GetReal"
                    op.errors = ctypes.addressof(fmu._errors)
                else:
                    op.function, func = ctypes.cast(fast.set_real, ctypes.c_void_p).value, "fmi2SetReal"
            op.what = monitor.code(func) | (max(fmu._mon, 0) << 32)
        stop = (ctypes.c_int * 2)()
        keep.append(stop)
        ops_p, count = ctypes.addressof(ops), len(self._plan)
        mon_p = ctypes.addressof(st) if st is not None else None
        stop_p = ctypes.addressof(stop)
        fn, steppers, stopped = self._fn, tuple(self._steppers), self._stopped
        #: the C call of one step, ``f(*args[:3], t, h, *args[3:])`` (benchmarks/bench_attitude_step.py)
        self.c_call = (fn, (ops_p, 0, count), (mon_p, stop_p))

        def run(t: float, h: float, _keep: list[Any] = keep) -> None:     # _keep: what C points into
            i = fn(ops_p, 0, count, t, h, mon_p, stop_p)
            while i >= 0:                  # a fault (raises) or a sum that only overflowed (resumes)
                i = fn(ops_p, stopped(i, stop[0], stop[1], t, h), count, t, h, mon_p, stop_p)
            for fmu in steppers:
                fmu.time = t + h

        steps_fn = _steps_fn
        at = ctypes.c_int64(0)
        ctx = _Steps(ops_p, count, len(self._tail), mon_p, stop_p, ctypes.addressof(at))
        keep += [at, ctx]
        ctx_p = ctypes.addressof(ctx)
        #: the C call of run_steps, ``f(ctx, 0, t0, h, k, k_end, n, t1)`` (benchmarks/bench_attitude_step.py)
        self.c_steps = (steps_fn, ctx_p)

        def run_steps(t0: float, h: float, k: int, k_end: int, n: int, t1: float, _keep: list[Any] = keep) -> None:
            if k >= k_end:
                return
            i = steps_fn(ctx_p, 0, t0, h, k, k_end, n, t1)
            while i >= 0:                  # as run: raises, or resumes after the operation
                j = min(at.value, k_end - 1)          # k_end: an operation of the tail
                if j > k:                  # the FMUs stepped through step j − 1, as one call per step leaves them
                    tp = t0 + (j - 1) * h
                    for fmu in steppers:
                        fmu.time = tp + h
                i = steps_fn(ctx_p, stopped(i, stop[0], stop[1], *segment_step(t0, h, j, n, t1)),
                             t0, h, at.value, k_end, n, t1)
            tj, hj = segment_step(t0, h, k_end - 1, n, t1)
            t_end = tj + hj
            for fmu in steppers:
                fmu.time = t_end
        self.run_steps = run_steps
        return run

    def _stopped(self, i: int, why: int, status: int, t: float, h: float) -> int:
        """Raise the error the Python path raises for operation ``i``; or, when its outputs'
        sum only overflowed, the index to resume from."""
        plan = self._plan + self._tail
        for kind, fmu, _, _ in plan[:i]:
            if kind == _STEP:
                fmu.time = t + h
        kind, fmu, names, arrays = plan[i]
        if kind == _STEP:
            raise fmu._error(f"fmi2DoStep(t={t:.6g} s, h={h:.6g} s)", status)
        if kind == _SET:
            raise fmu._error("fmi2SetReal", status)
        if why == _STOP_STATUS:
            raise fmu._error("fmi2GetReal", status)
        if why == _STOP_LOGGED_ERROR:
            raise fmu._error("fmi2GetReal", 3)
        bad = fmu._nonfinite(names, arrays[1][:])
        if bad:
            raise bad
        return i + 1
