"""System tier: the core back end runs the scenario's models, byte for byte as the FMUs.

Truth: the FMI back end. For every shipped scenario (``scenarios/*.toml``, the formation
among them) and both algorithms, ``--backend core`` must write the same results.csv and
events.csv, byte for byte, and say in its manifest which model ran for each instance; a
scenario with ``[parameters.<instance>]`` that the models read (alternative models' own
parameters, a controller's own inertia, an input the master never sets) too; and a user's
FMU file is refused in one line naming the instance and the file.
"""
import json
import subprocess
import sys
from pathlib import Path

import pytest

from master.config.mission import load_mission
from master.engine.core_system import CORE_MODELS
from master.engine.run import run_scenario
from orbatt_core.interfaces import MODELS

pytestmark = pytest.mark.system

ROOT = Path(__file__).resolve().parents[2]
SCEN = ROOT / "scenarios"
SHIPPED = sorted(p.stem for p in SCEN.glob("*.toml"))
ORBATT = [sys.executable, "-m", "master.cli"]


def _short(path):
    """--set values that keep a run of ``path`` short (a third of an orbit, or 60 s of attitude)."""
    sc = load_mission(path)
    base = sc.base
    return ["run.duration_s=60"] if base.run.mode == "attitude_only" else ["run.orbits=0.3"]


def _folders(out, manifest):
    """The run folders of a run: the chasers' of a formation, else the folder itself."""
    return [out / n for n in manifest["chasers"]] if "chasers" in manifest else [out]


def _both(path, tmp_path, algorithm, overrides=()):
    """(fmi manifest, fmi folder, core manifest, core folder) of the same run on both back ends."""
    runs = []
    for backend in ("fmi", "core"):
        out = tmp_path / backend
        m = run_scenario(path, out, algorithm=algorithm, overrides=list(overrides) + _short(path),
                         backend=backend, progress=False, plot=False)
        runs += [m, out]
    return runs


def _assert_identical(fmi_m, fmi_out, core_m, core_out):
    for a, b in zip(_folders(fmi_out, fmi_m), _folders(core_out, core_m), strict=True):
        for name in ("results.csv", "events.csv"):
            x, y = (a / name).read_bytes(), (b / name).read_bytes()
            assert name == "events.csv" or x.count(b"\n") > 2, (a / name, x[:200])
            assert x == y, f"{a / name} and {b / name} differ"
    # the manifest says which model ran for each instance, and it is the FMU's model
    assert core_m["backend"] == "core"
    assert set(core_m["fmus"]) == set(fmi_m["fmus"]) and core_m["fmus"]
    for inst, info in core_m["fmus"].items():
        assert info == {"backend": "core", "model": fmi_m["fmus"][inst]["model"]}, inst
    assert core_m["parameters_not_in_fmu"] == fmi_m["parameters_not_in_fmu"]
    drop = ("sim_seconds_per_wall_second", "chasers")
    assert ({k: v for k, v in core_m["summary"].items() if k not in drop}
            == {k: v for k, v in fmi_m["summary"].items() if k not in drop})


def test_every_project_model_has_a_core_model():
    """The core back end can run every model an FMU of the project is built from."""
    assert set(CORE_MODELS) == set(MODELS)


def _algorithms(name):
    """The algorithms a shipped scenario runs with: fixed-step where the mode has orbits and the
    scenario has no thruster errors (the fixed-step ThrustGate has none; such a scenario is refused
    with fixed-step, naming the key: tests/faults/test_hostile_inputs.py)."""
    sc = load_mission(SCEN / f"{name}.toml")
    if sc.base.run.mode == "attitude_only" or sc.base.spacecraft.thruster_error_key is not None:
        return ("paper",)
    return ("paper", "fixed-step")


@pytest.mark.parametrize("name,algorithm", [(n, a) for n in SHIPPED for a in _algorithms(n)])
def test_core_backend_runs_every_shipped_scenario_as_the_fmus(tmp_path, name, algorithm):
    """Every shipped scenario (the J2 orbits, the PD controller, the 4-chaser formation...):
    the core back end writes byte-identical results.csv and events.csv."""
    _assert_identical(*_both(SCEN / f"{name}.toml", tmp_path, algorithm))


PARAMETERS = """
[parameters.target]
j2 = 0.0
[parameters.chaser]
j2 = 1.2e-3
rtol = 1e-10
atol_m = 1e-4
r_eq = 6400000.0
[parameters.guidance]
t_thrust = 80.0
[parameters.attitude]
"ext_torque[2]" = 2e-4
max_substep = 0.25
[parameters.controller]
K = 1.3
P = 1.9
"inertia[1,1]" = 1.6
"omega_ref[3]" = 1e-3
"ext_torque[1]" = -1e-4
torque_max = 0.08
"""


@pytest.mark.parametrize("algorithm", ("paper", "fixed-step"))
def test_core_backend_honours_parameters_as_the_fmus(tmp_path, algorithm):
    """[parameters.<instance>] of the alternative models (J2 orbits, PD controller): their own
    parameters, a controller model of the inertia that differs from the body's, and inputs the
    master never connects (ext_torque, omega_ref): the same bytes through the core and the FMUs."""
    text = (SCEN / "paper_coupled_j2.toml").read_text().split("[parameters.target]")[0].replace(
        'controller = "LyapunovMRPController"', 'controller = "MRPFeedbackController"')
    assert 'controller = "MRPFeedbackController"' in text
    path = tmp_path / "params.toml"
    path.write_text(text + PARAMETERS)
    fmi_m, fmi_out, core_m, core_out = _both(path, tmp_path, algorithm)
    _assert_identical(fmi_m, fmi_out, core_m, core_out)
    # the parameters changed the run: it is not the scenario without them
    plain = tmp_path / "plain.toml"
    plain.write_text(text)
    run_scenario(plain, tmp_path / "plain", algorithm=algorithm, overrides=_short(plain), backend="core",
                 progress=False, plot=False)
    assert (tmp_path / "plain" / "results.csv").read_bytes() != (core_out / "results.csv").read_bytes()


def test_core_backend_runs_thruster_errors_as_the_fmus(tmp_path):
    """Thruster misalignment, scale error and minimum impulse bit: the same
    bytes through the core and the FMUs, events.csv's thrust columns included, and not the
    run without them."""
    errors = ["spacecraft.thruster_misalignment_deg=0.5", "spacecraft.thruster_misalignment_azimuth_deg=30",
              "spacecraft.thrust_scale_error=-0.02", "spacecraft.min_impulse_bit_N_s=3.3"]
    path = SCEN / "paper_coupled.toml"
    fmi_m, fmi_out, core_m, core_out = _both(path, tmp_path, "paper", errors)
    _assert_identical(fmi_m, fmi_out, core_m, core_out)
    assert core_m["summary"]["firings_below_min_impulse"] > 0
    assert b"misalignment_deg" in (core_out / "events.csv").read_bytes()


def _orbatt(*args):
    return subprocess.run(ORBATT + [str(a) for a in args], capture_output=True, text=True, cwd=ROOT, timeout=300)


def _refused(res, *fragments):
    assert res.returncode == 1, (res.returncode, res.stdout, res.stderr)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("orbatt: error: "), res.stderr
    for f in fragments:
        assert f in lines[0], (f, lines[0])
    return lines[0]


def test_core_backend_refuses_a_users_fmu_in_one_line(tmp_path):
    """An instance whose FMU is a file has no core model: one line naming the instance and the
    file, exit 1, nothing written into --out (from [fmus], from --fmu, in a formation)."""
    user = tmp_path / "my_orbit.fmu"
    user.write_bytes(b"not run")
    scen = tmp_path / "mine.toml"
    scen.write_text(f'name = "mine"\n[run]\norbits = 0.1\n[fmus]\nchaser = "{user}"\n')
    out = tmp_path / "out"
    line = _refused(_orbatt("run", scen, "--backend", "core", "--out", out, "--no-plot"),
                    "fmus.chaser", "instance 'chaser'", str(user), "--backend fmi")
    assert "has no core model" in line
    assert not out.exists()
    _refused(_orbatt("run", "paper_coupled", "--backend", "core", "--fmu", f"attitude={user}", "--out", out,
                     "--no-plot"), "--fmu attitude", "instance 'attitude'", str(user))
    assert not out.exists()
    form = tmp_path / "form.toml"
    form.write_text('name = "form"\n[run]\norbits = 0.1\n[[chasers]]\nname = "a"\n[[chasers]]\nname = "b"\n'
                    f'fmus = {{ controller = "{user}" }}\n')
    _refused(_orbatt("run", form, "--backend", "core", "--out", out, "--no-plot"),
             "chaser 'b'", "fmus.controller", "instance 'controller'", str(user))
    assert not out.exists()


def test_core_backend_takes_project_models_by_name_from_fmu(tmp_path):
    """``--fmu chaser=CowellJ2Orbit`` picks the core model as it picks the FMU: same bytes."""
    runs = []
    for backend in ("fmi", "core"):
        m = run_scenario(SCEN / "paper_coupled.toml", tmp_path / backend, overrides=["run.orbits=0.2"],
                         fmu_overrides={"chaser": "CowellJ2Orbit"}, backend=backend, progress=False, plot=False)
        runs += [m, tmp_path / backend]
    _assert_identical(*runs)
    assert runs[2]["fmus"]["chaser"]["model"] == "CowellJ2Orbit"
    assert runs[2]["fmus"]["target"]["model"] == "KeplerOrbit"
    man = json.loads((tmp_path / "core" / "manifest.json").read_text())
    assert man["fmus"]["chaser"] == {"backend": "core", "model": "CowellJ2Orbit"}
