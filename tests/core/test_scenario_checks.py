"""Scenario and campaign checks (master.config): ranges, cross-field physics, work limits, pins.

No FMU is loaded: every refusal here happens when the file is read, before
anything runs. Each case is a value a careless user could type; the expected message names the file, the key and the allowed range.
"""
import dataclasses
from pathlib import Path

import pytest

from master.config.campaign import load_campaign
from master.config.pinning import split_pin
from master.config.mission import load_mission, write_pinned_scenario
from master.config.scenario import SECTIONS, load_scenario, with_algorithm
from master.config.work import estimate_work
from master.errors import CampaignError, ScenarioError
from master.fmi.resolve import resolve_pinned, sha256
from master.errors import FMUError

pytestmark = pytest.mark.core

ROOT = Path(__file__).resolve().parents[2]
COUPLED = ROOT / "scenarios" / "paper_coupled.toml"
SHIPPED = sorted((ROOT / "scenarios").glob("*.toml"))
SINGLE = [p for p in SHIPPED if "[[chasers]]" not in p.read_text()]

def _single_scenarios(path):
    """The single-chaser scenarios of a shipped file (one per chaser of a formation)."""
    return [sc for _, sc in load_mission(path).spacecraft]


REFUSED = [  # --set override, fragments of the one-line message
    ("controller.k1_N_m=-1", ["controller.k1_N_m (from --set) must be > 0 N.m, got -1.0"]),
    ("controller.k2_N_m_s=-2", ["controller.k2_N_m_s", "must be > 0 N.m.s"]),
    ("controller.torque_max_N_m=0", ["controller.torque_max_N_m", "> 0 N.m"]),
    ("guidance.k_n=-0.05", ["guidance.k_n", "must be >= 0, got -0.05"]),
    ("guidance.k_a=-1", ["guidance.k_a", ">= 0 1/s3"]),
    ("guidance.t_thrust_s=0", ["guidance.t_thrust_s", "> 0 s"]),
    ("attitude.wheel_axis=[[1,0,0],[0,2,0],[0,0,1]]", ["attitude.wheel_axis", "column 2 has length 2", "unit"]),
    ("attitude.wheel_axis=[[1,1,0],[0,0,0],[0,0,1]]", ["attitude.wheel_axis", "linearly independent"]),
    ("attitude.wheel_inertia_kg_m2=[0.005,0,0.005]", ["attitude.wheel_inertia_kg_m2[2]", "> 0 kg.m2"]),
    ("attitude.inertia_kg_m2=[[1,0.5,0],[0,1,0],[0,0,1]]", ["attitude.inertia_kg_m2", "symmetric"]),
    ("attitude.inertia_kg_m2=[[1,0,0],[0,-1,0],[0,0,1]]", ["attitude.inertia_kg_m2", "positive definite"]),
    ("attitude.inertia_kg_m2=[[0.004,0,0],[0,1,0],[0,0,1]]", ["attitude.inertia_kg_m2", "J = I"]),
    ("attitude.max_substep_s=0", ["attitude.max_substep_s", "> 0 s"]),
    ("run.mode=\"orbit\"", ["run.mode", "must be one of coupled"]),
    ("run.algorithm=\"rk4\"", ["run.algorithm", "must be one of paper"]),
    ("target.a_km=-7000", ["target.a_km", "must be > 0 km, got -7000.0"]),
    ("target.e=1.2", ["target.e", "in [0, 1)"]),
    ("target.i_deg=200", ["target.i_deg", "in [0, 180] deg"]),
    ("target.mu_m3_s2=0", ["target.mu_m3_s2", "> 0 m3/s2"]),
    ("target.mu_m3_s2=-3.986e14", ["target.mu_m3_s2", "> 0 m3/s2"]),
    ("chaser.de=0.995", ["chaser.de", "not in [0, 1)"]),
    ("chaser.di_deg=-30", ["chaser.di_deg", "[0, 180]"]),
    ("spacecraft.thruster_axis_body=[0,0,0]", ["spacecraft.thruster_axis_body", "non-zero"]),
    ("spacecraft.pointing_limit_deg=0", ["spacecraft.pointing_limit_deg", "in (0, 180] deg"]),
    ("run.orbits=-1", ["run.orbits", "> 0"]),
    ("parameters.target.mu=-3.986e14", ["parameters.target.mu must be > 0 m3/s2", "(KeplerOrbit)"]),
    ("parameters.controller.k2=-2", ["parameters.controller.k2 must be > 0 N.m.s", "(LyapunovMRPController)"]),
    ("parameters.guidance.k_n=-1", ["parameters.guidance.k_n must be >= 0"]),
    ("parameters.attitude.max_substep=0", ["parameters.attitude.max_substep must be > 0 s"]),
    ("parameters.attitude.wheel_axis[2,2]=2", ["parameters.attitude.wheel_axis column 2 has length"]),
]


def _refused(path, overrides, *fragments):
    with pytest.raises(ScenarioError) as exc:
        load_scenario(path, overrides)
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith(f"{path}: "), msg
    for f in fragments:
        assert f in msg, (f, msg)
    return msg


@pytest.mark.parametrize("override, fragments", REFUSED, ids=[o for o, _ in REFUSED])
def test_out_of_range_value_is_refused_naming_key_and_range(override, fragments):
    _refused(COUPLED, [override], *fragments)


@pytest.mark.parametrize("mu", [3.986004418e14, 3.986e14, 4.0e14, 1.0e10])
def test_orbit_inside_the_earth_is_refused_whatever_mu(mu):
    """The surface check used to apply only when mu was Earth's exact value."""
    _refused(COUPLED, [f"target.mu_m3_s2={mu}", "target.a_km=6300"], "target.a_km", "inside the Earth")
    _refused(COUPLED, [f"target.mu_m3_s2={mu}", "chaser.da_m=-500e3"], "chaser.da_m", "inside the Earth")


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_shipped_scenarios_pass_every_check(path):
    """Every shipped scenario loads with both algorithms, except that fixed-step refuses one with
    thruster errors (its ThrustGate has none), naming the key and the algorithm."""
    for sc in _single_scenarios(path):
        with_algorithm(sc, "paper")
        key = sc.spacecraft.thruster_error_key
        if key is None:
            with_algorithm(sc, "fixed-step")
        else:
            with pytest.raises(ScenarioError, match=rf"spacecraft\.{key}.*fixed-step"):
                with_algorithm(sc, "fixed-step")


def test_guidance_period_not_a_multiple_of_the_step_is_refused_at_load():
    msg = _refused(COUPLED, ["run.algorithm=\"fixed-step\"", "run.guidance_period_s=100.3"],
                   "run.guidance_period_s", "whole multiple of run.attitude_step_s (0.5 s)")
    assert "fixed-step" in msg
    _refused(ROOT / "scenarios" / "paper_guidance_only.toml",
             ["run.algorithm=\"fixed-step\"", "run.guidance_period_s=15"], "whole multiple of run.orbit_step_s")
    sc = load_scenario(COUPLED, ["run.guidance_period_s=100.3"])    # the paper algorithm does not sample
    with pytest.raises(ScenarioError, match="run.guidance_period_s"):
        with_algorithm(sc, "fixed-step")                            # --algorithm fixed-step re-checks


@pytest.mark.parametrize("path, overrides", [
    (COUPLED, ["run.orbits=1e9"]),
    (COUPLED, ["run.record_interval_s=1e-9"]),
    (COUPLED, ["run.max_slew_s=1e-9"]),
    (COUPLED, ["run.algorithm=\"fixed-step\"", "run.guidance_period_s=1e-6", "run.attitude_step_s=1e-6"]),
    (ROOT / "scenarios" / "paper_attitude_only.toml", ["run.duration_s=1e12"]),
    (ROOT / "scenarios" / "paper_guidance_only.toml", ["guidance.t_thrust_s=1e-6"]),
], ids=["orbits", "record_interval", "max_slew", "fixed_step_tiny", "attitude_only_duration", "t_thrust"])
def test_practically_endless_runs_are_refused_before_starting(path, overrides):
    msg = _refused(path, overrides, "communication steps", "above run.max_steps", "--set run.max_steps=")
    key = overrides[-1].split("=")[0]
    assert key in msg                       # names what drives the estimate, with its value


def test_the_limits_can_be_raised_explicitly():
    over = ["run.orbits=1e5"]
    _refused(COUPLED, over, "above run.max_steps")
    _refused(COUPLED, over + ["run.max_steps=1e12"], "MB of results", "above run.max_output_mb")
    sc = load_scenario(COUPLED, over + ["run.max_steps=1e12", "run.max_output_mb=1e8"])
    assert sc.run.orbits == 1e5


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_work_estimate_is_finite_pure_and_grows_with_the_span(path):
    sc = _single_scenarios(path)[0]
    w = estimate_work(sc)
    assert w == estimate_work(sc) and 0 < w.steps <= sc.run.max_steps
    longer = sc.replace(run=dataclasses.replace(sc.run, orbits=4 * sc.run.orbits, duration_s=4 * sc.run.duration_s))
    w4 = estimate_work(longer)
    assert w4.steps > 3 * w.steps and w4.rows > 3 * (w.rows - 3) and w4.bytes > w.bytes


def test_campaign_of_a_billion_samples_is_refused_before_generating(tmp_path):
    camp = tmp_path / "big.toml"
    body = ('scenario = "paper_guidance_only"\nsamples = {n}\n{extra}'
            '[dispersions]\n"guidance.k_n" = {{ uniform = [0.03, 0.07] }}\n')
    camp.write_text(body.format(n=1_000_000_000, extra=""))
    with pytest.raises(CampaignError, match=r"samples: .*1e\+09 samples.*above max_samples = 100000"):
        load_campaign(camp)
    camp.write_text(body.format(n=1_000_000_000, extra="max_samples = 2000000000\n"))
    assert load_campaign(camp).n_samples == 1_000_000_000            # raised explicitly: accepted
    camp.write_text(body.format(n=10, extra="max_samples = 0\n"))
    with pytest.raises(CampaignError, match="max_samples: expected a positive integer"):
        load_campaign(camp)


def test_pin_syntax():
    assert split_pin("KeplerOrbit") == ("KeplerOrbit", None)
    assert split_pin("a/b.fmu@sha256:" + "AB" * 32) == ("a/b.fmu", "ab" * 32)
    for bad in ("x.fmu@sha256:abc", "x.fmu@sha256:" + "g" * 64, "@sha256:" + "0" * 64):
        with pytest.raises(ScenarioError, match="64 hex digits"):
            split_pin(bad, "--fmu chaser")
    _refused(COUPLED, ["fmus.chaser=\"x.fmu@sha256:123\""], "fmus.chaser", "64 hex digits")


def test_pinned_fmu_with_another_hash_is_refused_before_loading(tmp_path):
    fmu = tmp_path / "orbit.fmu"
    fmu.write_bytes(b"not even a zip: the hash is checked before anything reads the archive")
    good = sha256(fmu)
    assert resolve_pinned(f"{fmu}@sha256:{good}") == fmu.resolve()
    wrong = "0" * 64
    with pytest.raises(FMUError) as exc:
        resolve_pinned(f"{fmu}@sha256:{wrong}", where="fmus.chaser")
    msg = str(exc.value)
    assert all(s in msg for s in ("fmus.chaser", str(fmu), f"expected {wrong}", f"actual {good}")), msg


@pytest.mark.parametrize("path", SINGLE, ids=[p.stem for p in SINGLE])
def test_pinned_copy_loads_to_the_same_scenario(path, tmp_path):
    """(Formations are refused by --pin: one chaser's scenario per file here.)"""
    overrides = ["run.orbits=0.5", "guidance.k_n=0.07"] if "attitude_only" not in path.stem else ["run.duration_s=30"]
    sc = load_scenario(path, overrides)
    fmus = {}
    for inst in sc.instances:
        f = tmp_path / f"{inst}.fmu"
        f.write_bytes(inst.encode())
        fmus[inst] = (str(f), sha256(f))
    # orbatt run --set ... --algorithm fixed-step (paper where fixed-step refuses thruster errors)
    algorithm = "fixed-step" if sc.spacecraft.thruster_error_key is None else "paper"
    mission = load_mission(path, overrides, algorithm)
    dest = write_pinned_scenario(mission, fmus, tmp_path / "pinned.toml")
    back = load_scenario(dest)
    for name in SECTIONS:
        want = getattr(sc, name) if name != "run" else dataclasses.replace(sc.run, algorithm=algorithm)
        assert getattr(back, name) == want, name
    assert back.parameters == sc.parameters
    assert back.fmus == {inst: f"{p}@sha256:{h}" for inst, (p, h) in fmus.items()}
    with pytest.raises(FileExistsError):                 # never overwrites a file
        write_pinned_scenario(mission, fmus, dest)
