"""PerturbedOrbit slave (fmu_sources/PerturbedOrbit.py) instantiated directly: its one-day
trajectory against Basilisk's (tests/truth/basilisk_perturbed.json), its diagnostic outputs,
zero areas as CowellJ2Orbit, bad parameters refused."""
import json
from pathlib import Path

import numpy as np
import pytest

from slave_helpers import assert_init_fails, make_slave, slave_get, slave_set
from CowellJ2Orbit import CowellJ2Orbit
from PerturbedOrbit import PerturbedOrbit

pytestmark = pytest.mark.slaves

TRUTH = json.loads((Path(__file__).resolve().parents[1] / "truth" / "basilisk_perturbed.json").read_text())
C = TRUTH["case"]


def _basilisk_case(**extra):
    return make_slave(PerturbedOrbit, r0=TRUTH["start"]["r"], v0=TRUTH["start"]["v"], mu=C["mu"], j2=C["j2"],
                      r_eq=C["r_eq"], mass=C["mass"], cd=C["cd"], drag_area=C["drag_area"], rho_ref=C["rho_ref"],
                      h_ref=C["h_ref"], scale_height=C["scale_height"], omega_atm=C["omega_atm"], cr=C["cr"],
                      srp_area=C["srp_area"], sun_dir=C["sun_dir"], sun_rate=0.0, **extra)


def test_one_day_in_communication_steps_matches_basilisk():
    """100-s communication steps (the paper algorithm's orbit steps are of this size) over one day."""
    s = _basilisk_case(p_srp=C["p_srp_1au"])
    runs = TRUTH["trajectories"]
    extrapolated = 2.0 * np.array(runs["0.5"]["r"]) - np.array(runs["1"]["r"])
    t, worst = 0.0, 0.0
    for hour in range(1, 25):
        for _ in range(36):
            assert s.do_step(t, 100.0)
            t += 100.0
        worst = max(worst, float(np.linalg.norm(slave_get(s, "r") - extrapolated[hour])))
    assert worst < 0.02, f"{worst:.3g} m"


def test_diagnostic_outputs_are_the_forces_at_the_state():
    s = _basilisk_case(p_srp=C["p_srp_at_start"])
    assert slave_get(s, "density") == pytest.approx(TRUTH["start"]["density"], rel=1e-13)
    assert np.allclose(slave_get(s, "accel_drag"), TRUTH["start"]["accel_drag_N"], rtol=1e-12, atol=0.0)
    srp = slave_get(s, "accel_srp")
    assert np.linalg.norm(srp - TRUTH["start"]["accel_srp_N"]) < 1e-4 * np.linalg.norm(srp)
    assert s.do_step(0.0, 10.0)
    assert slave_get(s, "density") != TRUTH["start"]["density"]     # written again after the step


def test_zero_areas_step_as_cowell_j2_orbit():
    r0, v0 = TRUTH["start"]["r"], TRUTH["start"]["v"]
    p, c = make_slave(PerturbedOrbit, r0=r0, v0=v0), make_slave(CowellJ2Orbit, r0=r0, v0=v0)
    t = 0.0
    for h, a in ((50.0, (0.0, 0.0, 0.0)), (100.0, (2e-4, 0.0, -1e-4)), (7.5, (0.0, 0.0, 0.0))):
        for s in (p, c):
            slave_set(s, accel=a)
            assert s.do_step(t, h)
        t += h
        assert np.array_equal(slave_get(p, "r"), slave_get(c, "r"))
        assert np.array_equal(slave_get(p, "v"), slave_get(c, "v"))
    assert np.array_equal(slave_get(p, "accel_drag"), np.zeros(3))


@pytest.mark.parametrize("values, text", [
    (dict(mass=0.0), "mass must be > 0 kg"), (dict(drag_area=-1.0), "drag_area must be >= 0 m2"),
    (dict(scale_height=0.0), "scale_height must be > 0 m"), (dict(sun_dir=(0.0, 0.0, 0.0)), "sun_dir must be"),
    (dict(rho_ref=-1e-12), "rho_ref must be > 0 kg/m3")])
def test_bad_parameters_are_refused(values, text):
    s = PerturbedOrbit(instance_name="x")
    s.setup_experiment(0.0, None, None)
    s.enter_initialization_mode()
    slave_set(s, **values)
    assert_init_fails(s, text)
