"""FMU slave `MRPFeedbackController` (role `controller`): thin adapter over orbatt_core.pd_controller."""
from orbatt_core import attitude
from orbatt_core.pd_controller import mrp_feedback_control
from orbatt_fmi import PortSlave


class MRPFeedbackControllerKernel:
    """What the control law needs (the slave's :attr:`~orbatt_fmi.PortSlave.KERNEL`)."""
    __slots__ = ("body", "K", "P", "torque_max", "saturate", "slew_margin", "slew_factor")

    def outputs(self, x):
        """(wheel_torque, sigma_err, attitude_error, slew_time) from x = (σ, ω, h_wheel, σ_ref, ω_ref, ext_torque)."""
        sigma, omega, h, sigma_ref, omega_ref, ext_torque = x
        out = mrp_feedback_control(self.body, self.K, self.P, sigma, omega, h, sigma_ref, omega_ref, ext_torque,
                                   self.torque_max, self.saturate, self.slew_margin, self.slew_factor)
        return out.wheel_torque, out.sigma_err, out.attitude_error, out.slew_time


class MRPFeedbackController(PortSlave):
    FEEDTHROUGH = True
    KERNEL = MRPFeedbackControllerKernel
    # h_body is a role input; this law uses the model's J omega + A h_a instead (h_wheel).
    KERNEL_INPUTS = ("sigma", "omega", "h_wheel", "sigma_ref", "omega_ref", "ext_torque")
    KERNEL_OUTPUTS = ("wheel_torque", "sigma_err", "attitude_error", "slew_time")

    def setup(self):
        self.check_parameters()
        ix, v, k = self.index, self.v, self.kernel
        k.body = attitude.make_wheel_body(self.mat("inertia"), self.vec("wheel_inertia"),
                                          self.mat("wheel_axis"), need_axis_inverse=True)
        k.K, k.P = v[ix["K"]], v[ix["P"]]
        k.torque_max = v[ix["torque_max"]]
        k.saturate = bool(v[ix["saturate"]])
        k.slew_margin, k.slew_factor = v[ix["slew_margin"]], v[ix["slew_margin_factor"]]

    def compute(self):
        self.put_kernel_outputs(self.kernel.outputs(self.kernel_inputs()))
