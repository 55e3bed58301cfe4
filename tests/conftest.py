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
    # the README's test line is ``-m "not long"``; .ci/run runs ``-m long`` after it (LONG below)
    config.addinivalue_line(
        "markers", "long: leaves the README test line; .ci/run runs it after the README line")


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


#: The ``long`` tests: they leave the README's test line (``pytest -m "not long"``, a newcomer's
#: few minutes) and ``.ci/run`` runs them right after it (``pytest -m long``), so CI still runs
#: every test. {module: test functions (every parametrisation), or "*" for the whole module}.
#: What stays in the README line for each tier is said in the README.
LONG = {
    # valgrind runs the embedded interpreter ~30x slower: every memcheck run (about a third of
    # the suite's time). The same hosts and FMUs without valgrind stay in the README line
    # (test_fmusim_matches_fmpy, test_compliance_checker_matches_fmpy, the no-setup runs).
    "interop/test_c_hosts.py": (
        "test_compliance_checker_under_valgrind_reports_no_error",
        "test_valgrind_sees_the_loaders_numpy_false_positive",
        "test_fmusim_under_valgrind_reports_no_error",
        "test_control_fmu_is_clean_in_both_hosts_under_valgrind",
        "test_valgrind_sees_the_unwrapped_pythonfmu_binary",
        "test_plain_fmpy_process_under_valgrind_has_no_error_in_our_binaries",
    ),
    "interop/test_c_hosts_no_setup.py": ("test_no_setup_run_under_valgrind_reports_no_error",),
    "interop/test_non_python_host.py": ("test_ecos_cli_under_valgrind_reports_no_error_from_our_fmus",),
    # one orbit of paper_coupled in ecos, libcosim and ours; the formation export in both (a
    # quarter orbit each). The README line keeps every FMU alone in ecos and libcosim against fmpy
    # (test_fmus_other_masters.py), the SSP export in both and the ecos CLI.
    "interop/test_cross_master.py": "*",
    # one orbit of paper_coupled in OMSimulator's Python API and command-line program (about 20 s
    # here); the README line keeps its short run (112 s) with the same checks and each FMU alone
    "interop/test_omsimulator.py": ("test_one_orbit_in_omsimulator_equals_orbatt_fixed_step",),
    "interop/test_cross_master_formation.py": "*",
    # full-length scenario runs: the 16-orbit fixed-step runs (the paper-algorithm runs of the
    # same scenarios, and the checks on them, stay), the two 4- and 3-chaser formations
    "system/test_scenarios.py": (
        "test_guidance_only_converges_within_about_14_orbits[fixed-step]",
        "test_coupled_converges_about_an_orbit_after_ideal_pointing[fixed-step]",
        "test_coupled_never_fires_above_the_pointing_limit[fixed-step]",
        "test_both_algorithms_agree_on_the_coupled_scenario",
    ),
    # the 16-orbit runs of the two swapped scenarios (J2 orbits, PD controller) to convergence; the
    # README line keeps the swaps' other checks (J2 moves the orbits, the PD controller with the
    # Lyapunov gains is the Lyapunov controller, the refusals) and the core back end's J2/PD runs
    "system/test_swaps.py": ("test_swapped_scenario_converges_and_respects_the_limit",),
    "system/test_formations.py": ("test_train4_converges_and_holds", "test_pco3_converges_and_holds",
                                  # every figure of a two-chaser formation, drawn twice (matplotlib)
                                  "test_orbatt_plot_on_a_formation_folder_draws_the_formation_and_each_chaser"),
    # the core back end byte for byte as the FMUs: the README line keeps paper_coupled (both
    # algorithms), the attitude-only, guidance-only, realistic and formation_maneuver scenarios
    # and test_core_backend_honours_parameters_as_the_fmus (the J2 orbit and the PD controller
    # models, both algorithms); the other shipped scenarios leave it
    "system/test_core_backend.py": tuple(
        f"test_core_backend_runs_every_shipped_scenario_as_the_fmus[{name}-{algorithm}]"
        for name in ("formation_pco3", "formation_train4", "paper_coupled_drag", "paper_coupled_j2", "paper_coupled_pd")
        for algorithm in ("paper", "fixed-step")) + (
        "test_core_backend_runs_every_shipped_scenario_as_the_fmus[formation_maneuver-fixed-step]",),
    # kill and rerun: a signal, then a rerun or resume (the one-run SIGKILL test stays); the
    # campaigns on their own Dask schedulers (TLS, rows lost and rerun on another worker count),
    # a hung sample's time limit in a campaign (the watchdog of a single run stays). The README
    # line keeps test_sweep.py's campaign on a LocalCluster and every check on it, the formation
    # campaign and the campaign figures.
    "sweep/test_sweep.py": ("test_ctrl_c_keeps_finished_runs_and_resume_completes",
                            "test_lost_rows_rerun_on_a_scheduler_with_another_worker_count"),
    "sweep/test_sweep_tls.py": ("test_campaign_runs_on_a_tls_scheduler",),
    "faults/test_supervised_faults.py": ("test_a_campaign_records_a_hung_sample_as_failed_and_goes_on",),
    "faults/test_kill_and_rerun.py": (
        "test_a_formation_killed_with_sigkill_leaves_folders_the_next_run_reuses",
        "test_a_campaign_killed_with_sigkill_leaves_a_folder_the_next_sweep_reuses",
    ),
    "faults/test_last_good_run_survives.py": ("test_ctrl_c_over_a_finished_run_keeps_it_and_the_next_run_replaces_it",),
}


def _is_long(rel, item):
    names = LONG.get(rel)
    if names is None:
        return False
    return names == "*" or item.name in names or getattr(item, "originalname", item.name) in names


def pytest_collection_modifyitems(session, config, items):
    rank = {name: k for k, name in enumerate(HEAVY_FIRST)}
    tests_dir = Path(__file__).resolve().parent

    def rel_of(item):
        try:
            return Path(str(item.fspath)).resolve().relative_to(tests_dir).as_posix()
        except ValueError:
            return None

    for item in items:
        if _is_long(rel_of(item), item):
            item.add_marker(pytest.mark.long)

    def key(item):
        return rank.get(rel_of(item), len(rank))
    items.sort(key=key)          # stable: the order within a module and among the others is kept
