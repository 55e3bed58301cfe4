"""MRP feedback (PD) attitude control law with gyroscopic compensation.

An alternative to :mod:`orbatt_core.lyapunov_mrp` for the ``controller`` role
(SPEC §2.4): H. Schaub and J. L. Junkins, *Analytical Mechanics of Space Systems*, ch. 8
(the MRP feedback control law and its form for reaction wheels).

Derivation and sign convention
------------------------------
The dynamics of :mod:`orbatt_core.attitude` are, with h_B = Jω + A h_a,

    J ω̇ = h_B × ω + g_e − A g_a = −ω × h_B + g_e + L,   L = −A g_a,

so L [N m, in B] is the torque the wheels exert on the body: a wheel motor
torque g_a spins the wheel up and the body, by reaction, the other way.
With δσ = σ_B/R, ω_r = [BR]ω_R/N (in B) and δω = ω − ω_r, require

    L = −K δσ − P δω + J(ω̇_r − ω × ω_r) + ω × (Jω + A h_a) − g_e,

and command the wheel torques

    g_a = −A⁻¹ L.

This gives the closed loop  J (ᴮd/dt δω) = −K δσ − P δω  and, with
V = ½ δωᵀ J δω + 2K ln(1 + δσᵀδσ),  V̇ = −P |δω|² ≤ 0 (global asymptotic
stability of δσ = 0 for K, P > 0). Clipping g_a to ±torque_max
(``saturate``) voids that guarantee; the tests check convergence with it.

The role's inputs carry no reference acceleration: ω_R/N is taken as
constant (ω̇_r = 0 in N), which is exact for rest-to-rest slews and
constant-rate references. The gyroscopic term uses the controller's own
model Jω + A h_a from the measured ω and h_a (as in S&J), not the
measured h_B; with a perfect model the two agree.

For regulation (ω_R = 0) this law coincides with the Lennox/Hall Lyapunov law
of :mod:`orbatt_core.lyapunov_mrp` with k1 = K, k2 = P when h_B = Jω + A h_a;
it differs by the tracking feed-forward J(−ω × ω_r) and by compensating the
gyroscopic torque from the model rather than from the measured h_B.

Linearised about δσ = 0 (σ̇ ≈ ω/4), each axis obeys
σ̈ + (P/J) σ̇ + K/(4J) σ = 0: ω_n = √(K/(4J)), ζ = P/√(K J).
The FMU's default gains K = 1 N m, P = 1.5 N m s give, on the SPEC §4 inertia
(principal J ≈ 1.48 … 2.03 kg m²), ω_n ≈ 0.35 … 0.41 rad/s and ζ ≈ 1.05 … 1.23
(just over-damped), with a fastest rate pole P/J ≈ 1 rad/s that a 0.5 s
communication step samples comfortably.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

from .lyapunov_mrp import ControlOutput, axis_inverse, finish_control, rate_error
from .mrp import relative_mrp
from .vec import Vec3, VecLike, cross, matvec

if TYPE_CHECKING:                      # annotations only
    from .attitude import WheelBody


def mrp_feedback_control(body: WheelBody, K: float, P: float, sigma: VecLike, omega: VecLike,
                         h_wheel: VecLike, sigma_ref: VecLike, omega_ref: VecLike = (0.0, 0.0, 0.0),
                         ext_torque: VecLike = (0.0, 0.0, 0.0), torque_max: float = 0.0,
                         saturate: bool = False, slew_margin: float = 0.0,
                         slew_factor: float = 1.0) -> ControlOutput:
    """Wheel torques of the MRP feedback law with gyroscopic compensation.

    Parameters
    ----------
    body : WheelBody
        The controller's model of the spacecraft, from
        :func:`orbatt_core.attitude.make_wheel_body` with ``need_axis_inverse``.
    K : float
        [N m] attitude (proportional) gain.
    P : float
        [N m s] rate (derivative) gain.
    sigma : sequence of 3 float
        [-] measured σ_B/N.
    omega : sequence of 3 float
        [rad/s] measured ω_B/N in B.
    h_wheel : sequence of 3 float
        [N m s] wheel axial momenta h_a.
    sigma_ref : sequence of 3 float
        [-] σ_R/N.
    omega_ref : sequence of 3 float
        [rad/s] ω_R/N in R, assumed constant.
    ext_torque : sequence of 3 float
        [N m] estimate of the external torque g_e in B (compensated).
    torque_max : float
        [N m] per-wheel limit: used by the slew estimate and, when
        ``saturate``, to clip each g_a.
    saturate : bool
        Clip each wheel torque to ±torque_max.
    slew_margin, slew_factor : float
        [s], [-] the margin on the slew estimate
        (:func:`orbatt_core.lyapunov_mrp.slew_time_estimate`; 0, 1: the paper's).

    Returns
    -------
    ControlOutput
        g_a [N m], σ_B/R, its principal angle [rad] and the bang-bang slew
        estimate [s] (paper eq. 34, with the margin), as for the Lyapunov controller.

    Raises
    ------
    NonFiniteError
        An input is NaN or infinite (so g_a would be).
    """
    ds = relative_mrp(sigma, sigma_ref)
    dw = rate_error(ds, omega, omega_ref)
    w = omega
    # ω × (Jω + A h_a): gyroscopic torque from the controller's model
    Jw = matvec(body.J, w)
    Ah = matvec(body.axis, h_wheel)
    gyro = cross(w, (Jw[0] + Ah[0], Jw[1] + Ah[1], Jw[2] + Ah[2]))
    # J(ω̇_r − ω × ω_r) with ω̇_r = 0, ω_r = ω − δω = [BR]ω_R
    wr = (w[0] - dw[0], w[1] - dw[1], w[2] - dw[2])
    ff: Vec3
    if wr[0] == 0.0 and wr[1] == 0.0 and wr[2] == 0.0:
        ff = (0.0, 0.0, 0.0)
    else:
        ff = matvec(body.J, cross(wr, w))      # −J(ω × ω_r) = J(ω_r × ω)
    # −L = K δσ + P δω − ff − gyro + g_e, and g_a = A⁻¹(−L)
    minus_L = (K * ds[0] + P * dw[0] - ff[0] - gyro[0] + ext_torque[0],
               K * ds[1] + P * dw[1] - ff[1] - gyro[1] + ext_torque[1],
               K * ds[2] + P * dw[2] - ff[2] - gyro[2] + ext_torque[2])
    return finish_control(body, matvec(axis_inverse(body), minus_L), ds, torque_max, saturate,
                          "sigma, omega, h_wheel, sigma_ref, omega_ref or ext_torque", slew_margin, slew_factor)
