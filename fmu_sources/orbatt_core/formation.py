"""Formation slots as relative orbits: relative orbital elements, RSW offsets, guidance offsets.

Slots as free relative orbits
----------------------------------------
A slot is a *relative orbit*, given by D'Amico's quasi-nonsingular relative
orbital elements (ROE; S. D'Amico, *Autonomous Formation Flying in Low Earth
Orbit*, PhD thesis, TU Delft, 2010, ch. 2; S. D'Amico and O. Montenbruck,
"Proximity operations of formation-flying spacecraft using an
eccentricity/inclination vector separation", JGCD 29(3), 2006, §II), of the
chaser c about the target (u = M + ω, the mean argument of latitude)::

    δa = (a_c − a)/a
    δλ = (u_c − u) + (Ω_c − Ω) cos i
    δe = (e_c cos ω_c − e cos ω,  e_c sin ω_c − e sin ω)
    δi = (i_c − i,  (Ω_c − Ω) sin i)

(:func:`roe_of`; :class:`ROE` holds them times a, in m). The map back to the
chaser's elements is exact (:func:`roe_elements`). Under two-body motion
a, e, i, Ω, ω of both orbits are constant and u advances at each orbit's
mean motion, so with δa = 0 all six are constant: the slot is a free
(force-free) relative orbit of any shape (δe ≠ 0 gives the 2:1 radial /
along-track ellipse, δi the cross-track oscillation, δλ the mean
along-track offset), on a target of any eccentricity.

The guidance holds such a slot with constant offsets (:func:`roe_offsets`):
δa·a, e_c − e, δi_x, δΩ = δi_y / sin i, ω_c − ω and the mean argument of
latitude offset δu = δλ − δΩ cos i, held on the *mean* argument of latitude
(``mean_phase``, :func:`orbatt_core.guidance.desired_elements`). The slot
point at time t is the position of the orbit of those elements at the
target's mean anomaly + δu − δω: exactly the free chaser, moving (the
recorder's ``slot_error_m`` is the distance to it).

An RSW slot (:class:`RSWSlot`) is converted *exactly* to the relative orbit
that passes through it (:func:`rsw_slot_roe`): the δi vector along the
direction that puts the cross-track peak at argument of latitude φ,
δi = |δi| (sin φ, −cos φ), and δe = −k (cos φ, sin φ), whose radial motion −a δe·(cos θ, sin θ) peaks, and
whose along-track motion vanishes, at θ = φ; δa = 0 always, so every slot is
free. (k, δλ, |δi|) are solved by Newton's method so that the exact relative
position (rectilinear, in the target's O frame) is (x₀, y₀, z₀) when the
target's argument of latitude is φ. Over the rest of the orbit the slot point
moves on that relative orbit: by about ±e·|y₀| radially and along track for
an along-track slot (±3 m for 300 m at e = 0.01), and on the 2:1 ellipse of
amplitude x₀ (radial) and 2x₀ (along) for a radial offset x₀, which a free
orbit cannot hold constant. Following it costs nothing. (The first-order map
below, :func:`rsw_slot_offsets`, kept the true argument of latitude instead:
not a free orbit when e ≠ 0.)

The first-order element offsets
-------------------------------

The Naasz–Hall guidance (SPEC §2.2, :func:`orbatt_core.guidance.desired_elements`)
steers a chaser to *desired elements* = target elements + six offsets
(δa, δe, δi, δΩ, δω, δθ), with the argument of latitude locked at
θ* = θ_target + δθ. Engineers think of a slot as a place in the target's
O frame (RSW: radial, along-track, cross-track; SPEC §1). This module maps one
to the other.

The linearisation
-----------------
To first order in the offsets, the desired position minus the target's, in
the target's O frame, is (differentiating r⃗(a, e, i, Ω, ω, ν) with ν = θ − ω,
θ held; Schaub & Junkins, *Analytical Mechanics of Space Systems*, §14.6,
relative motion from orbit-element differences)::

    x (radial) = (r/a) δa − (r/p)(2ae + r cos ν) δe + (r² e sin ν / p)(δθ − δω)
    y (along)  = r (δθ + cos i · δΩ)
    z (cross)  = r (sin θ · δi − cos θ · sin i · δΩ)

(:func:`linear_rsw` evaluates it). A slot here is

* a constant radial offset ``radial_m`` (x₀),
* a constant along-track offset ``along_m`` (y₀), and
* a cross-track oscillation of amplitude ``cross_m`` (z₀) peaking when the
  target's argument of latitude is ``cross_phase_deg`` (φ):
  z = z₀ cos(θ − φ).

Setting r = a and e = 0 in the map above and solving gives
(:func:`rsw_slot_offsets`)::

    δa = x₀,   δi = (z₀/a) sin φ,   δΩ = −(z₀/a) cos φ / sin i,
    δθ = y₀/a − cos i · δΩ,   δe = δω = 0.

Validity
--------
* First order in |slot|/a: the neglected terms are O(|slot|²/a) (0.04 m for a
  500 m slot at a = 6823 km).
* Exact in the slot's shape only for a circular target: with eccentricity e,
  r/a varies by ±e over an orbit, so every component is scaled by r/a and the
  radial one gains (r² e sin ν/p)·δθ ≈ e·y₀·sin ν. The slot error of the
  conversion is therefore ≲ e·|slot| + O(|slot|²/a) (±5 m for a 500 m slot at
  e = 0.01); :func:`linear_rsw` gives the first-order shape for any e.
* sin i must not be small when z₀ cos φ ≠ 0 (δΩ has 1/sin i; the guidance
  itself refuses |sin i| < 1e-3).
* The map is refused beyond :data:`MAX_SLOT_FRACTION` of a
  (:func:`check_slot_validity`): |slot| = √(x₀² + y₀² + z₀²) ≤ 0.01·a
  (68.2 km at a = 6823 km). Reasoning: the terms the map neglects are of
  order |slot|²/a, i.e. a fraction |slot|/a of the slot itself (a slot y₀
  ahead on a circle lies at radial −y₀²/(2a), along a·sin(y₀/a), not at
  (0, y₀)); within 1 % of a they stay below 1 % of the slot (below 0.7 km at
  the limit, 4 cm for a 500 m slot), the size of the ±e·|slot| shape error
  the map already accepts for the paper's e = 0.01. Far outside it the
  offsets are meaningless: ``along_m = 1e9`` (147 times a) gives an
  along-track angle of 147 rad, which the guidance wraps, and the chaser
  flies to a point 11,656 km from the slot asked for.
* A radial offset x₀ ≠ 0 is not a force-free slot (δa changes the period):
  holding it costs continuous thrust. An along-track offset keeps δM, not δθ,
  constant in free flight, so on an eccentric target the guidance's slot and
  the free-flight motion differ by about 2e·|y₀| along track.
"""
from __future__ import annotations

import math
from typing import NamedTuple, Sequence

from .elements import Elements, mean_from_true, true_from_mean, wrap_pi
from .linalg3 import inverse3


#: [-] largest |slot| / a the first-order map is used for (see "Validity" above).
MAX_SLOT_FRACTION = 0.01

#: Names of the guidance's offsets, in the order of SPEC §2.2.
OFFSET_NAMES = ("offset_a", "offset_e", "offset_i", "offset_raan", "offset_argp", "offset_theta")


class RSWSlot(NamedTuple):
    """A formation slot in the target's O frame.

    Attributes
    ----------
    radial_m : [m] constant radial offset x₀
    along_m : [m] constant along-track offset y₀ (positive ahead of the target)
    cross_m : [m] amplitude z₀ of the cross-track oscillation
    cross_phase_deg : [deg] target argument of latitude φ at which the
        cross-track offset is +z₀ (90 = at the orbit's northernmost point)
    """
    radial_m: float = 0.0
    along_m: float = 0.0
    cross_m: float = 0.0
    cross_phase_deg: float = 90.0


def rsw_slot_offsets(slot: RSWSlot, a: float, i: float) -> tuple[float, float, float, float, float, float]:
    """The guidance's element offsets that put the slot ``slot`` around a target (a, i).

    Parameters
    ----------
    slot : RSWSlot
    a : float
        [m] target semi-major axis.
    i : float
        [rad] target inclination.

    Returns
    -------
    tuple of 6 float
        (offset_a [m], offset_e, offset_i [rad], offset_raan [rad],
        offset_argp [rad], offset_theta [rad]) — see the module docstring for
        the linearisation and its validity.

    Raises
    ------
    ValueError
        When the slot needs a node offset (z₀ cos φ ≠ 0) and |sin i| < 1e-3.
    """
    x0, y0, z0, phi_deg = (float(v) for v in slot)
    phi = math.radians(phi_deg)
    s, c = math.sin(phi), math.cos(phi)
    if abs(c) < 1e-12:                     # φ = ±90° given in degrees: no node offset
        s, c = math.copysign(1.0, s), 0.0
    d_i = z0 / a * s
    d_raan = _node_offset(-z0 / a * c, i, f"a cross-track slot with phase {phi_deg:g} deg")
    d_theta = y0 / a - math.cos(i) * d_raan
    return (x0, 0.0, d_i, d_raan, 0.0, d_theta)


def _node_offset(node: float, i: float, what: str) -> float:
    """[rad] δΩ = node / sin i for the node term ``node`` = sin i · δΩ [rad] at inclination i [rad].

    Raises ValueError (``what`` needs a node offset) when node ≠ 0 and |sin i| < 1e-3.
    """
    if node == 0.0:
        return 0.0
    if abs(math.sin(i)) < 1e-3:
        raise ValueError(f"{what} needs a node offset, undefined for inclination {math.degrees(i):.6g} deg")
    return node / math.sin(i)


def check_slot_validity(slot: RSWSlot, a: float) -> None:
    """Refuse a slot outside the range of a close formation: |slot| ≤ :data:`MAX_SLOT_FRACTION` · a.

    Parameters
    ----------
    slot : RSWSlot
    a : float
        [m] target semi-major axis.

    Raises
    ------
    ValueError
        Naming the largest distance field (``radial_m``, ``along_m`` or ``cross_m``), its value,
        |slot| [m] and the allowed range [m] (the reasoning is in the module docstring).
    """
    fields = {"radial_m": float(slot.radial_m), "along_m": float(slot.along_m), "cross_m": float(slot.cross_m)}
    size = math.sqrt(sum(v * v for v in fields.values()))
    limit = MAX_SLOT_FRACTION * a
    if not size <= limit:
        bad = [k for k, v in fields.items() if not math.isfinite(v)]
        key = bad[0] if bad else max(fields, key=lambda k: abs(fields[k]))
        raise ValueError(f"{key} = {fields[key]:g} m is outside the range of a formation slot (a close "
                         f"formation, where the relative orbital elements and the guidance's offsets are small): "
                         f"|slot| = sqrt(radial_m^2 + along_m^2 + cross_m^2) = {size:.6g} m must be "
                         f"<= {MAX_SLOT_FRACTION:g} a = {limit:.6g} m")


def linear_rsw(el_target: Elements, offsets: Sequence[float]) -> tuple[float, float, float]:
    """[m] first-order RSW position of the slot of ``offsets`` around a target.

    Parameters
    ----------
    el_target : Elements
        Target elements (SI, rad).
    offsets : sequence of 6 float
        The guidance's offsets, see :data:`OFFSET_NAMES`.

    Returns
    -------
    tuple of 3 float
        (x radial, y along, z cross) [m] from the map in the module docstring.
    """
    a, e, i, _, w, nu = el_target
    da, de, di, draan, dargp, dtheta = offsets
    p = a * (1.0 - e * e)
    r = p / (1.0 + e * math.cos(nu))
    th = w + nu
    x = (r / a) * da - (r / p) * (2.0 * a * e + r * math.cos(nu)) * de \
        + (r * r * e * math.sin(nu) / p) * (dtheta - dargp)
    y = r * (dtheta + math.cos(i) * draan)
    z = r * (math.sin(th) * di - math.cos(th) * math.sin(i) * draan)
    return (x, y, z)


class ROE(NamedTuple):
    """Relative orbital elements of a slot (D'Amico 2010, ch. 2), each times the target's a.

    Attributes
    ----------
    a_da_m : [m] a·δa, semi-major axis difference (≠ 0 is not force-free: δλ drifts)
    a_dlambda_m : [m] a·δλ, relative mean longitude (mean along-track offset)
    a_dex_m, a_dey_m : [m] a·δe, relative eccentricity vector (radial amplitude a|δe|,
        along-track amplitude 2a|δe|)
    a_dix_m, a_diy_m : [m] a·δi, relative inclination vector (cross-track amplitude a|δi|)
    """
    a_da_m: float = 0.0
    a_dlambda_m: float = 0.0
    a_dex_m: float = 0.0
    a_dey_m: float = 0.0
    a_dix_m: float = 0.0
    a_diy_m: float = 0.0


def roe_of(el_target: Elements, el_chaser: Elements) -> ROE:
    """The ROE of a chaser about a target, by their definition (module docstring).

    Parameters
    ----------
    el_target, el_chaser : Elements
        Osculating elements (SI, rad) at the same time.

    Returns
    -------
    ROE
        [m] each dimensionless ROE times the target's a; angles wrapped to (−π, π].
    """
    a, e, i, raan, w, nu = el_target
    ac, ec, ic, raanc, wc, nuc = el_chaser
    d_raan = wrap_pi(raanc - raan)
    u = mean_from_true(nu, e) + w
    uc = mean_from_true(nuc, ec) + wc
    return ROE(ac - a, a * (wrap_pi(uc - u) + d_raan * math.cos(i)),
               a * (ec * math.cos(wc) - e * math.cos(w)), a * (ec * math.sin(wc) - e * math.sin(w)),
               a * (ic - i), a * d_raan * math.sin(i))


def roe_offsets(roe: ROE, el_target: Elements) -> tuple[float, float, float, float, float, float]:
    """The guidance's constant offsets, held with ``mean_phase`` = True, of the slot ``roe``.

    Exact inverse of :func:`roe_of` (module docstring): a_c = a(1 + δa);
    e_c (cos ω_c, sin ω_c) = e (cos ω, sin ω) + δe; i_c = i + δi_x;
    Ω_c = Ω + δi_y / sin i; u_c = u + δλ − (Ω_c − Ω) cos i.

    Parameters
    ----------
    roe : ROE
        [m] the slot's ROE times a.
    el_target : Elements
        Target elements (SI, rad); only a, e, i, ω are used (constant in two-body motion).

    Returns
    -------
    tuple of 6 float
        (offset_a [m], offset_e, offset_i [rad], offset_raan [rad], offset_argp [rad],
        offset_theta [rad], the mean-argument-of-latitude offset δu), see :data:`OFFSET_NAMES`.

    Raises
    ------
    ValueError
        When δi_y ≠ 0 and |sin i| < 1e-3 (δΩ undefined), or the chaser's
        eccentricity would be 0 (ω_c undefined) or ≥ 1.
    """
    a, e, i, _, w, _ = el_target
    da, dl, dex, dey, dix, diy = (float(x) / a for x in roe)
    d_raan = _node_offset(diy, i, f"a relative inclination vector with a_diy_m = {roe.a_diy_m:g} m")
    ex, ey = e * math.cos(w) + dex, e * math.sin(w) + dey
    ec = math.hypot(ex, ey)
    if not 0.0 < ec < 1.0:
        raise ValueError(f"the slot's eccentricity vector gives a chaser eccentricity {ec:.6g} (must be in (0, 1))")
    d_w = 0.0 if dex == 0.0 and dey == 0.0 else wrap_pi(math.atan2(ey, ex) - w)
    return (a * da, ec - e if (dex or dey) else 0.0, dix, d_raan, d_w, dl - d_raan * math.cos(i))


def roe_elements(roe: ROE, el_target: Elements) -> Elements:
    """The chaser's elements on the slot ``roe`` when the target has the elements ``el_target``.

    The orbit :func:`orbatt_core.guidance.desired_elements` holds with
    :func:`roe_offsets` and ``mean_phase`` (same arithmetic).
    """
    da, de, di, d_raan, d_w, d_u = roe_offsets(roe, el_target)
    a, e, i, raan, w, nu = el_target
    m_c = mean_from_true(nu, e) + d_u - d_w
    return Elements(a + da, e + de, i + di, raan + d_raan, w + d_w, true_from_mean(m_c, e + de))


def _position(el: Elements) -> tuple[float, float, float]:
    """[m] inertial position of the elements ``el`` (perifocal → N, Vallado algorithm 10)."""
    a, e, i, raan, w, nu = el
    r = a * (1.0 - e * e) / (1.0 + e * math.cos(nu))
    th = w + nu
    cO, sO, ci, si, ct, st = math.cos(raan), math.sin(raan), math.cos(i), math.sin(i), math.cos(th), math.sin(th)
    return (r * (cO * ct - sO * st * ci), r * (sO * ct + cO * st * ci), r * st * si)


def relative_rsw(el_target: Elements, el_chaser: Elements) -> tuple[float, float, float]:
    """[m] chaser minus target position in the target's O frame (radial, along, cross), exact.

    Rectilinear, like the recorder's rel_pos columns: the rows r̂, ĥ × r̂, ĥ of the
    target at argument of latitude θ applied to r_c − r_t.
    """
    _, _, i, raan, w, nu = el_target
    pt, pc = _position(el_target), _position(el_chaser)
    d = (pc[0] - pt[0], pc[1] - pt[1], pc[2] - pt[2])
    th = w + nu
    cO, sO, ci, si, ct, st = math.cos(raan), math.sin(raan), math.cos(i), math.sin(i), math.cos(th), math.sin(th)
    rows = ((cO * ct - sO * st * ci, sO * ct + cO * st * ci, st * si),
            (-cO * st - sO * ct * ci, -sO * st + cO * ct * ci, ct * si),
            (sO * si, -cO * si, ci))
    x, y, z = (row[0] * d[0] + row[1] * d[1] + row[2] * d[2] for row in rows)
    return (x, y, z)


def _slot_roe(u: Sequence[float], a: float, s: float, c: float) -> ROE:
    """ROE of the unknowns u = (k, δλ, |δi|) of :func:`rsw_slot_roe`: δe = −k (cos φ, sin φ)."""
    return ROE(0.0, a * u[1], -a * u[0] * c, -a * u[0] * s, a * u[2] * s, -a * u[2] * c)


def rsw_slot_roe(slot: RSWSlot, el_target: Elements, tol_m: float = 1e-7) -> ROE:
    """The relative orbit through the RSW slot ``slot``, exactly (module docstring).

    δa = 0, δe = −k (cos φ, sin φ), δi = |δi| (sin φ, −cos φ), and (k, δλ, |δi|) by Newton's method
    (finite-difference Jacobian, :func:`orbatt_core.linalg3.inverse3`) such that
    :func:`relative_rsw` = (x₀, y₀, z₀) when the target's argument of latitude is φ.

    Parameters
    ----------
    slot : RSWSlot
    el_target : Elements
        Target elements (SI, rad); its ν is replaced by φ − ω.
    tol_m : float
        [m] largest residual accepted.

    Returns
    -------
    ROE

    Raises
    ------
    ValueError
        When the slot needs a node offset and |sin i| < 1e-3, or Newton's method
        does not reach ``tol_m`` in 30 iterations.
    """
    x0, y0, z0, phi_deg = (float(v) for v in slot)
    phi = math.radians(phi_deg)
    s, c = math.sin(phi), math.cos(phi)
    if abs(c) < 1e-12:                     # φ = ±90° given in degrees: no node offset
        s, c = math.copysign(1.0, s), 0.0
    a, e, i, raan, w, _ = el_target
    at = Elements(a, e, i, raan, w, phi - w)
    want = (x0, y0, z0)
    r = at.p / (1.0 + e * math.cos(at.nu))
    u = [x0 / a, y0 / r, z0 / r]            # near-circular first guess
    h = 1e-9

    def residual(v: Sequence[float]) -> tuple[float, float, float]:
        rel = relative_rsw(at, roe_elements(_slot_roe(v, a, s, c), at))
        return (rel[0] - want[0], rel[1] - want[1], rel[2] - want[2])

    for _ in range(30):
        f = residual(u)
        if max(abs(x) for x in f) <= tol_m:
            return _slot_roe(u, a, s, c)
        cols = []
        for k in range(3):
            up, um = list(u), list(u)
            up[k] += h
            um[k] -= h
            fp, fm = residual(up), residual(um)
            cols.append([(fp[j] - fm[j]) / (2.0 * h) for j in range(3)])
        jac = tuple(tuple(cols[k][j] for k in range(3)) for j in range(3))
        inv = inverse3(jac)
        u = [u[k] - sum(inv[k][j] * f[j] for j in range(3)) for k in range(3)]
    raise ValueError(f"no relative orbit found through the slot {tuple(slot)} (residual {max(map(abs, f)):.3g} m)")
