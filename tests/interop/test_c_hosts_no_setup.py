"""Every FMU in the two C hosts as another machine would see it: no set-up at all.

* ``plain``: ``env -i PATH=/usr/bin:/bin`` (no LD_PRELOAD, PYTHONHOME, PYTHONPATH). The FMU's
  binary (fmu_sources/native/lifecycle.c) finds a Python itself: here the one that built it
  (its record in resources/orbatt-python.txt).
* ``hidden``: the same in a mount namespace where the build Python (the whole pyenv), every
  virtual environment and the folders the FMUs' records name are covered by a tmpfs, so
  that only Debian's ``python3`` without numpy is left (``apt-get install libpython3.11``).
  Needs root and ``unshare``; skipped otherwise, failed under CI. Every FMU runs there: they
  need nothing but the standard library.

Both must exit 0 without a warning or error and reproduce fmpy's outputs (fmusim to its 16
digits, the checker bit for bit), and valgrind must report no error. The failure modes
(no libpython anywhere, no standard library, a Python older than 3.10, a damaged
``resources/``) must end in an fmi2Instantiate that returns NULL with one message naming
what was tried, and a clean non-zero exit: no signal, no abort.
"""
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

from fmu_archive import rezip
from interop_cases import check_nontrivial
from master.fmi.build import MODELS
from master.interop.hosts import run_fmu_fmpy
from native_hosts import (PYTHON_RECORD, assert_matches, case_of, checker_case_inputs, checker_cmd,
                          checker_counts, describe, fmusim_cmd, hidden_python, plain_env,
                          python_folders_to_hide, read_csv, require_namespaces, require_tool,
                          run_valgrind, system_libpythons)

pytestmark = [pytest.mark.interop,
              pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the C hosts here are Linux's")]

CHECKER = "fmuCheck.linux64"
FMUSIM = "fmusim"
SETTINGS = ("plain", "hidden")
#: the line the binary logs (loggingOn, status OK) naming the Python the slave runs in
RUNS_IN = "orbatt FMU binary: the slave runs in "
#: the start of the one message of a failed search (lifecycle.c ensure_loaded)
NO_PYTHON = "orbatt FMU binary: no usable CPython >= 3.10 for this FMU"
#: exit codes of a failed fmi2Instantiate: fmusim's error exit, the checker's
FAILED_EXIT = {FMUSIM: 3, CHECKER: 1}


@pytest.fixture(scope="module")
def hidden(fmu_paths):
    """The folders to hide, after checking that inside the namespace the only Python left is
    the system's (/usr/bin/python3, prefix /usr) and that it has no numpy."""
    require_namespaces()
    folders = python_folders_to_hide(fmu_paths.values())
    probe = ("import sys\nprint(sys.prefix)\ntry:\n    import numpy\n    print('numpy')\n"
             "except ImportError:\n    print('no numpy')\n")
    r = subprocess.run(hidden_python(["python3", "-c", probe], folders), env=plain_env(),
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["/usr", "no", "numpy"], (r.stdout, folders)
    for fmu in fmu_paths.values():          # what the FMU recorded is gone in there
        rec = _record(fmu)
        gone = subprocess.run(hidden_python(["test", "!", "-e", rec["library"]], folders), env=plain_env())
        assert gone.returncode == 0, f"{rec['library']} is still visible with {folders} hidden"
    return folders


def _record(fmu):
    from native_hosts import build_record
    return build_record(fmu)


def _command(setting, cmd, request):
    """``cmd`` as the setting runs it (``hidden``: in the namespace)."""
    if setting == "plain":
        return cmd
    return hidden_python(cmd, request.getfixturevalue("hidden"))



def _run(cmd, cwd, timeout=300, env=None):
    return subprocess.run(cmd, env=env or plain_env(), cwd=cwd, capture_output=True, text=True, timeout=timeout)


def _host_and_case(host, model, setting, fmu_paths):
    """(host executable, FMU, case) of a run."""
    return require_tool(host), *case_of(model, fmu_paths)


@pytest.mark.parametrize("setting", SETTINGS)
@pytest.mark.parametrize("model", MODELS)
def test_fmusim_with_no_setup_matches_fmpy(model, setting, fmu_paths, tmp_path, request):
    exe, fmu, (start, outputs, h, n) = _host_and_case(FMUSIM, model, setting, fmu_paths)
    cmd = fmusim_cmd(exe, model, fmu_paths, tmp_path / "fmusim.csv", log_level="ok")
    r = _run(_command(setting, cmd, request), tmp_path)
    assert r.returncode == 0, (r.returncode, r.stdout[-1000:], r.stderr[-2000:])
    # the one line logged is the binary's, naming the Python the slave runs in: no warning, no error
    lines = (r.stdout + r.stderr).strip().splitlines()
    assert len(lines) == 1 and RUNS_IN in lines[0], lines[-5:]
    rec = _record(fmu)
    if setting == "plain":
        assert f"from {rec['library']} (the Python that built the FMU), home {rec['home']}" in lines[0], lines
    else:
        assert "(the system's, by soname), home /usr" in lines[0], lines
    ref = run_fmu_fmpy(fmu, start, outputs, h, n)
    check_nontrivial(model, ref)
    # fmusim writes 16 significant digits (%.16g): 5e-16 relative at most
    assert_matches(read_csv(tmp_path / "fmusim.csv"), ref, outputs, f"fmusim {model} ({setting})", rtol=1e-15)


@pytest.mark.parametrize("setting", SETTINGS)
@pytest.mark.parametrize("model", MODELS)
def test_compliance_checker_with_no_setup_matches_fmpy(model, setting, fmu_paths, tmp_path, request):
    exe, fmu, (start, outputs, h, n) = _host_and_case(CHECKER, model, setting, fmu_paths)
    inputs = checker_case_inputs(model, fmu_paths, tmp_path / "inputs.csv")
    r = _run(_command(setting, checker_cmd(exe, fmu, tmp_path, h, n, tmp_path / "inputs.csv"), request), tmp_path)
    assert r.returncode == 0, (r.returncode, r.stdout[-1000:], r.stderr[-2000:])
    assert checker_counts(r.stdout + r.stderr) == (0, 0, 0), r.stdout[-2000:] + r.stderr[-2000:]
    ref = run_fmu_fmpy(fmu, inputs, outputs, h, n)
    # bit for bit (the checker writes 17 digits; a CSV row at every communication point)
    assert_matches(read_csv(tmp_path / "checker.csv"), ref, outputs, f"{CHECKER} {model} ({setting})", rtol=0.0)


#: valgrind runs: (host, model, setting); two steps each (valgrind slows Python ~30x)
VALGRIND_RUNS = [(CHECKER, "KeplerOrbit", "plain"), (CHECKER, "WheelRigidBody", "plain"),
                 (FMUSIM, "ThrustGate", "plain"), (CHECKER, "KeplerOrbit", "hidden"),
                 (FMUSIM, "CowellJ2Orbit", "hidden"), (CHECKER, "NaaszHallGuidance", "hidden")]


@pytest.mark.parametrize("host, model, setting", VALGRIND_RUNS)
def test_no_setup_run_under_valgrind_reports_no_error(host, model, setting, fmu_paths, tmp_path, request):
    """The search for a Python, its dlopen and initialisation, and the exit: no memcheck error
    at all (leaks aside), with no suppression file."""
    exe, fmu, (start, outputs, h, n) = _host_and_case(host, model, setting, fmu_paths)
    if host == CHECKER:
        cmd = checker_cmd(exe, fmu, tmp_path, h, 2)
    else:
        cmd = [str(exe), "--interface-type", "cs", "--stop-time", repr(2 * h), "--output-interval", repr(h),
               "--output-file", str(tmp_path / "fmusim.csv"), str(fmu)]
    wrap = None
    if setting == "hidden":     # the namespace wraps valgrind and the host together
        folders = request.getfixturevalue("hidden")
        wrap = lambda full: hidden_python(full, folders)      # noqa: E731
    r, errors = run_valgrind(cmd, tmp_path / "vg.xml", plain_env(), tmp_path, wrap=wrap)
    assert r.returncode == 0, (r.returncode, r.stdout[-1000:], r.stderr[-2000:])
    assert not errors, f"{len(errors)} memcheck error(s) ({host}, {model}, {setting}):\n{describe(errors)}"


# ------------------------------------------------------------------------------ failure modes
def _both_hosts(fmu, tmp_path, wrap=lambda cmd: cmd, env=None):
    """{host: completed process} of both hosts on ``fmu`` (two steps of 1 s)."""
    out = {}
    for host in (FMUSIM, CHECKER):
        exe = require_tool(host)
        d = tmp_path / host
        d.mkdir()
        cmd = (checker_cmd(exe, fmu, d, 1.0, 2) if host == CHECKER else
               [str(exe), "--interface-type", "cs", "--stop-time", "2", "--output-interval", "1",
                "--output-file", str(d / "out.csv"), str(fmu)])
        out[host] = _run(wrap(cmd), d, timeout=120, env=env)
    return out


def _assert_one_failure_message(runs, *must_say, override=True):
    """Each host: fmi2Instantiate failed cleanly (the host's own error exit, no signal, no
    abort) and printed the binary's message once, saying every one of ``must_say`` (and, with
    ``override``, naming the override variable)."""
    for host, r in runs.items():
        text = r.stdout + r.stderr
        assert r.returncode == FAILED_EXIT[host], (host, r.returncode, text[-2000:])
        for sign in ("Segmentation", "Aborted", "core dumped", "Fatal Python error", "corrupted"):
            assert sign not in text, (host, text[-2000:])
        assert text.count("orbatt FMU binary:") == 1, (host, text[-3000:])
        line = next(ln for ln in text.splitlines() if "orbatt FMU binary:" in ln)
        for words in must_say:
            assert words in line, (host, words, line)
        assert ("ORBATT_FMU_PYTHON" in line) == override, line


def test_no_libpython_anywhere(fmu_paths, tmp_path, hidden):
    """Build Python hidden and every system libpython3*.so* covered by /dev/null: the message
    lists the four candidates in order, each with why it failed."""
    blank = system_libpythons()
    assert blank, "no system libpython3*.so* to hide: this test would test the plain case"
    runs = _both_hosts(fmu_paths["KeplerOrbit"], tmp_path, wrap=lambda cmd: hidden_python(cmd, hidden, blank))
    rec = _record(fmu_paths["KeplerOrbit"])
    _assert_one_failure_message(runs, NO_PYTHON, "Tried, in order: ORBATT_FMU_PYTHON: not set; ",
                                f"{rec['library']} (the Python that built the FMU): cannot load",
                                "system libpython3.X.so.1.0 (X = 10 to 20): ", "not found by the dynamic loader",
                                "(python3 on PATH): ", "Set ORBATT_FMU_PYTHON to a python3 executable")


def test_a_libpython_without_its_standard_library(fmu_paths, tmp_path):
    """A copy of the build's libpython alone in a folder (ORBATT_FMU_PYTHON): refused before
    the interpreter starts (it would abort the host: "No module named 'encodings'")."""
    lib = tmp_path / "lonely" / "lib" / sysconfig.get_config_var("INSTSONAME")
    lib.parent.mkdir(parents=True)
    lib.write_bytes((Path(sysconfig.get_config_var("LIBDIR")) / lib.name).read_bytes())
    runs = _both_hosts(fmu_paths["KeplerOrbit"], tmp_path, env={**plain_env(), "ORBATT_FMU_PYTHON": str(lib)})
    v = f"{sys.version_info[0]}.{sys.version_info[1]}"
    _assert_one_failure_message(runs, NO_PYTHON, f"{lib} (ORBATT_FMU_PYTHON): Python {v}.",
                                f"its standard library (lib/python{v}/encodings) is in none of the 3 folders")


def test_a_python_older_than_the_minimum(fmu_paths, tmp_path):
    """A libpython that says it is 3.8.0 (a shared library exporting only Py_GetVersion and
    Py_IsInitialized): refused by its version, before any other function of it is called."""
    src = tmp_path / "old.c"
    src.write_text('const char *Py_GetVersion(void) { return "3.8.0 (default, Oct 14 2019)"; }\n'
                   'int Py_IsInitialized(void) { return 0; }\n')
    lib = tmp_path / "libpython3.8.so.1.0"
    subprocess.run(["gcc", "-shared", "-fPIC", "-o", str(lib), str(src)], check=True)
    runs = _both_hosts(fmu_paths["KeplerOrbit"], tmp_path, env={**plain_env(), "ORBATT_FMU_PYTHON": str(lib)})
    _assert_one_failure_message(runs, NO_PYTHON, f"{lib} (ORBATT_FMU_PYTHON): Python 3.8.0 is older than 3.10")


def test_a_damaged_build_record_with_no_other_python(fmu_paths, tmp_path, hidden):
    """resources/orbatt-python.txt overwritten with garbage, nothing else to find: the message
    says the record is damaged (and what else was tried)."""
    fmu = rezip(fmu_paths["KeplerOrbit"], tmp_path / "KeplerOrbit.fmu", {PYTHON_RECORD: b"\x00garbage\n"})
    runs = _both_hosts(fmu, tmp_path, wrap=lambda cmd: hidden_python(cmd, hidden, system_libpythons()))
    _assert_one_failure_message(runs, NO_PYTHON, f"/{PYTHON_RECORD}: no library=/path line (damaged?)",
                                "(python3 on PATH): ")


def test_a_damaged_build_record_falls_through_to_the_system_python(fmu_paths, tmp_path, hidden):
    """The same damaged record where the system has a Python: the FMU runs on it."""
    fmu = rezip(fmu_paths["KeplerOrbit"], tmp_path / "KeplerOrbit.fmu", {PYTHON_RECORD: b"\x00garbage\n"})
    exe = require_tool(FMUSIM)
    r = _run(hidden_python([exe, "--interface-type", "cs", "--stop-time", "2", "--output-interval", "1",
                            "--logging-on", "--log-level", "ok", "--output-file", tmp_path / "o.csv", fmu],
                           hidden), tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "(the system's, by soname), home /usr" in r.stdout + r.stderr, r.stdout + r.stderr


DAMAGED_SLAVES = {
    # resources/ member replaced (None: left out) → what the one message says
    "missing": (None, False, ["the slave script ", "/resources/KeplerOrbit.py (named by slavemodule.txt): "
                              "cannot read: No such file or directory", "the FMU's resources/ folder is damaged"]),
    "syntax": (b"class (:\n", False, ["/resources/KeplerOrbit.py does not compile: invalid syntax (",
                                      "the FMU's resources/ folder is damaged"]),
    "import": (b"import orbatt_no_such_module\n", True,
               ["orbatt FMU binary: pythonfmu could not create the slave in Python "]),
}


@pytest.mark.parametrize("damage", DAMAGED_SLAVES)
def test_a_slave_that_cannot_be_created(damage, fmu_paths, tmp_path):
    """resources/ with the slave script missing, not compiling, or importing what is not there.
    pythonfmu 0.7 segfaults on the first (it calls the NULL class findClass returns) and calls
    Py_Finalize on the second; the binary checks the script first. Each: one message naming
    the Python in use, and fmi2Instantiate returns NULL."""
    data, override, words = DAMAGED_SLAVES[damage]
    fmu = rezip(fmu_paths["KeplerOrbit"], tmp_path / "KeplerOrbit.fmu", {"resources/KeplerOrbit.py": data})
    runs = _both_hosts(fmu, tmp_path)
    _assert_one_failure_message(runs, *words, f"from {_record(fmu)['library']} (the Python that built the FMU)",
                                override=override)


def test_master_interop_env_stays_an_override(fmu_paths, tmp_path):
    """``python -m master.interop env`` (LD_PRELOAD, PYTHONHOME, PYTHONPATH) still works: the
    preloaded library is used, with the user's PYTHONHOME. A PYTHONHOME without a standard
    library is refused with a message instead of the host's abort of before."""
    from master.interop.hosts import embedded_python_env
    env = {**plain_env(), **embedded_python_env()}
    exe = require_tool(FMUSIM)
    cmd = [str(exe), "--interface-type", "cs", "--stop-time", "2", "--output-interval", "1",
           "--logging-on", "--log-level", "ok", "--output-file", str(tmp_path / "o.csv"), str(fmu_paths["KeplerOrbit"])]
    r = _run(cmd, tmp_path, env=env)
    assert r.returncode == 0 and "(already in the host process)" in r.stdout + r.stderr, r.stdout + r.stderr
    runs = _both_hosts(fmu_paths["KeplerOrbit"], tmp_path, env={**env, "PYTHONHOME": sys.prefix + "-nothing"})
    _assert_one_failure_message(runs, NO_PYTHON, "(already in the host process)",
                                f"but PYTHONHOME={sys.prefix}-nothing has no lib/python")


def test_the_only_python_symbols_are_taken_at_run_time(fmu_paths, tmp_path):
    """An FMU's binary loads into a process without Python: dlopen it from a C program that
    has no Python and call fmi2GetVersion (the checker's 'undefined symbol: Py_IsInitialized')."""
    src = tmp_path / "load.c"
    src.write_text('#include <dlfcn.h>\n#include <stdio.h>\n'
                   'int main(int argc, char **argv) { void *h = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);\n'
                   '  if (!h) { puts(dlerror()); return 1; }\n'
                   '  const char *(*v)(void) = (const char *(*)(void))dlsym(h, "fmi2GetVersion");\n'
                   '  printf("%s %d\\n", v(), dlsym(RTLD_DEFAULT, "Py_IsInitialized") != 0); return 0; }\n')
    exe = tmp_path / "load"
    subprocess.run(["gcc", "-o", str(exe), str(src), "-ldl"], check=True)
    with zipfile.ZipFile(fmu_paths["KeplerOrbit"]) as z:
        z.extract("binaries/linux64/KeplerOrbit.so", tmp_path)
    r = _run([exe, tmp_path / "binaries/linux64/KeplerOrbit.so"], tmp_path)
    assert (r.returncode, r.stdout.strip()) == (0, "2.0 0"), r.stdout + r.stderr
