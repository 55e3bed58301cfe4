"""Orbit perturbations: J2, atmospheric drag and solar radiation pressure, integrated by Cowell's method.

An alternative propagator for the ``orbit`` role (SPEC §2.1) that adds to the
two-body + J2 model of :mod:`orbatt_core.cowell` the two non-gravitational
forces that matter in low Earth orbit. The equations of motion in N are

    r̈ = −μ r/|r|³ + a_J2(r) + a_D(r, v) + a_SRP(t) + a_T,

integrated with the same RKF7(8) pair (:func:`orbatt_core.cowell.integrate`).

Drag (cannonball; Vallado §8.6.2, Montenbruck & Gill §3.5)::

    a_D = −½ ρ(h) (C_D A/m) |v_rel| v_rel,   v_rel = v − ω_atm ẑ × r,

with an atmosphere that co-rotates with the Earth at ω_atm about the polar
axis z (ω_atm = 0: a non-rotating atmosphere, as Basilisk's
``dragDynamicEffector`` without a wind message) and the exponential density
(Vallado §8.6.2 and Table 8-4)::

    ρ(h) = ρ_ref exp(−(h − h_ref)/H),   h = |r| − R  (altitude over a sphere of radius R).

Solar radiation pressure (cannonball; Montenbruck & Gill §3.4 with the Sun at
infinity, Vallado §8.6.4)::

    a_SRP = −P C_R (A_SRP/m) ŝ(t),

ŝ the unit vector from the Earth to the Sun. P is constant (the Sun at 1 AU:
its distance is not modelled) and there is **no eclipse**: the spacecraft is
always lit, so SRP is overestimated by the shadowed fraction of each orbit
(up to about 40 % in low Earth orbit). ŝ is fixed, or rotates slowly about a
pole p̂ at a constant rate (the Sun's apparent motion along the ecliptic,
about 0.9856°/day): ŝ(t) = Rodrigues rotation of ŝ₀ about p̂ by the angle rate·t.
Over one communication step ŝ is held at its value at the middle of the step
(it moves by 0.0034° in a 600-s step at the ecliptic rate).

All quantities SI. With zero drag and SRP areas the accelerations and the
propagation are those of :mod:`orbatt_core.cowell`, bit for bit.

References
----------
D. A. Vallado, *Fundamentals of Astrodynamics and Applications*, 4th ed., §8.6.2
(drag; the exponential atmosphere and its Table 8-4, p. 567) and §8.6.4
(solar radiation pressure);
O. Montenbruck and E. Gill, *Satellite Orbits*, §3.4 (solar radiation pressure)
and §3.5 (atmospheric drag; the Earth's rotation in the relative velocity).
"""
import math
from dataclasses import dataclass
from typing import Sequence

from .cowell import acceleration as cowell_acceleration
from .cowell import check_settings as check_integrator
from .cowell import integrate
from .errors import ParameterError, NonFiniteError
from .vec import Vec3, VecLike, all_finite

#: [kg/m^3] density at the reference altitude 400 km (Vallado 4th ed., Table 8-4, band 400–450 km,
#: the band of the paper's 445-km mean altitude).
RHO_REF_445KM = 3.725e-12
#: [m] reference (base) altitude of that band (Vallado Table 8-4).
H_REF_445KM = 400.0e3
#: [m] scale height of that band (Vallado Table 8-4).
SCALE_HEIGHT_445KM = 58.515e3
#: [rad/s] Earth's rotation rate, 7.292115e-5 rad/s (Vallado's value, WGS-84), the atmosphere's.
OMEGA_EARTH = 7.292115e-5
#: [N/m^2] solar radiation pressure at 1 AU, 4.56e-6 N/m² (Montenbruck & Gill §3.4: P = Φ/c
#: with Φ = 1367 W/m²).
P_SRP_1AU = 4.56e-6
#: [rad] mean obliquity of the ecliptic at J2000, 23.439291° (Vallado §3.7, IAU-76/FK5 at T = 0).
OBLIQUITY_J2000 = math.radians(23.439291)
#: [-] the ecliptic pole in an equatorial frame N (x to the equinox): (0, −sin ε, cos ε), to 12
#: digits (a start value in modelDescription.xml keeps the same digits).
ECLIPTIC_POLE = (0.0, round(-math.sin(OBLIQUITY_J2000), 12), round(math.cos(OBLIQUITY_J2000), 12))
#: [rad/s] the Sun's mean apparent motion: 2π per tropical year of 365.24219 days (to 12 digits).
SUN_RATE = float(f"{2.0 * math.pi / (365.24219 * 86400.0):.12g}")

_ZERO: Vec3 = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Perturbations:
    """Constants of the perturbing forces on one spacecraft (all SI).

    Attributes
    ----------
    mu : [m^3/s^2] gravitational parameter
    j2 : [-] second zonal harmonic (0: no J2)
    r_eq : [m] equatorial radius of the J2 term, also the sphere above which altitude is measured
    rho_ref : [kg/m^3] atmospheric density at h_ref
    h_ref : [m] reference altitude of the exponential atmosphere
    scale_height : [m] its scale height H
    omega_atm : [rad/s] rotation rate of the atmosphere about z (Earth's: co-rotating)
    drag_area_over_mass : [m^2/kg] C_D A / m, the inverse ballistic coefficient (0: no drag)
    p_srp : [N/m^2] solar radiation pressure at the spacecraft
    srp_area_over_mass : [m^2/kg] C_R A_SRP / m (0: no SRP)
    sun_dir0 : [-] unit vector to the Sun in N at t = 0
    sun_pole : [-] unit axis about which the Sun direction turns
    sun_rate : [rad/s] rate at which it turns (0: fixed)
    """
    mu: float
    j2: float
    r_eq: float
    rho_ref: float
    h_ref: float
    scale_height: float
    omega_atm: float
    drag_area_over_mass: float
    p_srp: float
    srp_area_over_mass: float
    sun_dir0: Vec3
    sun_pole: Vec3
    sun_rate: float


def make_perturbations(mu: float, j2: float, r_eq: float, rho_ref: float, h_ref: float, scale_height: float,
                       omega_atm: float, mass: float, cd: float, drag_area: float, p_srp: float, cr: float,
                       srp_area: float, sun_dir0: VecLike, sun_pole: VecLike, sun_rate: float) -> Perturbations:
    """Check the constants and build :class:`Perturbations`; sun_dir0 and sun_pole are normalised.

    Parameters
    ----------
    mass : float
        [kg] spacecraft mass, > 0.
    cd, cr : float
        [-] drag and radiation-pressure coefficients C_D, C_R, >= 0.
    drag_area, srp_area : float
        [m^2] areas facing the flow and the Sun, >= 0.
    sun_dir0, sun_pole : sequence of 3 float
        [-] directions (need not be unit), non-zero.
    Others as the attributes of :class:`Perturbations`.

    Raises
    ------
    ParameterError
        A value is outside its range (the message names it).
    """
    for name, x in (("rho_ref", rho_ref), ("scale_height", scale_height), ("mass", mass)):
        if not (math.isfinite(x) and x > 0.0):
            raise ParameterError(f"{name} must be > 0, got {x}")
    for name, x in (("cd", cd), ("drag_area", drag_area), ("p_srp", p_srp), ("cr", cr),
                    ("srp_area", srp_area)):
        if not (math.isfinite(x) and x >= 0.0):
            raise ParameterError(f"{name} must be >= 0, got {x}")
    for name, x in (("h_ref", h_ref), ("omega_atm", omega_atm), ("sun_rate", sun_rate)):
        if not math.isfinite(x):
            raise ParameterError(f"{name} must be finite, got {x}")
    dirs = []
    for name, d in (("sun_dir", sun_dir0), ("sun_pole", sun_pole)):
        n = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        if not (math.isfinite(n) and n > 0.0):
            raise ParameterError(f"{name} must be a finite non-zero vector, got {tuple(d)}")
        dirs.append((d[0] / n, d[1] / n, d[2] / n))
    return Perturbations(mu, j2, r_eq, rho_ref, h_ref, scale_height, omega_atm, cd * drag_area / mass,
                         p_srp, cr * srp_area / mass, dirs[0], dirs[1], sun_rate)


def density(r: VecLike, rho_ref: float, h_ref: float, scale_height: float, r_eq: float) -> float:
    """[kg/m^3] exponential atmosphere ρ = ρ_ref exp(−(|r| − R − h_ref)/H) (Vallado §8.6.2).

    Parameters
    ----------
    r : sequence of 3 float
        [m] position from the Earth's centre.
    rho_ref : float
        [kg/m^3] density at the reference altitude.
    h_ref : float
        [m] reference altitude.
    scale_height : float
        [m] scale height H.
    r_eq : float
        [m] radius R of the sphere altitude is measured from.
    """
    h = math.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]) - r_eq
    return rho_ref * math.exp(-(h - h_ref) / scale_height)


def accel_drag(r: VecLike, v: VecLike, p: Perturbations) -> Vec3:
    """[m/s^2] a_D = −½ ρ (C_D A/m) |v_rel| v_rel, v_rel = v − ω_atm ẑ × r (Vallado §8.6.2).

    Parameters
    ----------
    r, v : sequence of 3 float
        [m], [m/s] inertial position and velocity in N.
    p : Perturbations
        The constants (density model, ω_atm, C_D A/m).
    """
    if p.drag_area_over_mass == 0.0:
        return _ZERO
    w = p.omega_atm
    vx, vy, vz = v[0] + w * r[1], v[1] - w * r[0], v[2]
    speed = math.sqrt(vx * vx + vy * vy + vz * vz)
    k = -0.5 * density(r, p.rho_ref, p.h_ref, p.scale_height, p.r_eq) * p.drag_area_over_mass * speed
    return (k * vx, k * vy, k * vz)


def sun_direction(t: float, p: Perturbations) -> Vec3:
    """[-] unit vector to the Sun in N at time t [s]: ŝ₀ turned about p̂ by sun_rate·t (Rodrigues).

    ŝ = ŝ₀ cos θ + (p̂ × ŝ₀) sin θ + p̂ (p̂·ŝ₀)(1 − cos θ), θ = sun_rate·t.
    """
    s, k = p.sun_dir0, p.sun_pole
    if p.sun_rate == 0.0:
        return s
    th = p.sun_rate * t
    c, sn = math.cos(th), math.sin(th)
    kxs = (k[1] * s[2] - k[2] * s[1], k[2] * s[0] - k[0] * s[2], k[0] * s[1] - k[1] * s[0])
    kd = (k[0] * s[0] + k[1] * s[1] + k[2] * s[2]) * (1.0 - c)
    return (s[0] * c + kxs[0] * sn + k[0] * kd, s[1] * c + kxs[1] * sn + k[1] * kd,
            s[2] * c + kxs[2] * sn + k[2] * kd)


def accel_srp(t: float, p: Perturbations) -> Vec3:
    """[m/s^2] cannonball SRP a = −P C_R (A/m) ŝ(t), the Sun at infinity, no eclipse (M&G §3.4)."""
    if p.srp_area_over_mass == 0.0:
        return _ZERO
    k = -p.p_srp * p.srp_area_over_mass
    s = sun_direction(t, p)
    return (k * s[0], k * s[1], k * s[2])


def acceleration(t: float, r: VecLike, v: VecLike, p: Perturbations, thrust: VecLike = _ZERO) -> Vec3:
    """[m/s^2] r̈ = −μ r/|r|³ + a_J2 + a_D + a_SRP(t) + a_T at time t [s], frame N.

    The non-gravitational terms are added to the thrust a_T and passed to
    :func:`orbatt_core.cowell.acceleration`, so zero areas give its numbers exactly.
    """
    d = accel_drag(r, v, p)
    s = accel_srp(t, p)
    extra = (thrust[0] + d[0] + s[0], thrust[1] + d[1] + s[1], thrust[2] + d[2] + s[2])
    return cowell_acceleration(r, p.mu, p.j2, p.r_eq, extra)


def check_settings(p: Perturbations, rtol: float, atol: float) -> None:
    """Raise :class:`~orbatt_core.errors.IntegrationError` unless μ, J2, R and the tolerances are usable
    (:func:`orbatt_core.cowell.check_settings`)."""
    check_integrator(p.mu, p.j2, p.r_eq, rtol, atol)


def propagate(r0: VecLike, v0: VecLike, accel: VecLike, t: float, dt: float, p: Perturbations,
              rtol: float = 1e-12, atol: float = 1e-6) -> tuple[Vec3, Vec3]:
    """Integrate two-body + J2 + drag + SRP motion with a held thrust acceleration from t to t + dt.

    Parameters
    ----------
    r0, v0 : sequence of 3 float
        [m], [m/s] state at t, frame N.
    accel : sequence of 3 float
        [m/s^2] thrust acceleration a_T in N, constant over the step.
    t : float
        [s] time at the start of the step (the Sun direction is taken at t + dt/2).
    dt : float
        [s] step length (may be negative).
    p : Perturbations
        The force model.
    rtol, atol : float
        [-], [m] tolerances of :func:`orbatt_core.cowell.integrate`.

    Returns
    -------
    tuple of two Vec3
        (r, v): [m], [m/s] at t + dt.

    Raises
    ------
    NonEllipticOrbitError, NonFiniteError, IntegrationError
        As :func:`orbatt_core.cowell.propagate`.
    """
    if not all_finite(accel):
        raise NonFiniteError(f"thrust acceleration is not finite: {tuple(accel)}")
    s = accel_srp(t + 0.5 * dt, p)
    held = (float(accel[0]) + s[0], float(accel[1]) + s[1], float(accel[2]) + s[2])
    mu, j2, r_eq = p.mu, p.j2, p.r_eq

    def deriv(y: Sequence[float]) -> tuple[float, ...]:
        r, v = y[:3], y[3:]
        d = accel_drag(r, v, p)
        ax, ay, az = cowell_acceleration(r, mu, j2, r_eq, (held[0] + d[0], held[1] + d[1], held[2] + d[2]))
        return (y[3], y[4], y[5], ax, ay, az)

    return integrate(deriv, r0, v0, dt, mu, rtol, atol)
