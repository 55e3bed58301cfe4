"""WheelRigidBody slave with a wheel speed limit (wheel_speed_max): the applied
torque output is the command below the limit and zero for a wheel held at it, and equals what
the core's limited integration applies (Δh_a/h)."""
import numpy as np
import pytest

from reference import PAPER_INERTIA, WHEEL_IS
from slave_helpers import assert_init_fails, make_slave, slave_get, slave_set
from WheelRigidBody import WheelRigidBody
from orbatt_core import attitude as att

pytestmark = pytest.mark.slaves


def test_applied_torque_is_cut_at_the_limit():
    s = make_slave(WheelRigidBody, wheel_speed_max=20.0, max_substep=0.05)
    slave_set(s, wheel_torque=(0.01, -0.01, 0.0))
    t, applied = 0.0, []
    for _ in range(40):                        # 0.01 N m on 0.005 kg m2: 2 rad/s per second, 20 s
        assert s.do_step(t, 0.5)
        t += 0.5
        applied.append(slave_get(s, "wheel_torque_applied"))
    assert np.allclose(applied[0], (0.01, -0.01, 0.0), rtol=1e-9, atol=1e-15)    # far from the limit
    speed = slave_get(s, "wheel_speed")
    assert abs(speed[0]) == pytest.approx(20.0, rel=5e-3) and abs(speed[1]) == pytest.approx(20.0, rel=5e-3)
    assert np.allclose(applied[-1][:2], 0.0, atol=1e-6)                          # held at the limit
    body = att.make_wheel_body(PAPER_INERTIA.tolist(), WHEEL_IS.tolist(), ((1, 0, 0), (0, 1, 0), (0, 0, 1)))
    assert att.wheel_speeds(body, slave_get(s, "h_wheel"), slave_get(s, "omega")) == pytest.approx(speed)


def test_without_a_limit_the_applied_torque_is_the_command():
    s = make_slave(WheelRigidBody)
    slave_set(s, wheel_torque=(0.05, -0.02, 0.01))
    for k in range(10):
        assert s.do_step(0.5 * k, 0.5)
    assert tuple(slave_get(s, "wheel_torque_applied")) == (0.05, -0.02, 0.01)


def test_negative_limit_is_refused():
    s = WheelRigidBody(instance_name="x")
    s.setup_experiment(0.0, None, None)
    s.enter_initialization_mode()
    slave_set(s, wheel_speed_max=-1.0)
    assert_init_fails(s, "wheel_speed_max must be >= 0 rad/s")
