"""Formation slots given in the target's orbital frame, as the guidance's element offsets.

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
from typing import TYPE_CHECKING, NamedTuple, Sequence

if TYPE_CHECKING:                      # annotations only
    from .elements import Elements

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
    node = -z0 / a * c                     # = sin i · δΩ
    if node == 0.0:
        d_raan = 0.0
    elif abs(math.sin(i)) < 1e-3:
        raise ValueError(f"a cross-track slot with phase {phi_deg:g} deg needs a node offset, "
                         f"undefined for inclination {math.degrees(i):.6g} deg")
    else:
        d_raan = node / math.sin(i)
    d_theta = y0 / a - math.cos(i) * d_raan
    return (x0, 0.0, d_i, d_raan, 0.0, d_theta)


def check_slot_validity(slot: RSWSlot, a: float) -> None:
    """Refuse a slot outside the first-order map's validity: |slot| ≤ :data:`MAX_SLOT_FRACTION` · a.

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
        raise ValueError(f"{key} = {fields[key]:g} m is outside the first-order slot map's validity: "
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
