"""FMU slave `LyapunovMRPController` (role `controller`): thin adapter over orbatt_core.lyapunov_mrp."""
from orbatt_core import attitude
from orbatt_core.lyapunov_mrp import lyapunov_control
from orbatt_fmi import PortSlave
from orbatt_fmi.kernels import ControlLawKernel


class LyapunovMRPController(PortSlave):
    FEEDTHROUGH = True
    KERNEL = ControlLawKernel
    KERNEL_INPUTS = ("sigma", "omega", "h_body", "sigma_ref", "omega_ref", "ext_torque")
    KERNEL_OUTPUTS = ("wheel_torque", "sigma_err", "attitude_error", "slew_time")

    def setup(self):
        self.check_parameters()
        ix, v = self.index, self.v
        body = attitude.make_wheel_body(self.mat("inertia"), self.vec("wheel_inertia"), self.mat("wheel_axis"),
                                        need_axis_inverse=True)
        self.kernel.configure(lyapunov_control, body, v[ix["k1"]], v[ix["k2"]], v[ix["torque_max"]],
                              bool(v[ix["saturate"]]), v[ix["slew_margin"]], v[ix["slew_margin_factor"]])

    def compute(self):
        self.put_kernel_outputs(self.kernel.outputs(self.kernel_inputs()))
