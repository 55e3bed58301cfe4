"""Cowell propagation: two-body gravity plus the J2 zonal harmonic, integrated numerically.

An alternative to the exact Kepler arcs of :mod:`orbatt_core.kepler` for the
``orbit`` role (SPEC §2.1). The equations of motion in the inertial frame N are

    r̈ = −μ r/|r|³ + a_J2(r) + a_T,

with a_T the thrust acceleration, held constant over the step and applied
continuously (not as impulses), and the J2 acceleration (Earth's oblateness,
z along the pole)

    a_J2 = −(3/2) J2 μ R²/|r|⁵ · [x(1 − 5z²/|r|²), y(1 − 5z²/|r|²), z(3 − 5z²/|r|²)].

They are integrated with the embedded Runge–Kutta–Fehlberg 7(8) pair (13
stages, local extrapolation: the 8th-order solution is propagated, the 7th-order
one only estimates the error) with adaptive steps. All quantities SI.
The integrator is written out on plain floats rather than calling
``scipy.integrate.solve_ivp``: one FMU-sized step (0.5 s) costs about 30 µs
here against about 250 µs for ``solve_ivp(method="DOP853")`` at the same
tolerance, and the FMUs are stepped hundreds of thousands of times per run.

Like the Kepler propagator, the ``orbit`` role is for bound orbits: a start or
end state with non-negative two-body energy raises NonEllipticOrbitError.

J2 makes the node regress at the mean rate (secular theory, first order in J2)

    dΩ/dt = −(3/2) n J2 (R/p)² cos i,

which the tests check against this propagator.

References
----------
D. A. Vallado, *Fundamentals of Astrodynamics and Applications*, ch. 8
(special perturbations: Cowell's formulation, the J2 acceleration) and ch. 9
(general perturbations: secular J2 rates of Ω and ω);
E. Fehlberg, "Classical fifth-, sixth-, seventh-, and eighth-order Runge–Kutta
formulas with stepsize control", NASA TR R-287, 1968 (the RKF7(8) pair);
O. Montenbruck and E. Gill, *Satellite Orbits*, §3.2 (geopotential) and §4.1
(Runge–Kutta methods).
"""
import math
from typing import Callable, Sequence

from .errors import IntegrationError, NonFiniteError
from .kepler import semi_major_axis
from .vec import Vec3, VecLike, all_finite

#: Largest number of integration steps (accepted or rejected) in one call.
MAX_STEPS = 200_000

# --- RKF7(8) Butcher tableau (Fehlberg 1968) -----------------------------------
_C = (0.0, 2 / 27, 1 / 9, 1 / 6, 5 / 12, 1 / 2, 5 / 6, 1 / 6, 2 / 3, 1 / 3, 1.0, 0.0, 1.0)
#: Non-zero a_sj of each stage s, as (j, a_sj).
_A = (
    (),
    ((0, 2 / 27),),
    ((0, 1 / 36), (1, 1 / 12)),
    ((0, 1 / 24), (2, 1 / 8)),
    ((0, 5 / 12), (2, -25 / 16), (3, 25 / 16)),
    ((0, 1 / 20), (3, 1 / 4), (4, 1 / 5)),
    ((0, -25 / 108), (3, 125 / 108), (4, -65 / 27), (5, 125 / 54)),
    ((0, 31 / 300), (4, 61 / 225), (5, -2 / 9), (6, 13 / 900)),
    ((0, 2.0), (3, -53 / 6), (4, 704 / 45), (5, -107 / 9), (6, 67 / 90), (7, 3.0)),
    ((0, -91 / 108), (3, 23 / 108), (4, -976 / 135), (5, 311 / 54), (6, -19 / 60), (7, 17 / 6),
     (8, -1 / 12)),
    ((0, 2383 / 4100), (3, -341 / 164), (4, 4496 / 1025), (5, -301 / 82), (6, 2133 / 4100),
     (7, 45 / 82), (8, 45 / 164), (9, 18 / 41)),
    ((0, 3 / 205), (5, -6 / 41), (6, -3 / 205), (7, -3 / 41), (8, 3 / 41), (9, 6 / 41)),
    ((0, -1777 / 4100), (3, -341 / 164), (4, 4496 / 1025), (5, -289 / 82), (6, 2193 / 4100),
     (7, 51 / 82), (8, 33 / 164), (9, 12 / 41), (11, 1.0)),
)
#: 8th-order weights (non-zero), as (stage, b_s).
_B8 = ((5, 34 / 105), (6, 9 / 35), (7, 9 / 35), (8, 9 / 280), (9, 9 / 280), (11, 41 / 840),
       (12, 41 / 840))
#: The 7th- minus 8th-order solution is h·(41/840)(k0 + k10 − k11 − k12).
_E = 41 / 840


def accel_j2(r: VecLike, mu: float, j2: float, r_eq: float) -> Vec3:
    """J2 perturbing acceleration (without the two-body term).

    Parameters
    ----------
    r : sequence of 3 float
        [m] position in an Earth-centred inertial frame whose z axis is the
        body's symmetry (polar) axis.
    mu : float
        [m^3/s^2] gravitational parameter.
    j2 : float
        [-] second zonal harmonic coefficient J2.
    r_eq : float
        [m] equatorial radius R the coefficient refers to.

    Returns
    -------
    tuple of float
        [m/s^2] a_J2 = −(3/2) J2 μ R²/|r|⁵ [x(1 − 5z²/|r|²), y(1 − 5z²/|r|²),
        z(3 − 5z²/|r|²)], the gradient of the J2 term of the geopotential
        (Vallado ch. 8; Montenbruck & Gill §3.2 with C20 = −J2).
    """
    x, y, z = r
    r2 = x * x + y * y + z * z
    f = -1.5 * j2 * mu * r_eq * r_eq / (r2 * r2 * math.sqrt(r2))
    q = 5.0 * z * z / r2
    fxy = f * (1.0 - q)
    return (fxy * x, fxy * y, f * (3.0 - q) * z)


def acceleration(r: VecLike, mu: float, j2: float, r_eq: float, thrust: VecLike = (0.0, 0.0, 0.0)) -> Vec3:
    """[m/s^2] r̈ = −μ r/|r|³ + a_J2(r) + a_T: the Cowell equations of motion.

    Parameters as in :func:`accel_j2`; ``thrust`` is a_T [m/s^2] in N.
    """
    x, y, z = r
    r2 = x * x + y * y + z * z
    g = -mu / (r2 * math.sqrt(r2))
    p = accel_j2(r, mu, j2, r_eq) if j2 != 0.0 else (0.0, 0.0, 0.0)
    return (g * x + p[0] + thrust[0], g * y + p[1] + thrust[1], g * z + p[2] + thrust[2])


def check_settings(mu: float, j2: float, r_eq: float, rtol: float, atol: float) -> None:
    """Raise :class:`IntegrationError` unless the model constants and tolerances are usable.

    Parameters
    ----------
    mu : float
        [m^3/s^2] gravitational parameter, > 0.
    j2 : float
        [-] J2, finite.
    r_eq : float
        [m] equatorial radius, > 0.
    rtol : float
        [-] relative tolerance, 1e-15 < rtol < 1.
    atol : float
        [m] absolute position tolerance, > 0.
    """
    if not (math.isfinite(mu) and mu > 0.0):
        raise IntegrationError(f"mu must be a positive gravitational parameter, got {mu} m3/s2")
    if not (math.isfinite(j2) and math.isfinite(r_eq) and r_eq > 0.0):
        raise IntegrationError(f"j2 must be finite and r_eq > 0 m, got j2 = {j2}, r_eq = {r_eq} m")
    if not (1e-15 < rtol < 1.0):
        raise IntegrationError(f"rtol must lie in (1e-15, 1), got {rtol}")
    if not (math.isfinite(atol) and atol > 0.0):
        raise IntegrationError(f"atol must be > 0 m, got {atol} m")


def propagate(r0: VecLike, v0: VecLike, accel: VecLike, dt: float, mu: float, j2: float, r_eq: float,
              rtol: float = 1e-12, atol: float = 1e-6) -> tuple[Vec3, Vec3]:
    """Integrate two-body + J2 motion with a held thrust acceleration over dt.

    Parameters
    ----------
    r0, v0 : sequence of 3 float
        [m], [m/s] state at the start of the step, frame N.
    accel : sequence of 3 float
        [m/s^2] thrust acceleration a_T in N, constant over the step.
    dt : float
        [s] step length (may be negative).
    mu : float
        [m^3/s^2] gravitational parameter.
    j2 : float
        [-] J2 (0 gives pure two-body motion).
    r_eq : float
        [m] equatorial radius of the J2 term.
    rtol : float
        [-] relative tolerance of the local error estimate.
    atol : float
        [m] absolute tolerance on position; velocity uses atol·n [m/s], n the
        two-body mean motion at the start.

    Returns
    -------
    tuple of two Vec3
        (r, v): [m], [m/s] 3-tuples at the end of the step.

    Raises
    ------
    NonEllipticOrbitError
        The start or end state is not a bound two-body orbit (the ``orbit``
        role is elliptic only, like :mod:`orbatt_core.kepler`).
    NonFiniteError
        A state or the acceleration is not finite.
    IntegrationError
        The step size collapsed or the step budget ran out.
    """
    if not all_finite(accel):
        raise NonFiniteError(f"thrust acceleration is not finite: {tuple(accel)}")
    thrust = (float(accel[0]), float(accel[1]), float(accel[2]))

    def deriv(s: Sequence[float]) -> tuple[float, ...]:
        ax, ay, az = acceleration(s[:3], mu, j2, r_eq, thrust)
        return (s[3], s[4], s[5], ax, ay, az)

    return integrate(deriv, r0, v0, dt, mu, rtol, atol)


def integrate(deriv: Callable[[Sequence[float]], Sequence[float]], r0: VecLike, v0: VecLike, dt: float,
              mu: float, rtol: float, atol: float) -> tuple[Vec3, Vec3]:
    """Integrate ẏ = deriv(y), y = (r, v), over dt with the adaptive RKF7(8) pair.

    Shared by this module's :func:`propagate` and :mod:`orbatt_core.perturbed`.

    Parameters
    ----------
    deriv : callable
        (x, y, z, vx, vy, vz) → (vx, vy, vz, ax, ay, az), SI units, frame N.
    r0, v0 : sequence of 3 float
        [m], [m/s] state at the start.
    dt : float
        [s] span (may be negative).
    mu : float
        [m^3/s^2] gravitational parameter (ellipticity checks and step scales).
    rtol : float
        [-] relative tolerance of the local error estimate.
    atol : float
        [m] absolute position tolerance; velocity uses atol·n [m/s], n the larger of the
        two-body mean motion and the local circular rate at the start.

    Returns
    -------
    tuple of two Vec3
        (r, v): [m], [m/s] at the end.

    Raises
    ------
    NonEllipticOrbitError, NonFiniteError, IntegrationError
        As :func:`propagate`.
    """
    a = semi_major_axis(r0, v0, mu)
    y = (float(r0[0]), float(r0[1]), float(r0[2]), float(v0[0]), float(v0[1]), float(v0[2]))
    if dt == 0.0:
        return y[:3], y[3:]
    n = math.sqrt(mu / (a * a * a))
    r_now = math.sqrt(y[0] ** 2 + y[1] ** 2 + y[2] ** 2)
    n_local = math.sqrt(mu / r_now ** 3)     # fastest angular rate near the start
    tol_v = atol * max(n, n_local)
    atols = (atol, atol, atol, tol_v, tol_v, tol_v)
    y_end = _rkf78(deriv, y, dt, rtol, atols, h0=0.05 / max(n, n_local))
    if not all_finite(y_end):
        raise NonFiniteError("orbit state became non-finite during integration")
    r, v = (y_end[0], y_end[1], y_end[2]), (y_end[3], y_end[4], y_end[5])
    semi_major_axis(r, v, mu)
    return r, v


def _rkf78(deriv: Callable[[Sequence[float]], Sequence[float]], y: Sequence[float], dt: float, rtol: float,
           atols: Sequence[float], h0: float) -> Sequence[float]:
    """Adaptive RKF7(8) from 0 to dt; returns the 6-tuple state at dt."""
    direction = 1.0 if dt > 0.0 else -1.0
    span = abs(dt)
    h = min(span, h0)
    t = 0.0                                  # elapsed |time|
    h_min = 1e-13 * max(span, 1.0)
    k0 = deriv(y)
    for _ in range(MAX_STEPS):
        last = t + h >= span * (1.0 - 1e-14)
        if last:
            h = span - t
        hs = direction * h
        ks = [k0]
        for s in range(1, 13):
            ys = list(y)
            for j, a in _A[s]:
                ka = hs * a
                kj = ks[j]
                ys[0] += ka * kj[0]
                ys[1] += ka * kj[1]
                ys[2] += ka * kj[2]
                ys[3] += ka * kj[3]
                ys[4] += ka * kj[4]
                ys[5] += ka * kj[5]
            ks.append(deriv(ys))
        y_new = list(y)
        for j, b in _B8:
            kb = hs * b
            kj = ks[j]
            for c in range(6):
                y_new[c] += kb * kj[c]
        k10, k11, k12 = ks[10], ks[11], ks[12]
        he = hs * _E
        err = 0.0
        for c in range(6):
            scale = atols[c] + rtol * max(abs(y[c]), abs(y_new[c]))
            e = abs(he * (k0[c] + k10[c] - k11[c] - k12[c])) / scale
            if not e <= err:         # also catches NaN
                err = e if e == e else math.inf
        if err <= 1.0:
            y = tuple(y_new)
            t = span if last else t + h
            if last:
                return y
            k0 = deriv(y)
            factor = 5.0 if err == 0.0 else min(5.0, max(0.2, 0.9 * err ** -0.125))
        else:
            factor = max(0.2, 0.9 * err ** -0.125) if math.isfinite(err) else 0.2
            factor = min(factor, 0.9)
        h *= factor
        if h < h_min:
            raise IntegrationError(
                f"Cowell integration step collapsed to {h:.3g} s at t = {direction * t:.6g} s "
                f"of {dt:.6g} s (rtol = {rtol:g})")
    raise IntegrationError(
        f"Cowell integration needed more than {MAX_STEPS} steps for dt = {dt:.6g} s "
        f"(reached t = {direction * t:.6g} s; rtol = {rtol:g})")
