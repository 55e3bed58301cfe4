"""What a master algorithm may ask of a system: the typed interface both back ends implement.

A system is made of up to three subsystems, each ``None`` when the scenario's
mode leaves it out:

* :class:`Orbits` — target and chaser orbits and the guidance between them;
* :class:`AttitudeLoop` — attitude dynamics and the attitude controller, stepped together;
* :class:`Gate` — the attitude check → thrust logic as a unit (fixed-step algorithm).

The algorithms connect them (the gate's σ_ref to the attitude loop, the
thrust to the orbits); they never look inside. All values are SI, frames as
in SPEC §1: positions and velocities in N, MRPs σ_B/N, rates in B.
"""
from __future__ import annotations

from typing import Any, NamedTuple, Optional, Protocol, runtime_checkable

from orbatt_core.vec import Vec3

#: (r [m], v [m/s]) of one spacecraft in N.
RV = tuple[Vec3, Vec3]


class GateOutput(NamedTuple):
    """The gate's outputs at one communication point."""
    sigma_ref: Vec3        #: desired attitude σ_R/N for the controller
    accel: Vec3            #: [m/s², N] thrust acceleration for the chaser (0 when not firing)
    pointing_error: float  #: [rad] angle between the actual thruster axis and the held command
    firing: bool           #: whether the thrust passes


@runtime_checkable
class Orbits(Protocol):
    """Target and chaser orbits and the guidance law."""
    target_rv: RV  #: target (r, v) in N at the orbits' current time
    chaser_rv: RV  #: chaser (r, v) in N at the orbits' current time
    mu: float      #: [m³/s²] gravitational parameter

    def step(self, t: float, h: float, accel: Vec3) -> None:
        """Advance both orbits from t to t + h [s], the chaser with thrust acceleration ``accel`` [m/s², N]."""

    def guidance(self) -> Vec3:
        """[m/s², N] the guidance command for the current orbits (from the navigation's estimate
        of them when the scenario has orbit navigation)."""

    def estimate(self) -> Optional[tuple[RV, RV]]:
        """(chaser (r, v), target (r, v)) as the guidance sees them now; None without orbit navigation."""


@runtime_checkable
class AttitudeLoop(Protocol):
    """Attitude dynamics and controller, stepped together (controller output held over a step)."""
    # read-only state (an implementation may hold attributes or compute properties)
    @property
    def sigma(self) -> Vec3:
        """MRP σ_B/N."""

    @property
    def omega(self) -> Vec3:
        """[rad/s] body rate ω_B/N in B."""

    @property
    def h_wheel(self) -> Vec3:
        """[N·m·s] wheel axial momenta."""

    @property
    def wheel_torque(self) -> Vec3:
        """[N·m] wheel torques over the last step."""

    def wheels(self) -> tuple[Vec3, Vec3]:
        """([rad/s] wheel speeds relative to the body, [N·m] torques applied over the last step)
        — the applied torque is the commanded one cut at the wheel speed limit."""

    def estimate(self) -> Optional[tuple[Vec3, Vec3]]:
        """(σ, ω [rad/s]) as the controller sees them now; None without attitude navigation."""

    def set_reference(self, sigma_ref: Vec3) -> None:
        """Give the controller its desired attitude σ_R/N."""

    def slew_time(self) -> float:
        """[s] the controller's bang-bang slew estimate to the current reference."""

    def attitude_error(self) -> float:
        """[rad] principal angle of σ_B/R."""

    def step(self, t: float, h: float) -> None:
        """Advance dynamics and controller from t to t + h [s]."""

    def steps(self, t0: float, h: float, k: int, k_end: int, n: int, t1: float) -> None:
        """:meth:`step` for steps k … k_end − 1 of a segment of n steps from t0 to t1 [s]: step j
        from t0 + j·h, of h, and the last (j = n − 1) of t1 − (t0 + j·h), the times computed so."""


@runtime_checkable
class Gate(Protocol):
    """Thrust gate: samples the guidance command, gives σ_ref, passes thrust when pointed."""

    def command(self, accel_cmd: Vec3) -> None:
        """Pass a new guidance command [m/s², N] (the gate samples and holds it)."""

    def evaluate(self, t: float, sigma: Vec3) -> GateOutput:
        """The outputs at t for the current attitude σ_B/N."""

    def step(self, t: float, h: float) -> None:
        """Advance the gate's state from t to t + h [s]."""


class System(Protocol):
    """The subsystems of one scenario, and what the manifest records about them."""
    backend: str
    orbits: Optional[Orbits]
    attitude: Optional[AttitudeLoop]
    gate: Optional[Gate]
    fmu_info: dict[str, dict[str, Any]]      #: instance → {path, sha256, guid, model, generation_tool}
    skipped_parameters: dict[str, list[str]]  #: instance → parameter names the FMU does not have
    warnings: list[str]                       #: scenario defaults no FMU takes (console and manifest)
    notes: list[str]                          #: scenario values set on an FMU's equivalent parameter

    def close(self) -> None:
        """Free every instance (also after an error)."""
