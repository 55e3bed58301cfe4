"""System tier: swapping FMUs by role (scenarios paper_coupled_j2 / _pd, --fmu).

Swapped and original runs must differ where the physics says they should and
agree where it says they should; an FMU failing its role contract is refused
before anything is instantiated.
"""
import csv
import json
import math
import re
import zipfile
from pathlib import Path

import pytest

from master.errors import FMUError
from master.engine.run import run_scenario
from master.config.scenario import load_scenario
from master.engine.fmi_system import FMISystem

pytestmark = pytest.mark.system

ROOT = Path(__file__).resolve().parents[2]
SCEN = ROOT / "scenarios"


def _rows(out):
    with open(out / "results.csv", newline="") as f:
        return [r for r in csv.DictReader(f)]


def run(tmp_path, name, *over, **kw):
    out = tmp_path / (name + "_" + str(abs(hash(over)) % 10 ** 6))
    m = run_scenario(SCEN / f"{name}.toml", out, overrides=list(over), progress=False, plot=False, **kw)
    return m, out


@pytest.mark.parametrize("name", ["paper_coupled_j2", "paper_coupled_pd"])
def test_swapped_scenario_converges_and_respects_the_limit(tmp_path, name):
    m, out = run(tmp_path, name)
    s = m["summary"]
    assert s["convergence_orbit"] is not None and s["convergence_orbit"] < 14.5, s
    assert s["final_rel_pos_m"] < 5.0
    assert s["firings_above_limit"] == 0 and s["max_pointing_error_at_firing_deg"] <= 5.0
    models = {k: v["model"] for k, v in m["fmus"].items()}
    if name.endswith("j2"):
        assert models["target"] == models["chaser"] == "CowellJ2Orbit"
    else:
        assert models["controller"] == "MRPFeedbackController"
        assert m["parameters_not_in_fmu"] == {}
        assert m["parameters_mapped"] == {"controller": {"controller.k1_N_m": "K", "controller.k2_N_m_s": "P"}}


def _raan_deg(row_r, row_v):
    import numpy as np
    h = np.cross(row_r, row_v)
    return math.degrees(math.atan2(h[0], -h[1]))


def test_j2_moves_the_orbits_and_j2_zero_gives_kepler(tmp_path):
    """Physics: with J2 the target's node regresses by −(3/2) n J2 (R/p)² cos i per unit time;
    with J2 = 0 the numerical propagator reproduces the Kepler arcs."""
    sc = load_scenario(SCEN / "paper_coupled_j2.toml", ["run.orbits=1", "run.mode=guidance_only"])
    kep = load_scenario(SCEN / "paper_coupled.toml", ["run.orbits=1", "run.mode=guidance_only"])
    zero = load_scenario(SCEN / "paper_coupled_j2.toml", ["run.orbits=1", "run.mode=guidance_only",
                                                         "parameters.target.j2=0", "parameters.chaser.j2=0"])
    states = {}
    for key, s in (("j2", sc), ("kepler", kep), ("zero", zero)):
        sysm = FMISystem(s)
        try:
            for k in range(10):
                sysm.orbits.step(k * 560.0, 560.0, (0.0, 0.0, 0.0))
            states[key] = sysm.orbits.target_rv
        finally:
            sysm.close()
    d_zero = math.dist(states["zero"][0], states["kepler"][0])
    d_j2 = math.dist(states["j2"][0], states["kepler"][0])
    assert d_zero < 1.0                   # same physics: agree to < 1 m over 5600 s
    assert d_j2 > 1000.0                  # J2 moves the orbit by kilometres in one orbit
    a, e, i = 6823e3, 0.01, math.radians(28.0)
    n = math.sqrt(3.986004418e14 / a ** 3)
    p = a * (1 - e * e)
    rate = -1.5 * n * 1.08262668e-3 * (6378137.0 / p) ** 2 * math.cos(i)
    draan = _raan_deg(*states["j2"]) - _raan_deg(*states["kepler"])
    # osculating node after 5600 s vs the mean rate: same sign and size within 15 %
    assert draan == pytest.approx(math.degrees(rate * 5600.0), rel=0.15)


def test_pd_with_the_lyapunov_gains_reproduces_the_lyapunov_controller(tmp_path):
    """Physics: for a rest-to-rest regulation the PD law with K = k1, P = k2 is the Lyapunov
    law (SPEC §2.4); with its own gains it follows a different trajectory."""
    base = ["run.mode=attitude_only", "run.duration_s=60", "attitude.sigma0=[0.3, -0.4, 0.5]",
            "attitude.omega0_rad_s=[0.01, -0.02, 0.03]", "controller.sigma_ref=[0.0, 0.0, 0.0]"]
    ml, ol = run(tmp_path, "paper_coupled", *base)
    ms, os_ = run(tmp_path, "paper_coupled_pd", *base, "controller.k1_N_m=1.0",
                  "controller.k2_N_m_s=2.0")                   # K = k1, P = k2 (the role's equivalents)
    md, od = run(tmp_path, "paper_coupled_pd", *base)          # its own gains: P = 1.5
    rl, rs, rd = _rows(ol), _rows(os_), _rows(od)
    assert len(rl) == len(rs) == len(rd)
    worst_same = max(abs(float(a[c]) - float(b[c])) for a, b in zip(rl, rs) for c in ("sigma[1]", "omega[2]"))
    worst_diff = max(abs(float(a[c]) - float(b[c])) for a, b in zip(rl, rd) for c in ("sigma[1]", "omega[2]"))
    assert worst_same < 1e-9
    assert worst_diff > 1e-3


def rename_variables(src, dst, renames):
    """A copy of an FMU whose modelDescription.xml calls some variables otherwise (same value references)."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                text = data.decode()
                for old, new in renames.items():
                    assert f'name="{old}"' in text, old
                    text = text.replace(f'name="{old}"', f'name="{new}"')
                data = text.encode()
            zout.writestr(item, data)
    return dst


def _strip_variable(src, dst, name):
    # rename it (removing it would shift ModelStructure's variable indices)
    return rename_variables(src, dst, {name: "thrust_z"})


def test_fmu_missing_a_role_variable_is_refused_before_instantiation(tmp_path, monkeypatch):
    bad = _strip_variable(ROOT / "fmus" / "KeplerOrbit.fmu", tmp_path / "KeplerNoAccel3.fmu", "accel[3]")
    created = []
    import master.engine.fmi_system as ms
    orig = ms.FMUInstance.__init__

    def spy(self, *a, **k):
        created.append(a)
        orig(self, *a, **k)
    monkeypatch.setattr(ms.FMUInstance, "__init__", spy)
    sc = load_scenario(SCEN / "paper_coupled.toml")
    with pytest.raises(FMUError) as err:
        FMISystem(sc, {"chaser": str(bad)})
    assert "FMU 'chaser'" in str(err.value) and "accel[3]" in str(err.value) and "role 'orbit'" in str(err.value)
    assert created == []


def test_controller_fmu_for_the_orbit_role_is_refused_listing_every_problem(tmp_path):
    sc = load_scenario(SCEN / "paper_coupled.toml")
    with pytest.raises(FMUError) as err:
        FMISystem(sc, {"chaser": str(ROOT / "fmus" / "LyapunovMRPController.fmu"),
                       "target": str(ROOT / "fmus" / "WheelRigidBody.fmu")})
    msg = str(err.value)
    assert "FMU 'target'" in msg and "FMU 'chaser'" in msg
    for v in ("accel[1]", "r[1]", "v[3]"):
        assert v in msg


def test_fmu_override_is_recorded_in_the_manifest(tmp_path):
    fmu = ROOT / "fmus" / "CowellJ2Orbit.fmu"
    m, out = run(tmp_path, "paper_guidance_only", "run.orbits=0.2", fmu_overrides={"chaser": str(fmu)})
    man = json.loads((out / "manifest.json").read_text())
    assert man["fmu_overrides"] == {"chaser": str(fmu)}
    assert man["fmus"]["chaser"]["model"] == "CowellJ2Orbit" and man["fmus"]["target"]["model"] == "KeplerOrbit"


BROKEN_ORBIT = '''
from orbatt_core.interfaces import PORTS
from orbatt_fmi import PortSlave


class BrokenOrbit(PortSlave):
    """Fills the orbit role but returns NaN after its first step (and skips the finite check)."""
    PORTS = PORTS["KeplerOrbit"]
    MODEL_DESCRIPTION = "test double: an orbit FMU that returns NaN"

    def _check_outputs(self):
        pass

    def setup(self):
        self.put("r", self.vec("r0"))
        self.put("v", self.vec("v0"))

    def advance(self, t, h):
        self.put("r", (float("nan"), 0.0, 0.0))
'''


def test_an_fmu_returning_nan_is_stopped_naming_fmu_and_variable(tmp_path):
    from pythonfmu.builder import FmuBuilder
    src = tmp_path / "src"
    src.mkdir()
    (src / "BrokenOrbit.py").write_text(BROKEN_ORBIT)
    fmu = FmuBuilder.build_FMU(src / "BrokenOrbit.py", dest=tmp_path,
                               project_files=[ROOT / "fmu_sources" / "orbatt_core", ROOT / "fmu_sources" / "orbatt_fmi"])
    with pytest.raises(FMUError) as err:
        run(tmp_path, "paper_guidance_only", "run.orbits=0.1", fmu_overrides={"chaser": str(fmu)})
    msg = str(err.value)
    assert "FMU 'chaser' (BrokenOrbit.fmu)" in msg and "non-finite" in msg and "r[1]" in msg
    man = json.loads(next(tmp_path.glob("paper_guidance_only_*/manifest.json")).read_text())
    assert man["finished"] is False and "r[1]" in man["error"]
