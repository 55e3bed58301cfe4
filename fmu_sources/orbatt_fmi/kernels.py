"""Kernels shared by several FMU slaves (a slave's :attr:`~orbatt_fmi.PortSlave.KERNEL`).

Plain classes with ``__slots__``: no pythonfmu, no physics of their own (that is
:mod:`orbatt_core`'s).
"""


class ControlLawKernel:
    """An attitude controller's kernel: a control law of :mod:`orbatt_core` (``lyapunov_control``,
    ``mrp_feedback_control``: the same signature) and what it needs, set by :meth:`configure`."""
    __slots__ = ("law", "body", "gain1", "gain2", "torque_max", "saturate", "slew_margin", "slew_factor")

    def configure(self, law, body, gain1, gain2, torque_max, saturate, slew_margin, slew_factor):
        """The law, the controller's model of the body (a WheelBody with its axis inverse), its two
        gains (k1, k2 or K, P), the torque limit [N·m] and saturation, and the slew margin [s] and
        factor."""
        self.law, self.body, self.gain1, self.gain2 = law, body, gain1, gain2
        self.torque_max, self.saturate = torque_max, saturate
        self.slew_margin, self.slew_factor = slew_margin, slew_factor

    def outputs(self, x):
        """(wheel_torque, sigma_err, attitude_error, slew_time) from x = (σ, ω, the momentum the law
        takes (h_body or h_wheel), σ_ref, ω_ref, ext_torque)."""
        sigma, omega, h, sigma_ref, omega_ref, ext_torque = x
        out = self.law(self.body, self.gain1, self.gain2, sigma, omega, h, sigma_ref, omega_ref, ext_torque,
                       self.torque_max, self.saturate, self.slew_margin, self.slew_factor)
        return out.wheel_torque, out.sigma_err, out.attitude_error, out.slew_time
