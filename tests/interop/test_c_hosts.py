"""Every FMU of the registry in two FMI hosts written in C, against fmpy, and under valgrind.

Hosts (``native_hosts.tools_dir()``, see its README): ``fmusim`` (Reference FMUs v0.0.39) and
the FMI Compliance Checker ``fmuCheck.linux64`` (FMI Library 2.0.3). Here the host gets
``LD_PRELOAD``/``PYTHONHOME``/``PYTHONPATH`` (``master.interop.embedded_python_env``, the
override for unusual installations, ``python -m master.interop env``) and a minimal PATH; the
same hosts with no set-up at all, and with the build Python hidden, are
test_c_hosts_no_setup.py.

* fmusim sets every start value of the case (parameters, inputs, a non-default Boolean) with
  ``--start-value``; the checker reads the case's inputs from a CSV file (it sets no
  parameters). Both must exit 0 without a warning or error and reproduce fmpy's outputs at
  every communication point.
* valgrind memcheck under the checker (two steps), under fmusim (the attitude FMU) and under
  the control FMU must report no error at all (leaks aside), with no suppression file: the
  FMUs load no numpy, whose libraries made the dynamic loader report a false positive
  (``test_valgrind_sees_the_loaders_numpy_false_positive``). Before the FMUs shipped the life-cycle library
  (``fmu_sources/native/lifecycle.c``) every FMU had an invalid read in pythonfmu's
  ``finalizePythonInterpreter`` at exit; ``test_valgrind_sees_the_unwrapped_pythonfmu_binary``
  puts that binary back and checks that this setup reports it.
* A plain fmpy process (no orbatt import, so without the master's Python-side workaround)
  under valgrind: several FMUs, instantiated again after freeing, no error in an FMU binary.

Tools absent: skip with the reason; under CI (``CI=true``) fail (``native_hosts``).
"""
import shutil
import subprocess
import sys
import zipfile

import pytest

from interop_cases import CASES, check_nontrivial
from master.fmi.build import MODELS
from master.interop.hosts import run_fmu_fmpy
from once import once_per_session
from native_hosts import (assert_matches, case_of, checker_case_inputs, checker_cmd, checker_counts,
                          describe, fmusim_cmd, host_env, ours, read_csv, require_tool, run_valgrind)

pytestmark = pytest.mark.interop

CHECKER = "fmuCheck.linux64"
FMUSIM = "fmusim"
#: steps of the valgrind runs (valgrind slows the embedded interpreter ~30x)
VALGRIND_STEPS = 2


@pytest.mark.parametrize("model", MODELS)
def test_fmusim_matches_fmpy(model, fmu_paths, tmp_path):
    exe = require_tool(FMUSIM)
    fmu, (start, outputs, h, n) = case_of(model, fmu_paths)
    r = subprocess.run(fmusim_cmd(exe, model, fmu_paths, tmp_path / "fmusim.csv"), env=host_env(tmp_path),
                       cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, (r.returncode, r.stdout[-1000:], r.stderr[-2000:])
    assert not (r.stdout + r.stderr).strip(), r.stdout[-1000:] + r.stderr[-2000:]   # no warning, no error
    ref = run_fmu_fmpy(fmu, start, outputs, h, n)
    check_nontrivial(model, ref)
    # fmusim writes 16 significant digits (%.16g): 5e-16 relative at most
    assert_matches(read_csv(tmp_path / "fmusim.csv"), ref, outputs, f"fmusim {model}", rtol=1e-15)


@pytest.mark.parametrize("model", MODELS)
def test_compliance_checker_matches_fmpy(model, fmu_paths, tmp_path):
    exe = require_tool(CHECKER)
    fmu, (start, outputs, h, n) = case_of(model, fmu_paths)
    inputs = checker_case_inputs(model, fmu_paths, tmp_path / "inputs.csv")
    r = subprocess.run(checker_cmd(exe, fmu, tmp_path, h, n, tmp_path / "inputs.csv"), env=host_env(tmp_path),
                       cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, (r.returncode, r.stdout[-1000:], r.stderr[-2000:])
    assert checker_counts(r.stdout + r.stderr) == (0, 0, 0), r.stdout[-2000:] + r.stderr[-2000:]
    ref = run_fmu_fmpy(fmu, inputs, outputs, h, n)
    idle = run_fmu_fmpy(fmu, {}, outputs, h, n)
    assert any(ref[k] != idle[k] for k in outputs), f"{model}: the inputs change no output"
    # the checker writes 17 (%.16E): bit for bit. Its inputs interpolate linearly between the
    # rows of the CSV file, so every communication point has a row (no rounding in between)
    assert_matches(read_csv(tmp_path / "checker.csv"), ref, outputs, f"{CHECKER} {model}", rtol=0.0)


@pytest.fixture(scope="module")
def checker_under_valgrind(fmu_paths, tmp_path_factory):
    """{model: (completed process, memcheck errors)} of the checker under valgrind, every FMU
    of the registry, two runs at a time (valgrind is slow and single-threaded); no
    suppression file, as a user runs it."""
    from concurrent.futures import ThreadPoolExecutor
    exe = require_tool(CHECKER)

    def run(model):
        d = tmp_path_factory.mktemp(f"vg_{model}")
        h = CASES[model][2] if model in CASES else 1.0
        return run_valgrind(checker_cmd(exe, fmu_paths[model], d, h, VALGRIND_STEPS), d / "vg.xml",
                            host_env(d), d)
    def run_all(_folder):
        with ThreadPoolExecutor(max_workers=2) as pool:
            return dict(zip(MODELS, pool.map(run, MODELS)))
    return once_per_session(tmp_path_factory, "tests/interop/test_c_hosts.py checker_under_valgrind", run_all)


@pytest.mark.xdist_group("checker_under_valgrind")       # one worker, no waiting (--dist loadgroup)
@pytest.mark.parametrize("model", MODELS)
def test_compliance_checker_under_valgrind_reports_no_error(model, checker_under_valgrind):
    r, errors = checker_under_valgrind[model]
    assert r.returncode == 0, (r.returncode, r.stderr[-2000:])
    assert checker_counts(r.stdout + r.stderr) == (0, 0, 0), r.stdout[-2000:]
    assert not errors, f"{len(errors)} memcheck error(s) with {model}:\n{describe(errors)}"


def _is_loader_strncmp(error):
    """The dynamic loader's strncmp in is_dst (expanding $ORIGIN in an RPATH), no frame of ours."""
    return "strncmp" in error["fns"] and "is_dst" in error["fns"] and not ours(error)


def test_valgrind_sees_the_loaders_numpy_false_positive(tmp_path):
    """The clean runs above are not clean by blindness to the one error the FMUs once needed a
    suppression file for: in the same setup (valgrind, no suppression, the hosts' environment)
    a bare ``python -c "import numpy"`` reports the dynamic loader's strncmp/is_dst reads
    (numpy's bundled libraries have an $ORIGIN RPATH; no orbatt code involved), and
    ``import math`` reports nothing."""
    env = host_env(tmp_path)
    _, control = run_valgrind([sys.executable, "-c", "import numpy"], tmp_path / "np.xml", env, tmp_path)
    assert control and all(_is_loader_strncmp(e) for e in control), describe(control)
    _, plain = run_valgrind([sys.executable, "-c", "import math"], tmp_path / "math.xml", env, tmp_path)
    assert not plain, describe(plain)


def test_no_fmu_ships_a_valgrind_suppression_file(fmu_paths):
    """No FMU loads numpy, so none ships (or needs) a suppression file: every valgrind run of
    this module uses none."""
    for model in MODELS:
        with zipfile.ZipFile(fmu_paths[model]) as z:
            assert not [n for n in z.namelist() if n.endswith(".supp")], model


def test_fmusim_under_valgrind_reports_no_error(fmu_paths, tmp_path):
    """The attitude FMU (it and three others imported numpy and aborted the checker at exit before)."""
    exe = require_tool(FMUSIM)
    fmu = fmu_paths["WheelRigidBody"]
    cmd = [exe, "--interface-type", "cs", "--stop-time", "1", "--output-interval", "0.5",
           "--output-file", str(tmp_path / "fmusim.csv"), str(fmu)]
    r, errors = run_valgrind(cmd, tmp_path / "vg.xml", host_env(tmp_path), tmp_path)
    assert r.returncode == 0, (r.returncode, r.stderr[-2000:])
    assert not errors, f"{len(errors)} memcheck error(s):\n{describe(errors)}"


def test_control_fmu_is_clean_in_both_hosts_under_valgrind(tmp_path):
    """The plain-C BouncingBall: the hosts themselves give valgrind nothing to report."""
    exe = require_tool(CHECKER)
    sim = require_tool(FMUSIM)
    fmu = exe.parent / "BouncingBall.fmu"
    r, errors = run_valgrind(checker_cmd(exe, fmu, tmp_path, 0.1, 10), tmp_path / "chk.xml",
                             host_env(tmp_path), tmp_path)
    assert r.returncode == 0 and not errors, (r.returncode, describe(errors))
    r, errors = run_valgrind([sim, "--interface-type", "cs", "--stop-time", "1", str(fmu)],
                             tmp_path / "sim.xml", host_env(tmp_path), tmp_path)
    assert r.returncode == 0 and not errors, (r.returncode, describe(errors))


def _unwrapped(fmu, model, dest):
    """A copy of ``fmu`` whose binary is pythonfmu's export library itself (as pythonfmu builds it)."""
    with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            if info.filename == "binaries/linux64/libpythonfmu-export.so":
                continue
            data = zin.read(info)
            if info.filename == f"binaries/linux64/{model}.so":
                data = zin.read("binaries/linux64/libpythonfmu-export.so")
            zout.writestr(info, data)
    return dest


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the life-cycle library is Linux only")
def test_valgrind_sees_the_unwrapped_pythonfmu_binary(fmu_paths, tmp_path):
    """The same run as above with pythonfmu 0.7's binary as the FMU's binary: valgrind must
    report the exit-time invalid read in finalizePythonInterpreter (the fault the life-cycle
    library removes), so the clean runs above are not clean by blindness."""
    exe = require_tool(CHECKER)
    fmu = _unwrapped(fmu_paths["KeplerOrbit"], "KeplerOrbit", tmp_path / "KeplerOrbit.fmu")
    r, errors = run_valgrind(checker_cmd(exe, fmu, tmp_path, 10.0, VALGRIND_STEPS), tmp_path / "vg.xml",
                             host_env(tmp_path), tmp_path)
    assert any(e["kind"] == "InvalidRead" and "finalizePythonInterpreter" in e["fns"]
               and "_dl_fini" in e["fns"] for e in errors), describe(errors)


PLAIN_FMPY = '''
import sys, tempfile
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
tmp = tempfile.mkdtemp(dir=sys.argv[1])
for cycle in range(2):                 # the second cycle instantiates again after the frees
    slaves = []
    for k, path in enumerate(sys.argv[2:]):
        md = read_model_description(path)
        s = FMU2Slave(guid=md.guid, unzipDirectory=extract(path, f"{tmp}/{cycle}_{k}"),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=f"i{k}")
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        slaves.append(s)
    for step in range(3):
        for s in slaves:
            s.doStep(step * 0.5, 0.5)
    for s in slaves:
        s.terminate()
        s.freeInstance()
print("PLAIN FMPY OK")
'''


def test_plain_fmpy_process_under_valgrind_has_no_error_in_our_binaries(fmu_paths, tmp_path):
    """A Python host that is not our master (fmpy alone, no orbatt import, so no
    release_pythonfmu_states): three different FMUs in one process, each from its own
    extraction, freed and instantiated again, then the interpreter exits. No memcheck error
    may have a frame in an FMU binary (pythonfmu's binary alone: the invalid read in
    finalizePythonInterpreter at exit). CPython's own reports (uninitialised values in
    the interpreter) are not ours and not asserted on."""
    from native_hosts import ours
    script = tmp_path / "plain_fmpy.py"
    script.write_text(PLAIN_FMPY)
    models = ("KeplerOrbit", "NaaszHallGuidance", "WheelRigidBody")
    env = {"PATH": "/usr/bin:/bin", "HOME": str(tmp_path), "PYTHONMALLOC": "malloc"}   # malloc: for valgrind
    cmd = [sys.executable, script, tmp_path] + [fmu_paths[m] for m in models]
    r, errors = run_valgrind(cmd, tmp_path / "vg.xml", env, tmp_path)
    assert r.returncode == 0 and "PLAIN FMPY OK" in r.stdout, (r.returncode, r.stderr[-2000:])
    mine = [e for e in errors if ours(e)]
    assert not mine, f"{len(mine)} memcheck error(s) in the FMU binaries:\n{describe(mine)}"


def _exports(lib, undefined=False):
    """The functions ``lib`` exports (``undefined``: the symbols it takes from the process)."""
    nm = shutil.which("nm")
    assert nm, "nm (binutils, installed with gcc) is needed to list a library's exports"
    if undefined:
        out = subprocess.run([nm, "-D", "--undefined-only", str(lib)], capture_output=True, text=True, check=True)
        return {ln.split()[-1] for ln in out.stdout.splitlines() if ln.strip()}
    out = subprocess.run([nm, "-D", "--defined-only", str(lib)], capture_output=True, text=True, check=True)
    return {ln.split()[-1] for ln in out.stdout.splitlines() if " T " in ln}


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the life-cycle library is Linux only")
def test_every_fmu_binary_is_the_life_cycle_library_over_pythonfmus(fmu_paths, tmp_path):
    """binaries/linux64/<Model>.so is ours: it exports every function of pythonfmu's export
    library (shipped next to it), is never unloaded (NODELETE), and has no Python symbol at link
    time (it finds a Python itself where the host has none, lifecycle.c)."""
    for model in MODELS:
        d = tmp_path / model
        with zipfile.ZipFile(fmu_paths[model]) as z:
            z.extractall(d, members=[f"binaries/linux64/{model}.so", "binaries/linux64/libpythonfmu-export.so"])
        ours_so, theirs = d / f"binaries/linux64/{model}.so", d / "binaries/linux64/libpythonfmu-export.so"
        assert _exports(theirs) >= {"fmi2Instantiate", "fmi2DoStep", "finalizePythonInterpreter"}
        assert _exports(ours_so) == {n for n in _exports(theirs) if n.startswith("fmi2")} | {"finalizePythonInterpreter"}
        dyn = subprocess.run(["readelf", "-d", str(ours_so)], capture_output=True, text=True).stdout
        assert "NODELETE" in dyn and "libpython" not in dyn, dyn[-1500:]
        # it loads into any process: no Python symbol at link time (the C API comes by dlsym)
        undefined = subprocess.run(["nm", "-D", "--undefined-only", str(ours_so)], capture_output=True,
                                   text=True, check=True).stdout.split()
        assert not [u for u in undefined if u.startswith(("Py", "_Py"))], undefined
        assert {"Py_IsInitialized", "Py_Initialize"} <= _exports(theirs, undefined=True), \
            "pythonfmu's library no longer takes the C API from the process: see lifecycle.c"


def test_build_reports_a_failing_c_compiler_in_one_line(monkeypatch):
    from master.errors import BuildError
    from master.fmi import build
    monkeypatch.setattr(build, "_compiled", {})
    monkeypatch.setenv("CC", "/bin/false")
    with pytest.raises(BuildError) as exc:
        build._compile_lifecycle(build.SOURCES / build.NATIVE_SOURCE)
    assert "lifecycle.c" in str(exc.value) and "/bin/false" in str(exc.value) and "\n" not in str(exc.value)
