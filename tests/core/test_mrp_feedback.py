"""MRP feedback (PD) controller (orbatt_core.mrp_feedback).

Truth: the closed loop it is designed for, J ᴮd/dt δω = −K δσ − P δω, checked
instant by instant through the dynamics of orbatt_core.attitude (which fixes
the sign convention g_a = −A⁻¹L); V̇ = −P|δω|²; and convergence of the SPEC §4
attitude-only scenario sampled at 0.5 s.
"""
import math
import random

import numpy as np
import pytest

from reference import ref_dcm
from orbatt_core import NonFiniteError, SingularMatrixError, attitude
from orbatt_core.lyapunov_mrp import lyapunov_control
from orbatt_core.interfaces import I3, MRP_FEEDBACK_CONTROLLER, PAPER_INERTIA
from orbatt_core.mrp import mrp_rate, prv_to_mrp, to_short
from orbatt_core.mrp_feedback import mrp_feedback_control

pytestmark = pytest.mark.core

DEFAULTS = {p.name: p.start for p in MRP_FEEDBACK_CONTROLLER}
K, P = DEFAULTS["K"], DEFAULTS["P"]
TORQUE_MAX = 0.1
SIGMA0, OMEGA0 = (0.3, -0.4, 0.5), (0.01, -0.02, 0.03)
#: wheel axes not aligned with B (columns), to exercise A⁻¹
SKEW_AXES = ((0.9, 0.1, -0.2), (0.2, 1.0, 0.1), (-0.1, 0.3, 0.95))


@pytest.fixture(scope="module")
def paper_body():
    return attitude.make_wheel_body(PAPER_INERTIA, (0.005,) * 3, I3, need_axis_inverse=True)


def _rand3(rng, scale):
    return tuple(rng.uniform(-scale, scale) for _ in range(3))


@pytest.mark.parametrize("seed", range(5))
def test_closed_loop_dynamics_and_lyapunov_rate(seed):
    rng = random.Random(seed)
    body = attitude.make_wheel_body(PAPER_INERTIA, (0.005, 0.007, 0.004), SKEW_AXES, need_axis_inverse=True)
    sigma, sigma_ref = _rand3(rng, 0.5), _rand3(rng, 0.5)
    omega, omega_ref = _rand3(rng, 0.2), _rand3(rng, 0.05)
    g_e = _rand3(rng, 1e-3)
    h_b, h_a = attitude.initial_momenta(body, omega, _rand3(rng, 200.0))
    out = mrp_feedback_control(body, K, P, sigma, omega, h_a, sigma_ref, omega_ref, g_e)
    # the plant of orbatt_core.attitude, driven by the commanded g_a
    _, dh_b, dh_a = attitude.derivatives(body, sigma, h_b, h_a, out.wheel_torque, g_e)
    w = np.array(attitude.body_rate(body, h_b, h_a))
    J, A = np.array(body.J), np.array(body.axis)
    w_dot = np.linalg.solve(J, np.array(dh_b) - A @ np.array(dh_a))
    ds = np.array(out.sigma_err)
    # ω_r = [BR]ω_R, [BR] = I + (8[σ̃]² − 4(1−σ²)[σ̃])/(1+σ²)² of σ_B/R
    s2 = ds @ ds
    sk = np.array([[0, -ds[2], ds[1]], [ds[2], 0, -ds[0]], [-ds[1], ds[0], 0]])
    dcm_br = np.eye(3) + (8 * sk @ sk - 4 * (1 - s2) * sk) / (1 + s2) ** 2
    w_r = dcm_br @ np.array(omega_ref)
    dw = w - w_r
    # ᴮd/dt δω = ω̇ − (ω̇_r − ω × ω_r) with ω_R/N constant
    d_dw = w_dot + np.cross(w, w_r)
    assert np.allclose(J @ d_dw, -K * ds - P * dw, rtol=0, atol=1e-12)
    # V = ½δωᵀJδω + 2K ln(1+δσᵀδσ): V̇ = −P|δω|²
    ds_dot = np.array(mrp_rate(tuple(ds), tuple(dw)))
    v_dot = dw @ J @ d_dw + 4 * K * (ds @ ds_dot) / (1 + s2)
    assert v_dot == pytest.approx(-P * (dw @ dw), rel=1e-9, abs=1e-15)


def test_regulation_equals_lyapunov_law_with_consistent_momentum(paper_body):
    """For ω_R = 0 and h_B = Jω + A h_a the two laws coincide (k1 = K, k2 = P)."""
    omega = (0.05, -0.1, 0.02)
    h_b, h_a = attitude.initial_momenta(paper_body, omega, (30.0, -50.0, 10.0))
    g_e = (1e-4, 0.0, -2e-4)
    a = mrp_feedback_control(paper_body, K, P, SIGMA0, omega, h_a, (0.1, 0.0, 0.2), ext_torque=g_e)
    b = lyapunov_control(paper_body, K, P, SIGMA0, omega, h_b, (0.1, 0.0, 0.2), ext_torque=g_e)
    assert np.allclose(a.wheel_torque, b.wheel_torque, rtol=1e-12, atol=1e-15)


def _attitude_only(body, saturate, step=0.5, t_end=600.0):
    sigma = SIGMA0
    h_b, h_a = attitude.initial_momenta(body, OMEGA0, (0.0, 0.0, 0.0))
    worst_torque, t_conv, t = 0.0, None, 0.0
    for _ in range(int(round(t_end / step))):
        w = attitude.body_rate(body, h_b, h_a)
        out = mrp_feedback_control(body, K, P, sigma, w, h_a, (0.0, 0.0, 0.0),
                                   torque_max=TORQUE_MAX, saturate=saturate)
        worst_torque = max(worst_torque, max(abs(x) for x in out.wheel_torque))
        t_conv = None if out.attitude_error >= 1e-6 else (t if t_conv is None else t_conv)
        sigma, h_b, h_a = attitude.integrate(body, sigma, h_b, h_a, out.wheel_torque, (0.0,) * 3, step, step)
        t += step
    w = attitude.body_rate(body, h_b, h_a)
    final = mrp_feedback_control(body, K, P, sigma, w, h_a, (0.0, 0.0, 0.0), torque_max=TORQUE_MAX)
    return final.attitude_error, math.sqrt(sum(x * x for x in w)), worst_torque, t_conv


@pytest.mark.parametrize("saturate", [True, False], ids=["saturated", "unsaturated"])
def test_attitude_only_scenario_converges_in_600s(paper_body, saturate):
    err, rate, worst_torque, t_conv = _attitude_only(paper_body, saturate)
    assert err < 1e-6, f"attitude error after 600 s: {err:.3g} rad"
    assert rate < 1e-6
    if saturate:
        assert worst_torque <= TORQUE_MAX
    else:
        assert worst_torque > TORQUE_MAX      # the unsaturated run really exceeds the limit
    assert t_conv is not None and t_conv < 300.0, f"below 1e-6 rad from t = {t_conv} s"


def test_tracking_error_of_a_constant_rate_reference_vanishes_with_the_sample_time(paper_body):
    """A spin about a fixed axis is tracked; what remains is the sample-and-hold lag, O(h)."""
    w_ref = (0.01, 0.02, -0.005)
    rate = math.sqrt(sum(x * x for x in w_ref))
    axis = tuple(x / rate for x in w_ref)
    finals = []
    for step in (0.1, 0.05):
        sigma = SIGMA0
        h_b, h_a = attitude.initial_momenta(paper_body, OMEGA0, (0.0, 0.0, 0.0))
        for k in range(int(round(200.0 / step)) + 1):
            s_ref = to_short(prv_to_mrp(axis, rate * k * step))
            w = attitude.body_rate(paper_body, h_b, h_a)
            out = mrp_feedback_control(paper_body, K, P, sigma, w, h_a, s_ref, w_ref)
            sigma, h_b, h_a = attitude.integrate(paper_body, sigma, h_b, h_a, out.wheel_torque,
                                                 (0.0,) * 3, step, step)
        finals.append(out.attitude_error)
    assert finals[1] < 1e-5
    assert finals[1] / finals[0] == pytest.approx(0.5, abs=0.05)


def test_slew_time_and_error_outputs(paper_body):
    out = mrp_feedback_control(paper_body, K, P, SIGMA0, OMEGA0, (0.0,) * 3, (0.0,) * 3,
                               torque_max=TORQUE_MAX)
    phi = 4.0 * math.atan(math.sqrt(sum(x * x for x in SIGMA0)))
    assert out.attitude_error == pytest.approx(phi, rel=1e-14)
    assert out.sigma_err == pytest.approx(SIGMA0, rel=1e-14)
    i_max = max(np.linalg.eigvalsh(np.array(PAPER_INERTIA)))
    assert out.slew_time == pytest.approx(2.0 * math.sqrt(i_max * phi / TORQUE_MAX), rel=1e-14)   # eq. 34
    assert mrp_feedback_control(paper_body, K, P, SIGMA0, OMEGA0, (0.0,) * 3, (0.0,) * 3).slew_time == 0.0


def test_singular_wheel_axes_are_refused():
    with pytest.raises(SingularMatrixError, match="wheel_axis"):
        attitude.make_wheel_body(PAPER_INERTIA, (0.005,) * 3, ((1, 0, 1), (0, 1, 0), (0, 0, 0)),
                                 need_axis_inverse=True)


@pytest.mark.parametrize("where", ["sigma", "omega", "h_wheel", "sigma_ref", "omega_ref", "ext_torque"])
def test_non_finite_input_is_an_error_not_a_clipped_torque(paper_body, where):
    args = dict(sigma=SIGMA0, omega=OMEGA0, h_wheel=(0.0,) * 3, sigma_ref=(0.0,) * 3,
                omega_ref=(0.0,) * 3, ext_torque=(0.0,) * 3)
    args[where] = (math.nan, 0.0, 0.0)
    with pytest.raises(NonFiniteError, match="not finite"):
        mrp_feedback_control(paper_body, K, P, torque_max=TORQUE_MAX, saturate=True, **args)
