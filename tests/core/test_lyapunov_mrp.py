"""Lyapunov MRP controller and slew estimate (orbatt_core.lyapunov_mrp) against SPEC §2.4."""
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from reference import PAPER_INERTIA, WHEEL_IS, ref_controller, ref_dcm
from orbatt_core import attitude
from orbatt_core.lyapunov_mrp import lyapunov_control, lyapunov_value, slew_time_estimate

pytestmark = pytest.mark.core

A_SKEW = np.array([[1.0, 0.2, 0.5], [0.1, 1.0, 0.5], [0.0, 0.3, 0.7]])
A_SKEW = A_SKEW / np.linalg.norm(A_SKEW, axis=0)


def random_inputs(rng, A):
    """Random consistent controller inputs: h_a chosen so that J⁻¹(h_B − A h_a) = ω."""
    def mrp_(scale=1.0):
        v = rng.normal(size=3)
        return v / np.linalg.norm(v) * math.tan(rng.uniform(0, math.pi) / 4)
    J = PAPER_INERTIA - A @ np.diag(WHEEL_IS) @ A.T
    sigma, sigma_ref = mrp_(), mrp_()
    omega = rng.normal(scale=0.1, size=3)
    omega_ref = rng.normal(scale=0.05, size=3)
    h_b = rng.normal(scale=0.5, size=3)
    h_a = np.linalg.solve(A, h_b - J @ omega)
    g_e = rng.normal(scale=1e-3, size=3)
    return sigma, omega, h_b, h_a, sigma_ref, omega_ref, g_e


@pytest.mark.parametrize("A", [np.eye(3), A_SKEW], ids=["A=I", "A skew"])
@pytest.mark.parametrize("saturate", [False, True])
def test_torque_formula_random_inputs(A, saturate):
    rng = np.random.default_rng(30)
    body = attitude.make_wheel_body(PAPER_INERTIA, WHEEL_IS, A, need_axis_inverse=True)
    k1, k2, tmax = 1.3, 2.7, 0.6
    clipped = 0
    for _ in range(300):
        sigma, omega, h_b, h_a, sigma_ref, omega_ref, g_e = random_inputs(rng, A)
        out = lyapunov_control(body, k1, k2, sigma, omega, h_b, sigma_ref, omega_ref, g_e, tmax, saturate)
        g, ds, phi, ts = ref_controller(PAPER_INERTIA, WHEEL_IS, A, k1, k2, sigma, omega, h_b,
                                        sigma_ref, omega_ref, g_e, tmax, saturate)
        assert np.allclose(out.wheel_torque, g, rtol=1e-11, atol=1e-14)
        assert np.allclose(out.sigma_err, ds, rtol=1e-11, atol=1e-14)
        assert out.attitude_error == pytest.approx(phi, rel=1e-12, abs=1e-14)
        assert out.slew_time == pytest.approx(ts, rel=1e-12)
        clipped += int(np.any(np.abs(g) >= tmax))
    # the random inputs exercise the saturation (and its absence)
    assert 30 < clipped < 270
    if not saturate:
        assert np.max(np.abs(out.wheel_torque)) > 0.0


def test_no_clipping_when_torque_max_is_zero():
    body = attitude.make_wheel_body(PAPER_INERTIA, WHEEL_IS, np.eye(3), need_axis_inverse=True)
    out = lyapunov_control(body, 1.0, 2.0, (0.3, -0.4, 0.5), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                           (0.0, 0.0, 0.0), torque_max=0.0, saturate=True)
    assert np.allclose(out.wheel_torque, [0.3, -0.4, 0.5], rtol=1e-15)
    assert out.slew_time == 0.0


def test_slew_time_estimate_bang_bang():
    """Rest-to-rest bang-bang about one axis: accelerate half the angle, decelerate the other half:
    Φ/2 = ½ (g/I) (t/2)² ⇒ t = 2√(IΦ/g)."""
    I, g, phi = 2.0, 0.1, math.radians(60)
    t = slew_time_estimate(phi, I, g)
    assert 0.5 * (g / I) * (t / 2) ** 2 == pytest.approx(phi / 2, rel=1e-14)
    assert slew_time_estimate(-phi, I, g) == t


def test_lyapunov_value_formula():
    body = attitude.make_wheel_body(PAPER_INERTIA, WHEEL_IS, np.eye(3))
    ds, dw = np.array([0.1, 0.2, -0.3]), np.array([0.01, -0.02, 0.03])
    J = PAPER_INERTIA - np.diag(WHEEL_IS)
    assert lyapunov_value(body, 1.5, ds, dw) == pytest.approx(
        0.5 * dw @ J @ dw + 3.0 * math.log(1 + ds @ ds), rel=1e-14)


def test_closed_loop_lyapunov_rate_is_minus_k2_omega_squared():
    """With the commanded torques, dV/dt along the continuous dynamics is −k2|δω|²
    (σ_ref = 0, ω_ref = 0). dV/dt is evaluated by the chain rule from the dynamics
    written in the test: J ω̇ = h_B × ω + g_e − A g_a, σ̇ = ¼[(1−σ²)I + 2σ̃ + 2σσᵀ]ω."""
    rng = np.random.default_rng(31)
    for A in (np.eye(3), A_SKEW):
        body = attitude.make_wheel_body(PAPER_INERTIA, WHEEL_IS, A, need_axis_inverse=True)
        J = PAPER_INERTIA - A @ np.diag(WHEEL_IS) @ A.T
        k1, k2 = 1.0, 2.0
        for _ in range(100):
            sigma, omega, h_b, h_a, _, _, g_e = random_inputs(rng, A)
            g_a = np.array(lyapunov_control(body, k1, k2, sigma, omega, h_b, (0, 0, 0), (0, 0, 0), g_e).wheel_torque)
            wdot = np.linalg.solve(J, np.cross(h_b, omega) + g_e - A @ g_a)
            s2 = sigma @ sigma
            sdot = 0.25 * ((1 - s2) * omega + 2 * np.cross(sigma, omega) + 2 * sigma * (sigma @ omega))
            Vdot = omega @ J @ wdot + 2 * k1 * 2 * (sigma @ sdot) / (1 + s2)
            assert Vdot == pytest.approx(-k2 * omega @ omega, rel=1e-9, abs=1e-15)


def test_rate_reference_is_expressed_in_B():
    """δω = ω − [BR]ω_R: a body that tracks R exactly (σ = σ_R, ω = ω_R) has zero rate error,
    and for a rotated reference the error uses [BR] (checked against scipy)."""
    body = attitude.make_wheel_body(PAPER_INERTIA, WHEEL_IS, np.eye(3), need_axis_inverse=True)
    s = np.array([0.2, 0.1, -0.3])
    w_ref = np.array([0.01, 0.02, -0.03])
    out = lyapunov_control(body, 0.0, 1.0, s, w_ref, (0.0, 0.0, 0.0), s, w_ref)
    assert np.allclose(out.wheel_torque, 0.0, atol=1e-17)
    s_r = np.array([-0.1, 0.3, 0.2])
    w = np.array([0.05, 0.0, 0.01])
    out = lyapunov_control(body, 0.0, 1.0, s, w, (0.0, 0.0, 0.0), s_r, w_ref)
    BR = ref_dcm(s) @ ref_dcm(s_r).T
    assert np.allclose(out.wheel_torque, w - BR @ w_ref, atol=1e-15)
    sigma_br = Rotation.from_matrix(BR.T).as_mrp()        # scipy's short-set MRP of [BR]
    assert np.allclose(out.sigma_err, sigma_br, atol=1e-13)


@pytest.mark.parametrize("saturate", [True, False])
def test_non_finite_input_raises_instead_of_clipping(saturate):
    """min/max clipping would turn NaN into +torque_max: the core must refuse first."""
    from orbatt_core.errors import NonFiniteError
    body = attitude.make_wheel_body(PAPER_INERTIA, WHEEL_IS, np.eye(3), need_axis_inverse=True)
    with pytest.raises(NonFiniteError, match="wheel torque is not finite"):
        lyapunov_control(body, 1.0, 2.0, (0.1, 0.0, 0.0), (math.nan, 0.0, 0.0), (0.0, 0.0, 0.0),
                         (0.0, 0.0, 0.0), torque_max=0.1, saturate=saturate)


@pytest.mark.parametrize("A", [np.eye(3), A_SKEW], ids=["A=I", "A skew"])
def test_written_out_law_is_the_composed_one_to_the_bit(A):
    """lyapunov_control's written-out path (ω_R = 0) equals lyapunov_control_parts (relative_mrp,
    finish_control, ...) in every output bit: with and without saturation, slew margin and
    factor, σ_B/R switched to its short set or not, and at the near-360° shadow branch."""
    from orbatt_core.lyapunov_mrp import lyapunov_control_parts
    body = attitude.make_wheel_body(PAPER_INERTIA, WHEEL_IS, A, need_axis_inverse=True)
    rng = np.random.default_rng(7)
    shorted = branch = 0
    for i in range(4000):
        sigma, omega, h_b, _, sigma_ref, _, g_e = (tuple(float(x) for x in v) for v in random_inputs(rng, A))
        if i % 100 == 0:          # σ_R the shadow set of σ: the same attitude, denominator 0 (Φ = 360°)
            q = sum(x * x for x in sigma)
            sigma_ref = tuple(-x / q for x in sigma)
        q, rr = sum(x * x for x in sigma), sum(x * x for x in sigma_ref)
        den = 1.0 + rr * q + 2.0 * sum(a * b for a, b in zip(sigma, sigma_ref))
        branch += abs(den) < 1e-8
        args = (body, 0.5, 5.0, sigma, omega, h_b, sigma_ref, (0.0, 0.0, 0.0), g_e,
                [0.0, 0.05, 1e-4][i % 3], i % 2 == 0, [0.0, 12.5][i % 4 // 2], [1.0, 1.2][i % 3 // 2])
        got, want = lyapunov_control(*args), lyapunov_control_parts(*args)
        assert _bits(got) == _bits(want) and type(got) is type(want)
        a, b = 1.0 - rr, 1.0 - q         # the unswitched σ_B/R's norm: > 1 means to_short switched it
        raw = [(a * s - b * r) for s, r in zip(sigma, sigma_ref)]
        shorted += abs(den) >= 1e-8 and sum(x * x for x in want.sigma_err) < sum(
            (x + 2.0 * c) ** 2 for x, c in zip(raw, np.cross(sigma, sigma_ref))) / den ** 2 - 1e-12
    assert branch >= 40 and shorted > 100
    # torques whose sum overflows while each is finite: handed to finish_control, which goes on
    big = (0.0, 0.0, 0.0), (1e308, 1e308, 1e308), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    args = (body, 0.5, 1.0, (0.1, 0.0, 0.0), big[1], big[0], big[2], (0.0,) * 3, (0.0,) * 3, 0.05, True)
    got, want = lyapunov_control(*args), lyapunov_control_parts(*args)
    assert _bits(got) == _bits(want) and all(math.isfinite(x) for x in got.wheel_torque)


def _bits(x):
    """Nested tuples of floats as their hex texts: equal only when every bit is (the sign of a zero too)."""
    return tuple(_bits(v) for v in x) if isinstance(x, tuple) else float(x).hex()
