"""Scenario values of the perturbations ([environment], the bodies in [target] and [chaser]):
translated into PerturbedOrbit's parameters, used or refused (STYLE 11), and refused by the
core back end where it has no core model. No FMU is loaded."""
import math
from pathlib import Path

import pytest

from master.config.parameters import role_parameters
from master.config.scenario import load_scenario
from master.errors import ScenarioError

pytestmark = pytest.mark.core

ROOT = Path(__file__).resolve().parents[2]
DRAG = ROOT / "scenarios" / "paper_coupled_drag.toml"
COUPLED = ROOT / "scenarios" / "paper_coupled.toml"


def test_each_spacecraft_gets_its_own_body_and_the_common_environment():
    sc = load_scenario(DRAG, ["environment.sun_rate_deg_day=0.9856", "chaser.srp_area_m2=0.1"])
    t, c = role_parameters(sc, "target"), role_parameters(sc, "chaser")
    assert (t["mass"], t["drag_area"], t["cd"], t["srp_area"]) == (500.0, 2.0, 2.2, 0.0)
    assert (c["mass"], c["drag_area"], c["cd"], c["srp_area"]) == (100.0, 0.1, 2.2, 0.1)   # spacecraft.mass_kg
    for p in (t, c):                               # km -> m, deg/day -> rad/s
        assert p["rho_ref"] == 3.725e-12 and p["h_ref"] == 400e3 and p["scale_height"] == 58515.0
        assert p["r_eq"] == 6378137.0 and p["sun_rate"] == pytest.approx(math.radians(0.9856) / 86400, rel=1e-15)
    # the unperturbed models get none of these (their manifests list no skipped parameters)
    assert "drag_area" not in role_parameters(load_scenario(COUPLED), "chaser")


@pytest.mark.parametrize("override, fragments", [
    ("chaser.drag_area_m2=0.1", ["chaser.drag_area_m2 (from --set)", "needs an orbit model with perturbations",
                                 "fmus.chaser is KeplerOrbit"]),
    ("target.srp_area_m2=1", ["target.srp_area_m2", "fmus.target is KeplerOrbit"]),
    ("environment.density_kg_m3=1e-11", ["environment.density_kg_m3", "used only by an orbit model with perturbations"]),
    ("environment.scale_height_km=0", ["environment.scale_height_km", "> 0 km"]),
    ("chaser.drag_area_m2=-1", ["chaser.drag_area_m2", ">= 0 m2"]),
])
def test_unused_or_bad_perturbation_values_are_refused(override, fragments):
    with pytest.raises(ScenarioError) as exc:
        load_scenario(COUPLED, [override])
    for f in fragments:
        assert f in str(exc.value), str(exc.value)


def test_zero_sun_direction_is_refused():
    with pytest.raises(ScenarioError, match="environment.sun_direction.*non-zero vector"):
        load_scenario(DRAG, ["environment.sun_direction=[0.0, 0.0, 0.0]"])


def test_core_back_end_runs_each_orbit_instance_s_own_model():
    """paper_coupled_drag's orbits run PerturbedOrbit's core model (never replaced by Kepler's),
    paper_coupled_pd's controller MRPFeedbackController's; an FMU file, which has no core model,
    is refused (tests/system/test_core_backend.py)."""
    from master.engine.core_system import CowellJ2Core, CoreSystem, MRPFeedbackCore, PerturbedCore
    drag = CoreSystem(load_scenario(DRAG))
    assert {i: type(drag.models[i]) for i in ("target", "chaser")} == {"target": PerturbedCore,
                                                                        "chaser": PerturbedCore}
    assert drag.fmu_info["chaser"] == {"backend": "core", "model": "PerturbedOrbit"}
    pd = CoreSystem(load_scenario(ROOT / "scenarios" / "paper_coupled_pd.toml"))
    assert type(pd.models["controller"]) is MRPFeedbackCore
    j2 = CoreSystem(load_scenario(ROOT / "scenarios" / "paper_coupled_j2.toml"))
    assert type(j2.models["chaser"]) is CowellJ2Core
