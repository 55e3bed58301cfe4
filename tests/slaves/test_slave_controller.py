"""LyapunovMRPController slave, alone and in closed loop with the WheelRigidBody slave."""
import math

import numpy as np
import pytest

from reference import PAPER_INERTIA, WHEEL_IS, ref_controller
from slave_helpers import assert_init_fails, log_lines, make_slave, slave_get, slave_set
from LyapunovMRPController import LyapunovMRPController
from WheelRigidBody import WheelRigidBody

pytestmark = pytest.mark.slaves

A_SKEW = np.array([[1.0, 0.2, 0.5], [0.1, 1.0, 0.5], [0.0, 0.3, 0.7]])
A_SKEW = A_SKEW / np.linalg.norm(A_SKEW, axis=0)
INPUTS = ("sigma", "omega", "h_body", "h_wheel", "sigma_ref", "omega_ref", "ext_torque")


def _mrp(rng):
    v = rng.normal(size=3)
    return v / np.linalg.norm(v) * math.tan(rng.uniform(0, math.pi) / 4)


@pytest.mark.parametrize("saturate", [False, True])
@pytest.mark.parametrize("A", [np.eye(3), A_SKEW], ids=["A=I", "A skew"])
def test_outputs_equal_spec_formula_for_random_inputs(A, saturate):
    """g_a = A⁻¹(h_B×ω + g_e + k1δσ + k2δω), δσ by the SPEC §1 relative-MRP formula,
    δω = ω − [BR]ω_R, clipping, Φ and the slew time, all recomputed with NumPy."""
    rng = np.random.default_rng(50)
    k1, k2, tmax = 0.7, 1.9, 0.5
    s = make_slave(LyapunovMRPController, inertia=PAPER_INERTIA, wheel_inertia=WHEEL_IS, wheel_axis=A,
                   k1=k1, k2=k2, torque_max=tmax, saturate=saturate)
    J = PAPER_INERTIA - A @ np.diag(WHEEL_IS) @ A.T
    n_clipped = 0
    for _ in range(200):
        sigma, sigma_ref = _mrp(rng), _mrp(rng)
        omega, omega_ref = rng.normal(scale=0.1, size=3), rng.normal(scale=0.05, size=3)
        h_b = rng.normal(scale=0.5, size=3)
        h_a = np.linalg.solve(A, h_b - J @ omega)        # consistent: ω = J⁻¹(h_B − A h_a)
        g_e = rng.normal(scale=1e-3, size=3)
        slave_set(s, sigma=sigma, omega=omega, h_body=h_b, h_wheel=h_a, sigma_ref=sigma_ref,
                  omega_ref=omega_ref, ext_torque=g_e)
        g, ds, phi, ts = ref_controller(PAPER_INERTIA, WHEEL_IS, A, k1, k2, sigma, omega, h_b,
                                        sigma_ref, omega_ref, g_e, tmax, saturate)
        assert np.allclose(slave_get(s, "wheel_torque"), g, rtol=1e-11, atol=1e-14)
        assert np.allclose(slave_get(s, "sigma_err"), ds, rtol=1e-11, atol=1e-14)
        assert slave_get(s, "attitude_error") == pytest.approx(phi, rel=1e-12, abs=1e-14)
        assert slave_get(s, "slew_time") == pytest.approx(ts, rel=1e-12)
        n_clipped += int(np.any(np.abs(g) >= tmax))
    assert 20 < n_clipped < 180


def test_slew_time_is_available_right_after_setting_sigma_ref():
    """Direct feedthrough: outputs follow the inputs before any do_step (SPEC §2.4)."""
    s = make_slave(LyapunovMRPController, torque_max=0.1)
    assert slave_get(s, "slew_time") == 0.0
    phi = math.radians(90)
    slave_set(s, sigma_ref=(0.0, 0.0, math.tan(phi / 4)))
    i_max = max(np.linalg.eigvalsh(PAPER_INERTIA))
    assert slave_get(s, "attitude_error") == pytest.approx(phi, rel=1e-14)
    assert slave_get(s, "slew_time") == pytest.approx(2 * math.sqrt(i_max * phi / 0.1), rel=1e-14)
    assert s.do_step(0.0, 0.1)
    assert slave_get(s, "slew_time") == pytest.approx(2 * math.sqrt(i_max * phi / 0.1), rel=1e-14)


def closed_loop(h, T, saturate, torque_max=0.1):
    body = make_slave(WheelRigidBody, "body", inertia=PAPER_INERTIA, wheel_inertia=WHEEL_IS,
                      wheel_axis=np.eye(3), sigma0=(0.3, -0.4, 0.5), omega0=(0.01, -0.02, 0.03),
                      max_substep=h)
    ctl = make_slave(LyapunovMRPController, "ctl", inertia=PAPER_INERTIA, wheel_inertia=WHEEL_IS,
                     wheel_axis=np.eye(3), k1=1.0, k2=2.0, torque_max=torque_max, saturate=saturate)
    J = PAPER_INERTIA - np.diag(WHEEL_IS)
    V, gmax = [], 0.0
    for k in range(int(round(T / h))):
        sg, w, hb, ha = (slave_get(body, n) for n in ("sigma", "omega", "h_body", "h_wheel"))
        V.append(0.5 * w @ J @ w + 2.0 * 1.0 * math.log(1.0 + sg @ sg))   # σ_ref = 0: δσ = σ, δω = ω
        slave_set(ctl, sigma=sg, omega=w, h_body=hb, h_wheel=ha)
        g = slave_get(ctl, "wheel_torque")
        gmax = max(gmax, np.max(np.abs(g)))
        slave_set(body, wheel_torque=g)
        assert body.do_step(k * h, h)
        assert ctl.do_step(k * h, h)
    sg = slave_get(body, "sigma")
    slave_set(ctl, sigma=sg, omega=slave_get(body, "omega"), h_body=slave_get(body, "h_body"))
    return np.array(V), 4 * math.atan(np.linalg.norm(sg)), slave_get(ctl, "attitude_error"), gmax


def test_unsaturated_closed_loop_lyapunov_decreases_and_converges():
    """SPEC §4 attitude-only test, saturate = false, communication step 0.05 s (the controller
    is sampled; with 0.25 s V already rises on the first step). V = ½δωᵀJδω + 2k1 ln(1+δσᵀδσ)
    is recomputed from the outputs with J = I − A I_s Aᵀ; it must never increase by more than
    round-off (1e-15 V0), and the attitude error must be < 1e-6 rad after 600 s."""
    V, err, err_ctl, gmax = closed_loop(0.05, 600.0, saturate=False)
    assert gmax > 0.1                       # really unsaturated w.r.t. the paper's 0.1 N·m
    assert np.max(np.diff(V)) <= 1e-15 * V[0]
    assert V[-1] < 1e-20 * V[0]
    assert err < 1e-6 and err_ctl < 1e-6
    # it started from the SPEC §4 state (Φ0 = 4 atan|σ0| ≈ 141°)
    s0, w0 = np.array([0.3, -0.4, 0.5]), np.array([0.01, -0.02, 0.03])
    J = PAPER_INERTIA - np.diag(WHEEL_IS)
    assert V[0] == pytest.approx(0.5 * w0 @ J @ w0 + 2.0 * math.log(1.0 + s0 @ s0), rel=1e-12)


def test_saturated_closed_loop_converges_with_clipped_torques():
    V, err, _, gmax = closed_loop(0.05, 600.0, saturate=True)
    assert gmax == pytest.approx(0.1, rel=1e-15)
    assert err < 1e-6


# ------------------------------------------------------------------ bad input
def test_singular_wheel_axis_matrix_fails_initialisation():
    s = LyapunovMRPController(instance_name="axes")
    slave_set(s, wheel_axis=[[1.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    assert_init_fails(s, "LyapunovMRPController 'axes': wheel_axis matrix A is singular")


@pytest.mark.parametrize("saturate", [True, False])
def test_non_finite_input_is_an_error_not_a_nan_output(saturate):
    """A NaN measurement must not become a torque: before the fix in lyapunov_mrp.py, clipping
    (min/max) silently turned NaN into +torque_max on every wheel. The read logs the error and
    keeps the last valid outputs; the next do_step fails with the same message."""
    s = make_slave(LyapunovMRPController, "nan", saturate=saturate)
    before = slave_get(s, "wheel_torque")
    slave_set(s, omega=(math.nan, 0.0, 0.0))
    after = slave_get(s, "wheel_torque")
    assert np.all(np.isfinite(after)) and np.array_equal(after, before)
    msg = "LyapunovMRPController 'nan': wheel torque is not finite"
    assert any(msg in m for m in log_lines(s))
    assert s.do_step(0.0, 0.1) is False
    assert sum(msg in m for m in log_lines(s)) >= 2
    # valid inputs again: the controller recovers
    slave_set(s, omega=(0.0, 0.0, 0.0))
    assert s.do_step(0.1, 0.1) is True
