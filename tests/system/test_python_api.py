"""System tier: the Python API ``master.run`` (docs/python_api.md).

``master.run`` goes through the CLI's own steps, so for the same scenario its results are the
values of the CLI's results.csv and events.csv, its errors the CLI's one-line messages (as
exceptions of the same class), and with ``out=None`` it leaves nothing on disk.
"""
import csv
import json
import math
import os
import subprocess
import sys
import tempfile
import tomllib
import warnings
from pathlib import Path

import numpy as np
import pytest

import master
from master.api import override_strings
from master.errors import FMUError, OrbattError, OrbattWarning, ScenarioError

pytestmark = pytest.mark.system

ROOT = Path(__file__).resolve().parents[2]
ORBATT = [sys.executable, "-m", "master.cli"]
#: one target orbit of paper_coupled: 775 rows, 44 firings, a few seconds
SHORT = {"run.orbits": 1}


def orbatt(*args, cwd=None):
    return subprocess.run(ORBATT + [str(a) for a in args], capture_output=True, text=True,
                          cwd=cwd or ROOT, timeout=300)


def read_csv(path):
    """{column: [cell text]} of a CSV file, read independently of master (csv module only)."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return {name: [r[j] for r in rows[1:]] for j, name in enumerate(rows[0])}


def assert_same_values(array, path):
    """Each field of ``array`` is each column of ``path``, value for value (float() of the text)."""
    cols = read_csv(path)
    assert list(array.dtype.names) == list(cols), (array.dtype.names, list(cols))
    assert len(array) == len(next(iter(cols.values())))
    for name, cells in cols.items():
        got = array[name]
        if got.dtype.kind == "U":
            assert got.tolist() == cells, name
            continue
        want = np.array([float(c) if c else math.nan for c in cells])
        assert np.array_equal(got, want, equal_nan=True), name
        # the text written is what the value prints back to (nothing rounded by reading)
        assert all(c == "" or float(c) == g for c, g in zip(cells, got.tolist())), name


def same_table(a, b):
    """Two structured arrays with the same fields and values (NaN equal to NaN)."""
    return a.dtype == b.dtype and len(a) == len(b) and all(
        np.array_equal(a[n], b[n], equal_nan=a[n].dtype.kind == "f") for n in a.dtype.names)


def cli_error(*args):
    """The message of the CLI's one-line error (without ``orbatt: error: ``) and its exit code."""
    res = orbatt(*args)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("orbatt: error: "), res.stderr
    return lines[0][len("orbatt: error: "):], res.returncode


@pytest.fixture(scope="module")
def cli_run(tmp_path_factory):
    """``orbatt run paper_coupled --set run.orbits=1 --no-plot --out DIR``: DIR."""
    out = tmp_path_factory.mktemp("cli")
    res = orbatt("run", "paper_coupled", "--set", "run.orbits=1", "--no-plot", "--out", out)
    assert res.returncode == 0, res.stderr
    return out


@pytest.fixture(scope="module")
def api_run():
    """``master.run("paper_coupled", set={"run.orbits": 1})`` (out=None)."""
    return master.run("paper_coupled", set=SHORT)


def test_results_are_the_clis_results_csv(cli_run, api_run):
    assert_same_values(api_run.results, cli_run / "results.csv")
    assert_same_values(api_run.events, cli_run / "events.csv")
    assert len(api_run.results) == 775 and api_run.summary["firings"] == 44
    man = json.loads((cli_run / "manifest.json").read_text())
    machine = {"sim_seconds_per_wall_second"}           # wall-time figures differ from run to run
    assert {k: v for k, v in api_run.summary.items() if k not in machine} == \
        {k: v for k, v in man["summary"].items() if k not in machine}
    assert api_run.manifest["scenario"] == man["scenario"]
    assert api_run.manifest["fmus"] == man["fmus"]
    assert api_run.out is None and not api_run.formation


def test_with_out_it_writes_the_clis_files_byte_for_byte(cli_run, tmp_path):
    r = master.run("paper_coupled", set=SHORT, out=tmp_path / "api", plot=False)
    for name in ("results.csv", "events.csv"):
        assert (tmp_path / "api" / name).read_bytes() == (cli_run / name).read_bytes(), name
    assert r.out == tmp_path / "api"
    assert json.loads((tmp_path / "api" / "manifest.json").read_text())["summary"] == r.summary
    assert not list((tmp_path / "api").glob("*.png"))          # plot=False


def _snapshot(folder):
    """{relative path: (size, mtime_ns)} of everything under ``folder`` (nothing: {})."""
    if not folder.exists():
        return {}
    return {str(p.relative_to(folder)): (p.stat().st_size, p.stat().st_mtime_ns)
            for p in sorted(folder.rglob("*")) if p.is_file() or p.is_dir()}


def test_out_none_writes_nothing(tmp_path, monkeypatch):
    """Neither the working directory, nor the project's out/, nor the temporary folder keep
    anything of an ``out=None`` run."""
    cwd, tmp = tmp_path / "notebook", tmp_path / "tmp"
    cwd.mkdir()
    tmp.mkdir()
    (cwd / "analysis.ipynb").write_text("{}")
    monkeypatch.chdir(cwd)
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))
    before, out_before = _snapshot(cwd), _snapshot(ROOT / "out")
    r = master.run("paper_coupled", set={"run.orbits": 0.2}, backend="core")
    assert len(r.results) > 10 and r.summary["simulated_time_s"] > 1000
    assert _snapshot(cwd) == before
    assert _snapshot(ROOT / "out") == out_before
    assert list(tmp.iterdir()) == []            # its temporary run folder is removed
    # and the FMI back end: its child's extraction folders too (the supervisor's own TMPDIR)
    master.run("paper_coupled", set={"run.orbits": 0.2})
    assert _snapshot(cwd) == before and _snapshot(ROOT / "out") == out_before
    assert list(tmp.iterdir()) == []


@pytest.mark.parametrize("kwargs, argv, error", [
    ({"set": {"guidance.k_nn": 0.1}}, ["--set", "guidance.k_nn=0.1"], ScenarioError),
    ({"set": ["guidance.k_nn=0.1"]}, ["--set", "guidance.k_nn=0.1"], ScenarioError),
    ({"set": {"target.a_km": -5.0}}, ["--set", "target.a_km=-5.0"], ScenarioError),
    ({"set": {"run.algorithm": "papr"}}, ["--set", "run.algorithm=\"papr\""], ScenarioError),
    ({"algorithm": "papr"}, ["--algorithm", "papr"], None),        # argparse refuses it: a usage error
    ({"fmus": {"chaser": "does_not_exist.fmu"}}, ["--fmu", "chaser=does_not_exist.fmu"], FMUError),
    ({"fmus": {"controller": "KeplerOrbit"}}, ["--fmu", "controller=KeplerOrbit"], FMUError),
])
def test_bad_input_is_the_clis_error(kwargs, argv, error, tmp_path):
    """The same class the CLI reports (its exit code) and the same one-line message."""
    with pytest.raises(OrbattError) as exc:
        master.run("paper_coupled", **kwargs)
    assert "\n" not in str(exc.value)
    if error is None:          # the CLI refuses it in argparse; the API names the option the same way
        assert "--algorithm 'papr'" in str(exc.value) and "paper" in str(exc.value)
        return
    message, code = cli_error("run", "paper_coupled", *argv, "--no-plot", "--out", tmp_path)
    assert type(exc.value) is error
    assert str(exc.value) == message
    assert exc.value.exit_code == code


def test_unknown_scenario_is_the_clis_error(tmp_path):
    message, _ = cli_error("run", "paper_coupeld", "--out", tmp_path)
    with pytest.raises(OrbattError) as exc:
        master.run("paper_coupeld")
    assert str(exc.value) == message and "paper_coupled" in message


def test_set_mapping_equals_the_clis_strings():
    """``set={"k": v}`` is ``--set k=v``: numbers, booleans, strings and lists as TOML."""
    assert override_strings({"run.orbits": 2, "guidance.k_n": 0.1, "guidance.auto_gains": False,
                             "run.algorithm": "fixed-step", "chaser.dv_m_s": [0.0, 1e-05, -2.5],
                             "fmus.chaser": Path("my.fmu")}) == (
        "run.orbits=2", "guidance.k_n=0.1", "guidance.auto_gains=false", 'run.algorithm="fixed-step"',
        "chaser.dv_m_s=[0.0, 1e-05, -2.5]", 'fmus.chaser="my.fmu"')
    assert override_strings(["run.orbits=2"]) == ("run.orbits=2",)
    assert override_strings("run.orbits=2") == ("run.orbits=2",)
    with pytest.raises(OrbattError, match="run.orbits"):
        override_strings({"run.orbits": object()})
    sets = {"run.orbits": 0.5, "guidance.k_n": 0.08, "guidance.auto_gains": True}
    a = master.run("paper_coupled", set=sets, backend="core")
    b = master.run("paper_coupled", set=[f"{k}={v}".replace("True", "true") for k, v in sets.items()],
                   backend="core")
    assert a.manifest["scenario"] == b.manifest["scenario"]
    assert a.manifest["scenario"]["guidance"]["k_n"] == 0.08
    assert same_table(a.results, b.results) and same_table(a.events, b.events)
    # and a different gain gives a different run
    c = master.run("paper_coupled", set={"run.orbits": 0.5}, backend="core")
    assert not np.array_equal(a.results["slot_error_m"], c.results["slot_error_m"], equal_nan=True)


def test_a_scenario_table_runs_as_its_file():
    with open(ROOT / "scenarios" / "paper_coupled.toml", "rb") as f:
        table = tomllib.load(f)
    a = master.run(table, set={"run.orbits": 0.3}, backend="core")
    b = master.run("paper_coupled", set={"run.orbits": 0.3}, backend="core")
    assert same_table(a.results, b.results) and same_table(a.events, b.events)
    assert a.manifest["scenario_file"] == "<scenario table>"
    with pytest.raises(ScenarioError, match=r"^<scenario table>: .*\[run\].*orbitz"):
        master.run({**table, "run": {**table["run"], "orbitz": 1}})


def test_fmus_swap_is_the_clis(tmp_path):
    """``fmus={"controller": ...}`` runs the other FMU, as ``--fmu controller=...`` does."""
    pd_fmu = ROOT / "fmus" / "MRPFeedbackController.fmu"
    r = master.run("paper_coupled", set={"run.orbits": 0.3}, fmus={"controller": pd_fmu})
    assert Path(r.manifest["fmus"]["controller"]["path"]).name == "MRPFeedbackController.fmu"
    assert r.manifest["fmu_overrides"] == {"controller": str(pd_fmu)}
    res = orbatt("run", "paper_coupled", "--set", "run.orbits=0.3", "--fmu", f"controller={pd_fmu}",
                 "--no-plot", "--out", tmp_path)
    assert res.returncode == 0, res.stderr
    assert_same_values(r.results, tmp_path / "results.csv")
    default = master.run("paper_coupled", set={"run.orbits": 0.3})
    assert not np.array_equal(default.results["sigma[1]"], r.results["sigma[1]"])


def test_a_formation_gives_each_chasers_results(tmp_path):
    sets = {"run.orbits": 0.3}
    r = master.run("formation_train4", set=sets, backend="core")
    assert r.formation and list(r.chasers) == ["aft2", "aft1", "fwd1", "fwd2"]
    assert set(r.summary["chasers"]) == set(r.chasers)
    res = orbatt("run", "formation_train4", "--set", "run.orbits=0.3", "--backend", "core", "--no-plot",
                 "--out", tmp_path)
    assert res.returncode == 0, res.stderr
    for name, sc in r.chasers.items():
        assert_same_values(sc.results, tmp_path / name / "results.csv")
        assert_same_values(sc.events, tmp_path / name / "events.csv")
        assert sc.manifest["spacecraft"] == name
        assert sc.summary["final_slot_error_m"] == r.summary["chasers"][name]["final_slot_error_m"]
    with pytest.raises(OrbattError, match=r"per chaser: run.chasers\[name\].results \(chasers: aft2, aft1"):
        r.results
    pd = pytest.importorskip("pandas")
    df = r.results_df()
    assert list(df.index.names) == ["spacecraft", "row"]
    assert len(df.loc["aft1"]) == len(r.chasers["aft1"].results)
    assert isinstance(r.events_df(), pd.DataFrame)


def test_results_df_with_pandas(api_run):
    pd = pytest.importorskip("pandas")
    df = api_run.results_df()
    assert isinstance(df, pd.DataFrame) and len(df) == len(api_run.results)
    assert list(df.columns) == list(api_run.results.dtype.names)
    assert np.array_equal(df["slot_error_m"].to_numpy(), api_run.results["slot_error_m"], equal_nan=True)
    assert (api_run.events_df()["event"] == "fire_start").sum() == api_run.summary["firings"]


def test_results_df_without_pandas_says_to_use_the_arrays(api_run, monkeypatch):
    """Where pandas is not installed (runs whether it is or not: the import is made to fail)."""
    monkeypatch.setitem(sys.modules, "pandas", None)
    with pytest.raises(ImportError, match=r"pandas is not installed .*\.results"):
        api_run.results_df()


def test_warnings_are_python_warnings():
    """The CLI's ``orbatt: warning: ...`` lines are OrbattWarnings, and in the manifest."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        r = master.run("paper_attitude_only", set={"run.orbits": 2, "run.duration_s": 20}, backend="core")
    msgs = [str(w.message) for w in caught if issubclass(w.category, OrbattWarning)]
    assert any("run.orbits is ignored in attitude_only mode" in m for m in msgs), msgs
    assert msgs == r.manifest["warnings"]


def test_import_master_is_light():
    """``import master`` (and master.config) does not load the engine until master.run is used."""
    code = ("import sys, master, master.config.mission; assert 'master.engine.run' not in sys.modules; "
            "assert master.__version__; master.run; assert 'master.engine.run' in sys.modules; "
            "print(master.run.__module__)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                         env=dict(os.environ, PYTHONPATH=str(ROOT / "fmu_sources")))
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "master.api"
    with pytest.raises(AttributeError, match="no attribute 'runn'"):
        master.runn
