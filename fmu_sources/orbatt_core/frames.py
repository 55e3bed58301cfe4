"""Elements → position and velocity, and the orbital frame O, as NumPy arrays.

Master only: this module uses NumPy, no FMU imports it, and ``orbatt build`` does not ship it
in the FMUs (:data:`orbatt_core.MASTER_ONLY`). The master uses it for the initial states it
gives the orbit FMUs, for the O-frame columns of ``results.csv`` and for the figures; the FMUs'
own conversion, position and velocity to elements, is :func:`orbatt_core.elements.rv2coe`.

Angles in rad, lengths in m, SI throughout; Vallado, *Fundamentals of Astrodynamics and
Applications*, algorithm 10 (COE2RV).
"""
import math
from typing import Sequence

import numpy as np

from .errors import NonEllipticOrbitError
from .vec import VecLike, cross


def coe2rv(el: Sequence[float], mu: float) -> tuple[np.ndarray, np.ndarray]:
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


def rot_pqw_to_ijk(i: float, raan: float, argp: float) -> np.ndarray:
    """Rotation matrix from the perifocal frame to the inertial frame, R3(−Ω)R1(−i)R3(−ω)."""
    cO, sO = math.cos(raan), math.sin(raan)
    ci, si = math.cos(i), math.sin(i)
    cw, sw = math.cos(argp), math.sin(argp)
    return np.array([
        [cO * cw - sO * sw * ci, -cO * sw - sO * cw * ci, sO * si],
        [sO * cw + cO * sw * ci, -sO * sw + cO * cw * ci, -cO * si],
        [sw * si, cw * si, ci],
    ])


def rsw_basis(r: VecLike, v: VecLike) -> np.ndarray:
    """Orbital frame O of a spacecraft as a matrix whose rows are r̂, θ̂, ĥ.

    r̂ = r/|r|, ĥ = (r×v)/|r×v|, θ̂ = ĥ×r̂ (radial, along-track, cross-track;
    SPEC §1). ``rsw_basis(r, v) @ x_N`` gives the O-frame components of x.
    The cross products are :func:`~orbatt_core.vec.cross` on plain floats (the products and
    differences of ``np.cross``, without its cost per call: results.csv takes one per orbit row).
    """
    r = np.asarray(r, dtype=float)
    v = np.asarray(v, dtype=float)
    rhat = r / np.linalg.norm(r)
    h = np.array(cross(r.tolist(), v.tolist()))
    hhat = h / np.linalg.norm(h)
    that = np.array(cross(hhat.tolist(), rhat.tolist()))
    return np.array((rhat, that, hhat))


def relative_position_rsw(r_chaser: VecLike, r_target: VecLike, v_target: VecLike) -> np.ndarray:
    """[m] chaser − target position in the target's O frame (radial, along, cross)."""
    return rsw_basis(r_target, v_target) @ (np.asarray(r_chaser, float) - np.asarray(r_target, float))
