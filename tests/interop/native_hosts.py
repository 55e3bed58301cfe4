"""Helpers for the tests that run our FMUs in hosts written in C/C++ (not a test module).

The two community C hosts (the Reference FMUs' ``fmusim`` and the FMI Compliance Checker
``fmuCheck.linux64``, see their README) live in ``<repo>/../shared/tools/c-hosts/`` in the CI
clone; ``ORBATT_C_HOSTS`` points elsewhere. Where a tool is absent the tests skip with the
reason, except under CI (``CI=true``), where an absent tool is a failure.

valgrind runs write XML (``--xml=yes``) so that every error is read with its stacks: an error
is *ours* when a frame of any of its stacks lies in an FMU binary (``binaries/linux64/``).

A host runs as another machine would see it: :func:`plain_env` (``env -i PATH=/usr/bin:/bin``),
and :func:`hidden_python` wraps a command so that it runs in a mount namespace where the Python
that built the FMUs and every virtual environment are hidden (root and ``unshare`` needed).
"""
import os
import re
import shlex
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description

from interop_cases import CASES

ROOT = Path(__file__).resolve().parents[2]
TOOLS_ENV = "ORBATT_C_HOSTS"


def tools_dir():
    """Folder of the C hosts: $ORBATT_C_HOSTS, else <repo>/../shared/tools/c-hosts."""
    return Path(os.environ.get(TOOLS_ENV) or ROOT.parent / "shared" / "tools" / "c-hosts")


def unavailable(reason):
    """Skip with ``reason``; under CI (CI=true) fail instead: CI must run these tests."""
    if os.environ.get("CI", "").lower() == "true":
        pytest.fail(f"CI=true but {reason}", pytrace=False)
    pytest.skip(reason)


def _missing_libraries(exe):
    """Shared libraries ``exe`` needs that the loader cannot find (from ldd)."""
    r = subprocess.run(["ldd", str(exe)], capture_output=True, text=True)
    return [ln.split()[0] for ln in r.stdout.splitlines() if "not found" in ln]


def require_tool(name):
    """Path of the C host ``name`` (in tools_dir()), runnable here; else skip (or fail on CI)."""
    path = tools_dir() / name
    if not path.is_file():
        unavailable(f"{name} not found in {tools_dir()} (set {TOOLS_ENV} to the folder of the C hosts)")
    missing = _missing_libraries(path) if shutil.which("ldd") else []
    if missing:
        unavailable(f"{name} needs {', '.join(missing)} "
                    "(apt-get install -y libxml2 libminizip1 libsundials-cvode6)")
    return path


def require_valgrind():
    """Path of valgrind; else skip (or fail on CI)."""
    exe = shutil.which("valgrind")
    if not exe:
        unavailable("valgrind is not installed (apt-get install -y valgrind)")
    return exe


def host_env(home):
    """Environment of a C host: minimal PATH, HOME, and the embedded interpreter's variables."""
    from master.interop.hosts import embedded_python_env
    return {"PATH": "/usr/bin:/bin", "HOME": str(home), "LANG": "C.UTF-8", **embedded_python_env()}


#: the PATH of ``env -i PATH=/usr/bin:/bin``: a C host's whole environment in the no-set-up runs
PLAIN_PATH = "/usr/bin:/bin"
#: the FMU's record of the Python that built it (master/fmi/build.py PYTHON_RECORD)
PYTHON_RECORD = "resources/orbatt-python.txt"
#: where a libpython3.X.so.1.0 may be (lifecycle.c SYSTEM_LIBRARY_DIRS, and the loader's own)
SYSTEM_LIBRARY_DIRS = ("/usr/local/lib", "/usr/local/lib64", "/usr/lib/x86_64-linux-gnu", "/usr/lib64",
                       "/usr/lib", "/lib/x86_64-linux-gnu", "/lib64", "/lib")


def plain_env():
    """``env -i PATH=/usr/bin:/bin``: no LD_PRELOAD, PYTHONHOME, PYTHONPATH, not even HOME."""
    return {"PATH": PLAIN_PATH}


def build_record(fmu):
    """{key: value} of the FMU's resources/orbatt-python.txt (library, home, version)."""
    with zipfile.ZipFile(fmu) as z:
        text = z.read(PYTHON_RECORD).decode()
    return dict(ln.split("=", 1) for ln in text.splitlines() if "=" in ln and not ln.startswith("#"))


def python_folders_to_hide(fmus):
    """The build Python's installation (a pyenv root as a whole), this process's venv, every
    venv of this checkout and of its sibling worktrees, and what the FMUs' records name."""
    out = {Path(sys.prefix), Path(sys.base_prefix)}
    base = Path(sys.base_prefix)
    if base.parent.name == "versions":                   # pyenv: <root>/versions/<version>
        out.add(base.parent.parent)
    for fmu in fmus:
        rec = build_record(fmu)
        out.add(Path(rec["home"]))
        if rec.get("library"):
            out.add(Path(rec["library"]).parent)
    for folder in (ROOT, *ROOT.parent.iterdir()) if ROOT.parent.is_dir() else (ROOT,):
        for venv in (folder, *(folder.iterdir() if folder.is_dir() else ())):
            if (venv / "pyvenv.cfg").is_file():
                out.add(venv)
    system = {Path(p) for p in ("/", "/usr", "/usr/local", "/usr/lib", "/lib", "/bin", "/usr/bin")}
    clash = sorted(str(p) for p in out if p in system)
    if clash:
        unavailable(f"the build Python lives in {', '.join(clash)}: it cannot be hidden from a host")
    # outermost first: a folder inside one already hidden needs no mount of its own
    kept = []
    for p in sorted(out, key=lambda p: len(p.parts)):
        if p.is_dir() and not any(p.is_relative_to(k) for k in kept):
            kept.append(p)
    return kept


def system_libpythons():
    """Every libpython3*.so* file (resolved) in the system's library folders."""
    found = set()
    for d in SYSTEM_LIBRARY_DIRS:
        for f in Path(d).glob("libpython3*.so*") if Path(d).is_dir() else ():
            found.add(f.resolve())
    return sorted(str(f) for f in found if f.is_file())


def require_namespaces():
    """Skip (fail under CI) unless this process can make a mount namespace (root, unshare)."""
    if os.geteuid() != 0:
        unavailable("hiding the build Python needs root (unshare -m, mount -t tmpfs)")
    if not shutil.which("unshare"):
        unavailable("unshare (util-linux) is not installed")
    r = subprocess.run(["unshare", "-m", "--propagation", "private", "true"], capture_output=True, text=True)
    if r.returncode != 0:
        unavailable(f"unshare -m does not work here: {r.stderr.strip()}")


def hidden_python(cmd, hide, blank=()):
    """``cmd`` run by ``unshare -m`` with a tmpfs over every folder of ``hide`` and /dev/null over
    every file of ``blank`` (visible to ``cmd`` only; the mounts end with it)."""
    mounts = [f"mount -t tmpfs -o size=1m tmpfs {shlex.quote(str(d))}" for d in hide]
    mounts += [f"mount --bind /dev/null {shlex.quote(str(f))}" for f in blank]
    script = " && ".join(mounts + ['exec "$@"'])
    return ["unshare", "-m", "--propagation", "private", "/bin/sh", "-c", script, "hidden", *map(str, cmd)]


def format_value(value, var):
    """A start value as the C hosts' command lines and CSV files take it."""
    if var.type == "Boolean":
        return "true" if value else "false"
    return repr(float(value))


def case_of(model, fmu_paths):
    """(FMU path, (start values, outputs, step [s], steps)) of ``model``'s case."""
    if model not in CASES:
        pytest.fail(f"no case for {model} in tests/interop/interop_cases.py: add one")
    return fmu_paths[model], CASES[model]


def fmusim_cmd(exe, model, fmu_paths, out_csv, log_level="warning"):
    """fmusim on ``model``'s case: every start value set, every output written to ``out_csv``."""
    fmu, (start, outputs, h, n) = case_of(model, fmu_paths)
    md = {v.name: v for v in read_model_description(fmu).modelVariables}
    cmd = [str(exe), "--interface-type", "cs", "--stop-time", repr(n * h), "--output-interval", repr(h),
           "--logging-on", "--log-level", log_level, "--output-file", str(out_csv)]
    for name, value in start.items():
        cmd += ["--start-value", name, format_value(value, md[name])]
    for name in outputs:
        cmd += ["--output-variable", name]
    return cmd + [str(fmu)]


def checker_cmd(exe, fmu, tmp_path, h, n, inputs_csv=None):
    """fmuCheck.linux64: ``n`` steps of ``h``, output to tmp_path/checker.csv, inputs from a CSV."""
    cmd = [str(exe), "-h", repr(h), "-s", repr(n * h), "-n", "0", "-l", "3", "-t", str(tmp_path),
           "-o", str(tmp_path / "checker.csv")]
    if inputs_csv:
        cmd += ["-i", str(inputs_csv)]
    return cmd + [str(fmu)]


def checker_case_inputs(model, fmu_paths, csv):
    """Write the case's inputs (a row at every communication point) to ``csv``; the inputs."""
    fmu, (start, outputs, h, n) = case_of(model, fmu_paths)
    md = {v.name: v for v in read_model_description(fmu).modelVariables}
    inputs = {k: v for k, v in start.items() if md[k].causality == "input"}
    assert inputs, f"the {model} case sets no input: the checker run would test nothing of ours"
    names = sorted(inputs, key=lambda k: md[k].valueReference)
    row = ",".join(format_value(inputs[k], md[k]) for k in names)
    csv.write_text("time," + ",".join(names) + "\n" + "".join(f"{k * h!r},{row}\n" for k in range(n + 1)))
    return inputs


def checker_counts(text):
    """(FMU-reported warnings+errors, checker warnings, checker errors) from its summary."""
    fmu = re.search(r"FMU reported:\s+(\d+) warning\(s\) and error\(s\)", text)
    w = re.search(r"(\d+) Warning\(s\)", text)
    e = re.search(r"(\d+) Error\(s\)", text)
    assert fmu and w and e, text[-2000:]
    return int(fmu.group(1)), int(w.group(1)), int(e.group(1))


def assert_matches(got, ref, outputs, who, rtol):
    """``got`` equals fmpy's ``ref`` at every point to ``rtol`` (0: bit for bit)."""
    t, t_ref = np.array(got["time"]), np.array(ref["time"])
    assert len(t) == len(t_ref) and np.allclose(t, t_ref, rtol=1e-12, atol=1e-9), (who, t[:3], t_ref[:3])
    for name in outputs:
        a, b = np.array(got[name]), np.array(ref[name])
        assert np.allclose(a, b, rtol=rtol, atol=0.0), \
            f"{who}: {name} differs from fmpy by {np.max(np.abs(a - b)):.3g}"


def run_valgrind(cmd, xml_file, env, cwd, timeout=600, wrap=None):
    """Run ``cmd`` under valgrind memcheck, with no suppression file; (completed process,
    list of error dicts).

    Errors are invalid reads/writes/frees, uses of uninitialised values and the like; leaks
    are not errors here (an embedded interpreter is never fully freed; valgrind 3.19 lists
    leaks in its XML even with ``--leak-check=no``, so :func:`valgrind_errors` drops them).

    Each error is ``{"kind", "what", "objs"}``: ``objs`` the objects of every frame of
    every stack of the error (where it happened, where the block was freed/allocated).
    No suppression: since the FMUs need no numpy (whose bundled libraries' $ORIGIN RPATH made
    the dynamic loader's strncmp read past a string, a false positive the FMUs once shipped a
    suppression for), every error valgrind reports counts.
    ``wrap``: a function of the whole valgrind command line that returns the one to run
    (:func:`hidden_python`).
    """
    vg = require_valgrind()
    full = [vg, "--tool=memcheck", "--leak-check=no", "--xml=yes",
            f"--xml-file={xml_file}", *map(str, cmd)]
    if wrap:
        full = wrap(full)
    r = subprocess.run(full, env=env, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    return r, valgrind_errors(xml_file)


def valgrind_errors(xml_file):
    """The errors of a valgrind ``--xml=yes`` report, leaks excepted (see run_valgrind)."""
    root = ET.parse(xml_file).getroot()
    out = []
    for err in root.iter("error"):
        if (err.findtext("kind") or "").startswith("Leak_"):
            continue
        what = err.findtext("what") or err.findtext("xwhat/text") or ""
        objs = [f.findtext("obj") or "" for st in err.iter("stack") for f in st.iter("frame")]
        fns = [f.findtext("fn") or "" for st in err.iter("stack") for f in st.iter("frame")]
        out.append({"kind": err.findtext("kind"), "what": what, "objs": objs, "fns": fns})
    return out


def ours(error):
    """True when an error has a frame in an FMU binary (our life-cycle library or pythonfmu's)."""
    return any("/binaries/linux64/" in o for o in error["objs"])


def describe(errors, limit=3):
    """A short text of the first ``limit`` errors, for assertion messages."""
    lines = []
    for e in errors[:limit]:
        frames = [f"{fn} ({Path(o).name})" for fn, o in zip(e["fns"], e["objs"])][:6]
        lines.append(f"{e['kind']}: {e['what']} at " + " < ".join(frames))
    return "\n".join(lines) + (f"\n... {len(errors) - limit} more" if len(errors) > limit else "")


def read_csv(path):
    """{column: [float]} of a host's CSV output (quoted header, one row per output point)."""
    lines = Path(path).read_text().splitlines()
    head = [h.strip().strip('"') for h in lines[0].split(",")]
    rows = [[float(x) for x in ln.split(",")] for ln in lines[1:] if ln.strip()]
    return {h: [row[k] for row in rows] for k, h in enumerate(head)}

