"""Where a process is in its FMI calls, in a small shared record its supervisor reads.

A supervised simulation (:mod:`master.engine.supervise`) maps a file of
:data:`SIZE` bytes shared with its parent and calls :func:`activate`. From
then on every FMI call of :class:`master.fmi.fmu.FMUInstance` writes, before
and after the call, three fields of a C struct in that mapping (no system
call, no lock): ``seq`` (odd while inside a call), the function and the
instance; ``fmi2DoStep`` also writes the simulated time. The parent thereby
knows, at any moment and after any death of the child, which FMU instance was
in which FMI function at which simulated time, and how long the current call
has lasted (its watchdog). Without :func:`activate` (an unsupervised run)
:func:`wrap` returns the FMI function itself: no cost at all.
"""
import contextlib
import ctypes
import mmap
import sys

#: FMI functions by code (index); 0 = none yet
FUNCTIONS = ("(none)", "loading the binary", "fmi2Instantiate", "fmi2SetupExperiment",
             "fmi2EnterInitializationMode", "fmi2ExitInitializationMode", "fmi2SetReal", "fmi2GetReal",
             "fmi2SetBoolean", "fmi2DoStep", "fmi2Terminate", "fmi2FreeInstance")
_CODE = {name: i for i, name in enumerate(FUNCTIONS)}
_NAMES_BYTES = 4000


class Status(ctypes.Structure):
    _fields_ = [("seq", ctypes.c_uint64),          # odd while an FMI call is running
                ("func", ctypes.c_int32),          # FUNCTIONS index of the current / last call
                ("inst", ctypes.c_int32),          # instance index in `names` (-1: none)
                ("t", ctypes.c_double),            # [s] simulated time of the last fmi2DoStep (start + step)
                ("t_step", ctypes.c_double),       # [s] communication point the current fmi2DoStep starts at
                ("n_inst", ctypes.c_int32),
                ("phase", ctypes.c_int32),         # 0 starting, 1 FMUs initialised, 2 writing outputs
                ("names", ctypes.c_char * _NAMES_BYTES)]   # "instance\tfile\n" per instance


SIZE = ctypes.sizeof(Status)
assert sys.byteorder == "little" and Status.t.offset == 16, "monitor's fast writes assume this layout"
PHASE_STARTING, PHASE_READY, PHASE_WRITING = 0, 1, 2

_active = None          # (mmap, Status) of this process when supervised


def open_status(path, create=False):
    """(mmap, Status) over the file ``path`` (created with SIZE zero bytes when ``create``)."""
    if create:
        with open(path, "wb") as f:
            f.write(b"\0" * SIZE)
    g = open(path, "r+b")
    try:
        m = mmap.mmap(g.fileno(), SIZE)
    finally:
        g.close()
    st = Status.from_buffer(m)
    if create:
        st.inst = -1
    return m, st


def activate(path):
    """Report this process's FMI calls into the status file ``path`` (the supervisor's)."""
    global _active
    _active = open_status(path)
    return _active[1]


def active():
    """The Status record of this process, or None when not supervised."""
    return None if _active is None else _active[1]


def set_phase(phase):
    st = active()
    if st is not None:
        st.phase = phase


def register(instance, file_name):
    """Index of a new FMU instance in the record (-1 when not supervised)."""
    st = active()
    if st is None:
        return -1
    line = f"{instance}\t{file_name}\n".encode("utf-8", "replace")
    used = len(st.names)
    if used + len(line) < _NAMES_BYTES:
        st.names = st.names + line
    st.n_inst += 1
    return st.n_inst - 1


def instance_names(st):
    """[(instance, file name)] registered in a Status record."""
    out = []
    for line in bytes(st.names).split(b"\0", 1)[0].decode("utf-8", "replace").splitlines():
        name, _, file_name = line.partition("\t")
        out.append((name, file_name))
    return out


@contextlib.contextmanager
def calling(index, function):
    """Mark the block as FMI call ``function`` of instance ``index`` (no-op when not supervised)."""
    st = active()
    if st is None or index < 0:
        yield
        return
    st.func, st.inst = _CODE.get(function, 0), index
    st.seq += 1
    try:
        yield
    finally:
        st.seq += 1


def code(function):
    """The code of FMI function ``function`` in :data:`FUNCTIONS` (what the record's ``func`` holds)."""
    return _CODE[function]


def _fast_views():
    """Views of the record's first 32 bytes for the per-call writes: ``q[0]`` seq, ``q[1]``
    func | inst << 32 (the two int32 fields as one little-endian int64), ``d[0]`` t, ``d[1]`` t_step.

    One item store on a memoryview costs a fraction of a ctypes Structure field store;
    the parent reads the same bytes through :class:`Status`.
    """
    if _active is None:
        raise RuntimeError("monitor._fast_views: this process is not supervised (no status record)")
    mv = memoryview(_active[0])
    return mv[0:16].cast("Q"), mv[16:32].cast("d")


def wrap(fn, index, function):
    """``fn`` (a raw FMI function) marked as call ``function`` of instance ``index``; fn itself when
    not supervised. For fmi2DoStep the record also gets the simulated time."""
    st = active()
    if st is None or index < 0:
        return fn
    q, d = _fast_views()
    what = _CODE[function] | (index << 32)     # func (low int32) and inst (high int32), little-endian
    if function == "fmi2DoStep":
        def step(c, t, h, flag, _fn=fn, _q=q, _d=d, _what=what):
            _q[1] = _what
            _d[1] = t
            _q[0] += 1
            try:
                return _fn(c, t, h, flag)
            finally:
                _q[0] += 1
                _d[0] = t + h
        return step

    if function in ("fmi2GetReal", "fmi2SetReal"):
        # fixed arity (component, value references, count, values): no *args tuple per call
        def real(c, vr, n, v, _fn=fn, _q=q, _what=what):
            _q[1] = _what
            _q[0] += 1
            try:
                return _fn(c, vr, n, v)
            finally:
                _q[0] += 1
        return real

    def call(*args, _fn=fn, _q=q, _what=what):
        _q[1] = _what
        _q[0] += 1
        try:
            return _fn(*args)
        finally:
            _q[0] += 1
    return call
