"""orbatt's version, as ``orbatt --version``, ``master.__version__``, the manifest and the FMU cache's
key give it. The one source is ``__version__`` in ``orbatt_core/__init__.py``: the core ships inside
every FMU, whose modelDescription carries it, and cannot import the master; pyproject.toml's
``[tool.setuptools.dynamic]`` reads it for the wheel.

It is read from that file, not imported: ``import master`` must not load ``orbatt_core``, since an
FMU loaded into the same process imports the core shipped in its own resources folder only when
none is loaded yet (tests/fmus/test_fmu_lifecycle.py).
"""
import ast
import importlib.util
from pathlib import Path


def _core_version() -> str:
    """The string assigned to ``__version__`` in orbatt_core/__init__.py (found, not executed)."""
    spec = importlib.util.find_spec("orbatt_core")
    if spec is None or spec.origin is None:
        raise ImportError("orbatt_core is not installed: orbatt's version is read from it")
    for node in ast.parse(Path(spec.origin).read_text(encoding="utf-8")).body:
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "__version__"
                                                for t in node.targets):
            return str(ast.literal_eval(node.value))
    raise ImportError(f"{spec.origin} assigns no __version__")


__version__ = _core_version()
