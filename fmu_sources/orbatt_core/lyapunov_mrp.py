"""Lyapunov MRP attitude controller and bang-bang slew estimate.

Paper eqs. (35)–(46) (controller, Hall, Tsiotras & Shen) and (29)–(34)
(slew-time estimate); SPEC §2.4.

With δσ = σ_B/R and δω = ω − [BR]ω_R, the wheel motor torques

    g_a = A⁻¹ ( h_B × ω + g_e + k1 δσ + k2 δω )

give J δω̇ = −k1 δσ − k2 δω for a rest-to-rest slew (ω_R = 0) and, with
V = ½ δωᵀ J δω + 2 k1 ln(1 + δσᵀδσ), V̇ = −k2 |δω|² ≤ 0.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

from .errors import NonFiniteError, SingularMatrixError
from .mrp import mrp_to_dcm, principal_angle, relative_mrp
from .vec import Mat3, Vec3, VecLike, all_finite, dot, matvec

if TYPE_CHECKING:                      # annotations only
    from .attitude import WheelBody


class ControlOutput(NamedTuple):
    """Result of one evaluation of the controller.

    Attributes
    ----------
    wheel_torque : [N m] g_a, one per wheel (clipped when saturating)
    sigma_err : [-] σ_B/R, short set
    attitude_error : [rad] principal angle Φ of σ_B/R
    slew_time : [s] bang-bang estimate for Φ
    """
    wheel_torque: Vec3
    sigma_err: Vec3
    attitude_error: float
    slew_time: float


def slew_time_estimate(angle: float, i_max: float, torque_max: float, margin: float = 0.0,
                       factor: float = 1.0) -> float:
    """[s] bang-bang rest-to-rest slew time t = 2 √(I_max Φ / g_max), paper eq. (34), with a margin.

    The margin is a departure from the paper: the estimate is
    ``factor · 2 √(I_max Φ / g_max) + margin``. Its defaults (factor 1, margin 0 s)
    give eq. (34) exactly, to the bit (x · 1.0 + 0.0 = x for x ≥ 0).

    Parameters
    ----------
    angle : float
        [rad] slew angle Φ.
    i_max : float
        [kg m^2] largest principal moment of inertia.
    torque_max : float
        [N m] available torque g_max (> 0).
    margin : float
        [s] seconds added to the estimate (≥ 0; 0 = the paper's).
    factor : float
        [-] factor on the estimate (≥ 1; 1 = the paper's).
    """
    return factor * (2.0 * math.sqrt(i_max * abs(angle) / torque_max)) + margin


def rate_error(sigma_err: VecLike, omega: VecLike, omega_ref: VecLike) -> Vec3:
    """[rad/s] δω = ω − [BR] ω_R/N (ω_R given in R)."""
    if omega_ref[0] == 0.0 and omega_ref[1] == 0.0 and omega_ref[2] == 0.0:
        if type(omega) is tuple:
            return omega
        return (omega[0], omega[1], omega[2])
    wr = matvec(mrp_to_dcm(sigma_err), omega_ref)
    return (omega[0] - wr[0], omega[1] - wr[1], omega[2] - wr[2])


def lyapunov_control(body: WheelBody, k1: float, k2: float, sigma: VecLike, omega: VecLike, h_b: VecLike,
                     sigma_ref: VecLike, omega_ref: VecLike = (0.0, 0.0, 0.0),
                     ext_torque: VecLike = (0.0, 0.0, 0.0), torque_max: float = 0.0,
                     saturate: bool = False, slew_margin: float = 0.0, slew_factor: float = 1.0) -> ControlOutput:
    """Wheel torques of the Lyapunov MRP controller, paper eq. (42).

    Parameters
    ----------
    body : WheelBody
        The controller's model of the spacecraft (needs A⁻¹ and I_max).
    k1 : float
        [N m] attitude gain.
    k2 : float
        [N m s] rate gain.
    sigma, omega, h_b : sequence of 3 float
        σ_B/N, ω_B/N in B [rad/s], h_B in B [N m s].
    sigma_ref, omega_ref : sequence of 3 float
        σ_R/N and ω_R/N in R [rad/s].
    ext_torque : sequence of 3 float
        [N m] estimate of g_e in B.
    torque_max : float
        [N m] per-wheel torque limit; used by the slew estimate and, when
        ``saturate``, to clip each g_a.
    saturate : bool
        Clip each wheel torque to ±torque_max.
    slew_margin, slew_factor : float
        [s], [-] the margin on the slew estimate (:func:`slew_time_estimate`; 0, 1: the paper's).

    Returns
    -------
    ControlOutput
    """
    if body.Ainv is None or not (omega_ref[0] == 0.0 and omega_ref[1] == 0.0 and omega_ref[2] == 0.0):
        return lyapunov_control_parts(body, k1, k2, sigma, omega, h_b, sigma_ref, omega_ref, ext_torque,
                                      torque_max, saturate, slew_margin, slew_factor)
    # ω_R = 0 (every paper scenario): lyapunov_control_parts written out in one function (it runs
    # at every attitude step; a call costs more than its arithmetic), each sum and product that of
    # relative_mrp, to_short, finish_control, principal_angle and slew_time_estimate in their
    # order, so the result is bit-identical (tests/core/test_lyapunov_mrp.py)
    s0, s1, s2 = sigma
    r0, r1, r2 = sigma_ref
    q = s0 * s0 + s1 * s1 + s2 * s2
    rr = r0 * r0 + r1 * r1 + r2 * r2
    den = 1.0 + rr * q + 2.0 * (r0 * s0 + r1 * s1 + r2 * s2)
    if abs(den) < 1e-8:                # near 360°: relative_mrp's shadow-set branch
        d0, d1, d2 = relative_mrp(sigma, sigma_ref)
    else:
        a, b = 1.0 - rr, 1.0 - q
        d0 = (a * s0 - b * r0 + 2.0 * (s1 * r2 - s2 * r1)) / den
        d1 = (a * s1 - b * r1 + 2.0 * (s2 * r0 - s0 * r2)) / den
        d2 = (a * s2 - b * r2 + 2.0 * (s0 * r1 - s1 * r0)) / den
        n = d0 * d0 + d1 * d1 + d2 * d2
        if n > 1.0:                    # to_short
            d0, d1, d2 = -d0 / n, -d1 / n, -d2 / n
    # δω = ω (ω_R = 0); h_B × ω + g_e + k1 δσ + k2 δω, then A⁻¹
    b0, b1, b2 = h_b
    w0, w1, w2 = omega
    x0 = b1 * w2 - b2 * w1 + ext_torque[0] + k1 * d0 + k2 * w0
    x1 = b2 * w0 - b0 * w2 + ext_torque[1] + k1 * d1 + k2 * w1
    x2 = b0 * w1 - b1 * w0 + ext_torque[2] + k1 * d2 + k2 * w2
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = body.Ainv
    g0 = m00 * x0 + m01 * x1 + m02 * x2
    g1 = m10 * x0 + m11 * x1 + m12 * x2
    g2 = m20 * x0 + m21 * x1 + m22 * x2
    if not math.isfinite(g0 + g1 + g2):       # finish_control's check and message
        return finish_control(body, (g0, g1, g2), (d0, d1, d2), torque_max, saturate, _LYAPUNOV_INPUTS,
                              slew_margin, slew_factor)
    if saturate and torque_max > 0.0:
        m = torque_max
        g0 = m if g0 > m else -m if g0 < -m else g0
        g1 = m if g1 > m else -m if g1 < -m else g1
        g2 = m if g2 > m else -m if g2 < -m else g2
    phi = 4.0 * math.atan(math.sqrt(d0 * d0 + d1 * d1 + d2 * d2))
    t_slew = (slew_factor * (2.0 * math.sqrt(body.i_max * abs(phi) / torque_max)) + slew_margin
              if torque_max > 0.0 else 0.0)
    return ControlOutput((g0, g1, g2), (d0, d1, d2), phi, t_slew)


_LYAPUNOV_INPUTS = "sigma, omega, h_body, sigma_ref, omega_ref or ext_torque"


def lyapunov_control_parts(body: WheelBody, k1: float, k2: float, sigma: VecLike, omega: VecLike, h_b: VecLike,
                           sigma_ref: VecLike, omega_ref: VecLike = (0.0, 0.0, 0.0),
                           ext_torque: VecLike = (0.0, 0.0, 0.0), torque_max: float = 0.0,
                           saturate: bool = False, slew_margin: float = 0.0,
                           slew_factor: float = 1.0) -> ControlOutput:
    """:func:`lyapunov_control` composed of its parts (any ω_R, and the reference of its written-out form)."""
    ds = relative_mrp(sigma, sigma_ref)
    dw = rate_error(ds, omega, omega_ref)
    # h_B × ω + g_e + k1 δσ + k2 δω, then A⁻¹ (cross and matvec unrolled: hot path)
    b0, b1, b2 = h_b
    w0, w1, w2 = omega
    r0 = b1 * w2 - b2 * w1 + ext_torque[0] + k1 * ds[0] + k2 * dw[0]
    r1 = b2 * w0 - b0 * w2 + ext_torque[1] + k1 * ds[1] + k2 * dw[1]
    r2 = b0 * w1 - b1 * w0 + ext_torque[2] + k1 * ds[2] + k2 * dw[2]
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = axis_inverse(body)
    g = (m00 * r0 + m01 * r1 + m02 * r2, m10 * r0 + m11 * r1 + m12 * r2, m20 * r0 + m21 * r1 + m22 * r2)
    return finish_control(body, g, ds, torque_max, saturate, _LYAPUNOV_INPUTS, slew_margin, slew_factor)


def axis_inverse(body: WheelBody) -> Mat3:
    """A⁻¹ of the controller's model (made with ``need_axis_inverse``).

    Raises
    ------
    SingularMatrixError
        When ``body`` was made without A⁻¹.
    """
    if body.Ainv is None:
        raise SingularMatrixError("the controller's wheel model has no A⁻¹ "
                                  "(make_wheel_body(..., need_axis_inverse=True))")
    return body.Ainv


def finish_control(body: WheelBody, g: Vec3, ds: Vec3, torque_max: float, saturate: bool,
                   inputs: str, slew_margin: float = 0.0, slew_factor: float = 1.0) -> ControlOutput:
    """Common end of the attitude control laws: NaN check, saturation, slew estimate.

    Parameters
    ----------
    body : WheelBody
        The controller's model (its I_max sets the slew estimate).
    g : tuple of 3 float
        [N m] unsaturated wheel motor torques.
    ds : tuple of 3 float
        σ_B/R.
    torque_max : float
        [N m] per-wheel limit (0: no limit, no slew estimate).
    saturate : bool
        Clip each wheel torque to ±torque_max.
    inputs : str
        The law's inputs, named in the error message.
    slew_margin, slew_factor : float
        [s], [-] the margin on the slew estimate (:func:`slew_time_estimate`).
    """
    g0, g1, g2 = g
    if not math.isfinite(g0 + g1 + g2) and not all_finite(g):
        # checked before clipping: min/max would silently turn NaN into ±torque_max
        raise NonFiniteError(f"wheel torque is not finite: a controller input ({inputs}) is NaN or infinite")
    if saturate and torque_max > 0.0:
        m = torque_max
        g = (m if g0 > m else -m if g0 < -m else g0,
             m if g1 > m else -m if g1 < -m else g1,
             m if g2 > m else -m if g2 < -m else g2)
    else:
        g = (g0, g1, g2)
    phi = principal_angle(ds)
    t_slew = (slew_time_estimate(phi, body.i_max, torque_max, slew_margin, slew_factor)
              if torque_max > 0.0 else 0.0)
    return ControlOutput(g, ds, phi, t_slew)


def lyapunov_value(body: WheelBody, k1: float, sigma_err: VecLike, rate_err: VecLike) -> float:
    """V = ½ δωᵀ J δω + 2 k1 ln(1 + δσᵀδσ), paper eq. (35) with K = J."""
    return 0.5 * dot(rate_err, matvec(body.J, rate_err)) + 2.0 * k1 * math.log1p(dot(sigma_err, sigma_err))
