"""Slots as free relative orbits: D'Amico's relative orbital elements (orbatt_core.formation).

Truth: both orbits are propagated with the core's Kepler propagator
(kepler.kepler_propagate, itself tested against reference.ref_kepler_arc);
positions from elements and the target's O frame are built here with the
independent reference.ref_coe2rv and NumPy. A slot is right when (1) the exact
relative position passes through the RSW offsets asked for, (2) the chaser
placed on it and left alone stays on the guidance's slot point (a free orbit),
and (3) its ROE stay constant.
"""
import math

import numpy as np
import pytest

from reference import MU, ref_coe2rv
from orbatt_core.elements import Elements, mean_from_true, rv2coe, true_from_mean
from orbatt_core.formation import ROE, RSWSlot, relative_rsw, roe_elements, roe_of, roe_offsets, rsw_slot_roe
from orbatt_core.guidance import desired_elements
from orbatt_core.kepler import kepler_propagate, orbital_period

pytestmark = pytest.mark.core

A = 6823e3
D2R = math.pi / 180.0
SLOTS = [RSWSlot(0.0, 300.0, 0.0), RSWSlot(0.0, -150.0, 0.0), RSWSlot(0.0, -150.0, 200.0, 30.0),
         RSWSlot(20.0, 500.0, 200.0), RSWSlot(-40.0, 0.0, 100.0, 200.0)]
ECC = [0.001, 0.01, 0.1, 0.4]


def target(e, nu=0.3):
    return Elements(A, e, 28.0 * D2R, 135.0 * D2R, 90.0 * D2R, nu)


def rsw(el_t, el_c):
    """[m] chaser minus target in the target's O frame, from reference positions."""
    rt, vt = ref_coe2rv(*el_t)
    rc, _ = ref_coe2rv(*el_c)
    rhat = rt / np.linalg.norm(rt)
    hhat = np.cross(rt, vt) / np.linalg.norm(np.cross(rt, vt))
    return np.vstack((rhat, np.cross(hhat, rhat), hhat)) @ (rc - rt)


def test_kepler_equation_truth_value():
    """Vallado, Example 2-1: M = 235.4 deg, e = 0.4 gives E = 220.512074767522 deg."""
    e, big_e = 0.4, 220.512074767522 * D2R
    nu = 2.0 * math.atan(math.sqrt((1 + e) / (1 - e)) * math.tan(big_e / 2))
    assert true_from_mean(235.4 * D2R - 2 * math.pi, e) == pytest.approx(nu, abs=1e-12)
    assert mean_from_true(nu, e) == pytest.approx(235.4 * D2R - 2 * math.pi, abs=1e-12)
    for m in (-3.0, -0.2, 0.0, 1.0, 3.1, 9.0):
        for ecc in (0.0, 0.3, 0.95):
            assert mean_from_true(true_from_mean(m, ecc), ecc) == pytest.approx(m, abs=1e-11)


@pytest.mark.parametrize("e", ECC)
@pytest.mark.parametrize("slot", SLOTS)
def test_rsw_slot_passes_exactly_through_its_offsets(slot, e):
    """At the target's argument of latitude φ the relative orbit is at (x0, y0, z0) exactly; δa = 0."""
    el_t = target(e)
    roe = rsw_slot_roe(slot, el_t)
    at = el_t._replace(nu=slot.cross_phase_deg * D2R - el_t.argp)
    got = rsw(at, roe_elements(roe, at))
    assert np.allclose(got, (slot.radial_m, slot.along_m, slot.cross_m), atol=1e-6), got
    assert np.allclose(relative_rsw(at, roe_elements(roe, at)), got, atol=1e-6)
    assert roe.a_da_m == 0.0
    # the cross-track peak is at φ: a quarter orbit on, the cross-track offset is ~0 (to O(e·|slot|))
    quarter = at._replace(nu=at.nu + math.pi / 2)
    assert abs(rsw(quarter, roe_elements(roe, quarter))[2]) < 2.5 * e * 500.0 + 0.05 * slot.cross_m + 1e-3


@pytest.mark.parametrize("e", ECC)
@pytest.mark.parametrize("slot", SLOTS)
def test_the_slot_is_a_free_orbit(slot, e):
    """A chaser put on the slot and propagated with the target stays on the guidance's slot point,
    its ROE stay constant, and the relative orbit closes after one period."""
    el_t = target(e)
    roe = rsw_slot_roe(slot, el_t)
    offsets = roe_offsets(roe, el_t)
    rt0, vt0 = ref_coe2rv(*el_t)
    rc0, vc0 = ref_coe2rv(*roe_elements(roe, el_t))
    period = orbital_period(A, MU)
    rel0 = rsw(el_t, roe_elements(roe, el_t))
    for k in range(1, 49):
        dt = 2 * period * k / 48
        rt, vt = kepler_propagate(rt0, vt0, dt, MU)
        rc, vc = kepler_propagate(rc0, vc0, dt, MU)
        el_tk, el_ck = rv2coe(rt, vt, MU), rv2coe(rc, vc, MU)
        el_d, _ = desired_elements(el_tk, offsets, mean_phase=True)
        assert np.allclose(ref_coe2rv(*el_d)[0], rc, atol=1e-5), k            # slot point = free chaser
        assert np.allclose(roe_of(el_tk, el_ck), roe, atol=1e-5), k           # constant ROE
        if k in (24, 48):                                                     # after one and two periods
            assert np.allclose(rsw(el_tk, el_ck), rel0, atol=1e-5)


def test_the_first_order_true_phase_slot_is_not_free():
    """The defect fixed here: the old slot (argument-of-latitude offset alone, true phase) and the
    free chaser started on it at perigee separate by up to about 4e·|along| within an orbit (12 m for
    300 m at e = 0.01); a chaser held about the old slot swings ±2e·|along| (the 6.2 m formation_train4 had with them)."""
    el_t = target(0.01, nu=0.0)
    offsets = (0.0, 0.0, 0.0, 0.0, 0.0, 300.0 / A)
    el_d, _ = desired_elements(el_t, offsets)
    rt0, vt0 = ref_coe2rv(*el_t)
    rc0, vc0 = ref_coe2rv(*el_d)
    worst = 0.0
    for k in range(1, 49):
        dt = orbital_period(A, MU) * k / 48
        rt, vt = kepler_propagate(rt0, vt0, dt, MU)
        rc, _ = kepler_propagate(rc0, vc0, dt, MU)
        slot, _ = desired_elements(rv2coe(rt, vt, MU), offsets)
        worst = max(worst, float(np.linalg.norm(ref_coe2rv(*slot)[0] - rc)))
    assert 2 * 0.01 * 300.0 < worst < 5 * 0.01 * 300.0, worst


@pytest.mark.parametrize("roe", [ROE(0.0, 300.0, 50.0, -20.0, 100.0, 80.0), ROE(15.0, -200.0, 0.0, 0.0, 0.0, 0.0),
                                 ROE(0.0, 0.0, 100.0, 0.0, 200.0, 0.0)])
def test_roe_definition_and_its_inverse_agree(roe):
    """roe_of(target, roe_elements(roe, target)) gives back the ROE at any anomaly (δa ≠ 0 included)."""
    for nu in (0.0, 1.0, 2.5, -2.0):
        el_t = target(0.01, nu)
        assert np.allclose(roe_of(el_t, roe_elements(roe, el_t)), roe, atol=1e-6)


def test_roe_refusals():
    with pytest.raises(ValueError, match="node offset"):
        roe_offsets(ROE(a_diy_m=10.0), Elements(A, 0.01, 1e-5, 0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="eccentricity"):
        roe_offsets(ROE(a_dex_m=-0.01 * A), Elements(A, 0.01, 0.5, 0.0, 0.0, 0.0))


@pytest.mark.parametrize("e", [0.001, 0.01])
def test_projected_circular_orbit_roe(e):
    """a δe = (ρ/2)(cos φ, sin φ), a δi = ρ (sin φ, −cos φ): along/cross distance ρ = 200 m to about 4e·ρ
    (+ O(ρ²/a)), and chasers of φ = 0, 120, 240 deg 120 deg apart in that plane at any time."""
    rho, period = 200.0, orbital_period(A, MU)
    el0 = target(e, nu=0.0)
    rt0, vt0 = ref_coe2rv(*el0)
    roes = [ROE(0.0, 0.0, rho / 2 * math.cos(p), rho / 2 * math.sin(p), rho * math.sin(p), -rho * math.cos(p))
            for p in (0.0, 2 * math.pi / 3, 4 * math.pi / 3)]
    for k in range(24):
        rt, vt = kepler_propagate(rt0, vt0, period * k / 24, MU)
        el_t = rv2coe(rt, vt, MU)
        angles = []
        for roe in roes:
            rel = rsw(el_t, roe_elements(roe, el_t))
            assert abs(math.hypot(rel[1], rel[2]) - rho) < 4.5 * e * rho + 0.1, (k, rel)   # measured 4.0 e·ρ
            angles.append(math.atan2(rel[2], rel[1]))
        for a, b in zip(angles, angles[1:] + angles[:1]):
            assert abs(math.degrees((b - a) % (2 * math.pi)) - 120.0) < 300.0 * e + 0.05   # measured 249 e deg
