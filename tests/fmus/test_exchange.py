"""The master's exchange (master/fmi/exchange.py, native/exchange.c) against its Python path.

The native path makes the attitude loop's six FMI calls per step in one C call. It
must give bit-identical values, raise the same errors for the same faults, and mark
every call in the supervisor's record exactly as ``monitor.wrap`` does. The first
tests drive exchange.c with C-callable Python functions in place of an FMU's
(to see every call, its arguments and the record during it); the others run the
real FMUs both ways side by side.
"""
import ctypes
import math
import os
import stat

import pytest

from master.fmi import exchange, monitor

pytestmark = pytest.mark.fmus

GET_SET = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint),
                           ctypes.c_size_t, ctypes.POINTER(ctypes.c_double))
DO_STEP = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int)


@pytest.fixture
def native_run():
    fn, note = exchange.library()
    if fn is None:
        pytest.fail(f"the native exchange is not available here: {note}")
    return fn


@pytest.fixture
def record(tmp_path):
    """A supervisor's status record, active for this test (restored after)."""
    saved = monitor._active
    path = tmp_path / "status"
    monitor.open_status(path, create=True)
    st = monitor.activate(path)
    yield st
    monitor._active = saved


class FakeFMU:
    """C-callable fmi2GetReal / fmi2SetReal / fmi2DoStep that log their calls and the record's
    fields during each call; ``fail`` = {call number: status}, ``outputs`` = values to return."""

    def __init__(self, name, calls, record=None, outputs=(1.0, 2.0, 3.0), fail=None, errors=None, log_error_on=None):
        self.name, self.calls, self.record = name, calls, record
        self.outputs, self.fail, self.errors, self.log_error_on = list(outputs), fail or {}, errors, log_error_on
        self.get = GET_SET(self._get)
        self.set = GET_SET(self._set)
        self.step = DO_STEP(self._step)

    def _seen(self):
        st = self.record
        return None if st is None else (st.seq % 2, st.func, st.inst, st.t_step)

    def _status(self):
        return self.fail.get(len(self.calls) - 1, 0)

    def _get(self, c, vr, n, v):
        self.calls.append((self.name, "get", [vr[i] for i in range(n)], self._seen()))
        for i in range(n):
            v[i] = self.outputs[i]
        if self.log_error_on == len(self.calls) - 1:
            self.errors.value += 1
        return self._status()

    def _set(self, c, vr, n, v):
        self.calls.append((self.name, "set", [(vr[i], v[i]) for i in range(n)], self._seen()))
        return self._status()

    def _step(self, c, t, h, flag):
        self.calls.append((self.name, "step", (t, h, flag), self._seen()))
        return self._status()


def _ops(a, b, vr_a, vr_b, buf, errors, mon_index=(0, 1), marked=(1, 1)):
    """get a -> buf, set buf -> b, step a, step b (what a link and two steps make); ``marked``:
    whether a's and b's calls are marked in the monitor record (their instances registered)."""
    fp = lambda f: ctypes.cast(f, ctypes.c_void_p).value
    ops = (exchange._Op * 4)()
    code = monitor.code
    ia, ib = mon_index
    ma, mb = marked
    ops[0] = exchange._Op(0, ma, fp(a.get), 11, ctypes.addressof(vr_a), 3, ctypes.addressof(buf),
                          ctypes.addressof(errors), code("fmi2GetReal") | ia << 32)
    ops[1] = exchange._Op(1, mb, fp(b.set), 22, ctypes.addressof(vr_b), 2, ctypes.addressof(buf), None,
                          code("fmi2SetReal") | ib << 32)
    ops[2] = exchange._Op(2, ma, fp(a.step), 11, None, 0, None, None, code("fmi2DoStep") | ia << 32)
    ops[3] = exchange._Op(2, mb, fp(b.step), 22, None, 0, None, None, code("fmi2DoStep") | ib << 32)
    return ops


def _arrays():
    return (ctypes.c_uint * 3)(5, 6, 7), (ctypes.c_uint * 2)(8, 9), (ctypes.c_double * 3)(), ctypes.c_int64(0)


def test_calls_arguments_and_the_record_match_the_python_monitor(native_run, record):
    calls = []
    a, b = FakeFMU("a", calls, record), FakeFMU("b", calls, record)
    vr_a, vr_b, buf, errors = _arrays()
    ops = _ops(a, b, vr_a, vr_b, buf, errors, mon_index=(3, 4))
    stop = (ctypes.c_int * 2)()
    record.seq = 10
    assert native_run(ctypes.addressof(ops), 0, 4, 100.0, 0.5, ctypes.addressof(record), stop) == -1
    get, step = monitor.code("fmi2GetReal"), monitor.code("fmi2DoStep")
    assert calls == [
        ("a", "get", [5, 6, 7], (1, get, 3, 0.0)),
        ("b", "set", [(8, 1.0), (9, 2.0)], (1, monitor.code("fmi2SetReal"), 4, 0.0)),
        ("a", "step", (100.0, 0.5, 1), (1, step, 3, 100.0)),
        ("b", "step", (100.0, 0.5, 1), (1, step, 4, 100.0)),
    ]
    assert (record.seq, record.t, record.t_step) == (18, 100.5, 100.0)
    assert list(buf) == [1.0, 2.0, 3.0]

    # the same calls through the Python path's wrappers leave the same record
    calls2 = []
    a2, b2 = FakeFMU("a", calls2, record), FakeFMU("b", calls2, record)
    record.seq, record.t, record.t_step = 10, 0.0, 0.0
    wrap = monitor.wrap
    wrap(a2.get, 3, "fmi2GetReal")(None, vr_a, 3, buf)
    wrap(b2.set, 4, "fmi2SetReal")(None, vr_b, 2, buf)
    wrap(a2.step, 3, "fmi2DoStep")(None, 100.0, 0.5, 1)
    wrap(b2.step, 4, "fmi2DoStep")(None, 100.0, 0.5, 1)
    assert calls2 == calls
    assert (record.seq, record.t, record.t_step) == (18, 100.5, 100.0)


def test_only_the_calls_of_registered_instances_are_marked(native_run, record):
    """As monitor.wrap, which returns the bare function for an instance not in the record:
    b's calls (marked 0) leave the record as a's last call left it."""
    calls = []
    a, b = FakeFMU("a", calls, record), FakeFMU("b", calls, record)
    vr_a, vr_b, buf, errors = _arrays()
    ops = _ops(a, b, vr_a, vr_b, buf, errors, mon_index=(3, 4), marked=(1, 0))
    stop = (ctypes.c_int * 2)()
    record.seq, record.t, record.t_step = 10, 0.0, 0.0
    assert native_run(ctypes.addressof(ops), 0, 4, 100.0, 0.5, ctypes.addressof(record), stop) == -1
    get = monitor.code("fmi2GetReal")
    assert [c[3] for c in calls] == [(1, get, 3, 0.0), (0, get, 3, 0.0), (1, monitor.code("fmi2DoStep"), 3, 100.0),
                                     (0, monitor.code("fmi2DoStep"), 3, 100.0)]
    assert (record.seq, record.t) == (14, 100.5)


def test_an_exchange_is_built_once(fmu_paths, native_run):
    """A second build would leave the first run function pointing at freed operations."""
    sc, (system,) = _attitude_systems(fmu_paths, count=1)
    try:
        with pytest.raises(RuntimeError, match="built? twice|build called twice"):
            system.attitude._ex.build()
    finally:
        system.close()


def test_unsupervised_runs_leave_no_record(native_run):
    calls = []
    a, b = FakeFMU("a", calls), FakeFMU("b", calls)
    vr_a, vr_b, buf, errors = _arrays()
    ops = _ops(a, b, vr_a, vr_b, buf, errors)
    stop = (ctypes.c_int * 2)()
    assert native_run(ctypes.addressof(ops), 0, 4, 0.0, 1.0, None, stop) == -1
    assert [c[1] for c in calls] == ["get", "set", "step", "step"]


@pytest.mark.parametrize("op, status", [(0, 3), (1, 2), (2, 4), (3, 3)])
def test_a_failed_status_stops_at_that_call(native_run, op, status):
    calls = []
    a = FakeFMU("a", calls, fail={op: status})
    b = FakeFMU("b", calls, fail={op: status})
    vr_a, vr_b, buf, errors = _arrays()
    ops = _ops(a, b, vr_a, vr_b, buf, errors)
    stop = (ctypes.c_int * 2)()
    assert native_run(ctypes.addressof(ops), 0, 4, 0.0, 1.0, None, stop) == op
    assert list(stop) == [exchange._STOP_STATUS, status]
    assert len(calls) == op + 1            # nothing after the failed call
    # a warning (1) is not a failure
    calls.clear()
    a.fail = b.fail = {op: 1}
    assert native_run(ctypes.addressof(ops), 0, 4, 0.0, 1.0, None, stop) == -1 and len(calls) == 4


def test_an_error_logged_during_a_read_stops_the_run(native_run):
    calls = []
    vr_a, vr_b, buf, errors = _arrays()
    a = FakeFMU("a", calls, errors=errors, log_error_on=0)
    b = FakeFMU("b", calls)
    ops = _ops(a, b, vr_a, vr_b, buf, errors)
    stop = (ctypes.c_int * 2)()
    assert native_run(ctypes.addressof(ops), 0, 4, 0.0, 1.0, None, stop) == 0
    assert list(stop) == [exchange._STOP_LOGGED_ERROR, 0] and len(calls) == 1


@pytest.mark.parametrize("outputs, overflow_only", [
    ((1.0, math.nan, 3.0), False), ((math.inf, 1.0, 1.0), False), ((math.inf, -math.inf, 0.0), False),
    ((1e308, 1e308, 1.0), True)])
def test_non_finite_outputs_stop_the_run_and_an_overflowing_sum_resumes(native_run, outputs, overflow_only):
    calls = []
    vr_a, vr_b, buf, errors = _arrays()
    a, b = FakeFMU("a", calls, outputs=outputs), FakeFMU("b", calls)
    ops = _ops(a, b, vr_a, vr_b, buf, errors)
    stop = (ctypes.c_int * 2)()
    assert native_run(ctypes.addressof(ops), 0, 4, 0.0, 1.0, None, stop) == 0
    assert stop[0] == exchange._STOP_NONFINITE and len(calls) == 1
    assert any(not math.isfinite(x) for x in buf) != overflow_only
    # the Exchange resumes after the read when no value is non-finite
    assert native_run(ctypes.addressof(ops), 1, 4, 0.0, 1.0, None, stop) == -1 and len(calls) == 4


# ---------------------------------------------------------------- the real FMUs, both paths
def _attitude_systems(fmu_paths, count=2):
    from master.config.locate import find_scenario
    from master.config.scenario import load_scenario
    from master.engine.system import open_system
    sc = load_scenario(find_scenario("paper_attitude_only"))
    return sc, [open_system(sc, backend="fmi") for _ in range(count)]


def _python_loop(system):
    """The system's attitude loop rebuilt on the Python path (same FMU instances)."""
    from master.engine.fmi_system import FMIAttitudeLoop
    from master.engine.topology import coupled_connections
    loop = system.attitude
    return FMIAttitudeLoop(loop.att, loop.ctrl, coupled_connections(), native=False)


def test_native_and_python_paths_give_bit_identical_steps(fmu_paths, native_run):
    sc, (s_native, s_python) = _attitude_systems(fmu_paths)
    try:
        native, python = s_native.attitude, _python_loop(s_python)
        assert native.exchange.startswith("native") and python.exchange.startswith("python")
        h = sc.run.attitude_step_s
        for loop in (native, python):
            loop.set_reference((0.2, -0.1, 0.3))
        for k in range(400):
            t = k * h
            native.step(t, h)
            python.step(t, h)
            assert (native.sigma, native.omega, native.h_wheel, native.wheel_torque) == \
                   (python.sigma, python.omega, python.h_wheel, python.wheel_torque), k
        assert native.attitude_error() == python.attitude_error() > 0
        assert native.att.time == python.att.time == native.ctrl.time == 400 * h
    finally:
        s_native.close()
        s_python.close()


def test_the_orbit_step_is_bit_identical_on_both_paths(fmu_paths, native_run):
    from master.config.locate import find_scenario
    from master.config.scenario import load_scenario
    from master.engine.fmi_system import FMIOrbits
    from master.engine.system import open_system
    from master.engine.topology import coupled_connections
    sc = load_scenario(find_scenario("paper_guidance_only"))
    systems = [open_system(sc, backend="fmi") for _ in range(2)]
    try:
        native = systems[0].orbits
        o = systems[1].orbits
        python = FMIOrbits(o.target, o.chaser, o.guid, coupled_connections(), o.mu, native=False)
        assert native.exchange.startswith("native") and python.exchange.startswith("python")
        h = sc.run.orbit_step_s
        for k in range(50):
            a = native.guidance()
            assert a == python.guidance(), k
            native.step(k * h, h, a)
            python.step(k * h, h, a)
            assert (native.chaser_rv, native.target_rv) == (python.chaser_rv, python.target_rv), k
        assert native.chaser.time == python.guid.time == 50 * h
    finally:
        for s in systems:
            s.close()


@pytest.mark.parametrize("fault", ["controller reads a NaN reference", "attitude integrates a NaN torque"])
def test_native_and_python_paths_raise_the_same_error(fmu_paths, native_run, fault):
    from master.errors import FMUError
    sc, (s_native, s_python) = _attitude_systems(fmu_paths)
    try:
        loops = [s_native.attitude, _python_loop(s_python)]
        errors = []
        for loop in loops:
            h = sc.run.attitude_step_s
            for k in range(3):
                loop.step(k * h, h)
            if fault.startswith("controller"):
                loop.set_reference((math.nan, 0.0, 0.0))
            else:
                loop.att.set("ext_torque[2]", math.nan)
            with pytest.raises(FMUError) as exc:
                loop.step(3 * h, h)
            errors.append((type(exc.value), str(exc.value), loop.att.time, loop.ctrl.time))
        assert errors[0] == errors[1]
        what = "fmi2GetReal" if fault.startswith("controller") else "fmi2DoStep(t=1.5 s, h=0.5 s)"
        assert what in errors[0][1], errors[0]
        assert ("'controller'" if fault.startswith("controller") else "'attitude'") in errors[0][1]
    finally:
        s_native.close()
        s_python.close()


@pytest.mark.parametrize("fault", ["controller-nan-reference", "attitude-nan-torque"])
def test_native_and_python_steps_raise_the_same_error(fmu_paths, fault):
    """AttitudeLoop.steps (the steps between two rows in one call) stops at the same operation of
    the same step with the same error, and leaves the FMUs' times where one call per step does."""
    from master.errors import FMUError
    sc, (s_native, s_python) = _attitude_systems(fmu_paths)
    try:
        loops = [s_native.attitude, _python_loop(s_python)]
        errors = []
        h = sc.run.attitude_step_s
        for loop in loops:
            loop.steps(0.0, h, 0, 3, 10, 10 * h)
            if fault.startswith("controller"):
                loop.set_reference((math.nan, 0.0, 0.0))
            else:
                loop.att.set("ext_torque[2]", math.nan)
            with pytest.raises(FMUError) as exc:
                loop.steps(0.0, h, 3, 8, 10, 10 * h)
            errors.append((type(exc.value), str(exc.value), loop.att.time, loop.ctrl.time))
        assert errors[0] == errors[1]
        assert errors[0][2] == 1.5 and errors[0][3] == 1.5, errors[0]
    finally:
        s_native.close()
        s_python.close()


# ---------------------------------------------------------------- building and loading the library
@pytest.fixture
def fresh_library(monkeypatch, tmp_path):
    """library() decided again, with the cache in tmp_path/cache."""
    monkeypatch.setattr(exchange, "_loaded", None)
    monkeypatch.delenv("ORBATT_CACHE_DIR", raising=False)
    monkeypatch.setenv("ORBATT_CACHE", str(tmp_path / "cache"))
    monkeypatch.delenv(exchange.ENV, raising=False)
    return tmp_path / "cache"


def test_the_library_is_built_once_into_a_private_cache(fresh_library):
    fn, note = exchange.library()
    assert fn is not None and note.startswith("native"), note
    built = list(fresh_library.glob("exchange-*.so"))
    assert len(built) == 1 and stat.S_IMODE(fresh_library.stat().st_mode) == 0o700
    assert [p.name for p in fresh_library.iterdir()] == [built[0].name]     # no build litter
    mtime = built[0].stat().st_mtime_ns
    assert exchange.library_path() == built[0] and built[0].stat().st_mtime_ns == mtime


def test_no_compiler_falls_back_to_python_and_says_so(fresh_library, monkeypatch):
    monkeypatch.setenv("CC", "/bin/false")
    fn, note = exchange.library()
    assert fn is None and note.startswith("python (the native exchange is unavailable: ") and "/bin/false" in note
    assert "\n" not in note


def test_native_required_but_unavailable_is_one_error(fresh_library, monkeypatch):
    from master.errors import OrbattError
    monkeypatch.setenv("CC", "/bin/false")
    monkeypatch.setenv(exchange.ENV, "native")
    with pytest.raises(OrbattError, match=r"ORBATT_EXCHANGE=native: the exchange library cannot be used: "):
        exchange.library()


def test_a_cache_others_can_write_to_is_not_used(fresh_library):
    fresh_library.mkdir(mode=0o700)
    os.chmod(fresh_library, 0o777)
    fn, note = exchange.library()
    assert fn is None and "writable by group or others" in note and str(fresh_library) in note
    assert list(fresh_library.iterdir()) == []


def test_python_is_chosen_by_the_environment(fresh_library, monkeypatch):
    monkeypatch.setenv(exchange.ENV, "python")
    assert exchange.library() == (None, "python (ORBATT_EXCHANGE=python)")
    monkeypatch.setattr(exchange, "_loaded", None)
    monkeypatch.setenv(exchange.ENV, "fast")
    from master.errors import OrbattError
    with pytest.raises(OrbattError, match="ORBATT_EXCHANGE='fast': expected 'native' or 'python'"):
        exchange.library()


def test_a_symlinked_cache_folder_is_not_used(fresh_library, tmp_path):
    real = tmp_path / "elsewhere"
    real.mkdir(mode=0o700)
    fresh_library.symlink_to(real)
    fn, note = exchange.library()
    assert fn is None and "symbolic link" in note and list(real.iterdir()) == []


@pytest.mark.parametrize("plant", ["symlink to a file others can write", "group-writable file", "damaged file"])
def test_a_library_file_that_is_not_private_or_not_whole_is_built_again(fresh_library, tmp_path, plant):
    """The file under the library's name is opened without following a link and checked
    (regular, the user's, writable by no one else) before it is loaded; otherwise, or when it
    cannot be loaded, it is built again (renamed over the name: a link is replaced, not followed)."""
    _private_dir = exchange._private_dir
    _private_dir(fresh_library)
    name = fresh_library / f"exchange-{exchange._key()}.so"
    target = tmp_path / "theirs.so"
    target.write_bytes(b"not a library")
    if plant.startswith("symlink"):
        os.chmod(target, 0o666)
        name.symlink_to(target)
    elif plant.startswith("group"):
        name.write_bytes(b"x")
        os.chmod(name, 0o664)
    else:
        name.write_bytes(b"\x7fELF damaged")
        os.chmod(name, 0o600)
    fn, note = exchange.library()
    assert fn is not None and note.startswith("native"), note
    assert not name.is_symlink() and name.stat().st_size > 1000
    assert stat.S_IMODE(name.stat().st_mode) & 0o022 == 0
    assert target.read_bytes() == b"not a library"            # the link's target was never written


def test_no_home_folder_is_one_line_and_falls_back(monkeypatch):
    monkeypatch.setattr(exchange, "_loaded", None)
    monkeypatch.delenv("ORBATT_CACHE_DIR", raising=False)
    monkeypatch.delenv("ORBATT_CACHE", raising=False)
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    monkeypatch.delenv(exchange.ENV, raising=False)

    def no_home():
        raise RuntimeError("Could not determine home directory.")
    monkeypatch.setattr(exchange.Path, "home", staticmethod(no_home))
    fn, note = exchange.library()
    assert fn is None and "set ORBATT_CACHE" in note and "\n" not in note
