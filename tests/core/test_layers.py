"""The layers of master/ in order, read from the code (nothing imported, so it runs in the bare core tier).

master → cli, api → campaign, interop → engine → fmi, output → config → core: no module imports one of a
higher layer (module level, inside a function or for typing only), no import circle among the
project's modules, and no import below a module's first statement that is not an import
(docs/architecture.md, "The layers").
"""
import ast
from pathlib import Path

import pytest

pytestmark = pytest.mark.core

ROOT = Path(__file__).resolve().parents[2]

#: Layer of each package (a higher number may import a lower one, never the reverse).
LAYERS = {"master": 6, "master.cli": 5, "master.api": 5, "master.campaign": 4, "master.interop": 4, "master.engine": 3,
          "master.fmi": 2, "master.output": 2, "master.config": 1, "master.errors": 1, "master.version": 1,
          "orbatt_fmi": 0.5, "orbatt_core": 0}


def layer(module):
    """The layer of a dotted module name (None: not the project's)."""
    parts = module.split(".")
    for k in range(len(parts), 0, -1):
        if ".".join(parts[:k]) in LAYERS:
            return LAYERS[".".join(parts[:k])]
    return None


def modules(root):
    """{dotted name: path} of master/ and fmu_sources/ (orbatt_core, orbatt_fmi) under ``root``."""
    out = {}
    for base, strip in ((root / "master", root), (root / "fmu_sources", root / "fmu_sources")):
        for f in base.rglob("*.py"):
            out[".".join(f.relative_to(strip).with_suffix("").parts).removesuffix(".__init__")] = f
    return out


def imports(module, path, known):
    """[(imported project module, line)] of one file, every import statement wherever it is."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".")[: (len(module.split(".")) - node.level + (path.name == "__init__.py"))]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            targets = [target] + [f"{target}.{a.name}" for a in node.names if f"{target}.{a.name}" in known]
        else:
            continue
        for t in targets:
            while t and t not in known:
                t = t.rpartition(".")[0]
            if t and t != module:
                out.append((t, node.lineno))
    return out


def upward(root):
    """Imports that run back up the layers: ["a -> b (line n)"]."""
    known = modules(root)
    bad = []
    for mod, path in sorted(known.items()):
        for t, line in imports(mod, path, known):
            if layer(mod) is not None and layer(t) is not None and layer(t) > layer(mod):
                bad.append(f"{mod} -> {t} (line {line})")
    return bad


def circles(root):
    """Strongly connected sets of more than one module (Tarjan)."""
    known = modules(root)
    edges = {m: {t for t, _ in imports(m, p, known)} for m, p in known.items()}
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in edges.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on.discard(w)
                comp.add(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return out


def late_imports(root):
    """Module-level imports after a statement that is not an import, a docstring, ``__future__``,
    a version switch or ``if TYPE_CHECKING:`` (an import at the bottom of a file)."""
    bad = []
    for mod, path in sorted(modules(root).items()):
        seen_code = False
        for node in ast.parse(path.read_text(encoding="utf-8")).body:
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                if seen_code:
                    bad.append(f"{mod} line {node.lineno}")
            elif isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant):
                continue                          # the docstring
            elif isinstance(node, (ast.If, ast.Try)) and all(
                    isinstance(n, (ast.Import, ast.ImportFrom, ast.Pass)) for b in _branches(node) for n in b):
                continue                          # if TYPE_CHECKING / sys.version_info / try: import
            else:
                seen_code = True
    return bad


def _branches(node):
    if isinstance(node, ast.If):
        return [node.body, node.orelse]
    return [node.body, node.orelse, node.finalbody] + [h.body for h in node.handlers]


def test_no_import_runs_back_up_the_layers():
    assert upward(ROOT) == []


def test_no_import_circle():
    assert circles(ROOT) == []


def test_no_import_at_the_bottom_of_a_file():
    assert late_imports(ROOT) == []


def test_the_checks_see_a_violation(tmp_path):
    """The three checks above on a tree that breaks each rule once (a check that cannot fail is none)."""
    cfg = tmp_path / "master" / "config"
    eng = tmp_path / "master" / "engine"
    for d in (cfg, eng, tmp_path / "fmu_sources" / "orbatt_core"):
        d.mkdir(parents=True)
        (d / "__init__.py").write_text("")
    (tmp_path / "master" / "__init__.py").write_text("")
    (cfg / "a.py").write_text("X = 1\nfrom ..engine.b import Y\n")            # up, and at the bottom
    (eng / "b.py").write_text("def f():\n    from ..config import a\nY = 2\n")  # a circle with a.py
    assert upward(tmp_path) == ["master.config.a -> master.engine.b (line 2)"]
    assert circles(tmp_path) == [["master.config.a", "master.engine.b"]]
    assert late_imports(tmp_path) == ["master.config.a line 2"]
