"""fmus tier: `orbatt build` ships the core in every FMU, code that needs nothing but the
standard library, and rebuilds only what changed."""
import ast
import os
import shutil
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import pytest

from master.fmi.build import build_fmu
from orbatt_core import MASTER_ONLY
from orbatt_core.interfaces import MODELS

pytestmark = pytest.mark.fmus

ROOT = Path(__file__).resolve().parents[2]


def test_every_fmu_ships_the_core_the_adapter_and_its_documentation(fmu_paths):
    for model in MODELS:
        names = set(zipfile.ZipFile(fmu_paths[model]).namelist())
        assert f"resources/{model}.py" in names
        for f in ("orbatt_core/__init__.py", "orbatt_core/kepler.py", "orbatt_core/interfaces.py",
                  "orbatt_fmi/slave.py", "pythonfmu/fmi2slave.py"):
            assert f"resources/{f}" in names, (model, f)
        assert {"documentation/index.html", "documentation/README.md"} <= names
        assert f"binaries/linux64/{model}.so" in names


def runtime_imports(source):
    """Top-level names of the modules a Python source imports when it runs: every ``import`` and
    absolute ``from ... import`` anywhere (functions included), except in an
    ``if TYPE_CHECKING:`` block (annotations only, never executed)."""
    found = set()

    def visit(node):
        if isinstance(node, ast.If) and ast.unparse(node.test) in ("TYPE_CHECKING", "typing.TYPE_CHECKING"):
            for child in node.orelse:
                visit(child)
            return
        if isinstance(node, ast.Import):
            found.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            found.add(node.module.split(".")[0])
        for child in ast.iter_child_nodes(node):
            visit(child)
    visit(ast.parse(source))
    return found


def test_runtime_imports_sees_every_kind_of_import():
    """The scanner of the next test finds numpy however it is imported, and skips only the
    annotations-only block."""
    assert runtime_imports("import numpy as np") == {"numpy"}
    assert runtime_imports("def f():\n    from numpy.linalg import inv\n") == {"numpy"}
    assert runtime_imports("try:\n    import numpy\nexcept ImportError:\n    pass\n") == {"numpy"}
    assert runtime_imports("import os, scipy.linalg") == {"os", "scipy"}
    assert runtime_imports("from .vec import dot") == set()
    assert runtime_imports("if TYPE_CHECKING:\n    import numpy\nelse:\n    import json\n") == {"json"}


def test_fmus_ship_code_that_imports_only_the_standard_library(fmu_paths):
    """Every Python file in every FMU's resources/ imports nothing but the standard library,
    pythonfmu and the FMU's own packages (all shipped alongside); the core's MASTER_ONLY
    modules (NumPy, the master's) are not shipped, every other core module is."""
    core = {p.stem for p in (ROOT / "fmu_sources" / "orbatt_core").glob("*.py")}
    assert set(MASTER_ONLY) < core
    for model in MODELS:
        with zipfile.ZipFile(fmu_paths[model]) as z:
            sources = {n: z.read(n).decode() for n in z.namelist()
                       if n.startswith("resources/") and n.endswith(".py")}
        shipped_core = {Path(n).stem for n in sources if n.startswith("resources/orbatt_core/")}
        assert shipped_core == core - set(MASTER_ONLY), (model, sorted(shipped_core ^ (core - set(MASTER_ONLY))))
        own = {"orbatt_core", "orbatt_fmi", "pythonfmu", model}
        for name, text in sources.items():
            other = {m for m in runtime_imports(text) if m not in sys.stdlib_module_names and m not in own}
            assert not other, f"{model}: {name} imports {sorted(other)}"


#: Run in an interpreter without site-packages (``-I -S``) and with numpy made unimportable:
#: the FMU's resources/ folder first on sys.path, import its slave module as pythonfmu's C
#: layer does, instantiate, initialise and take two steps. Prints "ran".
FROM_RESOURCES = textwrap.dedent(r'''
    import sys
    sys.modules["numpy"] = None
    resources, model = sys.argv[1], sys.argv[2]
    sys.path.insert(0, resources)
    import importlib
    cls = getattr(importlib.import_module(model), model)
    s = cls(instance_name="x", resources=resources)
    s.setup_experiment(0.0, None, None)
    s.enter_initialization_mode()
    s.exit_initialization_mode()
    assert s.do_step(0.0, 1.0) and s.do_step(1.0, 1.0), [m.msg for m in s.log_queue]
    assert not [n for n, m in sys.modules.items() if m is not None and n.split(".")[0] in ("numpy", "scipy")]
    print("ran")
''')


def _interpreters():
    """This Python, and Debian's /usr/bin/python3 (no numpy installed) when there is one."""
    out = [sys.executable]
    if Path("/usr/bin/python3").is_file() and os.path.realpath("/usr/bin/python3") != os.path.realpath(sys.executable):
        out.append("/usr/bin/python3")
    return out


@pytest.mark.parametrize("python", _interpreters())
def test_each_fmus_resources_run_without_site_packages(fmu_paths, tmp_path, python):
    """What an FMU ships runs on a bare interpreter: resources/ alone on sys.path, no
    site-packages (``-I -S``), numpy unimportable; each FMU's slave imports, initialises and
    steps."""
    for model in MODELS:
        d = tmp_path / model
        with zipfile.ZipFile(fmu_paths[model]) as z:
            z.extractall(d, members=[n for n in z.namelist() if n.startswith("resources/")])
        proc = subprocess.run([python, "-I", "-S", "-c", FROM_RESOURCES, str(d / "resources"), model],
                              capture_output=True, text=True, timeout=120, cwd=tmp_path,
                              env={"PATH": "/usr/bin:/bin"})
        assert proc.returncode == 0 and proc.stdout.strip() == "ran", (model, python, proc.stdout, proc.stderr[-2000:])


def test_rebuilds_only_what_changed(tmp_path):
    src = tmp_path / "fmu_sources"
    shutil.copytree(ROOT / "fmu_sources", src, ignore=shutil.ignore_patterns("__pycache__"))
    dest = tmp_path / "fmus"
    _, built = build_fmu("KeplerOrbit", dest=dest, sources=src)
    assert built
    _, built = build_fmu("KeplerOrbit", dest=dest, sources=src)
    assert not built                                   # nothing changed: skipped
    (src / "orbatt_core" / "kepler.py").write_text((src / "orbatt_core" / "kepler.py").read_text() + "\n# edit\n")
    path, built = build_fmu("KeplerOrbit", dest=dest, sources=src)
    assert built                                       # a shipped core file changed: rebuilt
    assert b"# edit" in zipfile.ZipFile(path).read("resources/orbatt_core/kepler.py")
    _, built = build_fmu("KeplerOrbit", dest=dest, sources=src, force=True)
    assert built
