"""Refusals name their cause: the key that drives the work estimate, and a
formation slot outside the first-order map's validity with its key and allowed range.

Truth: the estimate's own arithmetic (master/config/work.py) — the key whose value makes
the estimate far larger than its default would is the cause, and it must be named first;
a key the estimate does not depend on (the longer intervals of a min) must not be named.
The slot range is the one orbatt_core/formation.py derives (|slot| <= 0.01 a).
"""
import math
import re
from pathlib import Path

import pytest

from master.config.mission import load_mission
from master.config.scenario import load_scenario
from master.config.work import estimate_work, ranked_drivers
from master.errors import ScenarioError
from orbatt_core.formation import MAX_SLOT_FRACTION, RSWSlot, check_slot_validity

pytestmark = pytest.mark.core

ROOT = Path(__file__).resolve().parents[2]
SCEN = ROOT / "scenarios"


def _refusal(name, overrides):
    with pytest.raises(ScenarioError) as info:
        load_scenario(SCEN / f"{name}.toml", overrides)
    msg = str(info.value)
    assert "\n" not in msg
    return msg


def _named(msg):
    """The keys a work message names, in order (``section.key = value``)."""
    keys = re.findall(r"\b((?:run|target|guidance|attitude|parameters\.attitude)\.[a-z_0-9]+) = ", msg)
    return [k for k in keys if k not in ("run.max_steps", "run.max_output_mb")]     # the limits


CAUSES = [  # scenario, --set, the cause (named first), keys that must not be named
    ("paper_coupled", ["guidance.t_thrust_s=1e-6"], "guidance.t_thrust_s", ["run.max_slew_s"]),
    ("paper_coupled", ["run.orbits=1e9"], "run.orbits", ["run.max_slew_s", "guidance.t_thrust_s"]),
    ("paper_coupled", ["run.record_interval_s=1e-9"], "run.record_interval_s", ["run.max_slew_s"]),
    ("paper_coupled", ["run.max_slew_s=1e-9"], "run.max_slew_s", ["guidance.t_thrust_s"]),
    ("paper_coupled", ["attitude.max_substep_s=1e-7"], "attitude.max_substep_s", ["run.max_slew_s"]),
    ("paper_coupled", ["parameters.attitude.max_substep=1e-8"], "parameters.attitude.max_substep",
     ["attitude.max_substep_s"]),
    ("paper_coupled", ['run.algorithm="fixed-step"', "run.attitude_step_s=1e-6", "run.guidance_period_s=1e-6"],
     "run.attitude_step_s", ["run.max_slew_s", "guidance.t_thrust_s"]),
    ("paper_guidance_only", ["guidance.t_thrust_s=1e-6"], "guidance.t_thrust_s", ["run.attitude_step_s"]),
    ("paper_attitude_only", ["run.duration_s=1e12"], "run.duration_s", ["run.orbits", "target.a_km"]),
]


@pytest.mark.parametrize("name, overrides, cause, absent", CAUSES, ids=[c[1][-1] for c in CAUSES])
def test_the_work_estimate_names_the_key_that_drives_it_first(name, overrides, cause, absent):
    msg = _refusal(name, overrides)
    keys = _named(msg)
    assert keys and keys[0] == cause, (keys, msg)
    assert f"driven by {cause} = " in msg, msg
    for key in absent:
        assert key not in msg, (key, msg)
    assert "above run.max_steps" in msg and "--set run.max_steps=" in msg


def test_a_tiny_thrust_interval_is_named_as_the_cause():
    """``--set guidance.t_thrust_s=1e-6`` on the coupled scenario: 1.8e11 steps, all from the
    slew-check-fire cycles that t_thrust_s shortens; run.max_slew_s (600 s, not the shortest
    interval) plays no part and is not named."""
    msg = _refusal("paper_coupled", ["guidance.t_thrust_s=1e-6"])
    assert "about 1.79e+11 communication steps" in msg
    assert "driven by guidance.t_thrust_s = 1e-06 (100 % of the steps" in msg
    assert "with its default 100" in msg
    assert _named(msg) == ["guidance.t_thrust_s", "run.orbits", "target.a_km", "target.mu_m3_s2",
                           "run.attitude_step_s", "run.record_interval_s"]


def test_the_output_estimate_names_its_cause_first():
    msg = _refusal("paper_coupled", ["run.orbits=1e5", "run.max_steps=1e12"])
    assert "MB of results" in msg and "above run.max_output_mb" in msg
    assert _named(msg)[0] == "run.orbits" and "driven by run.orbits = 100000" in msg


def test_the_formation_estimate_names_the_chasers_and_each_chasers_cause():
    """One chaser's run is under the limit, four are not: the message names the four chasers
    and, first among the keys of one chaser's run, guidance.t_thrust_s, which made it 33 times
    the default's steps (1.81e7 each, 7.25e7 for the four)."""
    with pytest.raises(ScenarioError) as info:
        load_mission(SCEN / "formation_train4.toml", ["guidance.t_thrust_s=0.01", "run.max_steps=5e7",
                                                        "run.max_output_mb=1e5"])
    msg = str(info.value)
    assert "the formation would take about 7.25e+07 communication steps (4 [[chasers]] of about 1.81e+07" in msg
    assert "each chaser's run is driven by guidance.t_thrust_s = 0.01 (99 % of the steps, 33.1x" in msg
    assert "run.max_slew_s" not in msg and _named(msg)[0] == "guidance.t_thrust_s"
    # no cause but the length of the run: the span is named first
    with pytest.raises(ScenarioError, match=r"each chaser's run is driven by run\.orbits = 16, target\.a_km"):
        load_mission(SCEN / "formation_train4.toml", ["run.max_steps=1e6"])


def test_shares_add_up_and_factors_are_against_the_defaults():
    sc = load_scenario(SCEN / "paper_coupled.toml", ["guidance.t_thrust_s=1e-6", "run.max_steps=1e12",
                                                          "run.max_output_mb=1e12"])
    w = estimate_work(sc)
    ranked = ranked_drivers(sc, w)
    by_key = {k: (share, factor) for k, share, factor in ranked}
    term_keys = {k for t in w.step_terms for k in t.keys}
    assert sum(by_key[k][0] for k in term_keys) == pytest.approx(1.0)
    assert by_key["guidance.t_thrust_s"][0] > 0.999
    default = estimate_work(load_scenario(SCEN / "paper_coupled.toml")).steps
    assert by_key["guidance.t_thrust_s"][1] == pytest.approx(w.steps / default)
    assert by_key["run.orbits"][1] == pytest.approx(1.0)
    assert "run.max_slew_s" not in by_key


# ---------------------------------------------------------------- formation slots
FORMATION = """name = "far"
[run]
orbits = 1.0
[[chasers]]
name = "lead"
slot = {slot}
"""


def _formation(tmp_path, slot, overrides=()):
    p = tmp_path / "f.toml"
    p.write_text(FORMATION.format(slot=slot))
    return load_mission(p, overrides)


def test_a_slot_far_outside_the_first_order_map_is_refused_with_its_key_and_range(tmp_path):
    with pytest.raises(ScenarioError) as info:
        _formation(tmp_path, "{ along_m = 1e9 }")
    msg = str(info.value)
    assert "[[chasers]] #1 (lead): slot.along_m = 1e+09 m is outside the range of a formation slot" in msg
    assert "must be <= 0.01 a = 68230 m" in msg and "target.a_km = 6823" in msg
    # the largest component is named; the size is the length of the whole slot
    with pytest.raises(ScenarioError, match=r"slot\.cross_m = -60000 m .* = 72111\d* m must be <= 0\.01 a"):
        _formation(tmp_path, "{ along_m = 40000.0, cross_m = -60000.0 }")
    with pytest.raises(ScenarioError, match=r"slot\.radial_m = 1e\+06 m"):
        _formation(tmp_path, "{ along_m = 300.0 }", ["chasers.lead.slot.radial_m=1e6"])


def test_slots_within_the_range_are_accepted(tmp_path):
    a = 6823e3
    edge = MAX_SLOT_FRACTION * a
    f = _formation(tmp_path, f"{{ along_m = {edge * 0.6}, cross_m = {edge * 0.8 * (1 - 1e-12)} }}")
    assert f.names == ("lead",)
    check_slot_validity(RSWSlot(along_m=500.0, cross_m=200.0), a)          # the shipped slots, far inside
    check_slot_validity(RSWSlot(radial_m=edge), a)                         # the limit itself
    with pytest.raises(ValueError, match="radial_m"):
        check_slot_validity(RSWSlot(radial_m=math.nextafter(edge, math.inf)), a)
    with pytest.raises(ValueError, match="along_m = nan"):
        check_slot_validity(RSWSlot(along_m=math.nan), a)
