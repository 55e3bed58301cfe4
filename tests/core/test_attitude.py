"""Wheel rigid-body dynamics (orbatt_core.attitude) against an independent integration.

Reference: the same physics written in another form — Euler's equation for a
gyrostat, J ω̇ = (Jω + A h_a) × ω + g_e − A g_a, ḣ_a = g_a, and DCM kinematics
Ċ = −[ω̃]C — integrated with scipy DOP853.
"""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from reference import PAPER_INERTIA, WHEEL_IS, ref_dcm
from orbatt_core import attitude
from orbatt_core.errors import NonFiniteError, SingularMatrixError

pytestmark = pytest.mark.core

A_SKEW = np.array([[1.0, 0.0, 0.6], [0.0, 1.0, 0.6], [0.0, 0.0, 0.6]])   # non-orthogonal axes
A_SKEW = A_SKEW / np.linalg.norm(A_SKEW, axis=0)


def tilde(x):
    return np.array([[0, -x[2], x[1]], [x[2], 0, -x[0]], [-x[1], x[0], 0]])


def test_mass_properties():
    body = attitude.make_wheel_body(PAPER_INERTIA, WHEEL_IS, A_SKEW, need_axis_inverse=True)
    J = PAPER_INERTIA - A_SKEW @ np.diag(WHEEL_IS) @ A_SKEW.T
    assert np.allclose(body.J, J, atol=1e-15)
    assert np.allclose(np.array(body.Jinv) @ J, np.eye(3), atol=1e-13)
    assert np.allclose(np.array(body.Ainv) @ A_SKEW, np.eye(3), atol=1e-13)
    assert body.i_max == pytest.approx(max(np.linalg.eigvalsh(PAPER_INERTIA)), rel=1e-14)


def test_momenta_rates_and_energy_definitions():
    body = attitude.make_wheel_body(PAPER_INERTIA, WHEEL_IS, A_SKEW)
    w = np.array([0.01, -0.02, 0.03])
    ws = np.array([100.0, -50.0, 20.0])
    h_b, h_a = attitude.initial_momenta(body, w, ws)
    # h_B = I ω + A I_s ω_s, h_a = I_s (ω_s + Aᵀω)
    assert np.allclose(h_b, PAPER_INERTIA @ w + A_SKEW @ (WHEEL_IS * ws), rtol=1e-14, atol=1e-16)
    assert np.allclose(h_a, WHEEL_IS * (ws + A_SKEW.T @ w), rtol=1e-14)
    assert np.allclose(attitude.body_rate(body, h_b, h_a), w, rtol=1e-12)
    assert np.allclose(attitude.wheel_speeds(body, h_a, w), ws, rtol=1e-12)
    # T = ½ωᵀIω + ω·A I_s ω_s + ½ Σ I_s ω_s² (body with wheels, expanded form)
    T = 0.5 * w @ PAPER_INERTIA @ w + w @ A_SKEW @ (WHEEL_IS * ws) + 0.5 * np.sum(WHEEL_IS * ws ** 2)
    assert attitude.kinetic_energy(body, h_b, h_a) == pytest.approx(T, rel=1e-13)


def _reference(body_I, Is, A, sigma0, w0, ws0, g_a, g_e, T):
    J = body_I - A @ np.diag(Is) @ A.T
    Jinv = np.linalg.inv(J)
    h_a0 = Is * (ws0 + A.T @ w0)

    def rhs(t, y):
        C = y[:9].reshape(3, 3)
        w = y[9:12]
        h_a = y[12:]
        wd = Jinv @ (np.cross(J @ w + A @ h_a, w) + g_e - A @ g_a)
        return np.concatenate(((-tilde(w) @ C).ravel(), wd, g_a))

    y0 = np.concatenate((ref_dcm(sigma0).ravel(), w0, h_a0))
    sol = solve_ivp(rhs, (0, T), y0, method="DOP853", rtol=1e-12, atol=1e-14)
    y = sol.y[:, -1]
    return y[:9].reshape(3, 3), y[9:12], y[12:]


@pytest.mark.parametrize("A", [np.eye(3), A_SKEW], ids=["A=I", "A skew"])
def test_integrate_matches_independent_gyrostat_equations(A):
    body = attitude.make_wheel_body(PAPER_INERTIA, WHEEL_IS, A)
    sigma0 = np.array([0.3, -0.4, 0.5])
    w0 = np.array([0.1, -0.2, 0.3])        # fast enough to pass the shadow-set switch
    ws0 = np.array([50.0, -30.0, 10.0])
    g_a = np.array([0.01, -0.02, 0.005])
    g_e = np.array([1e-3, 2e-3, -1e-3])
    T = 60.0
    h_b, h_a = attitude.initial_momenta(body, w0, ws0)
    s = tuple(sigma0)
    for _ in range(30):                     # 30 communication steps of 2 s, 0.02 s substeps
        s, h_b, h_a = attitude.integrate(body, s, h_b, h_a, g_a, g_e, T / 30, 0.02)
        assert s[0] ** 2 + s[1] ** 2 + s[2] ** 2 <= 1.0 + 1e-15
    C_ref, w_ref, ha_ref = _reference(PAPER_INERTIA, WHEEL_IS, A, sigma0, w0, ws0, g_a, g_e, T)
    assert np.allclose(ref_dcm(s), C_ref, atol=1e-9)
    assert np.allclose(attitude.body_rate(body, h_b, h_a), w_ref, atol=1e-10)
    assert np.allclose(h_a, ha_ref, atol=1e-12)


def test_inertial_momentum_constant_without_external_torque():
    body = attitude.make_wheel_body(PAPER_INERTIA, WHEEL_IS, np.eye(3))
    h_b, h_a = attitude.initial_momenta(body, (0.05, -0.1, 0.2), (10.0, 0.0, -10.0))
    s = (0.3, -0.4, 0.5)
    H0 = np.array(attitude.inertial_momentum(s, h_b))
    assert np.allclose(H0, ref_dcm(s).T @ np.array(h_b), atol=1e-15)
    for k in range(200):
        g_a = (0.01 * math.sin(0.3 * k), 0.01 * math.cos(0.2 * k), -0.01 * math.sin(0.1 * k))
        s, h_b, h_a = attitude.integrate(body, s, h_b, h_a, g_a, (0.0, 0.0, 0.0), 0.5, 0.05)
    H = np.array(attitude.inertial_momentum(s, h_b))
    assert np.linalg.norm(H - H0) / np.linalg.norm(H0) < 1e-10


def test_substeps_are_equal_and_bounded():
    """integrate(dt, max_substep) is n equal RK4 steps with n = ceil(dt / max_substep)."""
    body = attitude.make_wheel_body(PAPER_INERTIA, WHEEL_IS, np.eye(3))
    s0, hb0, ha0 = (0.1, 0.2, 0.3), (0.1, -0.1, 0.2), (0.0, 0.01, 0.0)
    g = (0.01, 0.0, -0.01)
    out = attitude.integrate(body, s0, hb0, ha0, g, (0.0, 0.0, 0.0), 1.0, 0.3)
    s, hb, ha = s0, hb0, ha0
    for _ in range(4):
        s, hb, ha = attitude.rk4_step(body, s, hb, ha, g, (0.0, 0.0, 0.0), 0.25)
    assert out == (s, hb, ha)
    assert attitude.integrate(body, s0, hb0, ha0, g, (0.0, 0.0, 0.0), 0.0, 0.3) == (s0, hb0, ha0)



def _bits(x):
    """Nested tuples of floats as their hex texts: equal only when every bit is (the sign of a zero too)."""
    return tuple(_bits(v) for v in x) if isinstance(x, tuple) else float(x).hex()


def _rk4_of_derivatives(body, s, hb, ha, g, ge, dt):
    """The RK4 step of attitude.derivatives, written plainly (h_a advanced exactly: ḣ_a = g)."""
    def along(x, k, c):
        return tuple(xi + c * ki for xi, ki in zip(x, k))
    mid = along(ha, g, 0.5 * dt)
    k1 = attitude.derivatives(body, s, hb, ha, g, ge)
    k2 = attitude.derivatives(body, along(s, k1[0], 0.5 * dt), along(hb, k1[1], 0.5 * dt), mid, g, ge)
    k3 = attitude.derivatives(body, along(s, k2[0], 0.5 * dt), along(hb, k2[1], 0.5 * dt), mid, g, ge)
    k4 = attitude.derivatives(body, along(s, k3[0], dt), along(hb, k3[1], dt), along(ha, g, dt), g, ge)
    d6 = dt / 6.0
    n = tuple(x + d6 * (a + 2.0 * b + 2.0 * c + d) for x, a, b, c, d in zip(s, k1[0], k2[0], k3[0], k4[0]))
    hb1 = tuple(x + d6 * (a + 2.0 * b + 2.0 * c + d) for x, a, b, c, d in zip(hb, k1[1], k2[1], k3[1], k4[1]))
    q = n[0] * n[0] + n[1] * n[1] + n[2] * n[2]
    return ((tuple(-x / q for x in n) if q > 1.0 else n), hb1, along(ha, g, dt)), q > 1.0


@pytest.mark.parametrize("axes", [np.eye(3), A_SKEW], ids=["orthogonal", "skew"])
def test_rk4_step_is_the_rk4_of_derivatives_to_the_bit(axes):
    """rk4_step's written-out stages are derivatives' arithmetic in its order: equal to the last
    bit over random states and step lengths, the shadow switch taken in some of them."""
    body = attitude.make_wheel_body(PAPER_INERTIA, WHEEL_IS, axes)
    rng = np.random.default_rng(24)
    switched = 0
    for _ in range(3000):
        s, hb, ha, g, ge = (tuple(float(x) for x in rng.uniform(-0.7, 0.7, 3)) for _ in range(5))
        dt = float(rng.choice([0.5, 0.1, 3.7, 60.0]))
        want, switch = _rk4_of_derivatives(body, s, hb, ha, g, ge, dt)
        assert _bits(attitude.rk4_step(body, s, hb, ha, g, ge, dt)) == _bits(want)
        switched += switch
    assert 100 < switched < 2900
# ------------------------------------------------------------------ bad input
def test_singular_inertia_refused():
    with pytest.raises(SingularMatrixError, match="inertia matrix is not positive definite"):
        attitude.make_wheel_body(np.zeros((3, 3)), WHEEL_IS, np.eye(3))
    with pytest.raises(SingularMatrixError, match="not symmetric"):
        attitude.make_wheel_body([[1, 0.1, 0], [0, 1, 0], [0, 0, 1]], WHEEL_IS, np.eye(3))
    with pytest.raises(SingularMatrixError, match="J = I − A I_s Aᵀ is singular"):
        attitude.make_wheel_body(np.eye(3) * 0.005, WHEEL_IS, np.eye(3))
    with pytest.raises(SingularMatrixError, match="wheel_inertia must be > 0"):
        attitude.make_wheel_body(PAPER_INERTIA, (0.005, 0.0, 0.005), np.eye(3))
    with pytest.raises(NonFiniteError):
        attitude.make_wheel_body(PAPER_INERTIA * math.nan, WHEEL_IS, np.eye(3))


def test_singular_wheel_axes_refused_only_when_inverted():
    A = np.array([[1.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]])   # two wheels on x
    attitude.make_wheel_body(PAPER_INERTIA, WHEEL_IS, A)                 # dynamics does not invert A
    with pytest.raises(SingularMatrixError, match="wheel_axis matrix A is singular"):
        attitude.make_wheel_body(PAPER_INERTIA, WHEEL_IS, A, need_axis_inverse=True)


def test_non_finite_state_raises():
    body = attitude.make_wheel_body(PAPER_INERTIA, WHEEL_IS, np.eye(3))
    with pytest.raises(NonFiniteError, match="non-finite"):
        attitude.integrate(body, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                           (math.nan, 0.0, 0.0), (0.0, 0.0, 0.0), 1.0, 0.5)
