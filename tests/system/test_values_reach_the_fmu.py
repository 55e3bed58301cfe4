"""System tier: nothing a user set is silently dropped when an FMU is swapped.

A scenario value goes to the swapped FMU's equivalent parameter where the role
contract names one (the PD law's K, P for the Lyapunov law's k1, k2); a value set
explicitly (in the file or by --set) that no FMU takes is a one-line error naming
the key and the FMU; a default the FMU lacks is a console warning, also in the
manifest.
"""
import csv
import json

import pytest

from master.config.scenario import load_scenario
from master.engine.fmi_system import FMISystem
from master.engine.run import run_scenario
from master.errors import FMUError
from test_cli import ROOT, one_line_error, orbatt
from test_swaps import rename_variables as _renamed

pytestmark = pytest.mark.system

SCEN = ROOT / "scenarios"
PD = ROOT / "fmus" / "MRPFeedbackController.fmu"
SHORT = ["run.mode=attitude_only", "run.duration_s=30", "attitude.sigma0=[0.3, -0.4, 0.5]"]


def _column(out, name):
    with open(out / "results.csv", newline="") as f:
        return [float(r[name]) for r in csv.DictReader(f)]


def test_k1_set_on_the_command_line_reaches_the_pd_controller(tmp_path):
    """`--fmu controller=fmus/MRPFeedbackController.fmu --set controller.k1_N_m=5` changes the run
    (it gave the default result before), and the manifest says where the value went."""
    runs = {}
    for k1 in (None, 5):
        sets = SHORT + ([f"controller.k1_N_m={k1}"] if k1 else [])
        out = tmp_path / f"k1_{k1}"
        m = run_scenario(SCEN / "paper_coupled.toml", out, overrides=sets, fmu_overrides={"controller": str(PD)},
                         progress=False, plot=False)
        assert m["parameters_mapped"] == {"controller": {"controller.k1_N_m": "K", "controller.k2_N_m_s": "P"}}
        assert m["parameters_not_in_fmu"] == {} and not [w for w in m["warnings"] if "FMU" in w]
        runs[k1] = _column(out, "sigma[1]")
    assert max(abs(a - b) for a, b in zip(runs[None], runs[5])) > 1e-3


def test_mapped_gains_equal_the_pd_controllers_own_parameters(tmp_path):
    """k1, k2 set as K, P give exactly the run of K, P given by FMU name."""
    own = tmp_path / "own.toml"
    own.write_text(f'[run]\nmode = "attitude_only"\nduration_s = 30.0\n[attitude]\nsigma0 = [0.3, -0.4, 0.5]\n'
                   f'[fmus]\ncontroller = "MRPFeedbackController"\n[parameters.controller]\nK = 3.0\nP = 2.5\n')
    a = run_scenario(own, tmp_path / "a", progress=False, plot=False)
    b = run_scenario(SCEN / "paper_coupled_pd.toml", tmp_path / "b", progress=False, plot=False,
                     overrides=SHORT + ["controller.k1_N_m=3.0", "controller.k2_N_m_s=2.5"])
    assert a["parameters_mapped"] == {} and b["parameters_mapped"]["controller"]["controller.k1_N_m"] == "K"
    assert (tmp_path / "a" / "results.csv").read_bytes() == (tmp_path / "b" / "results.csv").read_bytes()


def test_explicit_value_no_fmu_takes_is_refused_naming_key_and_fmu(tmp_path):
    """A controller FMU with neither k1 nor K: --set controller.k1_N_m=5 (or the file's k1) is an error."""
    bad = _renamed(PD, tmp_path / "NoGain.fmu", {"K": "gain_a"})
    err = one_line_error(orbatt("run", "paper_coupled", "--fmu", f"controller={bad}", "--set", "controller.k1_N_m=5",
                                "--no-plot", "--out", tmp_path / "out"),
                         "controller.k1_N_m = 5.0 (from --set)", "FMU 'controller' (NoGain.fmu)",
                         "has no parameter k1 nor its equivalent K")
    assert "k2" not in err                    # P is still there: k2 maps to it
    assert not (tmp_path / "out").exists()
    # the shipped file sets k1_N_m = 1.0 explicitly: refused too, naming the file
    sc = load_scenario(SCEN / "paper_coupled.toml")
    with pytest.raises(FMUError, match=r"controller\.k1_N_m = 1\.0 \(in .*paper_coupled\.toml\)"):
        FMISystem(sc, {"controller": str(bad)})


def test_default_no_fmu_takes_is_a_warning_on_console_and_in_manifest(tmp_path):
    bad = _renamed(PD, tmp_path / "NoGain.fmu", {"K": "gain_a"})
    scen = tmp_path / "minimal.toml"
    scen.write_text('[run]\nmode = "attitude_only"\nduration_s = 5.0\n')
    res = orbatt("run", scen, "--fmu", f"controller={bad}", "--no-plot", "--no-progress", "--out", tmp_path / "out")
    assert res.returncode == 0, res.stderr
    warn = ("FMU 'controller' (NoGain.fmu) has no parameter k1: the scenario's default controller.k1_N_m "
            "is not used (the FMU keeps its own values)")
    assert f"orbatt: warning: {warn}" in res.stderr.splitlines()
    m = json.loads((tmp_path / "out" / "manifest.json").read_text())
    assert warn in m["warnings"] and m["parameters_not_in_fmu"] == {"controller": ["k1"]}
    assert m["parameters_mapped"] == {"controller": {"controller.k2_N_m_s": "P"}}


def test_a_parameter_by_fmu_name_wins_over_the_scenario_key_it_would_take(tmp_path):
    """paper_coupled_pd sets k2_N_m_s = 1.5 (→ P); parameters.controller.P = 2 is the instance's own value."""
    sc = load_scenario(SCEN / "paper_coupled_pd.toml", ["parameters.controller.P=2.0"] + SHORT)
    system = FMISystem(sc)
    try:
        assert system.parameters["controller"].values["P"] == 2.0
        assert system.parameters["controller"].values["K"] == 1.0
        assert system.parameters["controller"].mapped == {"controller.k1_N_m": "K"}
    finally:
        system.close()


def test_core_back_end_maps_and_refuses_the_same(tmp_path):
    bad_model = {"controller": "MRPFeedbackController"}
    m = run_scenario(SCEN / "paper_coupled.toml", tmp_path / "core", overrides=SHORT + ["controller.k1_N_m=5"],
                     fmu_overrides=bad_model, backend="core", progress=False, plot=False)
    f = run_scenario(SCEN / "paper_coupled.toml", tmp_path / "fmi", overrides=SHORT + ["controller.k1_N_m=5"],
                     fmu_overrides=bad_model, progress=False, plot=False)
    assert m["parameters_mapped"] == f["parameters_mapped"] != {}
    assert (tmp_path / "core" / "results.csv").read_bytes() == (tmp_path / "fmi" / "results.csv").read_bytes()
