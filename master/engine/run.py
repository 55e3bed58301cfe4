"""Run a mission: N ≥ 1 spacecraft, their systems, algorithms, recorders and manifests, on one timeline.

:func:`run_mission` is the one run path, for one spacecraft or many (like
FMPy's ``simulate_fmu``: everything is resolved before it starts, and it
branches once, on the output layout). The mission
(:class:`~master.config.mission.Mission`) was read and checked before; the run:

1. opens every spacecraft's system (:class:`~master.engine.timeline.MissionSystem`)
   and its output folder, claims every file it will write, evaluates each
   guidance command at t = 0, and only then clears the previous run's files
   (a run that cannot start leaves an earlier run as it was);
2. writes each manifest (one builder, :func:`new_manifest`), then runs the
   algorithms: the event-driven ones interleaved on one timeline, the
   fixed-step one in lockstep (:mod:`master.engine.timeline`);
3. closes every manifest with the outcome (also after an error or Ctrl-C) and
   draws the figures.

The output layout is the one branch: a mission without ``[[chasers]]`` writes
its one spacecraft's ``results.csv``, ``events.csv`` and ``manifest.json`` at
the root of ``--out``; a formation writes one such folder per chaser,
``<out>/<name>/``, and ``<out>/manifest.json`` lists the chasers and carries
the per-chaser summaries. For pandas::

    pd.concat({n: pd.read_csv(out / n / "results.csv") for n in manifest["chasers"]},
              names=["spacecraft", "row"])
"""
from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import stat
import threading
import time
from pathlib import Path
from types import FrameType
from typing import Any, Callable, Iterator, Literal, Mapping, Optional, Sequence, Union, cast

from tqdm import tqdm

from orbatt_core.formation import OFFSET_NAMES

from ..config.formation import check_chaser_name
from ..config.mission import Mission, load_mission, single_mission, with_algorithm
from ..config.parameters import role_parameters
from ..config.scenario import Scenario
from ..errors import OrbattError
from ..fmi import monitor
from ..output.folder import OutputFolder, moved_paths, publish, unfinished_path, write_figures
from ..output.formation_plots import FORMATION_FIGURES, draw_spacecraft_figures, plot_formation
from ..output.plots import FIGURE_FILES
from ..output.results import Recorder, now, package_versions
from ..config.sections import end_time, target_period
from .algorithms import FixedStepAlgorithm, Outcome, _Base, algorithm_for
from .protocol import System
from .timeline import MissionSystem, formation_summary, interleave, labelled, lockstep
from ..output.run_folder import FINISHED, MANIFEST_JSON, RUN_FILES, is_finished, read_manifest

#: Progress callback of a run: update(t [s], a function giving the text shown beside the bar, or
#: None); the text is made only when the bar is redrawn (the callback runs at every recorded row).
Progress = Callable[[float, Optional[Callable[[], str]]], None]


def _no_progress(t: float, events: Optional[Callable[[], str]] = None) -> None:
    """The progress callback of a run without a progress bar."""


@contextlib.contextmanager
def _progress_bar(sc: Scenario, enabled: bool) -> Iterator[Progress]:
    """A tqdm bar over simulated orbits (or seconds for attitude-only runs); yields update(t, text)."""
    if not enabled:
        yield _no_progress
        return
    if sc.run.mode == "attitude_only":
        total, unit, scale = end_time(sc), "s", 1.0
    else:
        total, unit, scale = sc.run.orbits, "orbit", 1.0 / target_period(sc)
    # smoothing=0: the ETA from the average rate over the whole run so far (the first orbits,
    # with most slews and failed checks, are the slowest; a moving average swings with them)
    bar = tqdm(total=round(total, 3), unit=unit, desc=sc.name, leave=True, smoothing=0,
               bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} {unit}s [{elapsed}<{remaining}{postfix}]")
    state = {"last": 0.0}

    def update(t: float, events: Optional[Callable[[], str]] = None) -> None:
        x = min(total, t * scale)
        if x - state["last"] >= total / 400 or x >= total:
            if events is not None:        # before the update, which redraws the bar
                bar.set_postfix_str(events(), refresh=False)
            bar.update(x - state["last"])
            state["last"] = x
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




def preflight(sc: Scenario, system: System) -> None:
    """The checks that can fail on the inputs once the system is open, run before the output
    folder is touched: the guidance command at t = 0 (an FMU that refuses its inputs does so
    here). The extra guidance evaluation has no effect on the run: the algorithm evaluates the
    guidance at t = 0 on the same inputs."""
    if system.orbits is not None:
        system.orbits.guidance()


def run_scenario(scenario: Union[str, Path, Scenario, Mission], out_dir: Union[str, Path],
                 algorithm: Optional[str] = None, overrides: Sequence[str] = (),
                 fmu_overrides: Optional[dict[str, str]] = None, backend: str = "fmi", progress: bool = True,
                 plot: bool = True, report: Optional[Callable[[str], None]] = None,
                 lock: bool = True) -> dict[str, Any]:
    """:func:`run_mission` of a scenario file (read and checked once with ``overrides`` and
    ``algorithm``), of a loaded :class:`~master.config.mission.Mission`, or of one Scenario.

    Returns the manifest dictionary (a formation's: the top-level one).
    """
    if isinstance(scenario, Mission):
        if overrides:
            raise OrbattError("run_scenario: overrides need a scenario file, not a loaded mission")
        mission = with_algorithm(scenario, algorithm) if algorithm else scenario
    elif isinstance(scenario, Scenario):
        if overrides:
            raise OrbattError("run_scenario: overrides need a scenario file, not a loaded scenario")
        mission = single_mission(scenario, algorithm)
    else:
        mission = load_mission(scenario, overrides, algorithm)
    return run_mission(mission, out_dir, fmu_overrides, backend, progress, plot, report, lock)


def run_mission(mission: Mission, out_dir: Union[str, Path], fmu_overrides: Optional[Mapping[str, str]] = None,
                backend: str = "fmi", progress: bool = True, plot: bool = True,
                report: Optional[Callable[[str], None]] = None, lock: bool = True) -> dict[str, Any]:
    """Run a mission of N ≥ 1 spacecraft into ``out_dir``.

    Parameters
    ----------
    mission : Mission
        Read and checked (:func:`master.config.mission.load_mission`).
    out_dir : path-like
        ``--out``: an :class:`~master.output.folder.OutputFolder` (locked unless ``lock`` is
        False: a supervised child, whose parent holds the lock), and for a formation one per
        chaser in it; only files the folders' previous manifests list are removed or replaced.
    fmu_overrides : mapping, optional
        ``--fmu`` instance (or ``<chaser>.<instance>``) → FMU.
    backend : str
        ``fmi`` or ``core`` (:data:`master.engine.system.BACKENDS`).
    progress, plot : bool
        A progress bar; the figures.
    report : callable, optional
        Receives one-line notes (an FMU built on first use).
    lock : bool
        Lock the output folders.

    Returns
    -------
    dict
        The manifest (a formation's: the top-level one, with the per-chaser summaries).

    Raises
    ------
    OrbattError
        Subclasses, with one-line messages; KeyboardInterrupt is re-raised after
        everything is written.
    """
    if lock:
        return staged_run(mission, out_dir, plot, lambda target: run_mission(
            mission, target, fmu_overrides, backend, progress, plot, report, lock=False), report)
    with contextlib.ExitStack() as stack:
        top = stack.enter_context(OutputFolder(out_dir, lock=lock, report=report))
        if not os.access(top.path, os.W_OK):
            raise OrbattError(f"--out {top.path}: the output folder is not writable")
        system = MissionSystem(mission, fmu_overrides, backend=backend, report=report)
        for line in system.notes:
            (report or _quiet)(line)
        for line in system.warnings:
            (report or _quiet)(f"warning: {line}")
        try:
            folders = _open_folders(stack, top, mission, plot, lock, report)
            stale = _stale_chasers(top, mission)
            for name, member in system.members:
                try:
                    preflight(dict(mission.spacecraft)[name], member)
                except OrbattError as exc:
                    raise labelled(exc, system.labels[name]) from None
            monitor.set_phase(monitor.PHASE_WRITING)    # a supervisor now records how the run ends
            _clear_stale(top, stale, lock, report)
            for folder in dict.fromkeys([top, *folders.values()]):
                folder.clear()
        except BaseException:
            system.close()
            raise
        per_fmu = mission.fmu_overrides(fmu_overrides)
        mans = {name: new_manifest(mission, name, backend, per_fmu[name], member)
                for name, member in system.members}
        manifest = (new_manifest(mission, None, backend, fmu_overrides, system) if mission.formation
                    else mans[mission.names[0]])
        _simulate(top, folders, mission, system, manifest, mans, progress, report)
        if plot:
            try:
                paths = draw_spacecraft_figures(folders, progress, manifests=mans)
                if mission.formation:
                    paths += [str(top.path / n)
                              for n in write_figures(top, lambda d: plot_formation(top.path, dest=d))]
                    manifest["figures"] = paths
                    top.write_manifest(manifest)
            except KeyboardInterrupt:
                _figures_interrupted(top, folders, manifest, mans)
                raise
        return manifest


#: A manifest's note when Ctrl-C came while the figures were drawn (the simulation had finished).
FIGURES_INTERRUPTED = "interrupted while drawing the figures: `orbatt plot` of this folder draws them"


def _figures_interrupted(top: OutputFolder, folders: dict[str, OutputFolder], manifest: dict[str, Any],
                         mans: dict[str, dict[str, Any]]) -> None:
    """Every manifest lists the figures that were written before Ctrl-C and says how to draw the rest."""
    drawn: list[str] = []
    for name, folder in folders.items():
        m = mans[name]
        have = [str(folder.path / n) for n in FIGURE_FILES if n in folder.files]
        m.update(figures=have, figures_interrupted=True, figures_note=FIGURES_INTERRUPTED)
        drawn += have
        if m is not manifest:
            folder.write_manifest(m)
    if all(f is not top for f in folders.values()):      # a formation: its own figures too
        drawn += [str(top.path / n) for n in FORMATION_FIGURES if n in top.files]
    manifest.update(figures=drawn, figures_interrupted=True, figures_note=FIGURES_INTERRUPTED)
    top.write_manifest(manifest)


def _figures_note(path: Path) -> Optional[str]:
    """The console line for a run in ``path`` whose figures Ctrl-C stopped (None: not that case)."""
    try:
        m = read_manifest(path)
    except (OSError, ValueError):
        return None
    if not (isinstance(m, dict) and is_finished(m) and m.get("figures_interrupted")):
        return None
    return (f"the run finished; interrupted while drawing the figures ({len(m.get('figures') or [])} written): "
            f"`orbatt plot {path}` draws them")


def staged_run(mission: Mission, out_dir: Union[str, Path], plot: bool, run: Callable[[Path], dict[str, Any]],
               report: Optional[Callable[[str], None]] = None, within: Optional[Union[str, Path]] = None,
               ) -> dict[str, Any]:
    """``run(target)`` with ``out_dir`` locked, so that an earlier run's results there survive this one
    until it has finished.

    When ``out_dir`` holds no earlier run's files (or ``within`` is given: a campaign's sample), the
    target is ``out_dir`` itself. Otherwise it is the staging folder ``<out>.unfinished`` beside it
    (:func:`~master.output.folder.unfinished_path`, locked too): a finished run's files are then
    moved into ``out_dir``, replacing the earlier run's (only those orbatt wrote); a run that
    fails or is interrupted leaves the earlier results as they were and its own in the staging
    folder, and ``report`` says where. Returns the run's manifest.
    """
    say = report or _quiet
    with OutputFolder(out_dir, report=report, within=within) as dest:
        if within is not None or not dest.owned:
            try:
                return run(dest.path)
            except KeyboardInterrupt:
                note = _figures_note(dest.path)
                if note:
                    say(note)
                raise
        # a file of the user's where this run will write is refused now, not after the run
        _check_destination(dest, mission, plot)
        subfolders = [mission.folder(n) for n in mission.names if mission.folder(n)]
        with OutputFolder(unfinished_path(dest.path), report=report, option="--out (its .unfinished folder)") as stage:
            try:
                manifest = run(stage.path)
            except KeyboardInterrupt:
                if _figures_note(stage.path) is None:      # the simulation did not finish
                    _keep_earlier(dest, stage, say)
                    raise
                manifest = {}                               # it did: its results replace the earlier ones
                interrupted = True
            except BaseException:
                _keep_earlier(dest, stage, say)
                raise
            else:
                interrupted = False
            stale = _stale_chasers(dest, mission)
            publish(stage, dest, subfolders)
            _clear_stale(dest, stale, False, report)
        with contextlib.suppress(OSError):
            stage.path.rmdir()              # only when empty (orbatt's files all moved)
        if interrupted:
            say(_figures_note(dest.path) or "interrupted while drawing the figures")
            raise KeyboardInterrupt
        return moved_paths(manifest, stage.path, dest.path)


def _keep_earlier(dest: OutputFolder, stage: OutputFolder, say: Callable[[str], None]) -> None:
    """The line for a run that failed over an earlier run's results (which stay as they were)."""
    if stage.exists(stage.manifest):
        say(f"the earlier results in {dest.path}/ are as they were; this run's results so far are in {stage.path}/")


def _check_destination(dest: OutputFolder, mission: Mission, plot: bool) -> None:
    """Claim in ``dest`` the files a run of ``mission`` writes (before the run, as an unstaged run does)."""
    if mission.formation:
        dest.claim((MANIFEST_JSON,) + (FORMATION_FIGURES if plot else ()))
    for name in mission.names:
        sub = mission.folder(name)
        names = RUN_FILES + (FIGURE_FILES if plot else ())
        if not sub:
            dest.claim(names)
            continue
        if (dest.path / sub).is_dir() and not (dest.path / sub).is_symlink():
            with OutputFolder(dest.path / sub, lock=False, within=dest.path, option=f"--out (chaser {name})") as f:
                f.claim(names)


def new_manifest(mission: Mission, name: Optional[str], backend: str, fmu_overrides: Optional[Mapping[str, str]],
                 system: Union[System, MissionSystem]) -> dict[str, Any]:
    """A manifest as the run starts: what runs (the FMUs, their hashes, the scenario as resolved).

    Parameters
    ----------
    mission : Mission
    name : str or None
        The spacecraft whose folder it describes (its ``scenario``); None: the formation's
        top-level manifest (its ``formation`` and ``chasers``).
    backend : str
    fmu_overrides : mapping
        The ``--fmu`` values that apply (a chaser's own, for a chaser).
    system : System or MissionSystem
        The spacecraft's system, or the mission's for the top-level manifest.
    """
    if name is None:
        what: dict[str, Any] = {"formation": mission.to_dict(), "chasers": list(mission.names)}
        sc, warnings = mission.base, mission.warnings
    else:
        sc = dict(mission.spacecraft)[name]
        what = {"formation": mission.name, "spacecraft": name} if mission.formation else {}
        what["scenario"] = sc.to_dict()
        warnings = sc.warnings
    warnings = tuple(warnings) + tuple(w for w in system.warnings if w not in warnings)
    return {"scenario_file": mission.source, **what, "algorithm": sc.run.algorithm,
            "backend": backend, "fmu_overrides": dict(fmu_overrides or {}),
            "versions": package_versions(), "start": now(), "end": None,
            FINISHED: False, "interrupted": False, "error": None,
            "warnings": list(warnings), "fmus": system.fmu_info,
            "parameters_not_in_fmu": system.skipped_parameters,
            "parameters_mapped": {inst: p.mapped for inst, p in _parameters(system).items() if p.mapped},
            "fmi_exchange": getattr(system, "exchange", None)}


def _quiet(line: str) -> None:
    """Where notes go without a ``report`` callback: nowhere."""


def _parameters(system: Union[System, MissionSystem]) -> dict[str, Any]:
    """Instance → :class:`~master.config.parameters.FMUParameters` of every member (FMI and core)."""
    if isinstance(system, MissionSystem):
        out: dict[str, Any] = {}
        for n, s in system.members:
            pre = f"{n}." if system.labels.get(n) else ""
            out.update({pre + i: p for i, p in _parameters(s).items()})
        return out
    return dict(getattr(system, "parameters", {}))


def _open_folders(stack: contextlib.ExitStack, top: OutputFolder, mission: Mission, plot: bool, lock: bool,
                  report: Optional[Callable[[str], None]]) -> dict[str, OutputFolder]:
    """{spacecraft: its OutputFolder} (``top`` itself for a mission without ``[[chasers]]``,
    else ``<out>/<name>``), every file the run will write claimed in each."""
    if mission.formation:
        top.claim((MANIFEST_JSON,) + (FORMATION_FIGURES if plot else ()))
    folders: dict[str, OutputFolder] = {}
    for name in mission.names:
        sub = mission.folder(name)
        folders[name] = top if not sub else stack.enter_context(OutputFolder(
            top.path / sub, lock=lock, report=report, within=top.path, option=f"--out (chaser {name})"))
        folders[name].claim(RUN_FILES + (FIGURE_FILES if plot else ()))
    return folders


def _stale_chasers(top: OutputFolder, mission: Mission) -> list[str]:
    """Chaser folders of the folder's previous formation run (its manifest's ``chasers``) that
    this run does not have: real folders only (a symlink is never followed)."""
    try:
        old = json.loads(top.read_bytes(top.manifest)).get("chasers") or []
    except (OSError, ValueError, AttributeError):
        old = []
    out: list[str] = []
    for name in old:
        try:
            check_chaser_name(name)
        except ValueError:
            continue               # not a name orbatt gives a chaser folder
        if mission.formation and name in mission.names:
            continue
        try:
            if stat.S_ISDIR(os.lstat(top.path / name).st_mode):
                out.append(name)
        except OSError:
            continue
    return out


def _clear_stale(top: OutputFolder, names: Sequence[str], lock: bool,
                 report: Optional[Callable[[str], None]]) -> None:
    """Remove what orbatt wrote in each stale chaser folder, then the folder if nothing else is left."""
    for name in names:
        with OutputFolder(top.path / name, lock=lock, report=report, option=f"--out (old chaser {name})") as f:
            f.clear()
        with contextlib.suppress(OSError):
            (top.path / name).rmdir()          # only when empty: files of the user's stay, with their folder


def _start(mission: Mission, system: MissionSystem, folders: dict[str, OutputFolder],
           recs: dict[str, Recorder], algos: dict[str, _Base]) -> Callable[[Callable[[float], None]], None]:
    """Fill every spacecraft's recorder and algorithm; returns ``drive(progress)``, which runs
    them all on one timeline (the algorithm's scheduler, :mod:`master.engine.timeline`)."""
    scs = dict(mission.spacecraft)
    for name, member in system.members:
        recs[name] = _recorder(scs[name], member, folders[name])
        algos[name] = algorithm_for(scs[name])(scs[name], recs[name])
    labels = system.labels
    if issubclass(algorithm_for(mission.base), FixedStepAlgorithm):    # [run] is shared
        members = [(labels[name], cast(FixedStepAlgorithm, algos[name]), member)
                   for name, member in system.members]
        return lambda progress: lockstep(members, progress)
    loops = [(labels[name], algos[name].cycles(member)) for name, member in system.members]
    return lambda progress: interleave(loops, progress)


#: A run whose first this many attitude checks all fail gets a warning (the pointing limit is implausible).
NEVER_PASSES = 200


def never_passes_warning(sc: Scenario, failed: int) -> str:
    """The warning for a run none of whose first ``failed`` attitude checks passed."""
    lim = sc.spacecraft.pointing_limit_deg
    hint = f" (in radians? {lim:g} rad is {math.degrees(lim):.3g} deg)" if 0.0 < lim <= math.pi else ""
    return (f"{sc.source}: spacecraft.pointing_limit_deg = {lim:g} deg: none of the first {failed} attitude "
            f"checks passed, nothing has fired: the limit is probably below the pointing error the attitude "
            f"loop leaves at the end of a slew{hint}")


def _simulate(top: OutputFolder, folders: dict[str, OutputFolder], mission: Mission, system: MissionSystem,
              manifest: dict[str, Any], mans: dict[str, dict[str, Any]], progress: bool,
              report: Optional[Callable[[str], None]] = None) -> None:
    """Run the spacecraft on one timeline; every manifest says how it ended (also on error or Ctrl-C)."""
    recs: dict[str, Recorder] = {}
    algos: dict[str, _Base] = {}
    wall0 = time.perf_counter()
    many = f"{len(mission.names)} chasers: " if mission.formation else ""
    try:
        for name, m in mans.items():
            if m is not manifest:
                folders[name].write_manifest(m)
        top.write_manifest(manifest)
        scs = dict(mission.spacecraft)
        warned: set[str] = set()
        with _StopOnInterrupt() as stopper, _progress_bar(mission.base, progress) as update:
            def prog(t: float) -> None:
                stopper.check()
                for name, r in recs.items():
                    if name not in warned and r.events["check_pass"] == 0 and r.events["check_fail"] >= NEVER_PASSES:
                        warned.add(name)
                        w = never_passes_warning(scs[name], r.events["check_fail"])
                        w = f"chaser '{name}': {w}" if mission.formation else w
                        (report or _quiet)(f"warning: {w}")
                        for m in {id(x): x for x in (mans[name], manifest)}.values():
                            m["warnings"].append(w)
                update(t, events)

            def events() -> str:
                fired = sum(r.events["fire_start"] for r in recs.values())
                failed = sum(r.events["check_fail"] for r in recs.values())
                return f"{many}fired {fired}, failed checks {failed}"
            _start(mission, system, folders, recs, algos)(prog)
            for rec in recs.values():
                rec.close()
        manifest[FINISHED] = True
    except KeyboardInterrupt:
        manifest["interrupted"] = True
        raise
    except Exception as exc:
        manifest["error"] = str(exc) if isinstance(exc, OrbattError) else f"{type(exc).__name__}: {exc}"
        raise
    finally:
        for rec in recs.values():
            rec.close()
        try:
            system.close()
        finally:
            _finish(top, folders, mission, manifest, mans, recs, algos, time.perf_counter() - wall0)


def _finish(top: OutputFolder, folders: dict[str, OutputFolder], mission: Mission, manifest: dict[str, Any],
            mans: dict[str, dict[str, Any]], recs: dict[str, Recorder], algos: dict[str, _Base],
            wall: float) -> None:
    """Every spacecraft's manifest with its outcome, then the formation's (also after an error or Ctrl-C)."""
    per: dict[str, dict[str, Any]] = {}
    scs = dict(mission.spacecraft)
    for name, m in mans.items():
        m.update({FINISHED: manifest[FINISHED]}, interrupted=manifest["interrupted"], error=manifest["error"])
        algo = algos.get(name)
        _close_manifest(m, scs[name], recs.get(name), None if algo is None else algo.out, wall)
        if "summary" in m:
            per[name] = m["summary"]
        if m is not manifest:
            folders[name].write_manifest(m)
    if mission.formation:
        manifest["end"] = now()
        manifest["wall_time_s"] = wall
        if per:
            manifest["summary"] = formation_summary(per)
    top.write_manifest(manifest)


def _recorder(sc: Scenario, system: System, folder: OutputFolder) -> Recorder:
    """The run's Recorder (results.csv, events.csv); the slot offsets from the guidance parameters."""
    offsets, mean_phase = (0.0,) * 6, False
    if system.orbits is not None:
        g = role_parameters(sc, "guidance")
        offsets, mean_phase = tuple(g[k] for k in OFFSET_NAMES), bool(g["offset_mean_phase"])
    return Recorder(folder.path, system.orbits is not None, system.attitude is not None, sc.spacecraft.mass_kg,
                    offsets=offsets, folder=folder, wheel_speed_max=sc.attitude.wheel_speed_max_rad_s,
                    mean_phase=mean_phase, thruster_errors=sc.spacecraft.thruster_errors.active,
                    window_s=target_period(sc) if system.orbits is not None else None,
                    nav_orbit=sc.navigates("nav_orbit"), nav_attitude=sc.navigates("nav_attitude"))


def _close_manifest(manifest: dict[str, Any], sc: Scenario, rec: Optional[Recorder], outcome: Optional[Outcome],
                    wall: float) -> None:
    """The manifest's end: times, counts, and the summary (finished) or a partial one."""
    manifest["end"] = now()
    manifest["wall_time_s"] = wall
    if rec is not None:
        manifest["rows"] = rec.rows
        manifest["events"] = rec.events
        if not is_finished(manifest):
            manifest["partial_summary"] = {"simulated_time_s": rec.last_time,
                                           "firings": rec.events["fire_start"],
                                           "failed_checks": rec.events["check_fail"]}
    if is_finished(manifest) and rec is not None and outcome is not None:   # both are set once finished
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
    if rec.thruster_errors:
        summary["delta_v_commanded_m_s"] = rec.dv_commanded
        summary["firings_below_min_impulse"] = rec.events["min_impulse_skip"]
        summary["max_thrust_error_deg"] = math.degrees(rec.max_thrust_error)
    return summary
