"""The direct-core back end: the same physics and coupling called from orbatt_core (no FMI).

The speed and correctness reference of the FMI back end: with the same step
sizes and the same algorithm it gives the same numbers (tests/system checks
that). Each subsystem implements :mod:`master.engine.protocol`.
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Any, Callable, Optional

from orbatt_core import attitude as att_core
from orbatt_core.controller import ControlOutput, lyapunov_control
from orbatt_core.formation import OFFSET_NAMES
from orbatt_core.gate import ThrustGateLogic
from orbatt_core.guidance import Gains, naasz_hall
from orbatt_core.kepler import propagate_with_accel, semi_major_axis
from orbatt_core.mrp import to_short
from orbatt_core.vec import Vec3, VecLike

from ..config.parameters import initial_orbits, role_parameters
from .protocol import RV, AttitudeLoop, Gate, GateOutput, Orbits

if TYPE_CHECKING:
    from ..config.scenario import Scenario

ZERO3: Vec3 = (0.0, 0.0, 0.0)


class CoreOrbits:
    """Two Kepler orbits and the Naasz–Hall guidance (implements ``Orbits``)."""

    def __init__(self, sc: Scenario) -> None:
        self.mu = sc.target.mu_m3_s2
        self.target_rv: RV
        self.chaser_rv: RV
        self.target_rv, self.chaser_rv = initial_orbits(sc)
        for rv in (self.target_rv, self.chaser_rv):
            semi_major_axis(rv[0], rv[1], self.mu)   # refuses a non-elliptic start
        g = sc.guidance
        p = role_parameters(sc, "guidance")
        self.gains = None if g.auto_gains else Gains(g.k_a, g.k_e, g.k_i, g.k_raan, g.k_argp, g.k_n)
        self.offsets = tuple(p[k] for k in OFFSET_NAMES)
        self.t_thrust, self.k_n, self.accel_max = g.t_thrust_s, g.k_n, g.accel_max_m_s2

    def step(self, t: float, h: float, accel: VecLike) -> None:
        (rc, vc), (rt, vt) = self.chaser_rv, self.target_rv
        self.chaser_rv = propagate_with_accel(rc, vc, accel, h, self.mu)
        self.target_rv = propagate_with_accel(rt, vt, ZERO3, h, self.mu)

    def guidance(self) -> Vec3:
        out = naasz_hall(*self.chaser_rv, *self.target_rv, self.mu, self.gains, t_thrust=self.t_thrust,
                         k_n=self.k_n, offsets=self.offsets, accel_max=self.accel_max)
        a = out.accel_n
        return (float(a[0]), float(a[1]), float(a[2]))


class CoreAttitudeLoop:
    """Wheel rigid body and Lyapunov MRP controller (implements ``AttitudeLoop``)."""

    def __init__(self, sc: Scenario) -> None:
        a, c = sc.attitude, sc.controller
        self.body = att_core.make_wheel_body(a.inertia_kg_m2, a.wheel_inertia_kg_m2, a.wheel_axis)
        self.cbody = att_core.make_wheel_body(a.inertia_kg_m2, a.wheel_inertia_kg_m2, a.wheel_axis,
                                              need_axis_inverse=True)
        self.sigma = to_short(a.sigma0)
        self.h_b, self.h_a = att_core.initial_momenta(self.body, a.omega0_rad_s, a.wheel_speed0_rad_s)
        self.omega = att_core.body_rate(self.body, self.h_b, self.h_a)
        self.sigma_ref = ZERO3
        self.wheel_torque = ZERO3
        self.k1, self.k2, self.torque_max, self.saturate = c.k1_N_m, c.k2_N_m_s, c.torque_max_N_m, c.saturate
        self.max_substep = a.max_substep_s

    @property
    def h_wheel(self) -> Vec3:
        return self.h_a

    def _control(self) -> ControlOutput:
        return lyapunov_control(self.cbody, self.k1, self.k2, self.sigma, self.omega, self.h_b,
                                self.sigma_ref, ZERO3, ZERO3, self.torque_max, self.saturate)

    def set_reference(self, sigma_ref: VecLike) -> None:
        self.sigma_ref = (sigma_ref[0], sigma_ref[1], sigma_ref[2])

    def slew_time(self) -> float:
        return self._control().slew_time

    def attitude_error(self) -> float:
        return self._control().attitude_error

    def step(self, t: float, h: float) -> None:
        g = self._control().wheel_torque
        self.sigma, self.h_b, self.h_a = att_core.integrate(self.body, self.sigma, self.h_b, self.h_a, g,
                                                            ZERO3, h, self.max_substep)
        self.omega = att_core.body_rate(self.body, self.h_b, self.h_a)
        self.wheel_torque = g


class CoreGate:
    """The thrust gate logic (implements ``Gate``)."""

    def __init__(self, sc: Scenario) -> None:
        p = role_parameters(sc, "gate")
        self.logic = ThrustGateLogic((p["thruster_axis[1]"], p["thruster_axis[2]"], p["thruster_axis[3]"]),
                                     p["pointing_limit"], p["sample_period"], p["deadband"])
        self._u_cmd = ZERO3

    def command(self, accel_cmd: VecLike) -> None:
        self._u_cmd = (accel_cmd[0], accel_cmd[1], accel_cmd[2])

    def evaluate(self, t: float, sigma: VecLike) -> GateOutput:
        return GateOutput(*self.logic.outputs(t, self._u_cmd, sigma))

    def step(self, t: float, h: float) -> None:
        pass


class CoreSystem:
    """The scenario's subsystems on the physics core (implements ``System``)."""
    backend: str = "core"

    def __init__(self, sc: Scenario, fmu_overrides: Optional[dict[str, str]] = None,
                 report: Optional[Callable[[str], None]] = None) -> None:
        """``fmu_overrides`` and ``report`` are those of the FMI back end, unused here (no FMUs)."""
        self.sc = sc
        self.fmu_info: dict[str, dict[str, Any]] = {}
        self.skipped_parameters: dict[str, list[str]] = {}
        names = sc.instances
        self.orbits: Optional[Orbits] = CoreOrbits(sc) if "chaser" in names else None
        self.attitude: Optional[AttitudeLoop] = CoreAttitudeLoop(sc) if "attitude" in names else None
        self.gate: Optional[Gate] = CoreGate(sc) if "gate" in names else None

    def close(self) -> None:
        pass
