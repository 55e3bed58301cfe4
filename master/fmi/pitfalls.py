"""Warnings about the known pitfalls of pythonfmu FMUs in other FMI tools.

``orbatt check`` prints these after fmpy's validation and the role check.
They are warnings, not errors: the FMU may still run where the pitfall does
not apply (e.g. a Python host that has numpy).
"""
import re
import subprocess
import zipfile

from orbatt_core.interfaces import MODELS

from .fmu import read_description


_SMOKE = r"""
import sys
import tempfile
from master.fmi.fmu import install_exit_workaround
install_exit_workaround()   # the pythonfmu 0.7 exit-time workaround (release_pythonfmu_states)
from master.fmi.archive import extract_fmu   # bounded; its folder is removed at exit
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.fmi2 import fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE
from fmpy.fmi1 import calloc, free
path = sys.argv[1]
errors = []
def log(env, name, status, category, message):
    if status >= 3:
        errors.append(message.decode("utf-8", "replace") if message else "")
cb = fmi2CallbackFunctions()
cb.logger = fmi2CallbackLoggerTYPE(log)
cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
md = read_model_description(path)
d = str(extract_fmu(path))
s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
              instanceName="check")
s.instantiate(loggingOn=True, callbacks=cb)
s.setupExperiment(startTime=0.0)
s.enterInitializationMode()
s.exitInitializationMode()
if errors:   # an error logged during initialisation is its failure (pythonfmu returns fmi2OK)
    sys.exit("error logged during initialisation: " + errors[-1].strip().splitlines()[-1])
s.terminate()
s.freeInstance()
print("instantiated")
"""


def _links_libpython(fmu_path):
    """True/False: does the FMU's linux64 binary list libpython as a needed library (None: no binary)."""
    with zipfile.ZipFile(fmu_path) as z:
        libs = [n for n in z.namelist() if n.startswith("binaries/linux64/") and n.endswith(".so")]
        if not libs:
            return None
        data = z.read(libs[0])
    return re.search(rb"libpython3\.\d+", data) is not None


#: resources/ member our FMUs' Linux binary reads (master/fmi/build.py PYTHON_RECORD): its
#: presence marks an FMU whose binary finds a Python itself (fmu_sources/native/lifecycle.c)
_PYTHON_RECORD = "resources/orbatt-python.txt"
#: the folders lifecycle.c looks in for libpython3.X.so.1.0 besides the dynamic loader's cache
_SYSTEM_LIBRARY_DIRS = ("/usr/local/lib", "/usr/local/lib64", "/usr/lib/x86_64-linux-gnu",
                        "/usr/lib/aarch64-linux-gnu", "/usr/lib64", "/usr/lib")


def _build_record(fmu_path):
    """{key: value} of the FMU's build-Python record, or None for a binary that does not search."""
    with zipfile.ZipFile(fmu_path) as z:
        if _PYTHON_RECORD not in z.namelist():
            return None
        text = z.read(_PYTHON_RECORD).decode("utf-8", "replace")
    return dict(ln.split("=", 1) for ln in text.splitlines() if "=" in ln and not ln.startswith("#"))


def _libpython_a_c_host_finds(record):
    """What the binary's search would take on this machine (a library path or the override), or
    None: the override, the recorded library, a system libpython3.X.so.1.0 (the python3 on PATH,
    its last candidate, may still have one: not asked here)."""
    import ctypes.util
    import os
    from pathlib import Path
    if os.environ.get("ORBATT_FMU_PYTHON"):
        return f"ORBATT_FMU_PYTHON={os.environ['ORBATT_FMU_PYTHON']}"
    if record.get("library") and Path(record["library"]).is_file():
        return record["library"]
    for minor in range(20, 9, -1):
        name = f"libpython3.{minor}.so.1.0"
        if ctypes.util.find_library(f"python3.{minor}"):
            return name
        for d in _SYSTEM_LIBRARY_DIRS:
            if (Path(d) / name).is_file():
                return str(Path(d) / name)
    return None


def smoke_instantiate(fmu_path, python=None, timeout=120, env=None):
    """Instantiate and initialise the FMU in a fresh Python process; (ok, last stderr line).

    The process gets a private TMPDIR, removed afterwards: an FMU that crashes or hangs it
    leaves no extraction folder behind."""
    import os
    import shutil
    import sys
    import tempfile
    private = tempfile.mkdtemp(prefix="orbatt_check_")
    try:
        r = subprocess.run([python or sys.executable, "-c", _SMOKE, str(fmu_path)], capture_output=True,
                           text=True, timeout=timeout, env={**(env or os.environ), "TMPDIR": private})
    except subprocess.TimeoutExpired:
        return False, f"did not end within {timeout:g} s (an FMI call of initialisation hangs; --fmi-timeout)"
    finally:
        shutil.rmtree(private, ignore_errors=True)
    ok = r.returncode == 0 and "instantiated" in r.stdout
    tail = (r.stderr.strip().splitlines() or [""])[-1]
    return ok, f"exit code {r.returncode}: {tail}" if tail else f"exit code {r.returncode}"


def _python_needed(md):
    """What the host's Python must bring for this FMU: only the standard library for the
    project's models (the registry's), whatever its code imports for any other."""
    if md.modelName not in MODELS:
        return "what the FMU's code imports (e.g. numpy)"
    return "nothing but the standard library (no numpy needed)"


def pythonfmu_warnings(fmu_path, python_check=True, env=None):
    """List of warning lines for one FMU file.

    Parameters
    ----------
    fmu_path : path-like
    python_check : bool
        Also instantiate and initialise the FMU in a fresh Python process
        (:func:`smoke_instantiate`): this runs the FMU's code. False: only the
        archive and modelDescription.xml are read (``orbatt check --static``).
    env : dict, optional
        Environment of that process.
    """
    md = read_description(fmu_path)
    out = []
    cs = md.coSimulation
    is_pythonfmu = (md.generationTool or "").lower().startswith("pythonfmu")
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    need_iu = [v.name for v in outputs if v.initial in (None, "calculated", "approx")]
    if need_iu and not md.initialUnknowns:
        out.append(f"{len(need_iu)} output(s) with initial 'calculated'/'approx' but no "
                   f"ModelStructure/InitialUnknowns (pythonfmu writes none): e.g. {need_iu[0]}; "
                   f"declare outputs with initial='exact' and a start value")
    record = _build_record(fmu_path) if is_pythonfmu else None
    if cs is not None and cs.needsExecutionTool:
        where = ("an embedded CPython >= 3.10 (a Python host's own; in any other host on Linux one "
                 "the FMU's binary finds itself)" if record is not None else "the host's Python interpreter")
        out.append(f"needsExecutionTool=\"true\": the FMU runs Python code in {where} (pythonfmu); "
                   f"that Python needs {_python_needed(md)}")
    reals = [v for v in md.modelVariables if v.type == "Real"]
    no_unit = [v.name for v in reals if not v.unit and not (v.declaredType and v.declaredType.unit)
               and not (v.description or "").startswith("[-]")]
    if no_unit:
        out.append(f"{len(no_unit)} Real variable(s) without a unit and not described as "
                   f"dimensionless: {', '.join(no_unit[:6])}{' …' if len(no_unit) > 6 else ''}")
    if record is not None:
        found = _libpython_a_c_host_finds(record)
        if found is None:
            out.append("a C/C++ host on this machine would find no CPython >= 3.10 for the FMU's binary: "
                       f"the build's {record.get('library') or '(none recorded)'} is not here and no "
                       "libpython3.X.so.1.0 is installed (Debian: apt-get install libpython3.11); only "
                       "the python3 on PATH is left, if it has a shared library. ORBATT_FMU_PYTHON "
                       "names one (docs/other_tools.md)")
    elif is_pythonfmu and _links_libpython(fmu_path) is False:
        out.append("the pythonfmu binary does not link libpython: it takes the Python C API from the "
                   "host process. Python hosts (fmpy, ecospy, libcosimpy) work; a C/C++ host needs "
                   "libpython3.x.so preloaded (LD_PRELOAD) and PYTHONHOME/PYTHONPATH set to an "
                   f"environment that has {_python_needed(md)} (docs/other_tools.md)")
    if python_check:             # runs the FMU's code (any FMU: does its binary load and initialise?)
        ok, detail = smoke_instantiate(fmu_path, env=env)
        if not ok:
            hint = " (numpy is not importable by the embedded interpreter)" if "numpy" in detail else ""
            out.append(f"instantiating in a fresh Python process failed{hint}: {detail.strip()}")
    return out
