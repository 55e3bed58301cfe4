"""One wrapper over ``fmpy.fmi2.FMU2Slave``: names, value references, our errors.

``FMUInstance`` reads an FMU's modelDescription.xml with fmpy, extracts it,
instantiates it with a logger that keeps the FMU's messages, and exposes

* ``set(name, value)`` / ``get(name)`` for setup and occasional use;
* ``setter(names)`` / ``getter(names)`` / ``link(names, other, other_names)``
  returning closures over preallocated ctypes arrays for the master's inner
  loops, and ``do_step(t, h)``.

Life-cycle calls go through fmpy's public ``FMU2Slave`` methods. The per-step
calls (fmi2SetReal, fmi2GetReal, fmi2DoStep) go through :class:`FastCalls`, the
one place that calls the FMU's C functions directly (see there for why and
what it buys). Every FMI status above warning becomes
:class:`~master.errors.FMUError` naming the instance, the FMU file, the FMI
function and the FMU's last error message.

Nothing is registered at import time: entry points that load pythonfmu FMUs
call :func:`install_exit_workaround` (the CLI, the interop runner, the
benchmarks and the tests' conftest do).
"""
import atexit
import ctypes
import math
import shutil
import sys
from pathlib import Path

from fmpy import read_model_description
from fmpy.fmi1 import FMICallException, calloc, free
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE,
                       fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2Real, fmi2ValueReference, fmi2Boolean)

from ..errors import FMUError, FMUFault
from . import monitor
from .archive import check_archive, extract_fmu

_STATUS = {0: "ok", 1: "warning", 2: "discard", 3: "error", 4: "fatal", 5: "pending"}


def read_description(path):
    """fmpy's ModelDescription of an FMU file, or :class:`FMUError` naming the file."""
    path = Path(path)
    if not path.is_file():
        raise FMUError(f"FMU file not found: {path}")
    check_archive(path)          # bounded and confined before anything is read (archive.py)
    version = _fmi_version(path)
    if version is not None and not version.startswith("2."):
        raise FMUError(f"{path}: an FMI {version} FMU; orbatt runs FMI 2.0 co-simulation FMUs "
                       f"(export it for FMI 2.0)")
    try:
        md = read_model_description(str(path), validate=False)
    except Exception as exc:
        raise FMUError(f"{path}: not a readable FMU ({type(exc).__name__}: {exc})") from None
    problem = pythonfmu_resources_problem(path, md)
    if problem:
        raise FMUError(f"{path}: {problem}")
    return md


def _fmi_version(path):
    """The fmiVersion attribute of the FMU's modelDescription.xml (None when it cannot be read:
    fmpy's reader then says why)."""
    import re
    import zipfile
    try:
        with zipfile.ZipFile(path) as z, z.open("modelDescription.xml") as f:
            head = f.read(4096).decode("utf-8", "replace")
    except (OSError, KeyError, zipfile.BadZipFile, RuntimeError):
        return None
    m = re.search(r'<fmiModelDescription\b[^>]*?\bfmiVersion\s*=\s*"([^"]*)"', head)
    return m.group(1) if m else None


def pythonfmu_resources_problem(path, md):
    """Why a pythonfmu FMU cannot be loaded for want of its resources/ (None when it can).

    pythonfmu 0.7's binary reads the slave's module name from
    ``resources/slavemodule.txt`` in fmi2Instantiate and imports it from
    ``resources/`` (PySlaveInstance's constructor); without them it crashes the
    host process (a segmentation fault in fmi2Instantiate) instead of returning
    an error, so such an FMU is refused before it is loaded.
    """
    import zipfile
    if not (md.generationTool or "").lower().startswith("pythonfmu"):
        return None
    try:
        with zipfile.ZipFile(path) as z:
            names = set(z.namelist())
            module = z.read("resources/slavemodule.txt").decode("utf-8", "replace").strip() \
                if "resources/slavemodule.txt" in names else None
    except (OSError, zipfile.BadZipFile) as exc:
        return f"not a readable FMU ({exc})"
    if module is None:
        return ("a pythonfmu FMU without resources/slavemodule.txt (its resources/ folder is missing "
                "or incomplete): pythonfmu would crash loading it; rebuild it with pythonfmu build")
    if f"resources/{module}.py" not in names and not any(n.startswith(f"resources/{module}/") for n in names):
        return (f"a pythonfmu FMU whose slave module {module!r} (resources/slavemodule.txt) is not in "
                f"resources/: pythonfmu would crash loading it; rebuild it with pythonfmu build")
    return None


class FastCalls:
    """fmi2SetReal, fmi2GetReal and fmi2DoStep of one loaded FMU binary as bare ctypes calls.

    The master's fast path, and the only code that calls an FMU's C functions
    without fmpy's wrappers. fmpy's public low-level call
    ``FMU2Slave.fmi2GetReal(c, vr, n, values)`` runs ``_FMU._call`` around the C
    function: a dict lookup, an argument tuple, the optional FMI call logger and a
    status check that raises ``FMICallException``. Here the same C functions are
    called directly with value-reference and value arrays allocated once (by
    :meth:`FMUInstance.setter`, :meth:`~FMUInstance.getter`,
    :meth:`~FMUInstance.link`); the caller checks the returned status.
    ``benchmarks/bench_fmi_overhead.py`` measures what this buys per call over
    fmpy's public low-level calls with the same preallocated arrays (column
    "public" against "fast") and over ``setReal``/``getReal``.

    The functions are taken from ``FMU2Slave.dll``, the ``ctypes.CDLL`` fmpy
    loaded, by their FMI 2.0 names (``dll[name]`` returns a new function object,
    so fmpy's own are untouched): nothing depends on fmpy's private attributes.
    fmi2SetReal and fmi2GetReal get no ``argtypes``: ctypes' conversion of
    ``POINTER`` arguments costs about 0.5 µs per call, so their callers pass
    ctypes objects built once, of exactly the C types of FMI 2.0: the component
    as ``c_void_p``, the count as ``c_size_t`` and the two arrays.
    fmi2DoStep keeps its ``argtypes`` (two doubles, converted cheaply).
    """

    def __init__(self, dll):
        #: fmi2SetReal(c_void_p c, vr[], c_size_t nvr, value[]) -> status
        self.set_real = dll["fmi2SetReal"]
        #: fmi2GetReal(c_void_p c, vr[], c_size_t nvr, value[]) -> status
        self.get_real = dll["fmi2GetReal"]
        #: fmi2DoStep(c, t, h, noSetFMUStatePriorToCurrentPoint) -> status
        self.do_step = dll["fmi2DoStep"]
        for fn in (self.set_real, self.get_real, self.do_step):
            fn.restype = ctypes.c_int
        self.do_step.argtypes = [ctypes.c_void_p, fmi2Real, fmi2Real, ctypes.c_int]


class FMUInstance:
    """An instantiated FMI 2.0 co-simulation FMU.

    Parameters
    ----------
    path : path-like
        The .fmu file.
    instance_name : str
        Name used in messages and given to the FMU.
    unzip_dir : path-like, optional
        An existing extraction of the same FMU (instances of one FMU share it).
    """

    def __init__(self, path, instance_name, unzip_dir=None, model_description=None):
        self.path = Path(path)
        self.name = instance_name
        self.md = model_description or read_description(self.path)
        if self.md.coSimulation is None:
            raise FMUError(f"FMU '{instance_name}' ({self.path}): not a co-simulation FMU")
        self.variables = {v.name: v for v in self.md.modelVariables}
        self.vr = {n: v.valueReference for n, v in self.variables.items()}
        self._owns_dir = unzip_dir is None
        self.unzip_dir = Path(unzip_dir) if unzip_dir else extract_fmu(self.path)
        self.messages = []
        self.error_count = 0
        self._errors = ctypes.c_int64(0)   # error_count where C code reads it (master.fmi.exchange)
        self._mon = monitor.register(instance_name, self.path.name)
        self._slave = None
        self._instantiated = False
        self.time = 0.0

    # ------------------------------------------------------------ life cycle
    def _log(self, env, instance, status, category, message):
        text = message.decode("utf-8", "replace") if message else ""
        self.messages.append((status, text))
        del self.messages[:-50]
        if status >= 3:
            self.error_count += 1
            self._errors.value = self.error_count

    def instantiate(self, start_time=0.0):
        """Load the binary, instantiate, and enter initialization mode."""
        try:
            with monitor.calling(self._mon, "loading the binary"):
                self._slave = FMU2Slave(guid=self.md.guid, unzipDirectory=str(self.unzip_dir),
                                        modelIdentifier=self.md.coSimulation.modelIdentifier,
                                        instanceName=self.name)
        except Exception as exc:
            raise FMUError(f"FMU '{self.name}' ({self.path}): cannot load its binary: {exc}") from None
        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(self._log)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._callbacks = cb
        try:
            with monitor.calling(self._mon, "fmi2Instantiate"):
                self._slave.instantiate(callbacks=cb, loggingOn=True)
        except Exception as exc:
            raise self._error("fmi2Instantiate", exc) from None
        self._instantiated = True
        self._c = self._slave.component
        self._cp = ctypes.c_void_p(self._c)      # the component as FastCalls' get/set take it
        fast = self._fast = FastCalls(self._slave.dll)
        self._set_real = monitor.wrap(fast.set_real, self._mon, "fmi2SetReal")
        self._get_real = monitor.wrap(fast.get_real, self._mon, "fmi2GetReal")
        self._do_step = monitor.wrap(fast.do_step, self._mon, "fmi2DoStep")
        self._public("fmi2SetupExperiment", self._slave.setupExperiment, startTime=start_time)
        self._public("fmi2EnterInitializationMode", self._slave.enterInitializationMode)
        self.time = start_time

    def exit_initialization(self):
        errors_before = self.error_count
        self._public("fmi2ExitInitializationMode", self._slave.exitInitializationMode)
        if self.error_count != errors_before:
            # the FMU logged an error (pythonfmu cannot return one from initialization)
            raise self._error("fmi2ExitInitializationMode", 3)

    def close(self):
        """Terminate and free the instance (safe to call more than once) and remove the extraction."""
        if self._slave is not None and self._instantiated:
            try:
                self._public("fmi2Terminate", self._slave.terminate)
            finally:
                try:
                    # not FMU2Slave.freeInstance(): that also unloads the binary (dlclose),
                    # which instances of the same FMU share
                    self._public("fmi2FreeInstance", self._slave.fmi2FreeInstance, self._c)
                finally:
                    self._instantiated = False
        if self._owns_dir and self.unzip_dir.exists():
            shutil.rmtree(self.unzip_dir, ignore_errors=True)

    # ------------------------------------------------------------ errors
    def last_error(self):
        """The FMU's most recent error/fatal log message ('' if none)."""
        for status, text in reversed(self.messages):
            if status >= 2 and text:
                return text.splitlines()[-1] if "Fatal py exception" in text else text
        return ""

    def _error(self, function, status_or_exc):
        if isinstance(status_or_exc, int):
            what = f"{function} returned {_STATUS.get(status_or_exc, status_or_exc)}"
        else:
            what = f"{function} failed ({status_or_exc})"
        # prefer our own one-line message over pythonfmu's "Fatal py exception" line
        ours = [t for s, t in self.messages if s >= 2 and t and not t.startswith("Fatal py exception")]
        detail = ours[-1] if ours else self.last_error()
        # fmi2Error/fmi2Discard with the FMU's message: it refused its inputs (exit code 1);
        # fmi2Fatal or an exception of the call itself: the FMU failed (exit code 3)
        cls = FMUError if isinstance(status_or_exc, int) and status_or_exc < 4 else FMUFault
        return cls(f"FMU '{self.name}' ({self.path.name}): {what}" + (f": {detail}" if detail else ""))

    def _public(self, name, method, *args, **kwargs):
        """Call one of fmpy's public FMU2Slave methods (marked for the supervisor's monitor);
        a failed status becomes FMUError (FMUFault for fmi2Fatal)."""
        try:
            with monitor.calling(self._mon, name):
                return method(*args, **kwargs)
        except FMICallException as exc:
            raise self._error(name, exc.status) from None

    def _nonfinite(self, names, values):
        """FMUFault for the first non-finite value (None if all are finite: the sum overflowed)."""
        for name, x in zip(names, values):
            if not math.isfinite(x):
                return FMUFault(f"FMU '{self.name}' ({self.path.name}) returned a non-finite value {x} "
                                f"for {name} at t = {self.time:.6g} s")
        return None

    # ------------------------------------------------------------ variables
    def check_names(self, names):
        missing = [n for n in names if n not in self.vr]
        if missing:
            raise FMUError(f"FMU '{self.name}' ({self.path.name}) has no variable(s) {', '.join(missing)}")

    def set(self, name, value):
        """Set one variable (Real or Boolean) by name."""
        self.check_names([name])
        v = self.variables[name]
        vr = [v.valueReference]
        if v.type == "Boolean":
            self._public("fmi2SetBoolean", self._slave.setBoolean, vr, [bool(value)])
        elif v.type == "Real":
            self._public("fmi2SetReal", self._slave.setReal, vr, [float(value)])
        else:
            raise FMUError(f"FMU '{self.name}': variable {name} has unsupported type {v.type}")

    def get(self, name):
        """Get one Real variable by name."""
        return self.getter([name])()[0]

    def _arrays(self, names):
        """(count as c_size_t, value references, values): the arguments of FastCalls' get/set."""
        self.check_names(names)
        n = len(names)
        return ctypes.c_size_t(n), (fmi2ValueReference * n)(*[self.vr[x] for x in names]), (fmi2Real * n)()

    def setter(self, names):
        """A function ``f(values)`` setting the Real variables ``names`` in one fmi2SetReal call."""
        n, vr, buf = self._arrays(names)
        fn, c, err = self._set_real, self._cp, self._error

        def set_values(values):
            buf[:] = values
            status = fn(c, vr, n, buf)
            if status > 1:
                raise err("fmi2SetReal", status)
        return set_values

    def getter(self, names):
        """A function ``f()`` returning the Real variables ``names`` (a list) from one fmi2GetReal call.

        Raises FMUError on a failed status, on an error the FMU logged while
        computing the outputs, and on a non-finite value (one ``sum`` over the
        values detects it; the variable is looked up only then).
        """
        return self._reader(names)[0]

    def _reader(self, names):
        """(get_values, buffer, value references): the function of :meth:`getter`, the array it
        reads into and the value references it reads."""
        n, vr, buf = self._arrays(names)
        fn, c, err = self._get_real, self._cp, self._error
        names = list(names)
        isfinite = math.isfinite

        def get_values():
            errors_before = self.error_count
            status = fn(c, vr, n, buf)
            if status > 1:
                raise err("fmi2GetReal", status)
            if self.error_count != errors_before:
                # the FMU logged an error while computing outputs on read
                raise err("fmi2GetReal", 3)
            values = buf[:]
            if not isfinite(sum(values)):
                bad = self._nonfinite(names, values)
                if bad:
                    raise bad
            return values
        return get_values, buf, vr

    def link(self, names, other, other_names):
        """A connection: ``f()`` copies outputs ``names`` of this FMU to inputs ``other_names`` of ``other``.

        One fmi2GetReal into a preallocated array and one fmi2SetReal of the same
        array (the values do not go through Python floats on the way); the values
        are checked as by :meth:`getter` and returned as a list. ``names`` may be
        longer than ``other_names``: the extra outputs are read (and returned) but
        not passed on.
        """
        if len(names) < len(other_names):
            raise ValueError(f"link {self.name} -> {other.name}: {len(names)} outputs for {len(other_names)} inputs")
        get_values, buf, src_vr = self._reader(names)
        n, dst_vr, _ = other._arrays(other_names)
        fn, c, err = other._set_real, other._cp, other._error

        def transfer():
            values = get_values()
            status = fn(c, dst_vr, n, buf)
            if status > 1:
                raise err("fmi2SetReal", status)
            return values
        transfer.buffer, transfer.vr = buf, src_vr       # for master.fmi.exchange.Exchange
        return transfer

    def do_step(self, t, h):
        """fmi2DoStep from t over h [s]."""
        status = self._do_step(self._c, t, h, 1)
        if status > 1:
            raise self._error(f"fmi2DoStep(t={t:.6g} s, h={h:.6g} s)", status)
        self.time = t + h


# --------------------------------------------------------------------------
# pythonfmu 0.7 exit-time use-after-free (Linux) workaround
# --------------------------------------------------------------------------
def release_pythonfmu_states():
    """Reset the static PyState of every pythonfmu binary still mapped in this process.

    pythonfmu 0.7's libpythonfmu-export keeps a static ``std::shared_ptr<PyState>``
    and resets it in a ``__attribute__((destructor))`` (finalizePythonInterpreter).
    A binary that stays loaded until exit (fmpy's dlclose does not unload it) has the
    static destroyed first by the C++ exit handlers and then assigned in the
    destructor: a use-after-free (valgrind: invalid read in finalizePythonInterpreter
    of a block freed by __run_exit_handlers) that aborts the process at random with
    "corrupted double-linked list" / "free(): corrupted unsorted chunks" after all
    output was written (pythonfmu issue #228, second symptom). Calling the exported
    finalizePythonInterpreter() before the C exit handlers, from a Python atexit
    handler, empties the static while it is alive; the later destructor is a no-op.
    Safe with live instances: each holds its own reference to the PyState.
    """
    if not sys.platform.startswith("linux"):
        return 0
    import ctypes
    import os
    done = set()
    try:
        maps = open("/proc/self/maps").read().splitlines()
    except OSError:
        return 0
    for line in maps:
        parts = line.split(None, 5)
        if len(parts) < 6:
            continue
        path = parts[5].removesuffix(" (deleted)")
        if "/binaries/linux64/" not in path or not path.endswith(".so") or path in done:
            continue
        done.add(path)
        try:   # RTLD_NOLOAD: only an already loaded binary (matched by its load name)
            fn = ctypes.CDLL(path, mode=os.RTLD_NOLOAD | os.RTLD_LAZY).finalizePythonInterpreter
        except (OSError, AttributeError):
            continue
        fn.restype, fn.argtypes = None, []
        fn()
    return len(done)


_exit_workaround_installed = False


def install_exit_workaround():
    """Register :func:`release_pythonfmu_states` with atexit, once per process.

    Called by the entry points that load pythonfmu FMUs in this process (the
    ``orbatt`` CLI, ``python -m master.interop``, the benchmarks, the tests'
    conftest); importing this module registers nothing.
    """
    global _exit_workaround_installed
    if not _exit_workaround_installed:
        atexit.register(release_pythonfmu_states)
        _exit_workaround_installed = True
