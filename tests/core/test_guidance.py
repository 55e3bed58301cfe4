"""Naasz–Hall guidance (orbatt_core.guidance) against SPEC §2.2 closed forms,
finite differences of the element conversions, and its Lyapunov function."""
import math

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from reference import MU, TARGET_ELEMENTS, ref_coe2rv, ref_gains, ref_gauss, ref_guidance, ref_rv2coe
from orbatt_core import guidance
from orbatt_core.elements import Elements, rv2coe
from orbatt_core.frames import coe2rv, rsw_basis
from orbatt_core.errors import GuidanceSingularityError
from orbatt_core.guidance import Gains, auto_gains, gauss_matrix, naasz_hall
from orbatt_core.kepler import kepler_propagate, propagate_with_accel

pytestmark = pytest.mark.core

T_T = 100.0


def max_row_norm2(el, j):
    """max over ν of |row j of G|² (SPEC rows): dense grid, then bounded refinement."""
    f = lambda nu: -float(np.sum(ref_gauss(tuple(el[:5]) + (nu,))[j] ** 2))
    nus = np.linspace(0.0, 2 * math.pi, 4001)
    k = int(np.argmin([f(n) for n in nus]))
    lo, hi = nus[max(k - 1, 0)], nus[min(k + 1, len(nus) - 1)]
    res = minimize_scalar(f, bounds=(lo, hi), method="bounded", options={"xatol": 1e-12})
    return max(-res.fun, -f(nus[k]))


def test_auto_gains_are_the_closed_forms():
    rng = np.random.default_rng(40)
    els = [TARGET_ELEMENTS] + [(rng.uniform(6700e3, 42000e3), rng.uniform(0.001, 0.6), rng.uniform(0.1, 3.0),
                                rng.uniform(0, 6.28), rng.uniform(0, 6.28), rng.uniform(0, 6.28)) for _ in range(50)]
    for el in els:
        g = auto_gains(Elements(*el), MU, T_T, 0.05)
        assert np.allclose(g.diag(), ref_gains(el, T_T), rtol=1e-13, atol=0)
        assert g.k_n == 0.05


def test_gains_match_inverse_max_row_norm_at_paper_orbit():
    """K_j ≈ 1/(t_t · max_ν |row_j G|²): exact for a, e; within 0.01 % for i, Ω, ω (SPEC §2.2).

    For the i row at ω = 90° the exact value is h²(1−e²)/(p² t_t) (max of r²cos²θ at
    cos ν = −e is p²/(1−e²)), so the closed form is high by exactly e² = 1e-4.
    """
    el = TARGET_ELEMENTS
    K = auto_gains(Elements(*el), MU, T_T, 0.0).diag()
    rel = [1.0 / (T_T * max_row_norm2(el, j)) / K[j] - 1.0 for j in range(5)]
    assert abs(rel[0]) < 1e-12 and abs(rel[1]) < 1e-12
    for j in (2, 3, 4):
        assert abs(rel[j]) <= 1e-4 * (1 + 1e-9), (j, rel[j])
    assert rel[2] == pytest.approx(-el[1] ** 2, rel=1e-6)


def test_a_and_e_gains_exact_on_other_orbits():
    for el in [(7500e3, 0.2, 1.0, 0.3, 2.0, 0.0), (26000e3, 0.7, 1.1, 4.0, 4.5, 0.0)]:
        K = auto_gains(Elements(*el), MU, T_T, 0.0).diag()
        for j in (0, 1):
            assert 1.0 / (T_T * max_row_norm2(el, j)) == pytest.approx(K[j], rel=1e-10)


def test_gauss_matrix_is_the_spec_table():
    rng = np.random.default_rng(41)
    for _ in range(50):
        el = (rng.uniform(6700e3, 42000e3), rng.uniform(0.001, 0.8), rng.uniform(0.1, 3.0),
              rng.uniform(0, 6.28), rng.uniform(0, 6.28), rng.uniform(0, 6.28))
        assert np.allclose(gauss_matrix(Elements(*el), MU), ref_gauss(el), rtol=1e-13, atol=0)


ORBITS_FD = [TARGET_ELEMENTS[:5] + (nu,) for nu in (0.0, 0.7, 2.0, 3.5, 5.5)] + [
    (12000e3, 0.3, math.radians(60), math.radians(20), math.radians(200), nu) for nu in (0.4, 2.9, 4.8)]


@pytest.mark.parametrize("el", ORBITS_FD, ids=lambda el: f"e={el[1]} nu={el[5]:.1f}")
def test_gauss_matrix_is_the_derivative_of_the_elements(el):
    """Δelements = G ΔV for a small impulse ΔV in the chaser's RSW frame:
    central difference of coe2rv → add ΔV → rv2coe, to 1e-6 of the row scale
    (the row's largest entry; for the angle and e rows at least 1 % of r/h, since
    e.g. the i row vanishes at θ = 90°)."""
    r, v = coe2rv(el, MU)
    O = rsw_basis(r, v)
    G = gauss_matrix(Elements(*el), MU)
    dv = 1e-2   # [m/s]
    for k in range(3):
        du = np.zeros(3)
        du[k] = dv
        ep = rv2coe(r, v + O.T @ du, MU)
        em = rv2coe(r, v - O.T @ du, MU)
        fd = np.array([(ep.a - em.a), (ep.e - em.e), (ep.i - em.i),
                       math.remainder(ep.raan - em.raan, 2 * math.pi),
                       math.remainder(ep.argp - em.argp, 2 * math.pi)]) / (2 * dv)
        for j in range(5):
            scale = np.max(np.abs(G[j]))
            if j > 0:
                scale = max(scale, 0.01 * np.linalg.norm(r) / np.linalg.norm(np.cross(r, v)))
            assert abs(fd[j] - G[j][k]) <= 1e-6 * scale, (j, k, fd[j], G[j][k])


def test_law_matches_independent_recomputation():
    """u = −GᵀKη with the phase law ã = a*(1 + K_n δθ)^(−2/3), offsets, clipping, in RSW and N."""
    rng = np.random.default_rng(42)
    for n in range(60):
        tel = (rng.uniform(6700e3, 9000e3), rng.uniform(0.005, 0.2), rng.uniform(0.2, 2.9),
               rng.uniform(0, 6.28), rng.uniform(0, 6.28), rng.uniform(0, 6.28))
        cel = tuple(np.array(tel) + np.array([rng.normal(0, 2e3), rng.normal(0, 1e-3), rng.normal(0, 1e-3),
                                              rng.normal(0, 1e-3), rng.normal(0, 1e-2), rng.normal(0, 1e-2)]))
        offsets = tuple(rng.normal(0, s) for s in (500.0, 1e-4, 1e-4, 1e-4, 1e-3, 1e-3)) if n % 2 else (0.0,) * 6
        k_n = (0.0, 0.05, 0.3)[n % 3]
        accel_max = (0.0, 1e-4)[n % 2]
        rt, vt = ref_coe2rv(*tel)
        rc, vc = ref_coe2rv(*cel)
        out = naasz_hall(rc, vc, rt, vt, MU, t_thrust=T_T, k_n=k_n, offsets=offsets, accel_max=accel_max)
        u, uN, errors, eta, K = ref_guidance(rc, vc, rt, vt, T_T, k_n, offsets, accel_max)
        scale = np.linalg.norm(u)
        assert scale > 0
        assert np.allclose(out.accel_rsw, u, rtol=0, atol=1e-9 * scale)
        assert np.allclose(out.accel_n, uN, rtol=0, atol=1e-9 * scale)
        assert np.allclose(out.eta, eta, rtol=1e-7, atol=1e-12)
        assert np.allclose(out.errors, errors, rtol=1e-7, atol=1e-12)
        if accel_max:
            assert np.linalg.norm(out.accel_rsw) <= accel_max * (1 + 1e-12)
    # manual gains are used as given
    K = np.array([1e-9, 1.0, 2.0, 3.0, 4.0])
    out = naasz_hall(rc, vc, rt, vt, MU, Gains(*K, 0.1))
    u, *_ = ref_guidance(rc, vc, rt, vt, k_n=0.1, K=K)
    assert np.allclose(out.accel_rsw, u, rtol=1e-9, atol=1e-15)


def test_zero_error_gives_zero_command():
    rt, vt = ref_coe2rv(*TARGET_ELEMENTS)
    out = naasz_hall(rt, vt, rt, vt, MU, t_thrust=T_T, k_n=0.05)
    assert np.all(np.array(out.accel_n) == 0.0) and np.all(np.array(out.errors) == 0.0)


def test_phase_law_lagging_chaser_lowers_its_orbit():
    """δθ = θ* − θ > 0 (chaser behind) gives ã < a*: a lower, faster orbit (SPEC §2.2)."""
    el = TARGET_ELEMENTS
    rt, vt = ref_coe2rv(*el)
    rc, vc = ref_coe2rv(*(el[:5] + (el[5] - 2.0 / 6823.0,)))
    out = naasz_hall(rc, vc, rt, vt, MU, t_thrust=T_T, k_n=0.05)
    assert out.errors[5] == pytest.approx(-2.0 / 6823.0, rel=1e-6)   # chaser minus desired
    a_tilde = el[0] * (1 + 0.05 * 2.0 / 6823.0) ** (-2 / 3)
    assert out.eta[0] == pytest.approx(ref_rv2coe(rc, vc)[0] - a_tilde, rel=1e-9)
    assert out.eta[0] > 0 and out.accel_rsw[1] < 0      # decelerate along-track


def test_lyapunov_function_decreases_under_continuous_thrust():
    """V = ½ηᵀKη decreases monotonically along a guidance-only run with continuous small thrust.

    K_n = 0 (no phase control), so the desired elements are the target's constant
    elements and V̇ = −|GᵀKη|² ≤ 0; the gains use t_t = 3000 s (small thrust, ≤ 3 mm/s²).
    The chaser is propagated with the held command over 10 s steps. V and η are
    recomputed in the test from the states (textbook rv2coe, SPEC gains), independently
    of the code. The Lyapunov identity V̇ = −|GᵀKη|² = −|a|² holds for the law's command a:
    the total decrease of V must match ∫ |a|² dt (trapezoid) to 1 %, with a the command
    naasz_hall returned (not the test's own copy of the law).
    """
    t_t, h = 3000.0, 10.0
    tel = TARGET_ELEMENTS
    cel = (tel[0] + 2000.0, tel[1] + 1e-3, tel[2] + 1e-3, tel[3] - 1e-3, tel[4] + 0.05, 0.3)
    rt, vt = ref_coe2rv(*tel)
    rc, vc = ref_coe2rv(*cel)
    K = ref_gains(tel, t_t)
    Vs, rates = [], []
    period = 2 * math.pi * math.sqrt(tel[0] ** 3 / MU)
    n = int(2 * period / h)
    for _ in range(n):
        out = naasz_hall(rc, vc, rt, vt, MU, t_thrust=t_t, k_n=0.0)
        eta = ref_guidance(rc, vc, rt, vt, t_t, 0.0)[3]      # η from the states
        Vs.append(0.5 * eta @ (K * eta))
        a = np.asarray(out.accel_rsw)
        rates.append(a @ a)            # −dV/dt = |GᵀKη|² = |a|² for the code's command a
        assert np.linalg.norm(out.accel_rsw) < 3e-3
        rc, vc = propagate_with_accel(rc, vc, out.accel_n, h, MU)
        rt, vt = kepler_propagate(rt, vt, h, MU)
    Vs = np.array(Vs)
    assert np.all(np.diff(Vs) <= 1e-12 * Vs[0]), np.max(np.diff(Vs))
    assert Vs[-1] < 0.5 * Vs[0]
    rates = np.array(rates)
    predicted = np.sum(0.5 * (rates[1:] + rates[:-1])) * h
    assert (Vs[0] - Vs[-1]) == pytest.approx(predicted, rel=1e-2)


# ------------------------------------------------------------------ bad input
def _states(chaser_el, target_el=TARGET_ELEMENTS):
    return ref_coe2rv(*chaser_el) + ref_coe2rv(*target_el)


def test_eccentricity_below_range_is_refused():
    el = (6823e3, 0.5 * guidance.E_MIN) + TARGET_ELEMENTS[2:]
    with pytest.raises(GuidanceSingularityError, match=r"chaser eccentricity .* below the guidance's range"):
        naasz_hall(*_states(el), MU, t_thrust=T_T)
    with pytest.raises(GuidanceSingularityError, match=r"desired eccentricity"):
        naasz_hall(*_states(TARGET_ELEMENTS, el), MU, t_thrust=T_T)
    with pytest.raises(GuidanceSingularityError, match=r"desired eccentricity"):
        naasz_hall(*_states(TARGET_ELEMENTS), MU, t_thrust=T_T, offsets=(0.0, -0.01, 0, 0, 0, 0))
    ok = (6823e3, 2 * guidance.E_MIN) + TARGET_ELEMENTS[2:]
    assert np.all(np.isfinite(naasz_hall(*_states(ok), MU, t_thrust=T_T).accel_n))


def test_inclination_below_range_is_refused():
    small_i = math.asin(0.5 * guidance.SIN_I_MIN)
    for i in (small_i, math.pi - small_i, 0.0):
        el = TARGET_ELEMENTS[:2] + (i,) + TARGET_ELEMENTS[3:]
        with pytest.raises(GuidanceSingularityError, match=r"inclination .* sin i below"):
            naasz_hall(*_states(el), MU, t_thrust=T_T)


def test_bad_phase_gain_and_thrust_time_refused():
    with pytest.raises(GuidanceSingularityError, match="1 \\+ k_n"):
        guidance.phase_target_sma(7e6, -2.0, 1.0)
    with pytest.raises(GuidanceSingularityError, match="t_thrust must be > 0"):
        naasz_hall(*_states(TARGET_ELEMENTS), MU, t_thrust=0.0)
