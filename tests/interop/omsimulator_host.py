"""Helpers for the tests that run our FMUs and SSP export in OpenModelica's OMSimulator (not a test module).

A build of OMSimulator 3.0.0.post114 (Python package and command-line program) lives in
``<repo>/../shared/tools/omsimulator/`` (``ORBATT_OMSIMULATOR`` points elsewhere); its README says
how to use it. Where it is absent, or cannot run here, the tests skip with the reason, except under
CI (``CI=true``), where that is a failure (:func:`native_hosts.unavailable`).
"""
import csv
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

from native_hosts import PLAIN_PATH, _missing_libraries, unavailable

ROOT = Path(__file__).resolve().parents[2]
TOOL_ENV = "ORBATT_OMSIMULATOR"
#: the Debian packages the build needs besides the C and C++ runtime (its README)
DEBS = "libicu72"
#: the Python API, run in a child process: its log goes to the child's stdout
_API_SCRIPT = r"""
import sys, time
from OMSimulator import SSP
ssp, out, stop, h = sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4])
t0 = time.perf_counter()
m = SSP(ssp).instantiate()
m.setResultFile(out); m.setFixedStepSize(h); m.setStopTime(stop)
m.initialize(); m.stepUntil(stop)
m.terminate(); m.delete()
print(f"orbatt-test: wall {time.perf_counter() - t0:.3f} s", flush=True)
"""


def tool_dir():
    """Folder of the OMSimulator build: $ORBATT_OMSIMULATOR, else <repo>/../shared/tools/omsimulator."""
    return Path(os.environ.get(TOOL_ENV) or ROOT.parent / "shared" / "tools" / "omsimulator")


def require_omsimulator():
    """(folder of the build, its command-line program), both runnable here; else skip (fail on CI)."""
    folder = tool_dir()
    exe, lib = folder / "bin" / "OMSimulator", folder / "OMSimulator" / "libOMSimulator.so"
    for path in (exe, lib):
        if not path.is_file():
            unavailable(f"OMSimulator: {path} not found (set {TOOL_ENV} to the folder of an OMSimulator "
                        f"build; its PyPI package cannot be installed here)")
    missing = sorted(set(_missing_libraries(exe) + _missing_libraries(lib))) if shutil.which("ldd") else []
    if missing:
        unavailable(f"OMSimulator needs {', '.join(missing)} (apt-get install -y {DEBS})")
    try:
        import lxml  # noqa: F401  (OMSimulator's Python package imports it)
    except ImportError:
        unavailable("OMSimulator's Python package needs lxml (pip install lxml)")
    return folder, exe


def run_api(ssp, out_csv, stop, step, cwd):
    """Run ``ssp`` in OMSimulator's Python API in a child process whose environment is only PATH and
    PYTHONPATH; (return code, log, wall seconds of the simulation as the child measured it)."""
    folder, _ = require_omsimulator()
    env = {"PATH": PLAIN_PATH, "PYTHONPATH": str(folder)}
    r = subprocess.run([sys.executable, "-c", _API_SCRIPT, str(ssp), str(out_csv), repr(stop), repr(step)],
                       cwd=cwd, env=env, capture_output=True, text=True, timeout=900)
    log = r.stdout + r.stderr
    wall = next((float(ln.split()[2]) for ln in log.splitlines() if ln.startswith("orbatt-test: wall")), None)
    return r.returncode, log, wall


def run_cli(model, out_csv, stop, cwd, step=None):
    """Run an FMU or an SSP in OMSimulator's command-line program under ``env -i PATH=/usr/bin:/bin``;
    (return code, log, wall seconds of the process)."""
    _, exe = require_omsimulator()
    args = [str(exe), f"--stopTime={stop!r}", f"--resultFile={out_csv}"]
    if step is not None:
        args.append(f"--stepSize={step!r}")
    t0 = time.perf_counter()
    r = subprocess.run(["env", "-i", f"PATH={PLAIN_PATH}", *args, str(model)], cwd=cwd,
                       capture_output=True, text=True, timeout=900)
    return r.returncode, r.stdout + r.stderr, time.perf_counter() - t0


def problems(log):
    """The log's lines that are warnings or errors."""
    return [ln for ln in log.splitlines() if ln.lstrip().lower().startswith(("warning", "error", "fatal"))]


def read_result(path):
    """(column names, {time: row of floats}) of an OMSimulator CSV; a time written twice (it emits
    events at each communication point) keeps its last row."""
    with open(path, newline="") as f:
        rows = csv.reader(f)
        names = next(rows)
        out = {}
        for r in rows:
            vals = [float(x) for x in r]
            out[vals[0]] = vals
    return names, out
