"""Formations: N chasers around one target on one timeline (both algorithms).

Each chaser is an ordinary single-chaser system (:func:`master.engine.system.open_system`
on its own :class:`~master.config.scenario.Scenario` from
:mod:`master.config.formation`), run by its own algorithm instance:

* ``paper`` — each chaser's :class:`~master.engine.algorithms.PaperAlgorithm` event
  loop (slew → check → fire, SPEC §3). The master interleaves the N loops on one
  timeline (:func:`interleave`): it always advances the chaser whose last event is
  earliest by one cycle (to its next event), so no FMU is ever stepped backwards;
* ``fixed-step`` — each chaser's :class:`~master.engine.algorithms.FixedStepAlgorithm`,
  its thrust gated by its own ThrustGate instance (``<chaser>.gate``); the master
  steps every chaser from t = k·h to (k+1)·h before any goes on (:func:`lockstep`).

Every chaser's results are written as the run goes; Ctrl-C stops all of them at
the same point of the timeline.

The shared target
-----------------
Every chaser has its *own instance* of the target's FMU (``<chaser>.target``),
initialised from the same target state. The target does not thrust, so the
replicas follow the same trajectory; each chaser's guidance then sees the
target exactly at that chaser's own event times. One target instance shared by
all would have to be at every chaser's event time in turn — stepping it
backwards, which needs fmi2Get/SetFMUstate (pythonfmu FMUs do not offer it) —
or would force every chaser onto the union of all event times, which changes
each chaser's step partition and so its numbers. With replicas a formation of
one gives bit-identical results to today's single-chaser run, and chasers that
do not interact give exactly their own single-chaser results. The cost is one
KeplerOrbit instance per chaser (the cheapest FMU of the system).

Instances and results
---------------------
The instances of chaser ``<name>`` are ``<name>.target``, ``<name>.chaser``
(its orbit), ``<name>.guidance``, ``<name>.attitude``, ``<name>.controller``;
``--fmu <name>.attitude=x.fmu`` swaps one chaser's FMU, ``--fmu attitude=x.fmu``
every chaser's (role contracts are checked per instance). Results go to one
folder per spacecraft: ``<out>/<name>/results.csv``, ``events.csv`` and
``manifest.json`` in exactly today's single-chaser format (so every reader and
``plot_run`` works on them unchanged); ``<out>/manifest.json`` lists the
chasers and carries the per-chaser summaries. For pandas::

    pd.concat({n: pd.read_csv(out / n / "results.csv") for n in manifest["chasers"]},
              names=["spacecraft", "row"])
"""
from __future__ import annotations

import contextlib
import heapq
import os
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Iterator, Mapping, Optional, Sequence, Union, cast

from ..config.formation import check_chaser_name
from ..errors import FMUError, OrbattError, ScenarioError
from ..output.results import now, package_versions
from .algorithms import ALGORITHMS, FixedStepAlgorithm, PaperAlgorithm, _Base
from .run import RUN_FILES, _close_manifest, _progress_bar, _recorder, _StopOnInterrupt, preflight
from .system import open_system

if TYPE_CHECKING:
    from ..config.formation import Formation
    from ..config.scenario import Scenario
    from ..output.folder import OutputFolder
    from ..output.results import Recorder
    from .protocol import System

#: (chaser name, its cycle generator yielding the time [s] reached after each cycle)
Loop = tuple[str, Iterator[float]]


def split_fmu_overrides(names: Sequence[str],
                        fmu_overrides: Optional[Mapping[str, str]]) -> dict[str, dict[str, str]]:
    """{chaser: {instance: path}} from ``--fmu`` keys ``<chaser>.<instance>`` (one) or ``<instance>`` (all)."""
    out: dict[str, dict[str, str]] = {n: {} for n in names}
    for key, path in (fmu_overrides or {}).items():
        if "." in key:
            who, inst = key.split(".", 1)
            if who not in out:
                raise FMUError(f"--fmu {key}=...: the formation has no chaser '{who}' "
                               f"(chasers: {', '.join(names)})")
            out[who][inst] = path
    for key, path in (fmu_overrides or {}).items():
        if "." not in key:
            for n in names:
                out[n].setdefault(key, path)
    return out


class FormationSystem:
    """One single-chaser system per chaser (``members``: list of (name, system)), closed together."""

    def __init__(self, formation: Formation, fmu_overrides: Optional[Mapping[str, str]] = None,
                 backend: str = "fmi", report: Optional[Callable[[str], None]] = None) -> None:
        self.backend = backend
        self.members: list[tuple[str, System]] = []
        per = split_fmu_overrides(formation.names, fmu_overrides)
        try:
            for name, sc in formation.chasers:
                try:
                    self.members.append((name, open_system(sc, per[name], backend=backend, report=report)))
                except OrbattError as exc:
                    raise type(exc)(f"chaser '{name}': {exc}") from None
        except BaseException:
            self.close()
            raise
        self.fmu_info = {f"{n}.{i}": v for n, s in self.members for i, v in s.fmu_info.items()}
        self.skipped_parameters = {f"{n}.{i}": v for n, s in self.members
                                   for i, v in s.skipped_parameters.items()}

    def close(self) -> None:
        errors = []
        for name, system in reversed(self.members):
            try:
                system.close()
            except OrbattError as exc:
                errors.append(f"chaser '{name}': {exc}")
        self.members = []
        if errors:
            raise FMUError("; ".join(errors))


def interleave(loops: Sequence[Loop], progress: Callable[[float], None] = lambda t: None) -> None:
    """Drain the chasers' cycle generators in time order; ``progress(t)`` gets the timeline's time.

    Parameters
    ----------
    loops : list of (name, generator yielding the time [s] reached after each cycle)

    The chaser whose last event is earliest runs its next cycle (ties: file
    order), so the timeline's time — the earliest of the chasers' times — never
    goes back.
    """
    heap = [(0.0, k) for k in range(len(loops))]
    while heap:
        _, k = heapq.heappop(heap)
        name, gen = loops[k]
        try:
            t = next(gen)
        except StopIteration:
            continue
        except OrbattError as exc:
            raise type(exc)(f"chaser '{name}': {exc}") from None
        heapq.heappush(heap, (t, k))
        progress(heap[0][0])


def formation_summary(per_chaser: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Totals over the chasers (the keys the CLI prints) plus the per-chaser summaries."""
    vals = list(per_chaser.values())
    return {"simulated_time_s": min(s["simulated_time_s"] for s in vals),
            "sim_seconds_per_wall_second": min((s["sim_seconds_per_wall_second"] or 0.0) for s in vals),
            "delta_v_m_s": sum(s["delta_v_m_s"] for s in vals),
            "firings": sum(s["firings"] for s in vals),
            "failed_checks": sum(s["failed_checks"] for s in vals),
            "max_pointing_error_at_firing_deg": max(s["max_pointing_error_at_firing_deg"] for s in vals),
            "all_converged": all(s["convergence_time_s"] is not None for s in vals),
            "chasers": per_chaser}


def check_formation(formation: Formation, algorithm: str) -> None:
    """Refuse what the formation master cannot run, naming the field."""
    if algorithm not in ALGORITHMS:
        raise ScenarioError(f"{formation.source}: run.algorithm = {algorithm!r}: formations run with "
                            f"{' or '.join(ALGORITHMS)}")
    if formation.base.run.mode == "attitude_only":
        raise ScenarioError(f"{formation.source}: run.mode = 'attitude_only' has no orbits: "
                            f"a formation needs coupled or guidance_only")


def lockstep(members: Sequence[tuple[str, FixedStepAlgorithm, System]],
             progress: Callable[[float], None] = lambda t: None) -> None:
    """Step every chaser's fixed-step algorithm on one timeline t = k·h, chaser after chaser.

    Parameters
    ----------
    members : list of (name, FixedStepAlgorithm, system)
    progress : callable
        Gets the timeline's time [s] every recording interval.

    ``[run]`` and ``[target]`` are shared, so every chaser has the same step h and
    the same number of steps; each chaser's steps are exactly those of its own
    single-chaser run (:meth:`FixedStepAlgorithm.run` is the same start/step/finish).
    """
    if not members:
        return
    counts = {name: algo.start(system) for name, algo, system in members}
    n = counts[members[0][0]]
    if len(set(counts.values())) != 1:          # cannot happen with shared [run]/[target]
        raise OrbattError(f"the chasers' fixed-step runs have different step counts: {counts}")
    algo0 = members[0][1]
    h, every = algo0._h, algo0._every_rec
    for k in range(n):
        for name, algo, _ in members:
            try:
                algo.step(k)
            except OrbattError as exc:
                raise type(exc)(f"chaser '{name}': {exc}") from None
        if k % every == 0:
            progress(k * h + h)
    for name, algo, _ in members:
        algo.finish()


def _chaser_manifest(formation: Formation, name: str, sc: Scenario, system: System,
                     backend: str) -> dict[str, Any]:
    return {"scenario_file": formation.source, "formation": formation.name, "spacecraft": name,
            "scenario": sc.to_dict(), "algorithm": sc.run.algorithm, "backend": backend,
            "fmus": system.fmu_info, "parameters_not_in_fmu": system.skipped_parameters,
            "fmi_exchange": getattr(system, "exchange", None), "start": now(), "end": None, "finished": False, "interrupted": False, "error": None}


def _open_folders(stack: contextlib.ExitStack, top: OutputFolder, formation: Formation, plot: bool, lock: bool,
                  report: Optional[Callable[[str], None]]) -> dict[str, OutputFolder]:
    """{chaser: OutputFolder of <out>/<chaser>}, every file the run will write claimed in each."""
    from ..output.folder import OutputFolder
    from ..output.formation_plots import FORMATION_FIGURES
    from ..output.plots import FIGURE_FILES
    top.claim(("manifest.json",) + (FORMATION_FIGURES if plot else ()))
    folders: dict[str, OutputFolder] = {}
    for name in formation.names:
        folders[name] = stack.enter_context(OutputFolder(top.path / name, lock=lock, report=report,
                                                         within=top.path, option=f"--out (chaser {name})"))
        folders[name].claim(RUN_FILES + (FIGURE_FILES if plot else ()))
    return folders


def _stale_chasers(top: OutputFolder, formation: Formation) -> list[str]:
    """Chaser folders of the folder's previous formation run (its manifest's ``chasers``) that
    this run does not have: real folders only (a symlink is never followed)."""
    import json
    import stat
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
        if name in formation.names:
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
    from ..output.folder import OutputFolder
    for name in names:
        with OutputFolder(top.path / name, lock=lock, report=report, option=f"--out (old chaser {name})") as f:
            f.clear()
        with contextlib.suppress(OSError):
            (top.path / name).rmdir()          # only when empty: files of the user's stay, with their folder


def _start(formation: Formation, system: FormationSystem, folders: dict[str, OutputFolder],
           recs: dict[str, Recorder], algos: dict[str, _Base],
           mans: dict[str, dict[str, Any]]) -> Callable[[Callable[[float], None]], None]:
    """Fill recorders, algorithms, manifests of every chaser (manifests written); returns
    ``drive(progress)``, which runs them all on one timeline."""
    scs = dict(formation.chasers)
    for name, member in system.members:
        sc = scs[name]
        recs[name] = _recorder(sc, member, folders[name])
        mans[name] = _chaser_manifest(formation, name, sc, member, system.backend)
        folders[name].write_manifest(mans[name])
        algos[name] = ALGORITHMS[sc.run.algorithm](sc, recs[name])
    if formation.base.run.algorithm == "fixed-step":
        # [run] is shared: every chaser runs the base's algorithm
        members = [(name, cast(FixedStepAlgorithm, algos[name]), member) for name, member in system.members]
        return lambda progress: lockstep(members, progress)
    loops = [(name, cast(PaperAlgorithm, algos[name]).cycles(member)) for name, member in system.members]
    return lambda progress: interleave(loops, progress)


def _finish(top: OutputFolder, folders: dict[str, OutputFolder], formation: Formation, manifest: dict[str, Any],
            recs: dict[str, Recorder], algos: dict[str, _Base], mans: dict[str, dict[str, Any]],
            wall: float) -> None:
    """Per-chaser and top-level manifests with the outcome (also after an error or Ctrl-C)."""
    manifest["end"] = now()
    manifest["wall_time_s"] = wall
    per: dict[str, dict[str, Any]] = {}
    for name, rec in recs.items():
        m = mans[name]
        m.update(finished=manifest["finished"], interrupted=manifest["interrupted"], error=manifest["error"])
        _close_manifest(m, dict(formation.chasers)[name], rec, getattr(algos.get(name), "out", None), wall)
        if "summary" in m:
            per[name] = m["summary"]
        folders[name].write_manifest(m)
    if per:
        manifest["summary"] = formation_summary(per)
    top.write_manifest(manifest)


def _plot(top: OutputFolder, folders: dict[str, OutputFolder], mans: dict[str, dict[str, Any]],
          progress: bool) -> list[str]:
    """Every chaser's figures (into its folder, listed in its manifest), then the formation's."""
    from ..output.formation_plots import draw_formation_folder
    return draw_formation_folder(top, folders, progress, manifests=mans)


def _prepare(formation: Union[str, Path, Formation], overrides: Sequence[str], algorithm: Optional[str]) -> Formation:
    from ..config.formation import Formation, load_formation
    if not isinstance(formation, Formation):
        formation = load_formation(formation, overrides)
    if algorithm:
        formation = formation.with_algorithm(algorithm)
    check_formation(formation, formation.base.run.algorithm)
    return formation


def run_formation(formation: Union[str, Path, Formation], out_dir: Union[str, Path], algorithm: Optional[str] = None,
                  overrides: Sequence[str] = (), fmu_overrides: Optional[dict[str, str]] = None,
                  backend: str = "fmi", progress: bool = True, plot: bool = True,
                  report: Optional[Callable[[str], None]] = None, lock: bool = True) -> dict[str, Any]:
    """Run a formation (a :class:`~master.config.formation.Formation` or its file) into ``out_dir``.

    ``out_dir`` and every ``out_dir/<chaser>`` are :class:`~master.output.folder.OutputFolder`
    s (only orbatt's files replaced). Returns the top-level manifest; raises
    :class:`OrbattError` subclasses with one-line messages; KeyboardInterrupt is re-raised
    after everything is written.
    """
    from ..fmi import monitor
    from ..output.folder import OutputFolder
    formation = _prepare(formation, overrides, algorithm)
    with contextlib.ExitStack() as stack:
        top = stack.enter_context(OutputFolder(out_dir, lock=lock, report=report))
        system = FormationSystem(formation, fmu_overrides, backend=backend, report=report)
        try:
            folders = _open_folders(stack, top, formation, plot, lock, report)
            stale = _stale_chasers(top, formation)
            for name, member in system.members:
                try:
                    preflight(dict(formation.chasers)[name], member)
                except OrbattError as exc:
                    raise type(exc)(f"chaser '{name}': {exc}") from None
            monitor.set_phase(monitor.PHASE_WRITING)    # a supervisor now records how the run ends
            _clear_stale(top, stale, lock, report)
            top.clear()
            for folder in folders.values():
                folder.clear()
        except BaseException:
            system.close()
            raise
        manifest = {"scenario_file": formation.source, "formation": formation.to_dict(),
                    "chasers": list(formation.names), "algorithm": formation.base.run.algorithm,
                    "backend": backend, "fmu_overrides": dict(fmu_overrides or {}),
                    "versions": package_versions(), "start": now(), "end": None, "finished": False,
                    "interrupted": False, "error": None, "warnings": list(formation.warnings),
                    "fmus": system.fmu_info, "parameters_not_in_fmu": system.skipped_parameters}
        mans = _simulate(top, folders, formation, system, manifest, progress)
        if plot:
            manifest["figures"] = _plot(top, folders, mans, progress)
            top.write_manifest(manifest)
        return manifest


def _simulate(top: OutputFolder, folders: dict[str, OutputFolder], formation: Formation, system: FormationSystem,
              manifest: dict[str, Any], progress: bool) -> dict[str, dict[str, Any]]:
    """Interleave the chasers' loops; every manifest says how it ended (also on error or Ctrl-C).

    Returns the per-chaser manifests."""
    recs: dict[str, Recorder] = {}
    algos: dict[str, _Base] = {}
    mans: dict[str, dict[str, Any]] = {}
    wall0 = time.perf_counter()
    try:
        top.write_manifest(manifest)
        with _StopOnInterrupt() as stopper, _progress_bar(formation.base, progress) as update:
            def prog(t: float) -> None:
                stopper.check()
                fired = sum(r.events["fire_start"] for r in recs.values())
                failed = sum(r.events["check_fail"] for r in recs.values())
                update(t, f"{len(recs)} chasers: fired {fired}, failed checks {failed}")
            _start(formation, system, folders, recs, algos, mans)(prog)
        manifest["finished"] = True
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
            _finish(top, folders, formation, manifest, recs, algos, mans, time.perf_counter() - wall0)
    return mans
