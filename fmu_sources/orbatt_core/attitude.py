"""Rigid spacecraft with momentum wheels: dynamics and integrator.

Hall, Tsiotras & Shen formulation (paper eqs. 19–27; SPEC §2.3):

    J = I − A I_s Aᵀ,  ω = J⁻¹(h_B − A h_a),
    ḣ_B = h_B × ω + g_e,  ḣ_a = g_a,
    σ̇ = ¼[(1−σ²)I₃ + 2[σ̃] + 2σσᵀ] ω,  ω_s = I_s⁻¹ h_a − Aᵀω.

I is the inertia of the whole spacecraft including wheels (kg·m², in B),
I_s the wheels' axial inertias (kg·m²), A (3×N, here 3×3) has wheel j's spin
axis in B as column j; h_B (N·m·s, in B) is the system angular momentum,
h_a (N·m·s) the wheels' axial momenta, g_a (N·m) the wheel motor torques and
g_e (N·m, in B) the external torque.

Standard library only (the FMUs import this module): the set-up's 3×3 inverse, eigenvalues
and condition numbers are :mod:`orbatt_core.linalg3`'s.
"""
import math
from typing import NamedTuple, Optional

from .errors import NonFiniteError, SingularMatrixError
from .linalg3 import cond3, inverse3, sym_cond3, sym_eigvals3
from .mrp import mrp_rate, mrp_to_dcm
from .vec import Mat3, MatLike, Vec3, VecLike, all_finite, as_matrix3, as_vec3, cross, dot, matTvec, matvec

#: Condition-number limit above which a matrix is treated as singular.
COND_MAX = 1e12


class WheelBody(NamedTuple):
    """Mass properties of a spacecraft with three wheels, with derived matrices.

    Build it with :func:`make_wheel_body`; all matrices are 3×3 row tuples.
    """
    inertia: Mat3         # I [kg m^2]
    wheel_inertia: Vec3   # I_s [kg m^2], 3 values
    axis: Mat3            # A
    J: Mat3               # I − A I_s Aᵀ
    Jinv: Mat3
    Ainv: Optional[Mat3]  # None unless made with need_axis_inverse
    i_max: float          # [kg m^2] largest principal inertia of I


def _inverse(m: Mat3, what: str) -> Mat3:
    """M⁻¹ of a finite 3×3 matrix whose 2-norm condition number is below :data:`COND_MAX`.

    κ₂(M) by :func:`~orbatt_core.linalg3.cond3` (σ_max(M)·σ_max(M⁻¹), as
    ``numpy.linalg.cond``), M⁻¹ by LU with partial pivoting
    (:func:`~orbatt_core.linalg3.inverse3`).

    Raises
    ------
    NonFiniteError
        When an entry is not finite.
    SingularMatrixError
        When κ₂(M) is not below :data:`COND_MAX` (the message gives it).
    """
    if not (all_finite(m[0]) and all_finite(m[1]) and all_finite(m[2])):
        raise NonFiniteError(f"{what} has non-finite entries")
    c = cond3(m)
    if not c < COND_MAX:
        raise SingularMatrixError(f"{what} is singular (condition number {c:.3g})")
    return inverse3(m)


def _is_symmetric(m: Mat3, rtol: float = 1e-12, atol: float = 1e-15) -> bool:
    """|m_ij − m_ji| ≤ atol + rtol·|m_ji| for every entry (``numpy.allclose(M, Mᵀ, rtol, atol)``)."""
    return all(abs(m[i][j] - m[j][i]) <= atol + rtol * abs(m[j][i]) for i in range(3) for j in range(3))


def make_wheel_body(inertia: MatLike, wheel_inertia: VecLike, axis: MatLike,
                    need_axis_inverse: bool = False) -> WheelBody:
    """Check mass properties and precompute J, J⁻¹ (and A⁻¹), paper eqs. (19)–(21).

    J = I − A I_s Aᵀ, entry (i, j) = I_ij − Σₖ A_ik I_s,k A_jk (summed k = 0, 1, 2). The
    positive-definiteness checks use the eigenvalues of I and of ½(J + Jᵀ) (cyclic Jacobi,
    :func:`~orbatt_core.linalg3.sym_eigvals3`); J's condition number is λ_max/λ_min of
    those eigenvalues, A's (a general matrix) σ_max(A)·σ_max(A⁻¹)
    (:func:`~orbatt_core.linalg3.cond3`); the inverses are LU with partial pivoting.
    Standard library only: this runs inside the attitude and controller FMUs.

    Parameters
    ----------
    inertia : 3×3 array_like
        [kg m^2] I, symmetric positive definite.
    wheel_inertia : sequence of 3 float
        [kg m^2] axial wheel inertias I_s, > 0.
    axis : 3×3 array_like
        Wheel spin axes in B as columns.
    need_axis_inverse : bool
        Raise :class:`SingularMatrixError` if A is singular (the controller
        inverts A; the dynamics does not need to).

    Returns
    -------
    WheelBody
        With ``Ainv`` None unless ``need_axis_inverse``; ``i_max`` [kg m^2] the largest
        eigenvalue of I.
    """
    I = _matrix3(inertia, "inertia")
    Is = _vector3(wheel_inertia, "wheel_inertia")
    A = _matrix3(axis, "wheel_axis")
    if not (all_finite(I[0] + I[1] + I[2]) and all_finite(Is) and all_finite(A[0] + A[1] + A[2])):
        raise NonFiniteError("inertia, wheel_inertia or wheel_axis has non-finite entries")
    if any(x <= 0.0 for x in Is):
        raise SingularMatrixError(f"wheel_inertia must be > 0 kg·m² on every wheel, got {list(Is)}")
    if not _is_symmetric(I):
        raise SingularMatrixError("inertia matrix is not symmetric")
    # (A I_s)_ik = A_ik I_s,k, then ((A I_s) Aᵀ)_ij summed over k in order (NumPy's A @ diag(Is) @ A.T)
    AIs = tuple((A[i][0] * Is[0], A[i][1] * Is[1], A[i][2] * Is[2]) for i in range(3))

    def j_row(i: int) -> Vec3:
        r, s = I[i], AIs[i]
        return (r[0] - (s[0] * A[0][0] + s[1] * A[0][1] + s[2] * A[0][2]),
                r[1] - (s[0] * A[1][0] + s[1] * A[1][1] + s[2] * A[1][2]),
                r[2] - (s[0] * A[2][0] + s[1] * A[2][1] + s[2] * A[2][2]))
    J = (j_row(0), j_row(1), j_row(2))
    eig_I = sym_eigvals3(I)
    eig_J = sym_eigvals3(J)                 # of ½(J + Jᵀ)
    if eig_I[0] <= 0.0:
        raise SingularMatrixError(
            f"inertia matrix is not positive definite (eigenvalues {list(eig_I)})")
    if eig_J[0] <= 0.0 or sym_cond3(eig_J) > COND_MAX:
        raise SingularMatrixError(
            f"J = I − A I_s Aᵀ is singular or not positive definite (eigenvalues {list(eig_J)})")
    Jinv = _inverse(J, "J = I − A I_s Aᵀ")
    Ainv = _inverse(A, "wheel_axis matrix A") if need_axis_inverse else None
    return WheelBody(I, Is, A, J, Jinv, Ainv, eig_I[2])


def _vector3(v: VecLike, what: str) -> Vec3:
    """A 3-vector as three floats (NumPy's ``reshape(3)``: a flat sequence of exactly 3)."""
    if len(v) != 3:
        raise ValueError(f"{what} must have 3 entries, got {len(v)}")
    return as_vec3(v)


def _matrix3(m: MatLike, what: str) -> Mat3:
    """A 3×3 matrix (three rows of three) as row tuples of floats."""
    if len(m) != 3 or any(len(row) != 3 for row in m):
        raise ValueError(f"{what} must be 3×3, got {[len(row) for row in m]} entries per row")
    return as_matrix3(m)


def body_rate(body: WheelBody, h_b: VecLike, h_a: VecLike) -> Vec3:
    """[rad/s] ω_B/N in B: J⁻¹(h_B − A h_a) (paper eq. 21).

    Unrolled (the same operations, in the same order, as ``matvec`` twice):
    it runs once per attitude step and per RK4 stage.
    """
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = body.axis
    (j00, j01, j02), (j10, j11, j12), (j20, j21, j22) = body.Jinv
    x0 = h_b[0] - (a00 * h_a[0] + a01 * h_a[1] + a02 * h_a[2])
    x1 = h_b[1] - (a10 * h_a[0] + a11 * h_a[1] + a12 * h_a[2])
    x2 = h_b[2] - (a20 * h_a[0] + a21 * h_a[1] + a22 * h_a[2])
    return (j00 * x0 + j01 * x1 + j02 * x2,
            j10 * x0 + j11 * x1 + j12 * x2,
            j20 * x0 + j21 * x1 + j22 * x2)


def wheel_speeds(body: WheelBody, h_a: VecLike, omega: VecLike) -> Vec3:
    """[rad/s] ω_s = I_s⁻¹ h_a − Aᵀω, wheel speeds relative to the body."""
    Atw = matTvec(body.axis, omega)
    Is = body.wheel_inertia
    return (h_a[0] / Is[0] - Atw[0], h_a[1] / Is[1] - Atw[1], h_a[2] / Is[2] - Atw[2])


def initial_momenta(body: WheelBody, omega: VecLike, wheel_speed: VecLike) -> tuple[Vec3, Vec3]:
    """h_B [N m s] and h_a [N m s] from body rate and wheel speeds.

    h_a = I_s(ω_s + Aᵀω), h_B = Jω + A h_a (= Iω + A I_s ω_s).
    """
    Atw = matTvec(body.axis, omega)
    Is = body.wheel_inertia
    h_a = (Is[0] * (wheel_speed[0] + Atw[0]), Is[1] * (wheel_speed[1] + Atw[1]), Is[2] * (wheel_speed[2] + Atw[2]))
    Jw = matvec(body.J, omega)
    Ah = matvec(body.axis, h_a)
    return (Jw[0] + Ah[0], Jw[1] + Ah[1], Jw[2] + Ah[2]), h_a


def derivatives(body: WheelBody, sigma: VecLike, h_b: VecLike, h_a: VecLike, g_a: VecLike,
                g_e: VecLike) -> tuple[Vec3, Vec3, Vec3]:
    """Time derivatives (σ̇, ḣ_B, ḣ_a) of the state (paper eqs. 20–23)."""
    w = body_rate(body, h_b, h_a)
    hw = cross(h_b, w)
    return (mrp_rate(sigma, w),
            (hw[0] + g_e[0], hw[1] + g_e[1], hw[2] + g_e[2]),
            (g_a[0], g_a[1], g_a[2]))


def rk4_step(body: WheelBody, sigma: VecLike, h_b: VecLike, h_a: VecLike, g_a: VecLike, g_e: VecLike,
             dt: float) -> tuple[Vec3, Vec3, Vec3]:
    """One classical Runge–Kutta step of length dt [s] with held torques.

    The four stages evaluate :func:`derivatives` written out in one function (it
    runs for every attitude step: a call per stage costs more than its
    arithmetic): ω = J⁻¹(h_B − A h_a) (eq. 21), σ̇ (eq. 23), ḣ_B = h_B × ω + g_e
    (eq. 20), every product and sum the one of :func:`body_rate`,
    :func:`~orbatt_core.mrp.mrp_rate` and :func:`~orbatt_core.vec.cross`, in
    the same order, so the step is bit-identical to the RK4 of
    :func:`derivatives` (tests/core/test_attitude.py). ḣ_a = g_a is constant
    over the step, so h_a advances exactly (h_a + ½dt·g_a at the midpoint,
    h_a + dt·g_a at the end). The shadow-set switch (|σ| ≤ 1) is applied after the step.
    """
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = body.axis
    (j00, j01, j02), (j10, j11, j12), (j20, j21, j22) = body.Jinv
    e0, e1, e2 = g_e
    s0, s1, s2 = sigma
    b0, b1, b2 = h_b
    c0, c1, c2 = h_a
    g0, g1, g2 = g_a
    d2 = 0.5 * dt
    m0, m1, m2 = c0 + d2 * g0, c1 + d2 * g1, c2 + d2 * g2
    f0, f1, f2 = c0 + dt * g0, c1 + dt * g1, c2 + dt * g2
    # stage 1 at (σ, h_B, h_a)
    x0 = b0 - (a00 * c0 + a01 * c1 + a02 * c2)
    x1 = b1 - (a10 * c0 + a11 * c1 + a12 * c2)
    x2 = b2 - (a20 * c0 + a21 * c1 + a22 * c2)
    w0 = j00 * x0 + j01 * x1 + j02 * x2
    w1 = j10 * x0 + j11 * x1 + j12 * x2
    w2 = j20 * x0 + j21 * x1 + j22 * x2
    c = 1.0 - (s0 * s0 + s1 * s1 + s2 * s2)
    sw = s0 * w0 + s1 * w1 + s2 * w2
    p10 = 0.25 * (c * w0 + 2.0 * (s1 * w2 - s2 * w1) + 2.0 * s0 * sw)
    p11 = 0.25 * (c * w1 + 2.0 * (s2 * w0 - s0 * w2) + 2.0 * s1 * sw)
    p12 = 0.25 * (c * w2 + 2.0 * (s0 * w1 - s1 * w0) + 2.0 * s2 * sw)
    p13 = (b1 * w2 - b2 * w1) + e0
    p14 = (b2 * w0 - b0 * w2) + e1
    p15 = (b0 * w1 - b1 * w0) + e2
    # stage 2 at the midpoint along stage 1
    t0, t1, t2 = s0 + d2 * p10, s1 + d2 * p11, s2 + d2 * p12
    u0, u1, u2 = b0 + d2 * p13, b1 + d2 * p14, b2 + d2 * p15
    x0 = u0 - (a00 * m0 + a01 * m1 + a02 * m2)
    x1 = u1 - (a10 * m0 + a11 * m1 + a12 * m2)
    x2 = u2 - (a20 * m0 + a21 * m1 + a22 * m2)
    w0 = j00 * x0 + j01 * x1 + j02 * x2
    w1 = j10 * x0 + j11 * x1 + j12 * x2
    w2 = j20 * x0 + j21 * x1 + j22 * x2
    c = 1.0 - (t0 * t0 + t1 * t1 + t2 * t2)
    sw = t0 * w0 + t1 * w1 + t2 * w2
    p20 = 0.25 * (c * w0 + 2.0 * (t1 * w2 - t2 * w1) + 2.0 * t0 * sw)
    p21 = 0.25 * (c * w1 + 2.0 * (t2 * w0 - t0 * w2) + 2.0 * t1 * sw)
    p22 = 0.25 * (c * w2 + 2.0 * (t0 * w1 - t1 * w0) + 2.0 * t2 * sw)
    p23 = (u1 * w2 - u2 * w1) + e0
    p24 = (u2 * w0 - u0 * w2) + e1
    p25 = (u0 * w1 - u1 * w0) + e2
    # stage 3 at the midpoint along stage 2
    t0, t1, t2 = s0 + d2 * p20, s1 + d2 * p21, s2 + d2 * p22
    u0, u1, u2 = b0 + d2 * p23, b1 + d2 * p24, b2 + d2 * p25
    x0 = u0 - (a00 * m0 + a01 * m1 + a02 * m2)
    x1 = u1 - (a10 * m0 + a11 * m1 + a12 * m2)
    x2 = u2 - (a20 * m0 + a21 * m1 + a22 * m2)
    w0 = j00 * x0 + j01 * x1 + j02 * x2
    w1 = j10 * x0 + j11 * x1 + j12 * x2
    w2 = j20 * x0 + j21 * x1 + j22 * x2
    c = 1.0 - (t0 * t0 + t1 * t1 + t2 * t2)
    sw = t0 * w0 + t1 * w1 + t2 * w2
    p30 = 0.25 * (c * w0 + 2.0 * (t1 * w2 - t2 * w1) + 2.0 * t0 * sw)
    p31 = 0.25 * (c * w1 + 2.0 * (t2 * w0 - t0 * w2) + 2.0 * t1 * sw)
    p32 = 0.25 * (c * w2 + 2.0 * (t0 * w1 - t1 * w0) + 2.0 * t2 * sw)
    p33 = (u1 * w2 - u2 * w1) + e0
    p34 = (u2 * w0 - u0 * w2) + e1
    p35 = (u0 * w1 - u1 * w0) + e2
    # stage 4 at the end along stage 3
    t0, t1, t2 = s0 + dt * p30, s1 + dt * p31, s2 + dt * p32
    u0, u1, u2 = b0 + dt * p33, b1 + dt * p34, b2 + dt * p35
    x0 = u0 - (a00 * f0 + a01 * f1 + a02 * f2)
    x1 = u1 - (a10 * f0 + a11 * f1 + a12 * f2)
    x2 = u2 - (a20 * f0 + a21 * f1 + a22 * f2)
    w0 = j00 * x0 + j01 * x1 + j02 * x2
    w1 = j10 * x0 + j11 * x1 + j12 * x2
    w2 = j20 * x0 + j21 * x1 + j22 * x2
    c = 1.0 - (t0 * t0 + t1 * t1 + t2 * t2)
    sw = t0 * w0 + t1 * w1 + t2 * w2
    p40 = 0.25 * (c * w0 + 2.0 * (t1 * w2 - t2 * w1) + 2.0 * t0 * sw)
    p41 = 0.25 * (c * w1 + 2.0 * (t2 * w0 - t0 * w2) + 2.0 * t1 * sw)
    p42 = 0.25 * (c * w2 + 2.0 * (t0 * w1 - t1 * w0) + 2.0 * t2 * sw)
    p43 = (u1 * w2 - u2 * w1) + e0
    p44 = (u2 * w0 - u0 * w2) + e1
    p45 = (u0 * w1 - u1 * w0) + e2
    d6 = dt / 6.0
    n0 = s0 + d6 * (p10 + 2.0 * p20 + 2.0 * p30 + p40)
    n1 = s1 + d6 * (p11 + 2.0 * p21 + 2.0 * p31 + p41)
    n2 = s2 + d6 * (p12 + 2.0 * p22 + 2.0 * p32 + p42)
    hb = (b0 + d6 * (p13 + 2.0 * p23 + 2.0 * p33 + p43),
          b1 + d6 * (p14 + 2.0 * p24 + 2.0 * p34 + p44),
          b2 + d6 * (p15 + 2.0 * p25 + 2.0 * p35 + p45))
    q = n0 * n0 + n1 * n1 + n2 * n2
    if q > 1.0:                     # to_short: the shadow set −σ/|σ|²
        return (-n0 / q, -n1 / q, -n2 / q), hb, (f0, f1, f2)
    return (n0, n1, n2), hb, (f0, f1, f2)


def limit_wheel_torque(body: WheelBody, h_b: VecLike, h_a: VecLike, g_a: VecLike, dt: float,
                       speed_max: float) -> Vec3:
    """[N m] the motor torques g_a with each cut so that its wheel does not pass ±speed_max over dt.

    A wheel at or beyond the limit gets no torque that would speed it up further; one
    below it gets at most the torque that brings it to the limit in dt, from its
    speed ω_s = I_s⁻¹ h_a − Aᵀω at the start (ḣ_a = g_a, the body's reaction AᵀΔω
    neglected: it is I_s/J, here 0.3 %, of the change). Torques that slow a wheel pass.

    Parameters
    ----------
    body : WheelBody
    h_b, h_a : sequence of 3 float
        [N m s] system and wheel momenta at the start of the interval.
    g_a : sequence of 3 float
        [N m] commanded motor torques.
    dt : float
        [s] interval, > 0.
    speed_max : float
        [rad/s] largest wheel speed relative to the body, > 0.
    """
    ws = wheel_speeds(body, h_a, body_rate(body, h_b, h_a))
    i0, i1, i2 = body.wheel_inertia
    return (_cut(g_a[0], i0 / dt, speed_max, ws[0]),
            _cut(g_a[1], i1 / dt, speed_max, ws[1]),
            _cut(g_a[2], i2 / dt, speed_max, ws[2]))


def _cut(g: float, room: float, speed_max: float, speed: float) -> float:
    """[N m] one wheel's torque g cut so that its speed [rad/s] does not pass ±speed_max; ``room`` =
    I_s/dt [kg m²/s] (min and max as Python's: the first argument unless the second is beyond it)."""
    if g > 0.0:
        y = room * (speed_max - speed)
        y = y if y > 0.0 else 0.0                 # max(0.0, y)
        return y if y < g else g                  # min(g, y)
    if g < 0.0:
        y = room * (-speed_max - speed)
        y = y if y < 0.0 else 0.0                 # min(0.0, y)
        return y if y > g else g                  # max(g, y)
    return g


def applied_wheel_torque(h_a_before: VecLike, h_a_after: VecLike, g_a: VecLike, h: float,
                         speed_max: float) -> Vec3:
    """[N·m] the motor torque the wheels took over a step of h [s]: the commanded ``g_a`` with no
    limit (``speed_max`` 0) or no step, else Δh_a / h, the torque left after
    :func:`limit_wheel_torque` cut it (h_a [N·m·s] at the step's start and end)."""
    if speed_max > 0.0 and h > 0.0:
        a, b = h_a_after, h_a_before
        return ((a[0] - b[0]) / h, (a[1] - b[1]) / h, (a[2] - b[2]) / h)
    return (g_a[0], g_a[1], g_a[2])


def integrate(body: WheelBody, sigma: VecLike, h_b: VecLike, h_a: VecLike, g_a: VecLike, g_e: VecLike,
              dt: float, max_substep: float, wheel_speed_max: float = 0.0) -> tuple[Vec3, Vec3, Vec3]:
    """Advance the state by dt [s] in equal RK4 substeps no longer than max_substep [s].

    ``wheel_speed_max`` [rad/s] > 0 limits the wheel speeds: before each substep the
    torques are cut by :func:`limit_wheel_torque` (0: no limit, the torques as given).
    The torque actually applied over dt is (h_a(end) − h_a(start))/dt.

    Returns
    -------
    tuple of three Vec3
        (σ, h_B, h_a) at the end of the interval. Raises :class:`NonFiniteError`
        if the result is not finite.
    """
    if dt <= 0.0:
        return (sigma[0], sigma[1], sigma[2]), (h_b[0], h_b[1], h_b[2]), (h_a[0], h_a[1], h_a[2])
    n = max(1, int(math.ceil(dt / max_substep - 1e-9)))
    h = dt / n
    if wheel_speed_max > 0.0:
        s, hb, ha = (sigma[0], sigma[1], sigma[2]), (h_b[0], h_b[1], h_b[2]), (h_a[0], h_a[1], h_a[2])
        for _ in range(n):
            g = limit_wheel_torque(body, hb, ha, g_a, h, wheel_speed_max)
            s, hb, ha = rk4_step(body, s, hb, ha, g, g_e, h)
    else:
        s, hb, ha = rk4_step(body, sigma, h_b, h_a, g_a, g_e, h)
        for _ in range(n - 1):
            s, hb, ha = rk4_step(body, s, hb, ha, g_a, g_e, h)
    # one sum is non-finite when any term is; the full check only then (or on overflow)
    if not math.isfinite(sum(s) + sum(hb) + sum(ha)) and not (
            all_finite(s) and all_finite(hb) and all_finite(ha)):
        raise NonFiniteError("attitude state became non-finite")
    return s, hb, ha


def inertial_momentum(sigma: VecLike, h_b: VecLike) -> Vec3:
    """[N m s] system angular momentum in N: [NB] h_B = [BN]ᵀ h_B."""
    return matTvec(mrp_to_dcm(sigma), h_b)


def kinetic_energy(body: WheelBody, h_b: VecLike, h_a: VecLike) -> float:
    """[J] T = ½ ωᵀJω + ½ Σ h_a,j² / I_s,j (body plus wheels)."""
    w = body_rate(body, h_b, h_a)
    Is = body.wheel_inertia
    return 0.5 * dot(w, matvec(body.J, w)) + 0.5 * sum(h_a[j] ** 2 / Is[j] for j in range(3))
