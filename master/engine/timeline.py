"""N ≥ 1 spacecraft on one timeline: their systems, and the two schedulers of the algorithms.

A :class:`~master.config.mission.Mission` has N spacecraft; each is an
ordinary single-chaser system (:func:`master.engine.system.open_system` on its
own scenario), run by its own algorithm instance. :class:`MissionSystem` holds
the N systems the way libcosim's ``execution`` holds its slaves: a list, with
no special case for one. The run (:func:`master.engine.run.run_mission`)
drives them with one of two schedulers:

* :func:`interleave` — the event-driven algorithms (``paper``, and the
  attitude-only loop): each spacecraft's cycle generator; the master always
  advances the spacecraft whose last event is earliest by one cycle (to its
  next event), so no FMU is ever stepped backwards. With N = 1 it is the
  single loop;
* :func:`lockstep` — the ``fixed-step`` algorithm: every spacecraft is stepped
  from t = k·h to (k+1)·h before any goes on.

The shared target
-----------------
Every chaser of a formation has its *own instance* of the target's FMU
(``<chaser>.target``), initialised from the same target state. The target does
not thrust, so the replicas follow the same trajectory; each chaser's guidance
then sees the target exactly at that chaser's own event times. One target
instance shared by all would have to be at every chaser's event time in turn —
stepping it backwards, which needs fmi2Get/SetFMUstate (pythonfmu FMUs do not
offer it) — or would force every chaser onto the union of all event times,
which changes each chaser's step partition and so its numbers. With replicas a
formation of one gives bit-identical results to the single-chaser run, and
chasers that do not interact give exactly their own single-chaser results. The
cost is one KeplerOrbit instance per chaser (the cheapest FMU of the system).

Instances
---------
The instances of chaser ``<name>`` of a formation are ``<name>.target``,
``<name>.chaser`` (its orbit), ``<name>.guidance``, ``<name>.attitude``,
``<name>.controller``; ``--fmu <name>.attitude=x.fmu`` swaps one chaser's FMU,
``--fmu attitude=x.fmu`` every chaser's (role contracts are checked per
instance; :meth:`~master.config.mission.Mission.fmu_overrides`). A mission of
one spacecraft without ``[[chasers]]`` keeps the plain instance names.
"""
from __future__ import annotations

import heapq
from typing import Any, Callable, Iterator, Mapping, Optional, Sequence

from ..config.mission import Mission
from ..errors import FMUError, OrbattError
from .algorithms import FixedStepAlgorithm
from .protocol import System
from .system import open_system

#: (spacecraft label in messages, its cycle generator yielding the time [s] reached after each cycle);
#: the label is "" for a mission of one spacecraft (its messages are the scenario's own).
Loop = tuple[str, Iterator[float]]


def labelled(exc: OrbattError, label: str) -> OrbattError:
    """``exc`` with its message prefixed by ``chaser '<label>': `` (``exc`` itself for no label)."""
    return type(exc)(f"chaser '{label}': {exc}") if label else exc


class MissionSystem:
    """The N single-chaser systems of a mission, opened and closed together.

    Attributes
    ----------
    members : list of (str, System)
        Spacecraft name and its system, in file order.
    labels : dict
        Spacecraft name → its label in messages ("" for a mission of one spacecraft).
    fmu_info, skipped_parameters : dict
        Every member's, keyed by instance name (``<name>.<instance>`` in a formation).
    warnings, notes : list of str
        Every member's (a default no FMU takes; a value set on an equivalent parameter),
        with the chaser's name in a formation.
    exchange : dict
        Spacecraft name → how its attitude loop's FMI calls are made (None without one).
    """

    def __init__(self, mission: Mission, fmu_overrides: Optional[Mapping[str, str]] = None,
                 backend: str = "fmi", report: Optional[Callable[[str], None]] = None) -> None:
        self.backend = backend
        self.members: list[tuple[str, System]] = []
        self.labels = {n: (n if mission.formation else "") for n in mission.names}
        per = mission.fmu_overrides(fmu_overrides)
        try:
            for name, sc in mission.spacecraft:
                try:
                    self.members.append((name, open_system(sc, per[name], backend=backend, report=report)))
                except OrbattError as exc:
                    raise labelled(exc, self.labels[name]) from None
        except BaseException:
            self.close()
            raise
        self.fmu_info = {mission.prefix(n) + i: v for n, s in self.members for i, v in s.fmu_info.items()}
        self.skipped_parameters = {mission.prefix(n) + i: v for n, s in self.members
                                   for i, v in s.skipped_parameters.items()}
        self.exchange: dict[str, Any] = {n: getattr(s, "exchange", None) for n, s in self.members}
        lab = {n: (f"chaser '{n}': " if mission.formation else "") for n in mission.names}
        self.warnings = [lab[n] + w for n, s in self.members for w in s.warnings]
        self.notes = [lab[n] + w for n, s in self.members for w in s.notes]

    def close(self) -> None:
        """Close every member (last first); one :class:`FMUError` naming each that failed."""
        errors = []
        members, self.members = self.members, []
        for name, system in reversed(members):
            try:
                system.close()
            except OrbattError as exc:
                if not self.labels.get(name):
                    raise
                errors.append(f"chaser '{name}': {exc}")
        if errors:
            raise FMUError("; ".join(errors))


def interleave(loops: Sequence[Loop], progress: Callable[[float], None] = lambda t: None) -> None:
    """Drain the spacecraft's cycle generators in time order; ``progress(t)`` gets the timeline's time.

    Parameters
    ----------
    loops : list of (label, generator yielding the time [s] reached after each cycle)
        A non-empty label prefixes the messages of the generator's errors.
    progress : callable
        Gets the timeline's time [s] after each cycle.

    The spacecraft whose last event is earliest runs its next cycle (ties: file
    order), so the timeline's time — the earliest of the spacecraft's times —
    never goes back.
    """
    heap = [(0.0, k) for k in range(len(loops))]
    while heap:
        _, k = heapq.heappop(heap)
        label, gen = loops[k]
        try:
            t = next(gen)
        except StopIteration:
            continue
        except OrbattError as exc:
            if not label:
                raise
            raise labelled(exc, label) from None
        heapq.heappush(heap, (t, k))
        progress(heap[0][0])


def lockstep(members: Sequence[tuple[str, FixedStepAlgorithm, System]],
             progress: Callable[[float], None] = lambda t: None) -> None:
    """Step every spacecraft's fixed-step algorithm on one timeline t = k·h, one after the other.

    Parameters
    ----------
    members : list of (label, FixedStepAlgorithm, system)
        A non-empty label prefixes the messages of the spacecraft's errors.
    progress : callable
        Gets the timeline's time [s] every recording interval.

    ``[run]`` and ``[target]`` are shared, so every spacecraft has the same step h
    and the same number of steps; each spacecraft's steps are exactly those of its
    own single-chaser run (:meth:`FixedStepAlgorithm.run` is the same start/step/finish).
    """
    if not members:
        return
    counts = {label: algo.start(system) for label, algo, system in members}
    n = counts[members[0][0]]
    if len(set(counts.values())) != 1:          # cannot happen with shared [run]/[target]
        raise OrbattError(f"the chasers' fixed-step runs have different step counts: {counts}")
    algo0 = members[0][1]
    h, every = algo0._h, algo0._every_rec
    for k in range(n):
        for label, algo, _ in members:
            try:
                algo.step(k)
            except OrbattError as exc:
                if not label:
                    raise
                raise labelled(exc, label) from None
        if k % every == 0:
            progress(k * h + h)
    for _, algo, _ in members:
        algo.finish()


def formation_summary(per_chaser: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Totals over the chasers (the keys of a single run's summary that add up or have a worst
    value) plus the per-chaser summaries.

    Parameters
    ----------
    per_chaser : dict
        Chaser name → its finished run's summary.

    Returns
    -------
    dict
        ``simulated_time_s`` [s] and ``sim_seconds_per_wall_second`` (the least),
        ``delta_v_m_s`` [m/s], ``burn_time_s`` [s], ``firings``, ``failed_checks``,
        ``firings_above_limit`` (sums), ``max_pointing_error_at_firing_deg`` [deg]
        (the largest), ``all_converged`` and ``chasers``.
    """
    vals = list(per_chaser.values())
    return {"simulated_time_s": min(s["simulated_time_s"] for s in vals),
            "sim_seconds_per_wall_second": min((s["sim_seconds_per_wall_second"] or 0.0) for s in vals),
            "delta_v_m_s": sum(s["delta_v_m_s"] for s in vals),
            "burn_time_s": sum(s["burn_time_s"] for s in vals),
            "firings": sum(s["firings"] for s in vals),
            "failed_checks": sum(s["failed_checks"] for s in vals),
            "max_pointing_error_at_firing_deg": max(s["max_pointing_error_at_firing_deg"] for s in vals),
            "firings_above_limit": sum(s["firings_above_limit"] for s in vals),
            "all_converged": all(s["convergence_time_s"] is not None for s in vals),
            "chasers": per_chaser}
