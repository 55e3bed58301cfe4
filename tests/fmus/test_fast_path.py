"""The fast path of the FMUs' life-cycle library (fmu_sources/native/lifecycle.c) against pythonfmu's.

fmi2GetReal, fmi2SetReal and fmi2DoStep of an orbatt slave call the slave object's methods
from our C library with cached arguments instead of going through pythonfmu's C++ layer;
``ORBATT_FMU_FAST_PATH=0`` at fmi2Instantiate makes every call take pythonfmu's way. Both
must give the same values, statuses and log lines; fmi2Reset must leave the fast path on
the new slave object pythonfmu creates; fmi2GetRealStatus(fmi2LastSuccessfulTime) must
follow the steps.
"""
import math

import numpy as np
import pytest

pytestmark = pytest.mark.fmus

KNOWN_OUTPUTS = ("sigma", "omega", "h_body", "h_wheel", "wheel_speed", "h_inertial")


def _claimed():
    """True when the last slave this thread created was taken by the life-cycle library."""
    import orbatt_fmi.slave as slave_module
    return getattr(slave_module._created, "slave", None) is None


def _wheel(load_fmu, monkeypatch, fast, name):
    monkeypatch.setenv("ORBATT_FMU_FAST_PATH", "1" if fast else "0")
    f = load_fmu("WheelRigidBody", name)
    assert _claimed() == fast, "the fast path is taken exactly when it is not switched off"
    monkeypatch.delenv("ORBATT_FMU_FAST_PATH")
    f.init(omega0=[0.01, -0.02, 0.03], sigma0=[0.1, 0.2, -0.1])
    return f


def _trajectory(f, steps=40):
    out = []
    for k in range(steps):
        f.set(wheel_torque=[1e-3 * math.sin(0.1 * k), -2e-3, 5e-4], ext_torque=[0.0, 1e-5, 0.0])
        f.fmu.doStep(k * 0.5, 0.5)              # fmpy raises on a status above warning
        out.append(np.concatenate([np.atleast_1d(f.get(n)) for n in KNOWN_OUTPUTS]))
    return np.array(out)


def test_fast_and_pythonfmu_paths_give_the_same_values(load_fmu, monkeypatch):
    fast = _trajectory(_wheel(load_fmu, monkeypatch, True, "fast"))
    slow = _trajectory(_wheel(load_fmu, monkeypatch, False, "slow"))
    assert fast.shape == (40, 18) and np.array_equal(fast, slow)
    assert np.ptp(fast[:, 0]) > 0                               # the state moved


def test_fast_and_pythonfmu_paths_fail_and_log_alike(load_fmu, monkeypatch):
    """A NaN torque: the step is discarded (fmi2Discard) with the slave's one error line in the
    host's log, on both paths; the outputs stay finite; the next step fails the same way."""
    from fmpy.fmi1 import FMICallException
    results = []
    for fast in (True, False):
        f = _wheel(load_fmu, monkeypatch, fast, f"nan{int(fast)}")
        f.set(wheel_torque=[math.nan, 0.0, 0.0])
        n0 = len(f.log)
        with pytest.raises(FMICallException) as exc:
            f.fmu.doStep(0.0, 0.5)
        lines = [(status, msg.replace(f.name, "X")) for name, status, _, msg in f.log[n0:] if name == f.name]
        results.append((exc.value.status, lines, bool(np.all(np.isfinite(f.get("sigma"))))))
    assert results[0] == results[1]
    status, lines, finite = results[0]
    assert status == 2 and finite and any(s == 3 and "not finite" in m or "non-finite" in m for s, m in lines), lines


def test_last_successful_time_follows_the_steps(load_fmu, monkeypatch):
    from fmpy.fmi2 import fmi2LastSuccessfulTime
    from fmpy.fmi1 import FMICallException
    for fast in (True, False):
        f = _wheel(load_fmu, monkeypatch, fast, f"lst{int(fast)}")
        f.set(wheel_torque=[0.0, 0.0, 0.0])
        f.fmu.doStep(0.0, 0.5)
        f.fmu.doStep(0.5, 0.5)
        assert f.fmu.getRealStatus(fmi2LastSuccessfulTime) == 1.0
        f.set(wheel_torque=[math.nan, 0.0, 0.0])
        with pytest.raises(FMICallException):
            f.fmu.doStep(1.0, 0.5)
        assert f.fmu.getRealStatus(fmi2LastSuccessfulTime) == 1.0    # the discarded step did not count


def test_reset_moves_the_fast_path_to_the_new_slave(load_fmu, monkeypatch):
    """fmi2Reset makes pythonfmu create a new slave object; the fast path must use it (the old
    one, kept alive by a stale reference, would go on from where it was)."""
    f = _wheel(load_fmu, monkeypatch, True, "reset")
    first = _trajectory(f, 10)
    assert f.fmu.reset() == 0
    assert _claimed(), "the new slave object was taken by the life-cycle library"
    f.init(omega0=[0.01, -0.02, 0.03], sigma0=[0.1, 0.2, -0.1])
    again = _trajectory(f, 10)
    assert np.array_equal(first, again)


def _slave_object(model, instance):
    """The Python slave object pythonfmu created for ``instance`` (it lives in this interpreter)."""
    import gc
    for obj in gc.get_objects():
        if type(obj).__name__ == model and getattr(obj, "instance_name", None) == instance:
            return obj
    raise LookupError(instance)


CONTROLLERS = ("LyapunovMRPController", "MRPFeedbackController")


def _controller(load_fmu, monkeypatch, model, fast, name):
    monkeypatch.setenv("ORBATT_FMU_FAST_PATH", "1" if fast else "0")
    f = load_fmu(model, name)
    monkeypatch.delenv("ORBATT_FMU_FAST_PATH")
    f.init(sigma_ref=[0.1, -0.2, 0.3])
    return f


def _controller_outputs(f, steps=30, nan_at=None):
    out, statuses = [], []
    from fmpy.fmi1 import FMICallException
    for k in range(steps):
        s = [0.05 * math.sin(0.3 * k), -0.02, 0.01 * k] if k != nan_at else [math.nan, 0.0, 0.0]
        f.set(sigma=s, omega=[1e-3, -2e-3 * k, 5e-4], h_body=[1e-3, 0.0, -1e-3], h_wheel=[2e-3, 1e-3, 0.0])
        out.append(np.concatenate([np.atleast_1d(f.get(n)) for n in
                                   ("wheel_torque", "sigma_err", "attitude_error", "slew_time")]))
        try:
            f.fmu.doStep(0.5 * k, 0.5)
            statuses.append(0)
        except FMICallException as exc:
            statuses.append(exc.status)
    return np.array(out), statuses


@pytest.mark.parametrize("model", CONTROLLERS)
def test_controller_kernel_and_pythonfmu_paths_agree(load_fmu, monkeypatch, model):
    """The controllers' outputs computed by their kernel from the life-cycle library equal pythonfmu's
    path (the slave's get_real), also around a NaN input: the same statuses and log lines, the last
    valid outputs kept, the next step failed, and the one after the NaN computed again."""
    runs = []
    for fast in (True, False):
        f = _controller(load_fmu, monkeypatch, model, fast, f"{model}{int(fast)}")
        n0 = len(f.log)
        out, statuses = _controller_outputs(f, nan_at=12)
        lines = [(status, msg.replace(f.name, "X")) for name, status, _, msg in f.log[n0:] if name == f.name]
        runs.append((out, statuses, lines))
    (fast_out, fast_st, fast_lines), (slow_out, slow_st, slow_lines) = runs
    assert fast_out.shape == (30, 8) and np.array_equal(fast_out, slow_out)
    assert np.ptp(fast_out[:, 0]) > 0 and np.all(np.isfinite(fast_out))
    assert fast_st == slow_st and fast_st[12] == 2 and fast_st.count(0) == 29, fast_st
    assert fast_lines == slow_lines and any(s == 3 and "not finite" in m for s, m in fast_lines), fast_lines


@pytest.mark.parametrize("model", ("WheelRigidBody",) + CONTROLLERS)
def test_the_library_calls_the_kernel_not_the_slave_methods(load_fmu, monkeypatch, model):
    """With the fast path the life-cycle library steps a model by its kernel (the slave's
    :attr:`KERNEL`): a slave whose ``advance`` and ``compute`` were replaced by a failing function
    still steps and computes; through pythonfmu the same slave fails."""
    for fast in (True, False):
        monkeypatch.setenv("ORBATT_FMU_FAST_PATH", "1" if fast else "0")
        f = load_fmu(model, f"k{int(fast)}")
        monkeypatch.delenv("ORBATT_FMU_FAST_PATH")
        f.init()
        slave = _slave_object(model, f.name)
        assert slave._kernel() is not None

        def broken(*args):
            raise RuntimeError("the slave's own method was called")
        slave.advance = slave.compute = broken
        if model == "WheelRigidBody":
            f.set(wheel_torque=[1e-3, 0.0, 0.0])
        else:
            f.set(sigma=[0.1, 0.0, 0.0])
        n0 = len(f.log)
        value = f.get("sigma" if model == "WheelRigidBody" else "wheel_torque")
        from fmpy.fmi1 import FMICallException
        try:
            f.fmu.doStep(0.0, 0.5)
            failed = False
        except FMICallException:
            failed = True
        called = any("own method was called" in msg for _, _, _, msg in f.log[n0:])
        assert (failed or called) == (not fast), (fast, failed, called, value)
