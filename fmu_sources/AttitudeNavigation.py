"""FMU slave `AttitudeNavigation` (role `attitude_navigation`): thin adapter over orbatt_core.navigation.

Its clock and evaluation are those of the OrbitNavigation slave (FEEDTHROUGH: the inputs
plus the errors held at the slave's time).
"""
from orbatt_core.navigation import attitude_navigation
from orbatt_fmi import Clock, ClockedSlave


class AttitudeNavigationKernel(Clock):
    """The time and the error model (the slave's :attr:`~orbatt_fmi.PortSlave.KERNEL`)."""
    __slots__ = ("logic",)

    def outputs(self, x):
        """(σ̂, ω̂) from x = (σ, ω): the errors held at the time ``t``, drawn once per update."""
        sigma, omega = x
        return self.logic.estimate(self.t, sigma, omega)


class AttitudeNavigation(ClockedSlave):
    FEEDTHROUGH = True
    KERNEL = AttitudeNavigationKernel
    KERNEL_INPUTS = ("sigma", "omega")
    KERNEL_OUTPUTS = ("sigma_est", "omega_est")

    def setup(self):
        self.check_parameters()
        self.kernel.logic = attitude_navigation({p.name: x for p, x in zip(self.PORTS, self.v)})

    def compute(self):
        self.put_kernel_outputs(self.kernel.outputs(self.kernel_inputs()))
