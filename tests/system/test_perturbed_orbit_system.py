"""System tier: PerturbedOrbit in the coupled system (scenario paper_coupled_drag).

End to end through the FMUs against the mission criteria; each spacecraft's own body
reaches its FMU (the differential drag); the FMU and core back ends give the same numbers.
"""
import csv
import math
from pathlib import Path

import pytest

from master.config.scenario import load_scenario
from master.engine.run import run_scenario
from master.engine.system import open_system
from orbatt_core.kepler import semi_major_axis

pytestmark = pytest.mark.system

ROOT = Path(__file__).resolve().parents[2]
DRAG = ROOT / "scenarios" / "paper_coupled_drag.toml"
ZERO = (0.0, 0.0, 0.0)


def test_paper_coupled_drag_converges_and_respects_the_limit(tmp_path):
    m = run_scenario(DRAG, tmp_path / "run", progress=False, plot=False)
    s = m["summary"]
    assert m["finished"] and not m["interrupted"]
    assert s["convergence_orbit"] is not None and s["convergence_orbit"] < 14.5, s
    assert s["final_rel_pos_m"] < 5.0
    assert s["firings_above_limit"] == 0 and s["max_pointing_error_at_firing_deg"] <= 5.0
    assert {k: v["model"] for k, v in m["fmus"].items() if k in ("target", "chaser")} == {
        "target": "PerturbedOrbit", "chaser": "PerturbedOrbit"}
    assert m["parameters_not_in_fmu"] == {}


@pytest.mark.parametrize("backend", ["fmi", "core"])
def test_each_spacecraft_feels_its_own_drag(backend):
    """Coasting one orbit (no thrust): each loses semi-major axis in proportion to its
    C_D A/m (King-Hele: Δa ∝ C_D A/m at the same orbit), target 4.4e-3 m2/kg, chaser
    2.2e-3 m2/kg with this scenario's bodies, so the ratio is 4 to within the 2-km
    difference of their orbits; without drag, neither decays."""
    losses = {}
    for case, over in (("drag", ["environment.j2=0"]),
                       ("none", ["environment.j2=0", "target.drag_area_m2=0", "chaser.drag_area_m2=0"])):
        sc = load_scenario(DRAG, ["run.mode=guidance_only", *over])
        system = open_system(sc, backend=backend)
        try:
            o = system.orbits
            a0 = [semi_major_axis(*rv, sc.target.mu_m3_s2) for rv in (o.target_rv, o.chaser_rv)]
            period = 2 * math.pi * math.sqrt(a0[0] ** 3 / sc.target.mu_m3_s2)
            t = 0.0
            for _ in range(60):
                o.step(t, period / 60, ZERO)
                t += period / 60
            a1 = [semi_major_axis(*rv, sc.target.mu_m3_s2) for rv in (o.target_rv, o.chaser_rv)]
        finally:
            system.close()
        losses[case] = [x - y for x, y in zip(a0, a1)]
    (dt, dc), (nt, nc) = losses["drag"], losses["none"]
    assert dt > 1.0 and dc > 0.2, losses                   # metres per orbit at 445 km
    assert dt / dc == pytest.approx(4.0, rel=2e-3), losses
    assert abs(nt) < 1e-6 and abs(nc) < 1e-6, losses


def _cells(path):
    with open(path, newline="") as f:
        return list(csv.reader(f))


@pytest.mark.parametrize("algorithm", ["paper", "fixed-step"])
def test_fmi_and_core_back_ends_give_the_same_perturbed_run(tmp_path, algorithm):
    """The core back end runs PerturbedOrbit's own core functions: every cell of
    results.csv and events.csv is the same as through the FMUs (drag and SRP on)."""
    over = ["run.orbits=0.5", "target.srp_area_m2=2.0", "chaser.srp_area_m2=0.1"]
    runs = {b: run_scenario(DRAG, tmp_path / b, algorithm=algorithm, overrides=over, backend=b,
                            progress=False, plot=False) for b in ("fmi", "core")}
    for name in ("results.csv", "events.csv"):
        fmi, core = _cells(tmp_path / "fmi" / name), _cells(tmp_path / "core" / name)
        assert len(fmi) > 2 and fmi == core, name
    assert runs["fmi"]["events"] == runs["core"]["events"] and runs["fmi"]["events"]
    summaries = [{k: v for k, v in runs[b]["summary"].items() if k != "sim_seconds_per_wall_second"}
                 for b in ("fmi", "core")]
    assert summaries[0] == summaries[1]
