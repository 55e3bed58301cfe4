"""fmus tier: `orbatt check`'s pitfall about the Python a C host's run of our FMU would use.

Our FMUs' Linux binary finds a CPython itself (fmu_sources/native/lifecycle.c); the check
warns only when, on this machine, that search would find nothing (the recorded build library
gone and no system libpython3.X.so.1.0). A pythonfmu FMU without the record (a binary that
does not search) keeps the old LD_PRELOAD/PYTHONHOME advice.
"""
import pytest

from fmu_archive import rezip
from master.fmi import pitfalls
from master.fmi.pitfalls import pythonfmu_warnings

pytestmark = pytest.mark.fmus

NONE_FOUND = "a C/C++ host on this machine would find no CPython >= 3.10"


def test_no_python_warning_where_the_build_python_is_here(fmu_paths, monkeypatch):
    monkeypatch.delenv("ORBATT_FMU_PYTHON", raising=False)
    w = pythonfmu_warnings(fmu_paths["KeplerOrbit"], python_check=False)
    assert not any(NONE_FOUND in x for x in w), w
    assert not any("LD_PRELOAD" in x for x in w), w
    assert any("one the FMU's binary finds itself" in x for x in w), w


def test_warns_when_the_search_would_find_nothing(fmu_paths, tmp_path, monkeypatch):
    """Record naming a library that is not here, no system library (the loader's cache and the
    usual folders made empty for this check): the warning names the recorded library."""
    monkeypatch.delenv("ORBATT_FMU_PYTHON", raising=False)
    gone = "/nonexistent/lib/libpython3.11.so.1.0"
    fmu = rezip(fmu_paths["KeplerOrbit"], tmp_path / "KeplerOrbit.fmu",
                {pitfalls._PYTHON_RECORD: f"version=3.11\nhome=/nonexistent\nlibrary={gone}\n".encode()})
    monkeypatch.setattr(pitfalls, "_SYSTEM_LIBRARY_DIRS", (str(tmp_path),))
    monkeypatch.setattr("ctypes.util.find_library", lambda name: None)
    w = pythonfmu_warnings(fmu, python_check=False)
    assert any(NONE_FOUND in x and gone in x and "ORBATT_FMU_PYTHON" in x for x in w), w
    monkeypatch.setenv("ORBATT_FMU_PYTHON", "/usr/bin/python3")       # the override is a candidate
    assert not any(NONE_FOUND in x for x in pythonfmu_warnings(fmu, python_check=False))


def test_a_binary_that_does_not_search_keeps_the_preload_advice(fmu_paths, tmp_path):
    fmu = rezip(fmu_paths["KeplerOrbit"], tmp_path / "KeplerOrbit.fmu", {pitfalls._PYTHON_RECORD: None})
    w = pythonfmu_warnings(fmu, python_check=False)
    assert any("LD_PRELOAD" in x for x in w) and not any(NONE_FOUND in x for x in w), w
