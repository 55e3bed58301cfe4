"""Shared set-up of the orbatt test tiers.

Tiers (pytest markers, see pyproject.toml; one folder each):

* ``core``    – the pure physics core ``orbatt_core`` against published values,
  closed forms and invariants (no FMI; needs only NumPy, SciPy and pytest:
  ``PYTHONPATH=fmu_sources python -m pytest -m core tests/core``);
* ``slaves``  – the pythonfmu slave class of every model in the registry
  ``orbatt_core.interfaces.MODELS``, instantiated directly in Python;
* ``fmus``    – the built FMUs, validated and simulated with fmpy;
* ``system``  – the shipped scenarios end to end through the ``orbatt`` master;
* ``interop`` – the FMUs and the SSP export in other FMI masters (ecos, libcosim);
* ``sweep``   – Monte Carlo campaigns on Dask.

Reference values come from outside the code under test (``tests/reference.py``:
Vallado's worked examples, closed forms recomputed with NumPy, SciPy integrators
and root finders). None comes from earlier output of orbatt.

This file imports only the standard library and pytest: each tier's own needs
(pythonfmu, fmpy, the master) are imported by that tier's modules and conftest.
"""
import atexit
import logging
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
FMU_SOURCES = ROOT / "fmu_sources"
if str(FMU_SOURCES) not in sys.path:
    # orbatt_core and the slave scripts (KeplerOrbit.py, ...) are plain modules in fmu_sources/
    sys.path.insert(0, str(FMU_SOURCES))


def _release_pythonfmu_at_exit():
    """pythonfmu 0.7's exit-time fault (master.fmi.fmu.release_pythonfmu_states) in a test
    process that loaded FMUs in-process; nothing is imported for tiers that did not."""
    fmu = sys.modules.get("master.fmi.fmu")
    if fmu is not None:
        fmu.release_pythonfmu_states()


atexit.register(_release_pythonfmu_at_exit)


def pytest_configure(config):
    # keep slave/FMU tiers free of pythonfmu builder log noise
    logging.getLogger("pythonfmu").setLevel(logging.WARNING)
    config.addinivalue_line("markers", "long: leaves the README test line; .ci/run runs it after")


@pytest.fixture(scope="session")
def fmu_paths():
    """Build (or reuse, when up to date) every FMU of the registry into the repo's fmus/;
    {model: path} (the ``fmus`` and ``interop`` tiers)."""
    from master.fmi.build import build_all
    from orbatt_core.interfaces import MODELS
    paths = build_all(report=lambda *_: None)
    out = {Path(p).stem: Path(p) for p in paths}
    assert set(out) == set(MODELS), (sorted(out), sorted(MODELS))
    return out



#: Test modules that take the longest, longest first (``pytest --durations=0``, summed per
#: module, this machine). Collected first, so that pytest-xdist starts them first and the
#: many short tests fill both workers at the end; collected in file order, the system tier
#: came last and one worker finished its long tests alone.
HEAVY_FIRST = (
    "interop/test_c_hosts.py", "system/test_scenarios.py", "system/test_formations.py",
    "faults/test_supervised_faults.py", "faults/test_hostile_inputs.py", "faults/test_output_folder.py",
    "system/test_cli.py", "system/test_swaps.py", "sweep/test_sweep.py", "interop/test_non_python_host.py",
    "interop/test_cross_master_formation.py", "interop/test_cross_master.py",
)


def pytest_collection_modifyitems(session, config, items):
    rank = {name: k for k, name in enumerate(HEAVY_FIRST)}
    tests_dir = Path(__file__).resolve().parent

    def key(item):
        try:
            rel = Path(str(item.fspath)).resolve().relative_to(tests_dir).as_posix()
        except ValueError:
            return len(rank)
        return rank.get(rel, len(rank))
    items.sort(key=key)          # stable: the order within a module and among the others is kept
