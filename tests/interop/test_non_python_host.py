"""The SSP run by a C++ host, the ``ecos`` command line tool shipped in the ecospy wheel.

The FMUs' binary (fmu_sources/native/lifecycle.c) finds a Python itself in a host that has
none: the run gets ``env -i PATH=/usr/bin:/bin`` and no other variable, and once more with
the override of ``master.interop.embedded_python_env`` (LD_PRELOAD, PYTHONHOME, PYTHONPATH),
and must reproduce the in-process ecospy run of the same archive.
"""
import os
import shutil
import stat
import subprocess
from pathlib import Path

import numpy as np
import pytest

ecospy = pytest.importorskip("ecospy")

from master.interop.hosts import embedded_python_env, run_ssp_ecos  # noqa: E402
from master.interop.ssp import export_ssp  # noqa: E402

pytestmark = pytest.mark.interop

ROOT = Path(__file__).resolve().parents[2]


def _ecos(tmp_path):
    """A runnable copy of the ecos command line tool of the ecospy wheel (skip when absent)."""
    cli = Path(ecospy.__file__).parent / "binaries" / "ecos"
    if not cli.is_file():
        pytest.skip("this ecospy wheel ships no ecos command line tool")
    exe = tmp_path / "ecos"
    shutil.copy(cli, exe)
    exe.chmod(exe.stat().st_mode | stat.S_IXUSR)
    return exe


def _simulate_cmd(exe, info, stop_time):
    return [str(exe), "simulate", "--path", str(info["path"]), "--stepSize", str(info["step_size"]),
            "--stopTime", repr(stop_time), "--parameterSet", "initialValues", "--noParallel", "-l", "warn"]


def _assert_clean_exit(r):
    """Exit 0 and no sign of a heap fault at exit (glibc's abort messages)."""
    assert r.returncode == 0, (r.returncode, r.stderr[-2000:])
    for sign in ("corrupted", "free(): ", "double free", "Aborted", "Segmentation"):
        assert sign not in r.stderr, r.stderr[-2000:]


@pytest.mark.parametrize("setup", ["none", "embedded_python_env"])
def test_ecos_cli_runs_the_ssp(setup, tmp_path, fmu_paths):
    """``none``: ``env -i PATH=/usr/bin:/bin``, no variable at all (the FMUs' binary finds a
    Python itself); ``embedded_python_env``: the override of ``python -m master.interop env``."""
    exe = _ecos(tmp_path)
    info = export_ssp(ROOT / "scenarios" / "paper_coupled.toml", tmp_path / "pc.ssp", overrides=["run.orbits=0.02"])
    env = {"PATH": "/usr/bin:/bin"}
    if setup != "none":
        env.update(HOME=str(tmp_path), **embedded_python_env())
    run = tmp_path / "run"
    run.mkdir()
    r = subprocess.run(_simulate_cmd(exe, info, info["stop_time"]), cwd=run, env=env, capture_output=True,
                       text=True, timeout=300)
    _assert_clean_exit(r)
    (csv_path,) = run.glob("*.csv")
    # ecos writes ", " between columns and does not quote names: matrix entries such as
    # "inertia[1,1]" contain a bare comma, so split on ", " rather than with the csv module
    lines = csv_path.read_text().splitlines()
    head = lines[0].split(", ")
    last = lines[-1].split(", ")
    assert len(head) == len(last)
    col = {h.strip(): i for i, h in enumerate(head)}
    assert float(last[col["time"]]) == pytest.approx(info["stop_time"])
    names = [f"chaser.r[{k}]" for k in (1, 2, 3)] + [f"attitude.sigma[{k}]" for k in (1, 2, 3)]
    cli_vals = np.array([float(last[col[n.replace(".", "::", 1) + "[REAL]"]]) for n in names])
    ref = run_ssp_ecos(info["path"], info["n_steps"], info["step_size"], record=names, every=info["n_steps"])
    ref_vals = np.array(ref["values"][-1])
    # the CSV has 6 decimals: r to 1e-6 m, sigma to 1e-6
    assert np.allclose(cli_vals[:3], ref_vals[:3], rtol=0, atol=2e-6)
    assert np.allclose(cli_vals[3:], ref_vals[3:], rtol=0, atol=2e-6)
    assert abs(ref_vals[3:]).max() > 1e-3        # the attitude loop did slew


def test_ecos_cli_under_valgrind_reports_no_error_from_our_fmus(tmp_path, fmu_paths):
    """The same run over ten steps under valgrind memcheck: a clean exit and no error with a
    frame in an FMU binary (before the life-cycle library: the invalid read in pythonfmu's
    finalizePythonInterpreter at exit, once per FMU binary). Ten steps at least: with fewer
    the ecos tool (ecospy 0.7.2) dies of an integer division by zero (SIGFPE) in its
    progress report, valgrind or not."""
    from native_hosts import describe, ours, run_valgrind
    exe = _ecos(tmp_path)
    info = export_ssp(ROOT / "scenarios" / "paper_coupled.toml", tmp_path / "pc.ssp", overrides=["run.orbits=0.02"])
    env = {"PATH": "/usr/bin:/bin"}           # no set-up: the FMUs' binary finds a Python itself
    run = tmp_path / "run"
    run.mkdir()
    r, errors = run_valgrind(_simulate_cmd(exe, info, 10 * info["step_size"]), tmp_path / "vg.xml", env, run)
    _assert_clean_exit(r)
    (csv_path,) = run.glob("*.csv")
    assert len(csv_path.read_text().splitlines()) >= 3            # header, t = 0 and the steps
    mine = [e for e in errors if ours(e)]
    assert not mine, f"{len(mine)} memcheck error(s) in our FMUs' binaries:\n{describe(mine)}"


def test_embedded_python_env_points_at_the_base_installation():
    import sys
    env = embedded_python_env()
    assert Path(env["LD_PRELOAD"]).is_file() and "libpython3" in Path(env["LD_PRELOAD"]).name
    assert env["PYTHONHOME"] == sys.base_prefix
    assert (Path(env["PYTHONHOME"]) / "lib" / f"python{sys.version_info[0]}.{sys.version_info[1]}" / "os.py").is_file()
    assert os.path.isdir(env["PYTHONPATH"])
