"""fmus tier: `orbatt check` warns about the pythonfmu pitfalls and refuses bad units."""
import os
import re
import zipfile

import pytest

from master.fmi.contracts import check_fmu_file
from master.fmi.pitfalls import pythonfmu_warnings

pytestmark = pytest.mark.fmus




def test_our_fmus_only_warn_about_the_execution_tool(fmu_paths):
    for path in fmu_paths.values():
        w = pythonfmu_warnings(path, python_check=False)
        assert any("needsExecutionTool" in x for x in w)
        assert not any("InitialUnknowns" in x for x in w)
        assert not any("without a unit" in x for x in w)


def test_missing_initial_unknowns_is_reported(fmu_paths, tmp_path, rewrite_md):
    bad = rewrite_md(fmu_paths["KeplerOrbit"], tmp_path / "KeplerOrbit.fmu",
                      lambda s: s.replace(' initial="exact"', ""))
    w = pythonfmu_warnings(bad, python_check=False)
    assert any("InitialUnknowns" in x for x in w)


def test_missing_units_warn_and_fail_the_role(fmu_paths, tmp_path, rewrite_md):
    bad = rewrite_md(fmu_paths["KeplerOrbit"], tmp_path / "KeplerOrbit.fmu",
                      lambda s: re.sub(r' unit="[^"]*"', "", s))
    w = pythonfmu_warnings(bad, python_check=False)
    assert any(x.startswith("16 Real variable(s) without a unit") for x in w), w
    role, problems = check_fmu_file(bad, "orbit")
    assert any("r[1] has unit (none), need m" in p for p in problems)


def _with_numpy_import(src, dst, model):
    """A copy of our FMU ``src`` whose slave script imports numpy first (as a third-party
    pythonfmu FMU may)."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == f"resources/{model}.py":
                data = b"import numpy\n" + data
            zout.writestr(item, data)
    return dst


def test_numpy_missing_in_the_embedded_interpreter_is_reported(fmu_paths, tmp_path):
    """An FMU whose code imports numpy (ours need only the standard library: a copy of one
    made to import it, as a third-party FMU may), checked with numpy unimportable, is
    reported with the hint."""
    fake = tmp_path / "fake" / "numpy"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text("raise ImportError('No module named numpy (hidden by the test)')\n")
    env = dict(os.environ, PYTHONPATH=str(tmp_path / "fake"))
    needs = _with_numpy_import(fmu_paths["WheelRigidBody"], tmp_path / "WheelRigidBody.fmu", "WheelRigidBody")
    w = pythonfmu_warnings(needs, env=env)
    assert any("numpy is not importable" in x for x in w), w
    assert not any("fresh Python process failed" in x for x in pythonfmu_warnings(needs))
