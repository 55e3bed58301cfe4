"""How much work a scenario asks for, estimated before anything runs, and the limits on it.

:func:`estimate_work` is a pure function of the scenario: upper bounds on the
communication steps, the rows of results.csv and events.csv, and their size.
:func:`check_work` refuses a scenario above ``run.max_steps`` or
``run.max_output_mb`` with one line that names the keys driving the estimate
and says how to raise the limit (``--set run.max_steps=...``). The defaults
are far above any run of the paper (``paper_coupled``: about 3.6e5 steps by
this bound, 1.8e5 really, 9 s wall) and far below what would take days or
fill a disk (``run.orbits = 1e9`` gives about 1e13 steps).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Optional

from ..errors import ScenarioError
from .sections import Scenario, end_time

#: [bytes] per results.csv row; the shipped scenarios' baselines have 121-327.
BYTES_PER_ROW = 400
#: [bytes] per events.csv row; the shipped scenarios' baselines have 21-43.
BYTES_PER_EVENT = 60


@dataclass(frozen=True)
class Term:
    """One additive part of an estimate and the scenario keys that set it.

    Attributes
    ----------
    keys : tuple of str
        The scenario keys whose values set the part (of a ``min`` of intervals, only the shortest).
    amount : float
        Its steps (before the attitude sub-steps) or bytes.
    what : str
        What it counts, for messages.
    """
    keys: tuple[str, ...]
    amount: float
    what: str


@dataclass(frozen=True)
class WorkEstimate:
    """Upper bounds on the work of one run.

    Attributes
    ----------
    steps : int
        Communication steps (attitude steps, or orbit steps without attitude).
    rows : int
        Rows of results.csv.
    events : int
        Rows of events.csv.
    bytes : int
        [bytes] results.csv plus events.csv.
    drivers : tuple of str
        Every scenario key the estimate is driven by: the span keys, the keys of the terms, the
        sub-step key (:func:`ranked_drivers` orders them by cause for a message).
    span : tuple of str
        The keys of the simulated span (``run.orbits`` with the target's period, or ``run.duration_s``):
        they scale every term.
    step_terms, byte_terms : tuple of Term
        The additive parts of ``steps`` (before the sub-step factor) and of ``bytes``.
    substep_key : str or None
        The key of the attitude sub-steps when they multiply the steps (more than one per step).
    """
    steps: int
    rows: int
    events: int
    bytes: int
    drivers: tuple[str, ...]
    span: tuple[str, ...] = ()
    step_terms: tuple[Term, ...] = ()
    byte_terms: tuple[Term, ...] = ()
    substep_key: Optional[str] = None


def _ceil(x: float) -> int:
    return int(math.ceil(x - 1e-9)) if math.isfinite(x) else 10 ** 30


def _shortest(*pairs: tuple[str, float]) -> tuple[str, ...]:
    """The keys of the shortest of (key, interval) pairs (all of them on a tie)."""
    m = min(v for _, v in pairs)
    return tuple(k for k, v in pairs if v == m)


def estimate_work(sc: Scenario) -> WorkEstimate:
    """Upper bounds on the steps, rows and bytes of a run of scenario ``sc`` (a pure function).

    Paper algorithm, coupled: a cycle lasts at least min(attitude_step_s,
    max_slew_s, t_thrust_s), each cycle adds a sync row, up to four events and
    a segment end step; the attitude segments walk every record instant
    (counted as steps: ``record_interval_s = 1e-9`` is endless). Fixed-step algorithm: one step per communication
    step, a row every record interval, two events per guidance period.
    Attitude-only: one step per attitude step, a row every record interval.
    With attitude, a step counts once per integration sub-step of the attitude
    FMU (``attitude_step_s / max_substep_s``, rounded up).

    Each bound is kept as a sum of terms (:class:`Term`), each with the keys that set it,
    so that a message can name the key that drives the estimate (:func:`ranked_drivers`).
    """
    r = sc.run
    span = end_time(sc)
    span_key = "run.duration_s" if r.mode == "attitude_only" else "run.orbits"
    rec_every = max(1.0, r.record_interval_s / r.attitude_step_s)
    steps_t: list[Term]
    if r.mode == "attitude_only":
        steps = _ceil(span / r.attitude_step_s)
        rows, events = _ceil(steps / rec_every) + 2, 1
        steps_t = [Term(("run.attitude_step_s",), steps, "attitude steps")]
        rows_t = [Term(("run.record_interval_s",) if rec_every > 1 else ("run.attitude_step_s",), rows, "rows")]
        events_t = [Term(("run.duration_s",), events, "events")]
    elif r.algorithm == "fixed-step":
        key = "orbit_step_s" if r.mode == "guidance_only" else "attitude_step_s"
        h = getattr(r, key)
        steps = _ceil(span / h)
        every = max(1.0, r.record_interval_s / h)
        rows = _ceil(steps / every) + 2
        events = 2 * _ceil(span / r.guidance_period_s) + 2
        steps_t = [Term((f"run.{key}",), steps, "communication steps")]
        rows_t = [Term(("run.record_interval_s",) if every > 1 else (f"run.{key}",), rows, "rows")]
        events_t = [Term(("run.guidance_period_s",), events, "events, two per guidance period")]
    elif r.mode == "guidance_only":
        cycles = _ceil(span / sc.guidance.t_thrust_s)
        steps, rows, events = cycles, 2 * cycles + 2, 2 * cycles + 2
        steps_t = [Term(("guidance.t_thrust_s",), steps, "firing cycles, one per guidance.t_thrust_s")]
        rows_t = [Term(("guidance.t_thrust_s",), rows, "rows, two per firing cycle")]
        events_t = [Term(("guidance.t_thrust_s",), events, "events, two per firing cycle")]
    else:
        cycle_keys = _shortest(("run.attitude_step_s", r.attitude_step_s), ("run.max_slew_s", r.max_slew_s),
                               ("guidance.t_thrust_s", sc.guidance.t_thrust_s))
        shortest = min(r.attitude_step_s, r.max_slew_s, sc.guidance.t_thrust_s)
        cycles = _ceil(span / shortest)
        # attitude steps, the shorter last step of each segment, and the record instants walked
        walk, recorded = _ceil(span / r.attitude_step_s), _ceil(span / r.record_interval_s)
        steps = walk + 2 * cycles + recorded
        rows = 2 * cycles + min(steps, recorded) + 2
        events = 4 * cycles + 2
        cycle = f"slew-check-fire cycles, at least one per min({', '.join(sorted(set(cycle_keys)))})"
        steps_t = [Term(("run.attitude_step_s",), walk, "attitude steps"),
                   Term(cycle_keys, 2 * cycles, f"segment ends of the {cycle}"),
                   Term(("run.record_interval_s",), recorded, "record instants walked")]
        rows_t = [Term(cycle_keys, 2 * cycles + 2, f"rows of the {cycle}"),
                  Term(("run.record_interval_s",), min(steps, recorded), "rows every run.record_interval_s")]
        events_t = [Term(cycle_keys, events, f"events of the {cycle}")]
    spans: tuple[str, ...] = (span_key,)
    if r.mode != "attitude_only":      # the span is orbits of the target: its period drives it too
        spans += ("target.a_km", "target.mu_m3_s2")
    substep_key = None
    if r.mode != "guidance_only":      # the attitude FMU integrates in sub-steps of at most max_substep_s
        own = sc.parameters.get("attitude", {}).get("max_substep")     # [parameters.attitude] wins
        key = "attitude.max_substep_s" if own is None else "parameters.attitude.max_substep"
        sub = _ceil(r.attitude_step_s / (sc.attitude.max_substep_s if own is None else own)) \
            if (own is None or own > 0) else 1
        if sub > 1:
            steps *= sub
            substep_key = key
    byte_t = tuple(Term(t.keys, t.amount * BYTES_PER_ROW, t.what) for t in rows_t) \
        + tuple(Term(t.keys, t.amount * BYTES_PER_EVENT, t.what) for t in events_t)
    keys = spans + tuple(k for t in steps_t + rows_t + events_t for k in t.keys) \
        + ((substep_key,) if substep_key else ())
    return WorkEstimate(steps=steps, rows=rows, events=events,
                        bytes=rows * BYTES_PER_ROW + events * BYTES_PER_EVENT, drivers=tuple(dict.fromkeys(keys)),
                        span=spans, step_terms=tuple(steps_t), byte_terms=byte_t, substep_key=substep_key)


def _with_default(sc: Scenario, key: str) -> Optional[Scenario]:
    """``sc`` with ``key`` at its default value (a ``[parameters.*]`` key removed); None if it has none."""
    parts = key.split(".")
    if parts[0] == "parameters":
        table = {k: v for k, v in sc.parameters.get(parts[1], {}).items() if k != parts[2]}
        return sc.replace(parameters={**sc.parameters, parts[1]: table})
    section = getattr(sc, parts[0])
    for f in dataclasses.fields(section):
        if f.name == parts[1]:
            if f.default is not dataclasses.MISSING:
                default = f.default
            elif f.default_factory is not dataclasses.MISSING:
                default = f.default_factory()
            else:
                return None
            return sc.replace(**{parts[0]: dataclasses.replace(section, **{parts[1]: default})})
    return None


def ranked_drivers(sc: Scenario, w: WorkEstimate, what: str = "steps") -> list[tuple[str, float, float]]:
    """The keys that drive ``w.steps`` (``what = "steps"``) or ``w.bytes`` ("bytes"), the cause first.

    Returns
    -------
    list of (key, share, factor)
        ``share`` [-] is the fraction of the estimate in the terms that key sets (1 for the span
        keys and the sub-step key, which scale every term); ``factor`` [-] is how many times the
        estimate would shrink with the key at its default value. Keys whose value makes the
        estimate more than twice what its default would come first, the largest factor first;
        then the others, the largest share first. A key that no term depends on (the longer
        intervals of a ``min``) is not listed.
    """
    total = float(w.steps if what == "steps" else w.bytes)
    terms = w.step_terms if what == "steps" else w.byte_terms
    parts = sum(t.amount for t in terms) or 1.0
    share: dict[str, float] = {k: 1.0 for k in w.span}
    for t in terms:
        for k in t.keys:
            share[k] = share.get(k, 0.0) + t.amount / parts
    if what == "steps" and w.substep_key:
        share[w.substep_key] = 1.0
    out = []
    for key, sh in share.items():
        other = _with_default(sc, key)
        if other is None:
            factor = 1.0
        else:
            ow = estimate_work(other)
            base = float(ow.steps if what == "steps" else ow.bytes)
            factor = total / base if base > 0 else 1.0
        out.append((key, sh, factor))
    out.sort(key=lambda x: (-(x[2] if x[2] > 2.0 else 0.0), -x[1]))
    return out


def _named(sc: Scenario, w: WorkEstimate, what: str) -> str:
    """The drivers of the estimate for a message, the cause first: ``key = value (share[, factor])``;
    adjacent span keys that are not the cause share one "(the span)"."""
    ranked = ranked_drivers(sc, w, what)
    items: list[tuple[list[str], str]] = []
    for key, sh, factor in ranked:
        text = f"{key} = {_value(sc, key):g}"
        if factor > 2.0:
            if key.startswith("parameters."):
                note = f"{factor:.3g}x the {what} without it"
            else:
                other = _with_default(sc, key)
                default = f" {_value(other, key):g}" if other is not None else ""
                note = f"{factor:.3g}x the {what} with its default{default}"
            note = ("the span, " if key in w.span else f"{100 * sh:.3g} % of the {what}, " if sh < 1.0 else "") + note
        elif key in w.span:
            note = "the span"
        else:
            note = f"{100 * sh:.3g} % of the {what}" if sh < 1.0 else f"every {what[:-1]}"
        if items and note == "the span" and items[-1][1] == "the span":
            items[-1][0].append(text)
        else:
            items.append(([text], note))
    out = [f"{', '.join(texts)} ({note})" for texts, note in items]
    if not out:
        return ""
    return f"driven by {out[0]}" + (f"; also from {', '.join(out[1:])}" if out[1:] else "")


def check_work(sc: Scenario, src: Optional[str] = None) -> WorkEstimate:
    """The estimate of :func:`estimate_work`, or :class:`ScenarioError` if it exceeds the run's limits.

    The message names the keys that drive the estimate, the dominant one first
    (:func:`ranked_drivers`), each with its value and its share of the estimate.
    """
    src = src or sc.source
    w = estimate_work(sc)
    r = sc.run
    if w.steps > r.max_steps:
        raise ScenarioError(f"{src}: the run would take about {w.steps:.3g} communication steps, above "
                            f"run.max_steps = {r.max_steps:g}, {_named(sc, w, 'steps')}; check those "
                            f"values, or raise the limit if you mean it (--set run.max_steps={_above(w.steps)})")
    mb = w.bytes / 1e6
    if mb > r.max_output_mb:
        raise ScenarioError(f"{src}: the run would write about {mb:.3g} MB of results, above "
                            f"run.max_output_mb = {r.max_output_mb:g}, {_named(sc, w, 'bytes')}; check "
                            f"those values, or raise the limit if you mean it "
                            f"(--set run.max_output_mb={_above(mb)})")
    return w


def _value(sc: Any, key: str) -> float:
    """The value of a dotted scenario key (``section.key`` or ``parameters.<instance>.<variable>``)."""
    parts = key.split(".")
    if parts[0] == "parameters":
        return float(sc.parameters[parts[1]][parts[2]])
    return getattr(getattr(sc, parts[0]), parts[1])


def check_formation_work(base: Any, n_chasers: int, src: Optional[str] = None) -> WorkEstimate:
    """Refuse a formation of ``n_chasers`` whose shared run (scenario ``base``) times the number of
    chasers exceeds ``run.max_steps`` or ``run.max_output_mb`` (checked before any chaser is built).

    The message names the number of chasers and, as :func:`check_work` does, the keys that drive
    one chaser's estimate, the dominant one first.
    """
    src = src or base.source
    w = estimate_work(base)
    r = base.run
    if n_chasers > r.max_chasers:
        raise ScenarioError(f"{src}: {n_chasers} [[chasers]], above run.max_chasers = {r.max_chasers:g} "
                            f"(each chaser runs its own FMUs); raise the limit if you mean it "
                            f"(--set run.max_chasers={n_chasers})")
    steps, mb = w.steps * n_chasers, w.bytes * n_chasers / 1e6
    for total, limit, key, what, unit in ((steps, r.max_steps, "run.max_steps", "communication steps", "steps"),
                                          (mb, r.max_output_mb, "run.max_output_mb", "MB of results", "bytes")):
        if total > limit:
            raise ScenarioError(f"{src}: the formation would take about {total:.3g} {what} ({n_chasers} "
                                f"[[chasers]] of about {total / n_chasers:.3g} each), above {key} = {limit:g}; "
                                f"each chaser's run is {_named(base, w, unit)}; fewer chasers or a shorter "
                                f"run, or raise the limit if you mean it (--set {key}={_above(total)})")
    return w


def _above(x: float) -> str:
    """A round number above ``x`` (to suggest as a limit)."""
    return f"{10 ** math.ceil(math.log10(max(x, 1.0)) + 1e-12):.0e}".replace("+", "")
