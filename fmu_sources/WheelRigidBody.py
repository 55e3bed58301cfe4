"""FMU slave `WheelRigidBody` (role `attitude`): thin adapter over orbatt_core.attitude."""
from orbatt_core import attitude
from orbatt_core.mrp import to_short
from orbatt_fmi import PortSlave


class WheelBodyKernel:
    """The state of `WheelRigidBody` and its step (the slave's :attr:`~orbatt_fmi.PortSlave.KERNEL`)."""
    __slots__ = ("body", "max_substep", "speed_max", "sigma", "h_b", "h_a", "omega", "applied")

    def step(self, t, h, x):
        """Advance by h [s] with x = (g_a, g_e), the motor and the external torques [N·m], held;
        (σ, ω, h_B, h_a) at t + h."""
        g_a, g_e = x
        h_a0 = self.h_a
        self.sigma, self.h_b, self.h_a = attitude.integrate(
            self.body, self.sigma, self.h_b, self.h_a, g_a, g_e, h, self.max_substep, self.speed_max)
        self.applied = attitude.applied_wheel_torque(h_a0, self.h_a, g_a, h, self.speed_max)
        return self.state()

    def state(self):
        """(σ, ω, h_B, h_a), ω [rad/s] from the momenta."""
        self.omega = attitude.body_rate(self.body, self.h_b, self.h_a)
        return self.sigma, self.omega, self.h_b, self.h_a


class WheelRigidBody(PortSlave):
    LAZY_OUTPUTS = ("wheel_speed", "h_inertial", "wheel_torque_applied")
    KERNEL = WheelBodyKernel
    KERNEL_INPUTS = ("wheel_torque", "ext_torque")
    KERNEL_OUTPUTS = ("sigma", "omega", "h_body", "h_wheel")

    def setup(self):
        self.check_parameters()
        k = self.kernel
        k.body = attitude.make_wheel_body(self.mat("inertia"), self.vec("wheel_inertia"), self.mat("wheel_axis"))
        k.max_substep = self.v[self.index["max_substep"]]
        k.speed_max = self.v[self.index["wheel_speed_max"]]
        k.applied = (0.0, 0.0, 0.0)
        k.sigma = to_short(self.vec("sigma0"))
        k.h_b, k.h_a = attitude.initial_momenta(k.body, self.vec("omega0"), self.vec("wheel_speed0"))
        self.put_kernel_outputs(k.state())

    def advance(self, t, h):
        self.put_kernel_outputs(self.kernel.step(t, h, self.kernel_inputs()))

    def compute_lazy(self):
        k = self.kernel
        self.put("wheel_speed", attitude.wheel_speeds(k.body, k.h_a, k.omega))
        self.put("h_inertial", attitude.inertial_momentum(k.sigma, k.h_b))
        self.put("wheel_torque_applied", k.applied)
