"""FMU slave `OrbitNavigation` (role `orbit_navigation`): thin adapter over orbatt_core.navigation.

It knows its time as the ThrustGate does: the start time from fmi2SetupExperiment, then
t + h after each fmi2DoStep(t, h). Outputs are computed when read after inputs changed
(FEEDTHROUGH): the inputs plus the errors held at that time.
"""
from orbatt_core.navigation import orbit_navigation
from orbatt_fmi import Clock, ClockedSlave


class OrbitNavigationKernel(Clock):
    """The time and the error model (the slave's :attr:`~orbatt_fmi.PortSlave.KERNEL`)."""
    __slots__ = ("logic",)

    def outputs(self, x):
        """The estimated chaser r, v and target r, v from the true ones, x: the errors held at ``t``."""
        rc, vc, rt, vt = x
        (erc, evc), (ert, evt) = self.logic.estimate(self.t, (rc, vc), (rt, vt))
        return erc, evc, ert, evt


class OrbitNavigation(ClockedSlave):
    FEEDTHROUGH = True
    KERNEL = OrbitNavigationKernel
    KERNEL_INPUTS = ("chaser_r", "chaser_v", "target_r", "target_v")
    KERNEL_OUTPUTS = ("chaser_r_est", "chaser_v_est", "target_r_est", "target_v_est")

    def setup(self):
        self.check_parameters()
        self.kernel.logic = orbit_navigation({p.name: x for p, x in zip(self.PORTS, self.v)})

    def compute(self):
        self.put_kernel_outputs(self.kernel.outputs(self.kernel_inputs()))
