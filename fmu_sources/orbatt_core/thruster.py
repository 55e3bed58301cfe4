"""Thruster errors: a fixed axis misalignment, a magnitude scale error
and a minimum impulse bit.

The flight code points the *nominal* thruster axis T (body frame B) along the command
and checks the pointing error against T; the force acts along the *actual* axis, a
fixed rotation of T, with a magnitude off by a scale factor. A commanded firing whose
impulse is below the thruster's minimum impulse bit is not fired.

Equations (SI units, frames of SPEC §1; C = [BN] from σ_B/N at firing time, SPEC §1's
MRP direction cosine matrix, :func:`orbatt_core.mrp.mrp_to_dcm`)
------------------------------------------------------------------------------------
(TE1) actual axis in B, misalignment angle α [rad] and azimuth φ [rad] about the nominal
      unit axis t̂ = T/|T|:
          t_a = cos α · t̂ + sin α · (cos φ · e₁ + sin φ · e₂),
      e₁ = unit(b − (b·t̂) t̂) with b the body axis least aligned with t̂ (smallest |t̂_i|,
      the first on ties), e₂ = t̂ × e₁. For T = x̂_B: e₁ = ŷ_B, e₂ = ẑ_B, so φ = 0° tilts the
      thrust toward +y_B and φ = 90° toward +z_B. ∠(t_a, t̂) = α exactly (|t_a| = 1).
(TE2) actual thrust acceleration [m/s², N] for a commanded magnitude |u| [m/s²]:
          a = (1 + s) |u| Cᵀ t_a,
      s the scale error [-]; |a| = (1 + s)|u|; ∠(a, |u| Cᵀ t̂) = α.
(TE3) minimum impulse bit: a firing of duration t_t [s] at |u| commands the impulse
      m |u| t_t [N·s] (m the spacecraft mass [kg]); it is fired only if
          m |u| t_t ≥ I_min,
      otherwise it is not fired at all (the thruster stays off for t_t). This is the
      choice of Basilisk's firing logic ``thrFiringRemainder`` / ``thrFiringSchmitt``
      without their remainder or hysteresis: an on-time below the minimum is zeroed.
      Rounding up instead would add ΔV the guidance did not ask for, at every firing of
      the converged phase.
"""
import math
from dataclasses import dataclass

from .errors import CoreError
from .pointing import thruster_axis_inertial, unit
from .vec import Vec3, VecLike, cross, dot, norm


def misaligned_axis(thruster_axis: VecLike, angle: float, azimuth: float) -> Vec3:
    """(TE1) Unit actual thruster axis in B [-], ``angle`` [rad] from the nominal ``thruster_axis``
    (any non-zero length) at ``azimuth`` [rad] about it."""
    t = unit(thruster_axis, "thruster axis")
    i = min(range(3), key=lambda k: abs(t[k]))       # the body axis least aligned with t (first on ties)
    b = tuple(1.0 if k == i else 0.0 for k in range(3))
    bt = dot(b, t)
    e1 = unit((b[0] - bt * t[0], b[1] - bt * t[1], b[2] - bt * t[2]), "misalignment basis")
    e2 = cross(t, e1)
    ca, sa = math.cos(angle), math.sin(angle)
    cp, sp = math.cos(azimuth), math.sin(azimuth)
    return unit(tuple(ca * t[k] + sa * (cp * e1[k] + sp * e2[k]) for k in range(3)), "actual thruster axis")


def thrust_accel(sigma: VecLike, axis_body: VecLike, accel_norm: float, scale_error: float) -> Vec3:
    """(TE2) [m/s², N] thrust acceleration (1 + s)|u| Cᵀ t_a along the actual body axis
    ``axis_body`` (made unit) at attitude σ_B/N ``sigma`` [-], for the commanded magnitude
    ``accel_norm`` [m/s²] and scale error ``scale_error`` [-]."""
    a = thruster_axis_inertial(sigma, axis_body)
    f = (1.0 + scale_error) * accel_norm
    return (f * a[0], f * a[1], f * a[2])


def fires(accel_norm: float, duration: float, mass: float, min_impulse_bit: float) -> bool:
    """(TE3) Whether a firing of ``duration`` [s] at ``accel_norm`` [m/s²] on a spacecraft of
    ``mass`` [kg] reaches the minimum impulse bit ``min_impulse_bit`` [N·s] (0: always)."""
    return mass * accel_norm * duration >= min_impulse_bit


@dataclass(frozen=True)
class ThrusterErrors:
    """The thruster's fixed errors.

    Attributes
    ----------
    misalignment : [rad] angle α of the actual axis from the nominal one (TE1)
    azimuth : [rad] azimuth φ of the misalignment about the nominal axis (TE1)
    scale_error : [-] thrust-magnitude scale error s: |a| = (1 + s)|u| (TE2)
    min_impulse_bit : [N·s] minimum impulse bit I_min, 0 = none (TE3)
    """
    misalignment: float = 0.0
    azimuth: float = 0.0
    scale_error: float = 0.0
    min_impulse_bit: float = 0.0

    def __post_init__(self) -> None:
        vals = (self.misalignment, self.azimuth, self.scale_error, self.min_impulse_bit)
        if not all(math.isfinite(x) for x in vals):
            raise CoreError(f"thruster errors must be finite, got {vals!r}")
        if not 0.0 <= self.misalignment <= math.pi / 2:
            raise CoreError(f"thruster misalignment must be in [0, pi/2] rad, got {self.misalignment!r}")
        if not self.scale_error > -1.0:
            raise CoreError(f"thrust scale error must be > -1, got {self.scale_error!r}")
        if not self.min_impulse_bit >= 0.0:
            raise CoreError(f"minimum impulse bit must be >= 0 N.s, got {self.min_impulse_bit!r}")

    @property
    def active(self) -> bool:
        """Whether any error is set (all zero: the ideal thruster of the paper)."""
        return (self.misalignment, self.scale_error, self.min_impulse_bit) != (0.0, 0.0, 0.0)
