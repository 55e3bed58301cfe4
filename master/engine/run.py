"""Run a scenario: system + algorithm + recorder + manifest, with progress and clean-up."""
from __future__ import annotations

import contextlib
import math
import os
import signal
import threading
import time
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING, Any, Callable, Iterator, Literal, Optional, Sequence, Union

from .algorithms import Outcome, algorithm_for, end_time, target_period
from ..errors import OrbattError
from ..fmi import monitor
from ..output.folder import OutputFolder, write_figures
from ..output.results import Recorder, now, package_versions
from ..config.formation import Formation, is_formation
from ..config.scenario import Scenario, load_scenario, with_algorithm
from .system import open_system

if TYPE_CHECKING:
    from .protocol import System

#: Progress callback of a run: update(t [s], text shown beside the bar or None).
Progress = Callable[[float, Optional[str]], None]


def _no_progress(t: float, events: Optional[str] = None) -> None:
    """The progress callback of a run without a progress bar."""


@contextlib.contextmanager
def _progress_bar(sc: Scenario, enabled: bool) -> Iterator[Progress]:
    """A tqdm bar over simulated orbits (or seconds for attitude-only runs); yields update(t, text)."""
    if not enabled:
        yield _no_progress
        return
    from tqdm import tqdm
    if sc.run.mode == "attitude_only":
        total, unit, scale = end_time(sc), "s", 1.0
    else:
        total, unit, scale = sc.run.orbits, "orbit", 1.0 / target_period(sc)
    # smoothing=0: the ETA from the average rate over the whole run so far (the first orbits,
    # with most slews and failed checks, are the slowest; a moving average swings with them)
    bar = tqdm(total=round(total, 3), unit=unit, desc=sc.name, leave=True, smoothing=0,
               bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} {unit}s [{elapsed}<{remaining}{postfix}]")
    state = {"last": 0.0}

    def update(t: float, events: Optional[str] = None) -> None:
        x = min(total, t * scale)
        if x - state["last"] >= total / 400 or x >= total:
            bar.update(x - state["last"])
            state["last"] = x
            if events is not None:
                bar.set_postfix_str(events, refresh=False)
    try:
        yield update
    finally:
        bar.close()


class _StopOnInterrupt:
    """Ctrl-C sets a flag that the run checks between communication steps.

    A KeyboardInterrupt raised at an arbitrary point could land inside an FMU's
    embedded Python (pythonfmu turns that into fmi2Fatal and kills the instance);
    deferring it to the master's own loop keeps every FMU freeable. A second
    Ctrl-C interrupts at once.
    """

    def __init__(self) -> None:
        self.requested = False
        self._old: Any = None

    def __enter__(self) -> _StopOnInterrupt:
        if threading.current_thread() is threading.main_thread():
            self._old = signal.signal(signal.SIGINT, self._handler)
        return self

    def _handler(self, signum: int, frame: Optional[FrameType]) -> None:
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True

    def check(self) -> None:
        """Raise KeyboardInterrupt if Ctrl-C was pressed since the run began."""
        if self.requested:
            raise KeyboardInterrupt

    def __exit__(self, *exc: object) -> Literal[False]:
        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)
        return False


#: Files a run writes into its output folder (besides the figures, plots.FIGURE_FILES).
RUN_FILES = ("results.csv", "events.csv", "manifest.json")


def preflight(sc: Scenario, system: System) -> None:
    """The checks that can fail on the inputs once the system is open, run before the output
    folder is touched: the guidance command at t = 0 (an FMU that refuses its inputs does so
    here). The extra guidance evaluation has no effect on the run: the algorithm evaluates the
    guidance at t = 0 on the same inputs."""
    if system.orbits is not None:
        system.orbits.guidance()


def run_scenario(scenario: Union[str, Path, Scenario, Formation], out_dir: Union[str, Path],
                 algorithm: Optional[str] = None, overrides: Sequence[str] = (),
                 fmu_overrides: Optional[dict[str, str]] = None, backend: str = "fmi", progress: bool = True,
                 plot: bool = True, report: Optional[Callable[[str], None]] = None,
                 lock: bool = True) -> dict[str, Any]:
    """Run a scenario file (or a loaded Scenario) and write results into out_dir.

    Returns the manifest dictionary. Raises :class:`OrbattError` subclasses with
    one-line messages; KeyboardInterrupt is re-raised after everything is written.
    The output folder is an :class:`~master.output.folder.OutputFolder` (locked unless
    ``lock`` is False: a supervised child, whose parent holds the lock); only files the
    folder's previous manifest lists are removed or replaced.
    """
    if isinstance(scenario, Formation) or (not isinstance(scenario, Scenario) and is_formation(scenario)):
        # [[chasers]]: N chasers on one timeline (master.engine.formation)
        from .formation import run_formation
        return run_formation(scenario, out_dir, algorithm, overrides, fmu_overrides, backend, progress,
                             plot, report, lock)
    with OutputFolder(out_dir, lock=lock, report=report) as folder:
        return _run(scenario, folder, algorithm, overrides, fmu_overrides, backend, progress, plot, report)


def _run(scenario: Union[str, Path, Scenario], folder: OutputFolder, algorithm: Optional[str],
         overrides: Sequence[str], fmu_overrides: Optional[dict[str, str]], backend: str, progress: bool,
         plot: bool, report: Optional[Callable[[str], None]]) -> dict[str, Any]:
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario, overrides)
    if algorithm:
        sc = with_algorithm(sc, algorithm)
    out = folder.path
    if not os.access(out, os.W_OK):
        raise OrbattError(f"--out {out}: the output folder is not writable")
    system = _open_and_prepare(sc, folder, fmu_overrides, backend, plot, report)
    manifest = _new_manifest(sc, backend, fmu_overrides, system)
    folder.write_manifest(manifest)
    wall0 = time.perf_counter()
    rec, outcome = None, None
    try:
        with _StopOnInterrupt() as stopper, _progress_bar(sc, progress) as update:
            with _recorder(sc, system, folder) as rec:
                def prog(t: float) -> None:
                    stopper.check()
                    update(t, f"fired {rec.events['fire_start']}, failed checks {rec.events['check_fail']}")
                outcome = algorithm_for(sc)(sc, rec, prog).run(system)
        manifest["finished"] = True
    except KeyboardInterrupt:
        manifest["interrupted"] = True
        raise
    except OrbattError as exc:
        manifest["error"] = str(exc)
        raise
    except Exception as exc:
        manifest["error"] = f"{type(exc).__name__}: {exc}"
        raise
    finally:
        try:
            system.close()
        finally:
            _close_manifest(manifest, sc, rec, outcome, time.perf_counter() - wall0)
            folder.write_manifest(manifest)
    if plot:
        from ..output.plots import plot_run
        manifest["figures"] = [str(out / n) for n in write_figures(
            folder, lambda d: plot_run(out, dest=d, progress=progress or None))]
        folder.write_manifest(manifest)
    return manifest


def _open_and_prepare(sc: Scenario, folder: OutputFolder, fmu_overrides: Optional[dict[str, str]], backend: str,
                      plot: bool, report: Optional[Callable[[str], None]]) -> System:
    """Open (check, instantiate, initialise) the system and run every check that can fail on the
    inputs before the folder is touched; then clear the previous run's files. A run that cannot
    start leaves an earlier run as it was."""
    system = open_system(sc, fmu_overrides, backend=backend, report=report)
    try:
        from ..output.plots import FIGURE_FILES
        folder.claim(RUN_FILES + (FIGURE_FILES if plot else ()))
        preflight(sc, system)
        monitor.set_phase(monitor.PHASE_WRITING)    # a supervisor now records how the run ends
        folder.clear()
    except BaseException:
        system.close()
        raise
    return system


def _new_manifest(sc: Scenario, backend: str, fmu_overrides: Optional[dict[str, str]],
                  system: System) -> dict[str, Any]:
    """The manifest as the run starts (the FMUs that run, their hashes, the scenario as resolved)."""
    return {"scenario_file": sc.source, "scenario": sc.to_dict(), "algorithm": sc.run.algorithm,
            "backend": backend, "fmu_overrides": dict(fmu_overrides or {}),
            "versions": package_versions(), "start": now(), "end": None,
            "finished": False, "interrupted": False, "error": None,
            "warnings": list(sc.warnings), "fmus": system.fmu_info,
            "parameters_not_in_fmu": system.skipped_parameters,
            "fmi_exchange": getattr(system, "exchange", None)}


def _recorder(sc: Scenario, system: System, folder: OutputFolder) -> Recorder:
    """The run's Recorder (results.csv, events.csv); the slot offsets from the guidance parameters."""
    offsets = (0.0,) * 6
    if system.orbits is not None:
        from ..config.parameters import role_parameters
        g = role_parameters(sc, "guidance")
        offsets = tuple(g[k] for k in ("offset_a", "offset_e", "offset_i", "offset_raan",
                                       "offset_argp", "offset_theta"))
    return Recorder(folder.path, system.orbits is not None, system.attitude is not None, sc.spacecraft.mass_kg,
                    offsets=offsets, folder=folder, wheel_speed_max=sc.attitude.wheel_speed_max_rad_s)


def _close_manifest(manifest: dict[str, Any], sc: Scenario, rec: Optional[Recorder], outcome: Optional[Outcome],
                    wall: float) -> None:
    """The manifest's end: times, counts, and the summary (finished) or a partial one."""
    manifest["end"] = now()
    manifest["wall_time_s"] = wall
    if rec is not None:
        manifest["rows"] = rec.rows
        manifest["events"] = rec.events
        if not manifest["finished"]:
            manifest["partial_summary"] = {"simulated_time_s": rec.last_time,
                                           "firings": rec.events["fire_start"],
                                           "failed_checks": rec.events["check_fail"]}
    if manifest["finished"] and rec is not None and outcome is not None:   # both are set once finished
        manifest["summary"] = _summary(sc, rec, outcome, wall)


def _summary(sc: Scenario, rec: Recorder, outcome: Outcome, wall: float) -> dict[str, Any]:
    """The mission figures of a finished run (SPEC §5)."""
    sim_t = outcome.t
    summary = {
        "simulated_time_s": sim_t,
        "sim_seconds_per_wall_second": sim_t / wall if wall > 0 else None,
        "delta_v_m_s": outcome.delta_v,
        "burn_time_s": outcome.burn_time,
        "firings": rec.events["fire_start"],
        "failed_checks": rec.events["check_fail"],
        "max_pointing_error_at_firing_deg": math.degrees(outcome.max_fire_error),
        "firings_above_limit": outcome.fire_above_limit,
    }
    if rec.has_orbits:
        summary.update(rec.convergence.summary(target_period(sc)))
    if rec.wheel_limit:
        summary["max_wheel_speed_rad_s"] = rec.max_wheel_speed
        summary["rows_at_wheel_speed_limit"] = rec.limited_rows
    return summary
