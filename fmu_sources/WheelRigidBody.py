"""FMU slave `WheelRigidBody` (role `attitude`): thin adapter over orbatt_core.attitude."""
from orbatt_core import attitude
from orbatt_core.mrp import to_short
from orbatt_fmi import PortSlave


class WheelRigidBody(PortSlave):
    LAZY_OUTPUTS = ("wheel_speed", "h_inertial", "wheel_torque_applied")

    def setup(self):
        self.check_parameters()
        self.body = attitude.make_wheel_body(self.mat("inertia"), self.vec("wheel_inertia"),
                                             self.mat("wheel_axis"))
        self.max_substep = self.v[self.index["max_substep"]]
        self.speed_max = self.v[self.index["wheel_speed_max"]]
        self.applied = (0.0, 0.0, 0.0)
        self.sigma = to_short(self.vec("sigma0"))
        self.h_b, self.h_a = attitude.initial_momenta(self.body, self.vec("omega0"), self.vec("wheel_speed0"))
        self._publish()

    def advance(self, t, h):
        g_a, g_e = self.vecs("wheel_torque", "ext_torque")
        h_a0 = self.h_a
        self.sigma, self.h_b, self.h_a = attitude.integrate(
            self.body, self.sigma, self.h_b, self.h_a, g_a, g_e, h, self.max_substep, self.speed_max)
        self.applied = attitude.applied_wheel_torque(h_a0, self.h_a, g_a, h, self.speed_max)
        self._publish()

    def _publish(self):
        self.omega = attitude.body_rate(self.body, self.h_b, self.h_a)
        self.put_block(("sigma", "omega", "h_body", "h_wheel"), (*self.sigma, *self.omega, *self.h_b, *self.h_a))

    def compute_lazy(self):
        self.put("wheel_speed", attitude.wheel_speeds(self.body, self.h_a, self.omega))
        self.put("h_inertial", attitude.inertial_momentum(self.sigma, self.h_b))
        self.put("wheel_torque_applied", self.applied)
