"""FMU slave `MRPFeedbackController` (role `controller`): thin adapter over orbatt_core.mrp_feedback."""
from orbatt_core import attitude
from orbatt_core.mrp_feedback import mrp_feedback_control
from orbatt_fmi import PortSlave
from orbatt_fmi.kernels import ControlLawKernel


class MRPFeedbackController(PortSlave):
    FEEDTHROUGH = True
    KERNEL = ControlLawKernel
    # h_body is a role input; this law uses the model's J omega + A h_a instead (h_wheel).
    KERNEL_INPUTS = ("sigma", "omega", "h_wheel", "sigma_ref", "omega_ref", "ext_torque")
    KERNEL_OUTPUTS = ("wheel_torque", "sigma_err", "attitude_error", "slew_time")

    def setup(self):
        self.check_parameters()
        ix, v = self.index, self.v
        body = attitude.make_wheel_body(self.mat("inertia"), self.vec("wheel_inertia"), self.mat("wheel_axis"),
                                        need_axis_inverse=True)
        self.kernel.configure(mrp_feedback_control, body, v[ix["K"]], v[ix["P"]], v[ix["torque_max"]],
                              bool(v[ix["saturate"]]), v[ix["slew_margin"]], v[ix["slew_margin_factor"]])

    def compute(self):
        self.put_kernel_outputs(self.kernel.outputs(self.kernel_inputs()))
