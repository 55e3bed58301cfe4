"""Thruster errors (orbatt_core.thruster).

Truth: geometry and arithmetic independent of the implementation — the angle between the
actual and the nominal axis (and ΔV) is the configured misalignment, computed here with
NumPy's arccos of the normalised dot product; the azimuth's zero and 90° directions for
the paper's T = x̂_B; |ΔV| scales by (1 + s); the minimum impulse bit fires at and above
m|u|t_t = I_min and not below; and the scenario keys are range-checked and refused in one
line where they cannot act.
"""
import math
from pathlib import Path

import numpy as np
import pytest

from orbatt_core.errors import CoreError
from orbatt_core.mrp import mrp_to_dcm
from orbatt_core.pointing import thruster_axis_inertial
from orbatt_core.thruster import ThrusterErrors, fires, misaligned_axis, thrust_accel
from orbatt_core.vec import angle_between

pytestmark = pytest.mark.core

COUPLED = Path(__file__).resolve().parents[2] / "scenarios" / "paper_coupled.toml"
AXES = [(1.0, 0.0, 0.0), (0.0, 0.0, 2.0), (0.3, -0.8, 0.5), (1.0, 1.0, 1.0)]


def _angle(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.arccos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1.0, 1.0)))


@pytest.mark.parametrize("T", AXES)
@pytest.mark.parametrize("alpha_deg", [0.1, 0.5, 2.0, 20.0])
@pytest.mark.parametrize("phi_deg", [0.0, 37.0, 90.0, 200.0])
def test_misaligned_axis_is_the_configured_angle_from_the_nominal(T, alpha_deg, phi_deg):
    t_a = misaligned_axis(T, math.radians(alpha_deg), math.radians(phi_deg))
    assert np.linalg.norm(t_a) == pytest.approx(1.0, abs=1e-15)
    assert math.degrees(_angle(t_a, T)) == pytest.approx(alpha_deg, rel=1e-9)


def test_azimuth_zero_tilts_toward_y_and_ninety_toward_z_for_the_x_axis():
    a = math.radians(3.0)
    assert misaligned_axis((1.0, 0.0, 0.0), a, 0.0) == pytest.approx((math.cos(a), math.sin(a), 0.0), abs=1e-15)
    assert misaligned_axis((1.0, 0.0, 0.0), a, math.pi / 2) == pytest.approx((math.cos(a), 0.0, math.sin(a)),
                                                                           abs=1e-15)
    assert misaligned_axis((2.0, 0.0, 0.0), 0.0, 1.0) == (1.0, 0.0, 0.0)


@pytest.mark.parametrize("T", AXES)
def test_azimuths_trace_a_cone_about_the_nominal_axis(T):
    """Opposite azimuths are 2α apart, quarter turns sqrt(2)·sin α apart in chord: e1, e2 orthonormal."""
    a = math.radians(5.0)
    p = [np.array(misaligned_axis(T, a, math.radians(phi))) for phi in (0.0, 90.0, 180.0)]
    assert _angle(p[0], p[2]) == pytest.approx(2 * a, rel=1e-9)
    assert np.linalg.norm(p[0] - p[1]) == pytest.approx(math.sqrt(2) * math.sin(a), rel=1e-9)


@pytest.mark.parametrize("sigma", [(0.0, 0.0, 0.0), (0.1, -0.3, 0.2), (-0.5, 0.4, 0.6)])
@pytest.mark.parametrize("scale", [-0.02, 0.0, 0.02, 0.3])
def test_actual_dv_direction_and_magnitude(sigma, scale):
    T, alpha, n = (1.0, 0.0, 0.0), math.radians(0.5), 3.7e-4
    a = thrust_accel(sigma, misaligned_axis(T, alpha, 0.7), n, scale)
    # independent: C^T t_a with NumPy
    C = np.array(mrp_to_dcm(sigma))
    nominal = n * (C.T @ np.array(T))
    assert np.linalg.norm(a) == pytest.approx((1.0 + scale) * n, rel=1e-12)
    assert _angle(a, nominal) == pytest.approx(alpha, rel=1e-7)
    assert angle_between(a, nominal) == pytest.approx(alpha, rel=1e-9)


def test_zero_errors_are_the_nominal_thrust():
    sigma, T, n = (0.2, -0.1, 0.4), (1.0, 0.0, 0.0), 2e-4
    ax = thruster_axis_inertial(sigma, T)
    assert thrust_accel(sigma, misaligned_axis(T, 0.0, 0.0), n, 0.0) == (n * ax[0], n * ax[1], n * ax[2])


def test_minimum_impulse_bit_fires_at_and_above_it_only():
    m, t_t, u = 128.0, 64.0, 2.0 ** -20     # binary-exact: m |u| t_t = 2**-7 N s exactly
    i_min = 2.0 ** -7
    assert fires(u, t_t, m, i_min) and fires(2 * u, t_t, m, i_min)
    assert not fires(0.99 * u, t_t, m, i_min) and not fires(u, 0.99 * t_t, m, i_min)
    assert fires(0.0, t_t, m, 0.0)           # no bit: everything fires


def test_errors_are_checked():
    assert not ThrusterErrors().active
    assert ThrusterErrors(scale_error=0.02).active and ThrusterErrors(min_impulse_bit=1e-3).active
    assert not ThrusterErrors(azimuth=1.0).active          # an azimuth alone is no misalignment
    for bad in ({"misalignment": -0.1}, {"misalignment": 2.0}, {"scale_error": -1.0},
                {"min_impulse_bit": -1.0}, {"azimuth": math.nan}):
        with pytest.raises(CoreError):
            ThrusterErrors(**bad)


def test_scenario_keys_are_ranged_and_refused_where_they_cannot_act():
    from master.config.scenario import load_scenario
    from master.errors import ScenarioError
    sc = load_scenario(COUPLED, ["spacecraft.thruster_misalignment_deg=0.5",
                                 "spacecraft.thruster_misalignment_azimuth_deg=90"])
    assert sc.spacecraft.thruster_errors == ThrusterErrors(math.radians(0.5), math.radians(90.0))
    assert not load_scenario(COUPLED).spacecraft.thruster_errors.active
    cases = {
        "spacecraft.thruster_misalignment_deg=45": r"spacecraft\.thruster_misalignment_deg.*30",
        "spacecraft.thrust_scale_error=0.8": r"spacecraft\.thrust_scale_error.*0\.5",
        "spacecraft.min_impulse_bit_N_s=-1": r"spacecraft\.min_impulse_bit_N_s",
        "spacecraft.thruster_misalignment_azimuth_deg=10": r"azimuth_deg.*only with spacecraft\.thruster_misalignment_deg",
    }
    for kv, msg in cases.items():
        with pytest.raises(ScenarioError, match=msg) as exc:
            load_scenario(COUPLED, [kv])
        assert "\n" not in str(exc.value)
    with pytest.raises(ScenarioError, match=r"thrust_scale_error.*run\.mode = \"coupled\".*guidance_only"):
        load_scenario(COUPLED, ["spacecraft.thrust_scale_error=0.02", "run.mode=guidance_only"])
    with pytest.raises(ScenarioError, match=r"min_impulse_bit_N_s.*paper algorithm.*fixed-step"):
        load_scenario(COUPLED, ["spacecraft.min_impulse_bit_N_s=0.01", "run.algorithm=fixed-step"])
