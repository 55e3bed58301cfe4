"""FMU slave `LyapunovMRPController` (role `controller`): thin adapter over orbatt_core.controller."""
from orbatt_core import attitude
from orbatt_core.controller import lyapunov_control
from orbatt_fmi import PortSlave


class LyapunovMRPControllerKernel:
    """What the control law needs (the slave's :attr:`~orbatt_fmi.PortSlave.KERNEL`)."""
    __slots__ = ("body", "k1", "k2", "torque_max", "saturate", "slew_margin", "slew_factor")

    def outputs(self, x):
        """(wheel_torque, sigma_err, attitude_error, slew_time) from x = (σ, ω, h_body, σ_ref, ω_ref, ext_torque)."""
        sigma, omega, h, sigma_ref, omega_ref, ext_torque = x
        out = lyapunov_control(self.body, self.k1, self.k2, sigma, omega, h, sigma_ref, omega_ref, ext_torque,
                               self.torque_max, self.saturate, self.slew_margin, self.slew_factor)
        return out.wheel_torque, out.sigma_err, out.attitude_error, out.slew_time


class LyapunovMRPController(PortSlave):
    FEEDTHROUGH = True
    KERNEL = LyapunovMRPControllerKernel
    KERNEL_INPUTS = ("sigma", "omega", "h_body", "sigma_ref", "omega_ref", "ext_torque")
    KERNEL_OUTPUTS = ("wheel_torque", "sigma_err", "attitude_error", "slew_time")

    def setup(self):
        self.check_parameters()
        ix, v, k = self.index, self.v, self.kernel
        k.body = attitude.make_wheel_body(self.mat("inertia"), self.vec("wheel_inertia"),
                                          self.mat("wheel_axis"), need_axis_inverse=True)
        k.k1, k.k2 = v[ix["k1"]], v[ix["k2"]]
        k.torque_max = v[ix["torque_max"]]
        k.saturate = bool(v[ix["saturate"]])
        k.slew_margin, k.slew_factor = v[ix["slew_margin"]], v[ix["slew_margin_factor"]]

    def compute(self):
        self.put_kernel_outputs(self.kernel.outputs(self.kernel_inputs()))
