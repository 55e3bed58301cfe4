"""The slew margin (a departure from the paper): the bang-bang estimate of
paper eq. (34) times ``slew_margin_factor`` plus ``slew_margin`` [s].

Truth: eq. (34) recomputed here, bit for bit at the defaults (factor 1, margin 0 s: the paper's
algorithm); the scenario keys ``controller.slew_margin_s`` and ``controller.slew_margin_factor``
with their ranges; the FMU parameters they become, sent only when they differ from the paper's,
and refused in one line when set for an FMU that has no such parameter.
"""
import math
from pathlib import Path

import numpy as np
import pytest

from orbatt_core import ParameterError
from orbatt_core import attitude as att
from orbatt_core.lyapunov_mrp import lyapunov_control, slew_time_estimate
from orbatt_core.interfaces import MODELS, PORTS
from orbatt_core.mrp_feedback import mrp_feedback_control
from orbatt_core.ranges import check_values

from master.config.parameters import fmu_parameters, role_parameters
from master.config.scenario import load_scenario
from master.errors import FMUError, ScenarioError
from reference import PAPER_INERTIA, WHEEL_IS

pytestmark = pytest.mark.core

COUPLED = Path(__file__).resolve().parents[2] / "scenarios" / "paper_coupled.toml"
CONTROLLERS = ("LyapunovMRPController", "MRPFeedbackController")


def _paper(angle, i_max, g_max):
    """Paper eq. (34): t = 2 √(I_max Φ / g_max)."""
    return 2.0 * math.sqrt(i_max * abs(angle) / g_max)


def test_default_margin_is_the_papers_estimate_bit_for_bit():
    rng = np.random.default_rng(23)
    for _ in range(2000):
        angle, i_max, g = rng.uniform(0, math.pi), rng.uniform(0.1, 100.0), rng.uniform(1e-3, 1.0)
        assert slew_time_estimate(angle, i_max, g) == _paper(angle, i_max, g)
        assert slew_time_estimate(angle, i_max, g, 0.0, 1.0) == _paper(angle, i_max, g)
    assert slew_time_estimate(0.0, 2.0, 0.1) == 0.0


def test_margin_adds_seconds_and_factor_scales_the_estimate():
    t = _paper(0.3, 2.0, 0.1)                       # 4.899 s
    assert slew_time_estimate(0.3, 2.0, 0.1, margin=10.0) == pytest.approx(t + 10.0, rel=1e-15)
    assert slew_time_estimate(0.3, 2.0, 0.1, factor=1.5) == pytest.approx(1.5 * t, rel=1e-15)
    assert slew_time_estimate(0.3, 2.0, 0.1, 10.0, 1.5) == pytest.approx(1.5 * t + 10.0, rel=1e-15)
    assert slew_time_estimate(0.0, 2.0, 0.1, margin=7.0) == 7.0    # on target: the margin alone


@pytest.mark.parametrize("law", ["lyapunov", "pd"])
def test_both_control_laws_give_the_margin_and_nothing_else_changes(law):
    body = att.make_wheel_body(PAPER_INERTIA.tolist(), WHEEL_IS.tolist(), np.eye(3).tolist(),
                               need_axis_inverse=True)
    sigma, omega, h = (0.1, -0.2, 0.05), (0.01, 0.0, -0.02), (0.01, 0.02, 0.0)
    ref = (0.0, 0.3, 0.0)

    def run(**margin):
        if law == "lyapunov":
            return lyapunov_control(body, 1.0, 2.0, sigma, omega, h, ref, torque_max=0.1, saturate=True, **margin)
        return mrp_feedback_control(body, 1.0, 1.5, sigma, omega, h, ref, torque_max=0.1, saturate=True, **margin)

    paper, wider = run(), run(slew_margin=12.5, slew_factor=2.0)
    assert paper.slew_time == _paper(paper.attitude_error, body.i_max, 0.1)
    assert wider.slew_time == pytest.approx(2.0 * paper.slew_time + 12.5, rel=1e-15)
    assert wider[:3] == paper[:3]                   # torques, σ_B/R, Φ: untouched by the margin


@pytest.mark.parametrize("model", CONTROLLERS)
def test_the_controller_models_have_the_parameters_at_the_papers_values(model):
    ports = {p.name: p for p in PORTS[model]}
    assert (ports["slew_margin"].causality, ports["slew_margin"].unit, ports["slew_margin"].start) == \
        ("parameter", "s", 0.0)
    assert (ports["slew_margin_factor"].causality, ports["slew_margin_factor"].unit,
            ports["slew_margin_factor"].start) == ("parameter", "", 1.0)
    names = [p.name for p in PORTS[model]]
    # appended after the model's own ports: no value reference of the others moved
    assert names[-2:] == ["slew_margin", "slew_margin_factor"]
    with pytest.raises(ParameterError, match="slew_margin must be >= 0 s, got -1.0"):
        check_values(model, {"slew_margin": -1.0})
    with pytest.raises(ParameterError, match="slew_margin_factor must be >= 1, got 0.5"):
        check_values(model, {"slew_margin_factor": 0.5})


@pytest.mark.parametrize("setting, fragment", [
    ("controller.slew_margin_s=-1", "controller.slew_margin_s"),
    ("controller.slew_margin_s=4000", "controller.slew_margin_s"),
    ("controller.slew_margin_factor=0.9", "controller.slew_margin_factor"),
    ("controller.slew_margin_factor=101", "controller.slew_margin_factor"),
    ("controller.slew_margin_s=nan", "controller.slew_margin_s"),
])
def test_out_of_range_keys_are_refused_naming_the_key(setting, fragment):
    with pytest.raises(ScenarioError) as exc:
        load_scenario(COUPLED, [setting])
    msg = str(exc.value)
    assert fragment in msg and "\n" not in msg, msg


def test_the_parameters_are_sent_only_when_they_differ_from_the_papers():
    assert not {"slew_margin", "slew_margin_factor"} & set(role_parameters(load_scenario(COUPLED), "controller"))
    sc = load_scenario(COUPLED, ["controller.slew_margin_s=20", "controller.slew_margin_factor=1.25"])
    p = role_parameters(sc, "controller")
    assert (p["slew_margin"], p["slew_margin_factor"]) == (20.0, 1.25)
    only_s = role_parameters(load_scenario(COUPLED, ["controller.slew_margin_s=5"]), "controller")
    assert only_s["slew_margin"] == 5.0 and "slew_margin_factor" not in only_s
    for model in CONTROLLERS:                       # both project controllers take them by name
        units = {q.name: q.unit for q in MODELS[model].ports}
        got = fmu_parameters(sc, "controller", units, model).values
        assert (got["slew_margin"], got["slew_margin_factor"]) == (20.0, 1.25)


def test_a_margin_for_an_fmu_without_the_parameter_is_refused_in_one_line():
    units = {q.name: q.unit for q in MODELS["LyapunovMRPController"].ports
             if q.name not in ("slew_margin", "slew_margin_factor")}
    fmu_parameters(load_scenario(COUPLED), "controller", units, "old.fmu")     # default: fine, untold
    with pytest.raises(FMUError) as exc:
        fmu_parameters(load_scenario(COUPLED, ["controller.slew_margin_s=10"]), "controller", units, "old.fmu")
    msg = str(exc.value)
    assert "controller.slew_margin_s = 10.0 (from --set)" in msg and "old.fmu" in msg and "slew_margin" in msg
