"""Classical orbital elements ↔ position and velocity.

Angles in rad, lengths in m, SI throughout. The element set is
(a, e, i, Ω, ω, ν) with argument of latitude θ = ω + ν (paper §2).
Conversions follow Vallado, *Fundamentals of Astrodynamics and Applications*,
algorithm 9 (RV2COE).

Standard library only (the guidance FMU imports this module). The way back, elements to
position and velocity (COE2RV), and the orbital frame O as NumPy arrays are the master's:
:mod:`orbatt_core.frames`.
"""
import math
from typing import NamedTuple

from .errors import NonEllipticOrbitError, NonFiniteError
from .vec import VecLike, cross, dot, norm

TWO_PI = 2.0 * math.pi


def wrap_pi(angle: float) -> float:
    """Wrap an angle to (−π, π]."""
    w = math.fmod(angle + math.pi, TWO_PI)
    if w <= 0.0:
        w += TWO_PI
    return w - math.pi


class Elements(NamedTuple):
    """Classical orbital elements.

    Attributes
    ----------
    a : [m] semi-major axis
    e : [-] eccentricity
    i : [rad] inclination
    raan : [rad] right ascension of the ascending node Ω
    argp : [rad] argument of periapsis ω
    nu : [rad] true anomaly ν
    """
    a: float
    e: float
    i: float
    raan: float
    argp: float
    nu: float

    @property
    def p(self) -> float:
        """[m] semi-latus rectum a(1 − e²)."""
        return self.a * (1.0 - self.e * self.e)

    @property
    def theta(self) -> float:
        """[rad] argument of latitude ω + ν, in [0, 2π)."""
        return (self.argp + self.nu) % TWO_PI


def rv2coe(r: VecLike, v: VecLike, mu: float) -> Elements:
    """Classical elements of an elliptic orbit from position and velocity.

    Parameters
    ----------
    r, v : sequence of 3 float
        [m], [m/s] inertial position and velocity.
    mu : float
        [m^3/s^2] gravitational parameter.

    Returns
    -------
    Elements
        Angles in [0, 2π) (i in [0, π]). For e = 0 the periapsis is put at the
        node (ω = 0); for i = 0 the node is put on the x axis (Ω = 0).

    Raises
    ------
    NonEllipticOrbitError
        When the orbit is not bound or the angular momentum is zero.
    """
    # plain floats: this runs at every guidance evaluation (several times faster than NumPy here)
    r = (float(r[0]), float(r[1]), float(r[2]))
    v = (float(v[0]), float(v[1]), float(v[2]))
    if not all(math.isfinite(x) for x in r + v):
        raise NonFiniteError("orbit state is not finite")
    rn = norm(r)
    vn2 = dot(v, v)
    hvec = cross(r, v)
    hn = norm(hvec)
    if rn == 0.0 or hn <= 1e-12 * rn * math.sqrt(vn2 + 1e-300):
        raise NonEllipticOrbitError("orbit is degenerate: angular momentum r × v is zero")
    energy = 0.5 * vn2 - mu / rn
    if energy >= 0.0:
        raise NonEllipticOrbitError(
            f"orbit is not elliptic: specific energy {energy:.6g} J/kg >= 0")
    a = -mu / (2.0 * energy)
    c1, c2 = (vn2 - mu / rn) / mu, dot(r, v) / mu
    evec = (c1 * r[0] - c2 * v[0], c1 * r[1] - c2 * v[1], c1 * r[2] - c2 * v[2])
    e = norm(evec)
    i = math.acos(max(-1.0, min(1.0, hvec[2] / hn)))
    nvec = (-hvec[1], hvec[0], 0.0)
    nn = norm(nvec)
    eps = 1e-11
    if nn > eps * hn:
        raan = math.atan2(nvec[1], nvec[0]) % TWO_PI
        node = (nvec[0] / nn, nvec[1] / nn, 0.0)
    else:
        raan = 0.0
        node = (1.0, 0.0, 0.0)
    hhat = (hvec[0] / hn, hvec[1] / hn, hvec[2] / hn)

    def plane_angle(x: VecLike, y: VecLike) -> float:
        # angle from x to y measured in the orbit plane, positive about h
        return math.atan2(dot(hhat, cross(x, y)), dot(x, y)) % TWO_PI

    if e > eps:
        argp = plane_angle(node, evec)
        nu = plane_angle(evec, r)
    else:
        argp = 0.0
        nu = plane_angle(node, r)
    return Elements(a, e, i, raan, argp, nu)


def mean_from_true(nu: float, e: float) -> float:
    """[rad] mean anomaly M of the true anomaly ``nu`` [rad] on an ellipse of eccentricity ``e``.

    Through the eccentric anomaly: tan(E/2) = √((1 − e)/(1 + e)) tan(ν/2), then
    Kepler's equation M = E − e sin E (Vallado, algorithm 5, ν → E, and eq. 2-4).
    The result is in (−π, π] plus the whole revolutions of ``nu``.
    """
    turns = nu - wrap_pi(nu)
    nu_w = nu - turns
    big_e = 2.0 * math.atan2(math.sqrt(1.0 - e) * math.sin(0.5 * nu_w), math.sqrt(1.0 + e) * math.cos(0.5 * nu_w))
    return big_e - e * math.sin(big_e) + turns


def true_from_mean(m: float, e: float) -> float:
    """[rad] true anomaly ν of the mean anomaly ``m`` [rad] (eccentricity ``e`` < 1).

    Kepler's equation M = E − e sin E solved by Newton's method from E₀ = M + e sin M
    (Vallado, algorithm 2), to |ΔE| ≤ 1e-15 rad, then
    tan(ν/2) = √((1 + e)/(1 − e)) tan(E/2). Whole revolutions of ``m`` are kept.
    """
    turns = m - wrap_pi(m)
    m_w = m - turns
    big_e = m_w + e * math.sin(m_w) if e < 0.8 else math.pi * math.copysign(1.0, m_w)
    for _ in range(60):
        step = (big_e - e * math.sin(big_e) - m_w) / (1.0 - e * math.cos(big_e))
        big_e -= step
        if abs(step) <= 1e-15:
            break
    nu = 2.0 * math.atan2(math.sqrt(1.0 + e) * math.sin(0.5 * big_e), math.sqrt(1.0 - e) * math.cos(0.5 * big_e))
    return nu + turns
