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
        The scenario keys the estimate is driven by (named in messages).
    """
    steps: int
    rows: int
    events: int
    bytes: int
    drivers: tuple[str, ...]


def _ceil(x: float) -> int:
    return int(math.ceil(x - 1e-9)) if math.isfinite(x) else 10 ** 30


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
    """
    r = sc.run
    span = end_time(sc)
    span_key = "run.duration_s" if r.mode == "attitude_only" else "run.orbits"
    rec_every = max(1.0, r.record_interval_s / r.attitude_step_s)
    if r.mode == "attitude_only":
        steps = _ceil(span / r.attitude_step_s)
        drivers: tuple[str, ...] = (span_key, "run.attitude_step_s")
        rows, events = _ceil(steps / rec_every) + 2, 1
    elif r.algorithm == "fixed-step":
        key = "orbit_step_s" if r.mode == "guidance_only" else "attitude_step_s"
        h = getattr(r, key)
        steps = _ceil(span / h)
        rows = _ceil(steps / max(1.0, r.record_interval_s / h)) + 2
        events = 2 * _ceil(span / r.guidance_period_s) + 2
        drivers = (span_key, f"run.{key}", "run.record_interval_s")
    elif r.mode == "guidance_only":
        cycles = _ceil(span / sc.guidance.t_thrust_s)
        steps, rows, events = cycles, 2 * cycles + 2, 2 * cycles + 2
        drivers = (span_key, "guidance.t_thrust_s")
    else:
        shortest = min(r.attitude_step_s, r.max_slew_s, sc.guidance.t_thrust_s)
        cycles = _ceil(span / shortest)
        # attitude steps, the shorter last step of each segment, and the record instants walked
        steps = _ceil(span / r.attitude_step_s) + 2 * cycles + _ceil(span / r.record_interval_s)
        rows = 2 * cycles + min(steps, _ceil(span / r.record_interval_s)) + 2
        events = 4 * cycles + 2
        drivers = (span_key, "run.attitude_step_s", "run.max_slew_s", "run.record_interval_s")
    if r.mode != "attitude_only":      # the span is orbits of the target: its period drives it too
        drivers = drivers[:1] + ("target.a_km", "target.mu_m3_s2") + drivers[1:]
    if r.mode != "guidance_only":      # the attitude FMU integrates in sub-steps of at most max_substep_s
        own = sc.parameters.get("attitude", {}).get("max_substep")     # [parameters.attitude] wins
        key = "attitude.max_substep_s" if own is None else "parameters.attitude.max_substep"
        sub = _ceil(r.attitude_step_s / (sc.attitude.max_substep_s if own is None else own)) \
            if (own is None or own > 0) else 1
        if sub > 1:
            steps *= sub
            drivers += (key,)
    return WorkEstimate(steps=steps, rows=rows, events=events,
                        bytes=rows * BYTES_PER_ROW + events * BYTES_PER_EVENT, drivers=drivers)


def check_work(sc: Scenario, src: Optional[str] = None) -> WorkEstimate:
    """The estimate of :func:`estimate_work`, or :class:`ScenarioError` if it exceeds the run's limits."""
    src = src or sc.source
    w = estimate_work(sc)
    r = sc.run
    named = ", ".join(f"{k} = {_value(sc, k):g}" for k in w.drivers)
    if w.steps > r.max_steps:
        raise ScenarioError(f"{src}: the run would take about {w.steps:.3g} communication steps (from "
                            f"{named}), above run.max_steps = {r.max_steps:g}; check those "
                            f"values, or raise the limit if you mean it (--set run.max_steps={_above(w.steps)})")
    mb = w.bytes / 1e6
    if mb > r.max_output_mb:
        raise ScenarioError(f"{src}: the run would write about {mb:.3g} MB of results (from "
                            f"{named}), above run.max_output_mb = {r.max_output_mb:g}; check "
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
    chasers exceeds ``run.max_steps`` or ``run.max_output_mb`` (checked before any chaser is built)."""
    src = src or base.source
    w = estimate_work(base)
    r = base.run
    if n_chasers > r.max_chasers:
        raise ScenarioError(f"{src}: {n_chasers} [[chasers]], above run.max_chasers = {r.max_chasers:g} "
                            f"(each chaser runs its own FMUs); raise the limit if you mean it "
                            f"(--set run.max_chasers={n_chasers})")
    steps, mb = w.steps * n_chasers, w.bytes * n_chasers / 1e6
    for total, limit, key, what in ((steps, r.max_steps, "run.max_steps", "communication steps"),
                                    (mb, r.max_output_mb, "run.max_output_mb", "MB of results")):
        if total > limit:
            raise ScenarioError(f"{src}: the formation would take about {total:.3g} {what} ({n_chasers} "
                                f"[[chasers]] of about {total / n_chasers:.3g} each), above {key} = {limit:g}; "
                                f"fewer chasers or a shorter run, or raise the limit if you mean it "
                                f"(--set {key}={_above(total)})")
    return w


def _above(x: float) -> str:
    """A round number above ``x`` (to suggest as a limit)."""
    return f"{10 ** math.ceil(math.log10(max(x, 1.0)) + 1e-12):.0e}".replace("+", "")
