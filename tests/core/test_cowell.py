"""Cowell two-body + J2 propagator (orbatt_core.cowell) against independent truth.

Truth models: exact Kepler arcs (j2 = 0), the first-order secular node
regression dΩ/dt = −(3/2) n J2 (R/p)² cos i (Vallado ch. 9), the gradient
of the J2 potential, scipy's DOP853, and the invariants of the J2 problem
(energy with the J2 potential, polar angular momentum).
"""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from reference import MU, TARGET_ELEMENTS as TARGET
from orbatt_core import IntegrationError, NonEllipticOrbitError, NonFiniteError
from orbatt_core import cowell
from orbatt_core.constants import J2_EARTH, R_EARTH
from orbatt_core.elements import rv2coe
from orbatt_core.frames import coe2rv
from orbatt_core.kepler import kepler_propagate

pytestmark = pytest.mark.core

PERIOD = 2.0 * math.pi * math.sqrt(TARGET[0] ** 3 / MU)
ZERO = (0.0, 0.0, 0.0)


@pytest.fixture(scope="module")
def state0():
    r, v = coe2rv(TARGET, MU)
    return tuple(r), tuple(v)


def _chunks(span, step):
    """Step lengths covering [0, span] with steps of at most `step`."""
    n = int(math.ceil(span / step - 1e-9))
    return [span / n] * n


@pytest.mark.parametrize("step", [60.0, 15 * PERIOD], ids=["60s-steps", "one-call"])
def test_two_body_matches_kepler_over_15_orbits(state0, step):
    r0, v0 = state0
    r, v, t, worst = r0, v0, 0.0, 0.0
    for h in _chunks(15 * PERIOD, step):
        r, v = cowell.propagate(r, v, ZERO, h, MU, 0.0, R_EARTH)
        t += h
        rk, vk = kepler_propagate(r0, v0, t, MU)
        worst = max(worst, float(np.linalg.norm(np.subtract(r, rk))))
    assert worst < 1.0, f"max |r_cowell - r_kepler| = {worst:.3g} m over 15 orbits"
    assert float(np.linalg.norm(np.subtract(v, vk))) < 1e-3


def test_raan_drift_matches_secular_j2_rate(state0):
    r, v = state0
    samples = 15 * 50
    h = 15 * PERIOD / samples
    t = np.arange(samples + 1) * h
    raan = [TARGET[3]]
    for _ in range(samples):
        r, v = cowell.propagate(r, v, ZERO, h, MU, J2_EARTH, R_EARTH)
        raan.append(rv2coe(r, v, MU).raan)
    slope = np.polyfit(t, np.unwrap(raan), 1)[0]
    a, e, i = TARGET[:3]
    p = a * (1.0 - e * e)
    n = math.sqrt(MU / a ** 3)
    expected = -1.5 * n * J2_EARTH * (R_EARTH / p) ** 2 * math.cos(i)
    rel = abs(slope / expected - 1.0)
    assert rel < 0.01, f"dRAAN/dt = {slope:.6e} rad/s, secular theory {expected:.6e} ({100 * rel:.3f}%)"


def test_accel_j2_is_gradient_of_j2_potential():
    def potential(r):
        rn = np.linalg.norm(r)
        # J2 disturbing function R_J2 = −(μ/r) J2 (R/r)² P2(z/r), a_J2 = ∇R_J2
        return -MU / rn * J2_EARTH * (R_EARTH / rn) ** 2 * 0.5 * (3.0 * (r[2] / rn) ** 2 - 1.0)

    r = np.array([4.1e6, -3.3e6, 4.7e6])
    d = 1.0
    grad = np.array([(potential(r + d * e) - potential(r - d * e)) / (2 * d) for e in np.eye(3)])
    a = np.array(cowell.accel_j2(r, MU, J2_EARTH, R_EARTH))
    assert np.allclose(a, grad, rtol=1e-7, atol=0.0)
    # oblateness pulls toward the equator: a_z opposes z above the equator
    assert a[2] < 0.0


def test_held_thrust_matches_dop853(state0):
    r0, v0 = state0
    thrust = (1e-4, -2e-4, 3e-4)

    def f(_, y):
        return [*y[3:], *cowell.acceleration(y[:3], MU, J2_EARTH, R_EARTH, thrust)]

    ref = solve_ivp(f, (0.0, PERIOD), np.r_[r0, v0], method="DOP853", rtol=1e-13, atol=1e-9)
    r, v = r0, v0
    for h in _chunks(PERIOD, 100.0):
        r, v = cowell.propagate(r, v, thrust, h, MU, J2_EARTH, R_EARTH)
    assert np.linalg.norm(np.subtract(r, ref.y[:3, -1])) < 1e-2
    assert np.linalg.norm(np.subtract(v, ref.y[3:, -1])) < 1e-5


def test_j2_invariants_energy_and_polar_momentum(state0):
    r, v = state0

    def energy(r, v):
        # E = v²/2 − U with a = ∇U, U = μ/r + R_J2 (R_J2 as in the gradient test above)
        rn = np.linalg.norm(r)
        r_j2 = -MU / rn * J2_EARTH * (R_EARTH / rn) ** 2 * 0.5 * (3.0 * (r[2] / rn) ** 2 - 1.0)
        return 0.5 * np.dot(v, v) - MU / rn - r_j2

    e0, hz0 = energy(r, v), np.cross(r, v)[2]
    r, v = cowell.propagate(r, v, ZERO, 15 * PERIOD, MU, J2_EARTH, R_EARTH)
    assert abs(energy(r, v) / e0 - 1.0) < 1e-10
    assert abs(np.cross(r, v)[2] / hz0 - 1.0) < 1e-10


def test_rkf78_is_eighth_order(state0):
    """Fixed steps (tolerances too loose to reject or shrink): error ∝ h⁸."""
    r0, v0 = coe2rv((6823e3, 0.3, 0.5, 1.0, 2.0, 0.0), MU)
    rk, _ = kepler_propagate(r0, v0, PERIOD, MU)

    def deriv(s):
        return (s[3], s[4], s[5], *cowell.acceleration(s[:3], MU, 0.0, R_EARTH))

    errors = []
    for n in (40, 80):
        y = (*r0, *v0)
        for _ in range(n):
            y = cowell._rkf78(deriv, y, PERIOD / n, 1e-1, (1e9,) * 6, h0=PERIOD / n)
        errors.append(np.linalg.norm(np.subtract(y[:3], rk)))
    order = math.log2(errors[0] / errors[1])
    assert order > 7.5, f"observed order {order:.2f}"


def test_backward_step_returns_to_start(state0):
    r0, v0 = state0
    r, v = cowell.propagate(r0, v0, ZERO, 3000.0, MU, J2_EARTH, R_EARTH)
    rb, vb = cowell.propagate(r, v, ZERO, -3000.0, MU, J2_EARTH, R_EARTH)
    assert np.linalg.norm(np.subtract(rb, r0)) < 1e-4
    assert cowell.propagate(r0, v0, ZERO, 0.0, MU, J2_EARTH, R_EARTH) == (r0, v0)


def test_rejects_non_elliptic_and_non_finite(state0):
    r0, v0 = state0
    fast = tuple(1.5 * x for x in v0)          # above escape speed
    with pytest.raises(NonEllipticOrbitError, match="not elliptic"):
        cowell.propagate(r0, fast, ZERO, 10.0, MU, J2_EARTH, R_EARTH)
    with pytest.raises(NonFiniteError):
        cowell.propagate((math.nan, 0.0, 0.0), v0, ZERO, 10.0, MU, J2_EARTH, R_EARTH)
    with pytest.raises(NonFiniteError, match="thrust"):
        cowell.propagate(r0, v0, (math.inf, 0.0, 0.0), 10.0, MU, J2_EARTH, R_EARTH)
    # a held thrust that raises the energy past zero within the step
    vhat = np.asarray(v0) / np.linalg.norm(v0)
    with pytest.raises(NonEllipticOrbitError):
        cowell.propagate(r0, v0, tuple(50.0 * vhat), 100.0, MU, J2_EARTH, R_EARTH)


@pytest.mark.parametrize("kwargs, text", [
    (dict(rtol=0.0), "rtol"), (dict(rtol=1.0), "rtol"), (dict(atol=-1.0), "atol"),
    (dict(mu=0.0), "mu"), (dict(r_eq=0.0), "r_eq"), (dict(j2=math.nan), "j2"),
])
def test_check_settings_rejects_bad_values(kwargs, text):
    args = dict(mu=MU, j2=J2_EARTH, r_eq=R_EARTH, rtol=1e-12, atol=1e-6)
    args.update(kwargs)
    with pytest.raises(IntegrationError, match=text):
        cowell.check_settings(**args)
