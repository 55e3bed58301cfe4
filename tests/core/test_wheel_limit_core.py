"""Wheel speed limit of the wheel rigid body (orbatt_core.attitude).

Truth: the limit itself (no wheel passes it by more than the body-reaction share I_s/J of
a substep's change), the conservation of [NB]h_B with no external torque whatever the
wheel torques, the unlimited integration bit for bit, and the torque arithmetic.
"""
import math

import numpy as np
import pytest

from reference import PAPER_INERTIA, WHEEL_IS
from orbatt_core import attitude as att

pytestmark = pytest.mark.core

EYE = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
ZERO = (0.0, 0.0, 0.0)


@pytest.fixture(scope="module")
def body():
    return att.make_wheel_body(PAPER_INERTIA.tolist(), WHEEL_IS.tolist(), EYE)


def test_torque_that_speeds_a_wheel_past_the_limit_is_cut(body):
    h_b, h_a = att.initial_momenta(body, ZERO, (50.0, -50.0, 10.0))
    # wheel 1 at 50 rad/s, limit 60: +0.1 N m for 1 s would add 20 rad/s; only 10 rad/s of room
    g = att.limit_wheel_torque(body, h_b, h_a, (0.1, 0.1, -0.1), 1.0, 60.0)
    assert g[0] == pytest.approx(0.005 * 10.0, rel=1e-12)
    assert g[1] == 0.1                              # slows wheel 2 (at -50): passes
    assert g[2] == -0.1                             # wheel 3 far from the limit: passes
    h_b, h_a = att.initial_momenta(body, ZERO, (60.0, -61.0, 0.0))
    g = att.limit_wheel_torque(body, h_b, h_a, (0.1, -0.1, 0.0), 0.5, 60.0)
    assert g == (0.0, 0.0, 0.0)                     # at and beyond the limit: nothing faster


def _limited_run(body, max_substep, limit=40.0, g=(0.1, -0.07, 0.02)):
    """120 s of 0.5-s steps with held torques: (largest |ω_s|, last ω_s, |Δ[NB]h_B|/|[NB]h_B|)."""
    sigma, (h_b, h_a) = ZERO, att.initial_momenta(body, (0.01, -0.02, 0.03), ZERO)
    hn0 = np.array(att.inertial_momentum(sigma, h_b))
    worst = 0.0
    for _ in range(240):
        sigma, h_b, h_a = att.integrate(body, sigma, h_b, h_a, g, ZERO, 0.5, max_substep, limit)
        ws = att.wheel_speeds(body, h_a, att.body_rate(body, h_b, h_a))
        worst = max(worst, max(abs(x) for x in ws))
    hn = np.array(att.inertial_momentum(sigma, h_b))
    return worst, ws, float(np.linalg.norm(hn - hn0) / np.linalg.norm(hn0))


def test_limited_run_stays_at_the_limit_and_conserves_momentum(body):
    """Unlimited, wheel 1 would reach 0.1 N m * 120 s / 0.005 kg m2 = 2400 rad/s. The cut torques
    are internal: [NB]h_B keeps to the RK4 error, which falls as the fourth power of the substep."""
    limit = 40.0
    worst, ws, drift = _limited_run(body, 0.05, limit)
    assert limit * 0.999 <= worst <= limit * (1.0 + 5e-3), worst
    assert abs(ws[0]) == pytest.approx(limit, rel=5e-3) and abs(ws[1]) == pytest.approx(limit, rel=5e-3)
    _, _, drift_half = _limited_run(body, 0.025, limit)
    assert drift_half < 1e-10 and 16.0 / 1.3 < drift / drift_half < 16.0 * 1.3, (drift, drift_half)


def test_no_limit_is_the_unlimited_integration_bit_for_bit(body):
    s0, (b0, a0) = (0.1, -0.2, 0.3), att.initial_momenta(body, (0.01, -0.02, 0.03), (5.0, 0.0, -3.0))
    g, e = (1e-3, -2e-3, 5e-4), (1e-5, 0.0, -2e-5)
    assert att.integrate(body, s0, b0, a0, g, e, 0.5, 0.25) == att.integrate(body, s0, b0, a0, g, e, 0.5, 0.25, 0.0)
    # a limit far away changes nothing either (the torques pass untouched)
    assert att.integrate(body, s0, b0, a0, g, e, 0.5, 0.25) == att.integrate(body, s0, b0, a0, g, e, 0.5, 0.25, 1e4)


def test_scenario_limit_reaches_the_attitude_fmu_only_when_set():
    from pathlib import Path

    from master.config.parameters import role_parameters
    from master.config.scenario import load_scenario
    from master.errors import ScenarioError
    coupled = Path(__file__).resolve().parents[2] / "scenarios" / "paper_coupled.toml"
    assert "wheel_speed_max" not in role_parameters(load_scenario(coupled), "attitude")
    sc = load_scenario(coupled, ["attitude.wheel_speed_max_rad_s=600"])
    assert role_parameters(sc, "attitude")["wheel_speed_max"] == 600.0
    with pytest.raises(ScenarioError, match="attitude.wheel_speed0_rad_s.*faster than attitude.wheel_speed_max_rad_s"):
        load_scenario(coupled, ["attitude.wheel_speed_max_rad_s=50", "attitude.wheel_speed0_rad_s=[60.0, 0.0, 0.0]"])


def _limit_reference(body, h_b, h_a, g_a, dt, speed_max):
    """limit_wheel_torque's rule with wheel_speeds, body_rate, min and max (its written-out form's truth)."""
    ws = att.wheel_speeds(body, h_a, att.body_rate(body, h_b, h_a))
    out = []
    for j in range(3):
        g, room = g_a[j], body.wheel_inertia[j] / dt
        if g > 0.0:
            g = min(g, max(0.0, room * (speed_max - ws[j])))
        elif g < 0.0:
            g = max(g, min(0.0, room * (-speed_max - ws[j])))
        out.append(g)
    return tuple(out)


@pytest.mark.parametrize("skew", [False, True])
def test_written_out_limit_is_the_rule_to_the_bit(skew):
    """Every branch (torque up, down, zero; wheel below, at, beyond the limit), equal to the bit."""
    axes = np.array([[1.0, 0.0, 0.6], [0.0, 1.0, 0.6], [0.0, 0.0, 0.6]]) if skew else np.eye(3)
    axes = axes / np.linalg.norm(axes, axis=0)
    b = att.make_wheel_body(PAPER_INERTIA.tolist(), WHEEL_IS.tolist(), axes.tolist())
    rng = np.random.default_rng(21)
    cut = passed = 0
    for i in range(3000):
        speeds = tuple(float(x) for x in rng.uniform(-70.0, 70.0, 3))
        if i % 10 == 0:
            speeds = (60.0, -60.0, 0.0)                          # exactly at the limit
        h_b, h_a = att.initial_momenta(b, tuple(float(x) for x in rng.normal(0, 0.01, 3)), speeds)
        g = tuple(float(x) for x in rng.normal(0, 0.1, 3))
        if i % 7 == 0:
            g = (0.0, g[1], -0.0)
        dt = float(rng.choice([0.5, 0.05, 3.0]))
        got = att.limit_wheel_torque(b, h_b, h_a, g, dt, 60.0)
        want = _limit_reference(b, h_b, h_a, g, dt, 60.0)
        assert got == want and all(math.copysign(1, x) == math.copysign(1, y) for x, y in zip(got, want))
        cut += sum(x != y for x, y in zip(got, g))
        passed += sum(x == y for x, y in zip(got, g))
    assert cut > 500 and passed > 500
