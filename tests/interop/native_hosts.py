"""Helpers for the tests that run our FMUs in hosts written in C/C++ (not a test module).

The two community C hosts (the Reference FMUs' ``fmusim`` and the FMI Compliance Checker
``fmuCheck.linux64``, see their README) live in ``<repo>/../shared/tools/c-hosts/`` in the CI
clone; ``ORBATT_C_HOSTS`` points elsewhere. Where a tool is absent the tests skip with the
reason, except under CI (``CI=true``), where an absent tool is a failure.

valgrind runs write XML (``--xml=yes``) so that every error is read with its stacks: an error
is *ours* when a frame of any of its stacks lies in an FMU binary (``binaries/linux64/``).
"""
import os
import shutil
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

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


def run_valgrind(cmd, xml_file, env, cwd, timeout=600):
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
    """
    vg = require_valgrind()
    full = [vg, "--tool=memcheck", "--leak-check=no", "--xml=yes",
            f"--xml-file={xml_file}", *map(str, cmd)]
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

