"""Classical orbital elements ↔ position and velocity.

Angles in rad, lengths in m, SI throughout. The element set is
(a, e, i, Ω, ω, ν) with argument of latitude θ = ω + ν (paper §2).
Conversions follow Vallado, *Fundamentals of Astrodynamics and Applications*,
algorithms 9 (RV2COE) and 10 (COE2RV).
"""
import math
from typing import NamedTuple

import numpy as np

from .errors import NonEllipticOrbitError, NonFiniteError

TWO_PI = 2.0 * math.pi


def wrap_pi(angle):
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
    def p(self):
        """[m] semi-latus rectum a(1 − e²)."""
        return self.a * (1.0 - self.e * self.e)

    @property
    def theta(self):
        """[rad] argument of latitude ω + ν, in [0, 2π)."""
        return (self.argp + self.nu) % TWO_PI


def rv2coe(r, v, mu):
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
    r = np.asarray(r, dtype=float)
    v = np.asarray(v, dtype=float)
    if not (np.all(np.isfinite(r)) and np.all(np.isfinite(v))):
        raise NonFiniteError("orbit state is not finite")
    rn = float(np.linalg.norm(r))
    vn2 = float(v @ v)
    hvec = np.cross(r, v)
    hn = float(np.linalg.norm(hvec))
    if rn == 0.0 or hn <= 1e-12 * rn * math.sqrt(vn2 + 1e-300):
        raise NonEllipticOrbitError("orbit is degenerate: angular momentum r × v is zero")
    energy = 0.5 * vn2 - mu / rn
    if energy >= 0.0:
        raise NonEllipticOrbitError(
            f"orbit is not elliptic: specific energy {energy:.6g} J/kg >= 0")
    a = -mu / (2.0 * energy)
    evec = ((vn2 - mu / rn) * r - float(r @ v) * v) / mu
    e = float(np.linalg.norm(evec))
    i = math.acos(max(-1.0, min(1.0, hvec[2] / hn)))
    nvec = np.array([-hvec[1], hvec[0], 0.0])
    nn = float(np.linalg.norm(nvec))
    eps = 1e-11
    if nn > eps * hn:
        raan = math.atan2(nvec[1], nvec[0]) % TWO_PI
        node = nvec / nn
    else:
        raan = 0.0
        node = np.array([1.0, 0.0, 0.0])
    hhat = hvec / hn
    # angles measured in the orbit plane, positive about h
    def plane_angle(x, y):
        return math.atan2(float(hhat @ np.cross(x, y)), float(x @ y)) % TWO_PI

    if e > eps:
        argp = plane_angle(node, evec)
        nu = plane_angle(evec, r)
    else:
        argp = 0.0
        nu = plane_angle(node, r)
    return Elements(a, e, i, raan, argp, nu)


def coe2rv(el, mu):
    """Position and velocity from classical elements (Vallado alg. 10).

    Parameters
    ----------
    el : Elements or sequence (a, e, i, raan, argp, nu)
        [m, -, rad, rad, rad, rad]
    mu : float
        [m^3/s^2]

    Returns
    -------
    tuple of numpy.ndarray
        r [m], v [m/s] in the inertial frame.
    """
    a, e, i, raan, argp, nu = (float(x) for x in el)
    if not (0.0 <= e < 1.0) or a <= 0.0:
        raise NonEllipticOrbitError(f"elements are not elliptic: a = {a:.6g} m, e = {e:.6g}")
    p = a * (1.0 - e * e)
    rn = p / (1.0 + e * math.cos(nu))
    r_pqw = np.array([rn * math.cos(nu), rn * math.sin(nu), 0.0])
    v_pqw = math.sqrt(mu / p) * np.array([-math.sin(nu), e + math.cos(nu), 0.0])
    R = rot_pqw_to_ijk(i, raan, argp)
    return R @ r_pqw, R @ v_pqw


def rot_pqw_to_ijk(i, raan, argp):
    """Rotation matrix from the perifocal frame to the inertial frame, R3(−Ω)R1(−i)R3(−ω)."""
    cO, sO = math.cos(raan), math.sin(raan)
    ci, si = math.cos(i), math.sin(i)
    cw, sw = math.cos(argp), math.sin(argp)
    return np.array([
        [cO * cw - sO * sw * ci, -cO * sw - sO * cw * ci, sO * si],
        [sO * cw + cO * sw * ci, -sO * sw + cO * cw * ci, -cO * si],
        [sw * si, cw * si, ci],
    ])


def rsw_basis(r, v):
    """Orbital frame O of a spacecraft as a matrix whose rows are r̂, θ̂, ĥ.

    r̂ = r/|r|, ĥ = (r×v)/|r×v|, θ̂ = ĥ×r̂ (radial, along-track, cross-track;
    SPEC §1). ``rsw_basis(r, v) @ x_N`` gives the O-frame components of x.
    """
    r = np.asarray(r, dtype=float)
    v = np.asarray(v, dtype=float)
    rhat = r / np.linalg.norm(r)
    h = np.cross(r, v)
    hhat = h / np.linalg.norm(h)
    that = np.cross(hhat, rhat)
    return np.vstack((rhat, that, hhat))


def relative_position_rsw(r_chaser, r_target, v_target):
    """[m] chaser − target position in the target's O frame (radial, along, cross)."""
    return rsw_basis(r_target, v_target) @ (np.asarray(r_chaser, float) - np.asarray(r_target, float))
