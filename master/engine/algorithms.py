"""Master algorithms: interchangeable strategies over the same system.

* ``paper`` — the event-driven loop of SPEC §3 (the paper's Figure 1):
  guidance → desired attitude → bang-bang slew estimate t_m → coast both
  orbits to t₁ → guidance at t₁ → attitude dynamics and controller stepped to
  t₁ → attitude check → fire along the *actual* thruster axis for t_t, or loop
  without firing.
* ``fixed-step`` — Gauss–Seidel with one communication step h: the guidance
  is sampled every ``guidance_period_s``, the thrust is gated at every step by
  ε ≤ limit (the ThrustGate).

How the thrust is pointed is a second, orthogonal strategy: with the attitude
subsystems, :class:`AttitudePointing` (slew, check, fire along the actual
axis); without them (``guidance_only``), :class:`IdealPointing` (thrust exactly
along the command). An ``attitude_only`` scenario runs
:class:`AttitudeOnlyAlgorithm` whichever algorithm it names.

The algorithms own the coupling: they pass values between the subsystems of
:mod:`master.engine.protocol` (the gate's σ_ref to the attitude loop, the
thrust to the orbits). Within a segment, communication points are
t_seg + k·h (never accumulated), and a segment ends exactly at its end time
with a shorter last step.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING, Callable, Iterator, Optional, TypeVar, Union

from orbatt_core.pointing import desired_attitude, pointing_error, thruster_axis_inertial
from orbatt_core.thruster import fires, misaligned_axis, thrust_accel
from orbatt_core.vec import norm

from ..config.sections import ALGORITHMS as ALGORITHM_NAMES
from ..config.sections import Scenario, end_time, target_period
from ..errors import OrbattError
from ..fmi.exchange import segment_step
from .protocol import AttitudeLoop, Gate, Orbits, System, Vec3

if TYPE_CHECKING:
    from ..output.results import Recorder

ZERO3: Vec3 = (0.0, 0.0, 0.0)
_T = TypeVar("_T")


def _dv(accel: Vec3, duration: float) -> Vec3:
    """[m/s] ΔV of ``accel`` [m/s²] held for ``duration`` [s]."""
    return (accel[0] * duration, accel[1] * duration, accel[2] * duration)


def need(part: Optional[_T], what: str, algorithm: str) -> _T:
    """A subsystem the algorithm cannot run without (the scenario's mode decides which exist)."""
    if part is None:
        raise OrbattError(f"the {algorithm} algorithm needs the {what} subsystem, which this system does not have")
    return part


def first_step_reaching(t0: float, h: float, n: int, k: int, threshold: float) -> int:
    """The first step j ≥ k of a segment of n steps of h [s] from t0 whose end t0 + j·h + h
    reaches ``threshold`` [s], the ends computed as the steps compute them; n − 1 (the last step,
    which ends the segment) when none before it does.

    The ends of the steps before the last grow with j (each a sum of growing terms, rounded), so
    the first is found from an estimate, without computing every step's end."""
    last = n - 1
    if k >= last:
        return last

    def end(j: int) -> float:        # (t_j + h_j of segment_step, for a step before the last)
        return (t0 + j * h) + h

    j = min(max(k, math.ceil((threshold - t0) / h) - 1), last - 1)
    while j > k and end(j - 1) >= threshold:
        j -= 1
    while j < last and end(j) < threshold:
        j += 1
    return j


class Outcome:
    """What an algorithm measured while running (mission figures)."""

    def __init__(self) -> None:
        self.delta_v = 0.0          # [m/s] total ΔV of the chaser
        self.burn_time = 0.0        # [s]
        self.t = 0.0                # [s] simulated time reached
        self.max_fire_error = 0.0   # [rad] largest pointing error at a firing
        self.fire_above_limit = 0   # firings with ε above the limit (must stay 0)


class _Base:
    """Shared pieces: recording, attitude segments, firing accounting."""
    name: str = ""                #: the algorithm's name (a key of ALGORITHMS, or "attitude-only")

    def __init__(self, sc: Scenario, recorder: Recorder, progress: Optional[Callable[[float], None]] = None):
        self.sc = sc
        self.rec = recorder
        self.progress: Callable[[float], None] = progress or (lambda t: None)
        self.T: Vec3 = sc.spacecraft.thruster_axis_body
        self.limit = math.radians(sc.spacecraft.pointing_limit_deg)
        self.h = sc.run.attitude_step_s
        self.t_end = end_time(sc)
        self.out = Outcome()
        self.u_dir: Optional[Vec3] = None   # commanded direction the pointing error refers to
        # thruster errors (orbatt_core.thruster): None for the ideal thruster, today's code path
        errors = sc.spacecraft.thruster_errors
        self.thruster = errors if errors.active else None
        self.T_actual: Vec3 = self.T if self.thruster is None else \
            misaligned_axis(self.T, errors.misalignment, errors.azimuth)
        self._rec_k = 1                     # next in-segment recording index (t = k·interval)

    def run(self, system: System) -> Outcome:
        """Run the system to the end time; the figures measured on the way."""
        raise NotImplementedError

    def cycles(self, system: System) -> Iterator[float]:
        """Run the system one cycle at a time, yielding the time [s] reached after each (the
        event-driven algorithms; :func:`master.engine.timeline.interleave` drains them)."""
        raise NotImplementedError(f"the {self.name} algorithm runs in lockstep, not in cycles")

    def record_sync(self, system: System, t: float, accel: Vec3 = ZERO3, u: Optional[Vec3] = None) -> None:
        """A row with every subsystem at time t (the orbits included)."""
        att = system.attitude
        pe = None
        if att is not None and self.u_dir is not None:
            pe = pointing_error(att.sigma, self.T, self.u_dir)
        self.rec.row(t, orbits=system.orbits, attitude=att, thrust_accel=accel,
                     accel_cmd_norm=None if u is None else norm(u), pointing_error=pe,
                     attitude_error=None if att is None else att.attitude_error())

    def attitude_segment(self, system: System, t0: float, t1: float) -> None:
        """Step attitude dynamics + controller from t0 to exactly t1 (points t0 + k·h)."""
        att = need(system.attitude, "attitude", self.name)
        h = self.h
        span = t1 - t0
        if span <= 0.0:
            return
        n = max(1, math.ceil(span / h - 1e-9))
        interval = self.sc.run.record_interval_s
        k = 0
        while k < n:
            # the steps up to the next one that ends at or after a row's time, in one call
            j = first_step_reaching(t0, h, n, k, self._rec_k * interval - 1e-9)
            att.steps(t0, h, k, j + 1, n, t1)
            tk, hk = segment_step(t0, h, j, n, t1)
            t_after = tk + hk
            if t_after >= self._rec_k * interval - 1e-9:
                while self._rec_k * interval <= t_after + 1e-9:
                    self._rec_k += 1
                if t_after < t1 - 1e-9:   # the segment end is recorded as a sync row
                    pe = None if self.u_dir is None else pointing_error(att.sigma, self.T, self.u_dir)
                    self.rec.row(t_after, orbits=None, attitude=att, pointing_error=pe,
                                 attitude_error=att.attitude_error())
            k = j + 1

    def fire(self, accel: Vec3, duration: float, eps: Optional[float] = None) -> None:
        """Account one firing of ``duration`` [s] at ``accel`` [m/s²] with pointing error ``eps`` [rad]."""
        a = norm(accel)
        self.out.delta_v += a * duration
        self.out.burn_time += duration
        if eps is not None:
            self.out.max_fire_error = max(self.out.max_fire_error, eps)
            if eps > self.limit + 1e-12:
                self.out.fire_above_limit += 1


# ---------------------------------------------------------------- pointing strategies
class IdealPointing:
    """Thrust exactly along the guidance command; no attitude subsystems (``guidance_only``)."""

    def __init__(self, algo: _Base, system: System) -> None:
        self.algo = algo
        self.orbits: Orbits = need(system.orbits, "orbits", algo.name)

    def coast(self, system: System, t: float, dt: float) -> None:
        self.orbits.step(t, dt, ZERO3)

    def paper_cycle(self, system: System, t: float, u0: Vec3) -> float:
        """Fire along û0 for t_t (or to the end of the run); return the time reached."""
        a = self.algo
        t_t = min(a.sc.guidance.t_thrust_s, a.t_end - t)
        a.u_dir = u0
        a.rec.event(t, "fire_start", 0.0)
        a.record_sync(system, t, accel=u0, u=u0)
        self.orbits.step(t, t_t, u0)
        a.fire(u0, t_t, 0.0)
        t += t_t
        a.rec.event(t, "fire_end", 0.0)
        a.record_sync(system, t)
        return t

    def fixed_thrust(self, system: System, t: float, u: Vec3, sample: bool) -> tuple[Vec3, Optional[float], bool]:
        """(accel, pointing error or None, firing) at a fixed-step communication point."""
        fire_now = norm(u) > self.algo.sc.guidance.deadband_m_s2
        return (u, 0.0, True) if fire_now else (ZERO3, None, False)

    def advance(self, system: System, t: float, h: float) -> None:
        pass


class AttitudePointing:
    """Thrust along the actual thruster axis, once the attitude loop has pointed it (SPEC §3)."""

    def __init__(self, algo: _Base, system: System) -> None:
        self.algo = algo
        self.orbits: Orbits = need(system.orbits, "orbits", algo.name)
        self.att: AttitudeLoop = need(system.attitude, "attitude", algo.name)
        self.gate: Optional[Gate] = system.gate

    def coast(self, system: System, t: float, dt: float) -> None:
        self.orbits.step(t, dt, ZERO3)
        self.algo.attitude_segment(system, t, t + dt)

    def paper_cycle(self, system: System, t: float, u0: Vec3) -> float:
        """Slew toward û, coast the orbits meanwhile, check, fire or not; return the time reached."""
        a, att, orbits = self.algo, self.att, self.orbits
        deadband = a.sc.guidance.deadband_m_s2
        # 1. desired attitude for û0 and the bang-bang estimate
        sigma0 = att.sigma
        att.set_reference(desired_attitude(sigma0, a.T, u0))
        t_m = att.slew_time()
        dt = min(max(t_m, a.h), a.sc.run.max_slew_s, a.t_end - t)
        t1 = t + dt
        a.u_dir = u0
        a.rec.event(t, "slew_start", pointing_error(sigma0, a.T, u0), t_m)
        # 2.-3. coast both orbits to t1, guidance at t1, slew toward the attitude for û1
        orbits.step(t, dt, ZERO3)
        u1 = orbits.guidance()
        n1 = norm(u1)
        if n1 > deadband:
            att.set_reference(desired_attitude(sigma0, a.T, u1))
            a.u_dir = u1
        a.attitude_segment(system, t, t1)
        # 4. attitude check at t1 (none when the slew ran to the end of the run)
        eps = pointing_error(att.sigma, a.T, a.u_dir)
        if t1 >= a.t_end - 1e-9:
            t = t1
        elif n1 > deadband and eps <= a.limit:
            t = self._fire(system, t1, n1, u1, eps)
        else:
            a.rec.event(t1, "check_fail", eps)
            t = t1
        a.record_sync(system, t, u=u1)
        return t

    def _fire(self, system: System, t1: float, n1: float, u1: Vec3, eps: float) -> float:
        """Check passed at t1: fire |u1| along the actual thruster axis for t_t."""
        a, att = self.algo, self.att
        t_t = min(a.sc.guidance.t_thrust_s, a.t_end - t1)
        a.rec.event(t1, "check_pass", eps)
        axis = thruster_axis_inertial(att.sigma, a.T)
        accel = (n1 * axis[0], n1 * axis[1], n1 * axis[2])
        th = a.thruster
        if th is None:
            a.rec.event(t1, "fire_start", eps)
        else:
            # the check used the nominal axis T (above); the force acts along the actual one
            nominal = _dv(accel, t_t)          # the ideal thruster's ΔV (what today's code fires)
            if not fires(n1, t_t, a.sc.spacecraft.mass_kg, th.min_impulse_bit):
                a.rec.event(t1, "min_impulse_skip", eps, thrust=(_dv(u1, t_t), ZERO3, nominal))
                return self._hold(system, t1, t_t, u1)
            accel = thrust_accel(att.sigma, a.T_actual, n1, th.scale_error)
            a.rec.event(t1, "fire_start", eps, thrust=(_dv(u1, t_t), _dv(accel, t_t), nominal))
        a.record_sync(system, t1, accel=accel, u=u1)
        self.orbits.step(t1, t_t, accel)
        a.attitude_segment(system, t1, t1 + t_t)
        a.fire(accel, t_t, eps)
        t = t1 + t_t
        a.rec.event(t, "fire_end", pointing_error(att.sigma, a.T, u1))   # u1 is a.u_dir here
        return t

    def _hold(self, system: System, t1: float, t_t: float, u1: Vec3) -> float:
        """A firing below the minimum impulse bit is not fired: the chaser coasts for its t_t
        while the attitude loop holds the reference (orbatt_core.thruster, TE3)."""
        a = self.algo
        a.record_sync(system, t1, u=u1)
        self.orbits.step(t1, t_t, ZERO3)
        a.attitude_segment(system, t1, t1 + t_t)
        return t1 + t_t

    def fixed_thrust(self, system: System, t: float, u: Vec3, sample: bool) -> tuple[Vec3, Optional[float], bool]:
        """The gate's (accel, pointing error, firing) at t; its σ_ref goes to the attitude loop."""
        a, att = self.algo, self.att
        gate = self.gate
        assert gate is not None          # FixedStepAlgorithm.start checked it once (need)
        if sample:
            gate.command(u)
        out = gate.evaluate(t, att.sigma)
        att.set_reference(out.sigma_ref)
        if sample and norm(u) > a.sc.guidance.deadband_m_s2:
            a.u_dir = u
            a.rec.event(t, "slew_start", out.pointing_error, att.slew_time())
        return out.accel, out.pointing_error, out.firing

    def advance(self, system: System, t: float, h: float) -> None:
        self.att.step(t, h)
        gate = self.gate
        assert gate is not None          # FixedStepAlgorithm.start checked it once (need)
        gate.step(t, h)


def pointing_for(algo: _Base, system: System) -> Union[IdealPointing, AttitudePointing]:
    """The pointing strategy a system supports, bound to the algorithm that runs it."""
    return IdealPointing(algo, system) if system.attitude is None else AttitudePointing(algo, system)


# ---------------------------------------------------------------- algorithms
class PaperAlgorithm(_Base):
    """The event-driven algorithm of SPEC §3 / the paper's Figure 1."""
    name = "paper"

    def run(self, system: System) -> Outcome:
        for t in self.cycles(system):
            self.progress(t)
        return self.out

    def cycles(self, system: System) -> Iterator[float]:
        """Run the loop one cycle (slew → check → fire, or coast) at a time, yielding the time reached.

        :meth:`run` drains it; :func:`master.engine.timeline.interleave` drains the
        generators of N spacecraft on one timeline.
        """
        pointing = pointing_for(self, system)
        t_t = self.sc.guidance.t_thrust_s
        deadband = self.sc.guidance.deadband_m_s2
        orbits = need(system.orbits, "orbits", self.name)
        t = 0.0
        first = orbits.guidance()      # the t = 0 row carries the first command
        if norm(first) > deadband:
            self.u_dir = first
        self.record_sync(system, t, u=first)
        u0: Optional[Vec3] = first
        while t < self.t_end - 1e-9:
            if u0 is None:
                u0 = orbits.guidance()
            if norm(u0) <= deadband:
                # below the deadband the chaser coasts for one firing period (or to the end)
                dt = min(t_t, self.t_end - t)
                self.rec.event(t, "coast")
                pointing.coast(system, t, dt)
                t += dt
                self.record_sync(system, t, u=u0)
            else:
                t = pointing.paper_cycle(system, t, u0)
            u0 = None
            self.out.t = t
            yield t


class FixedStepAlgorithm(_Base):
    """Gauss–Seidel, one communication step; thrust gated at every step by ε ≤ limit.

    In the coupled mode the attitude check → thrust logic is the ``ThrustGate``
    FMU (the same FMU other masters run from the SSP export): at each
    communication point t = k·h the master passes the guidance command to the
    gate at the sample instants (every ``guidance_period_s``; the gate holds it
    in between), the current attitude, and connects the gate's σ_ref to the
    controller and its gated acceleration to the chaser; then it steps the
    orbits, the attitude loop and the gate from t to t + h.
    """
    name = "fixed-step"

    def _steps(self, system: System) -> tuple[float, int]:
        """(communication step h [s], steps per guidance sample); the scenario's checks
        (master.config.checks.check_fixed_step) made the period a whole multiple of h."""
        h = self.sc.run.orbit_step_s if system.attitude is None else self.h
        return h, max(1, round(self.sc.run.guidance_period_s / h))

    def run(self, system: System) -> Outcome:
        n = self.start(system)
        every_rec = self._every_rec
        for k in range(n):
            self.step(k)
            if k % every_rec == 0:
                self.progress(k * self._h + self._h)
        return self.finish()

    def start(self, system: System) -> int:
        """Bind the algorithm to ``system`` before step 0; returns the number of steps n.

        :meth:`run` calls :meth:`step` for k = 0 … n-1 and then :meth:`finish`;
        :func:`master.engine.timeline.lockstep` does the same for N spacecraft on one
        timeline t = k·h.
        """
        self._system = system
        self._pointing = pointing_for(self, system)
        self._h, self._every_g = self._steps(system)
        self._every_rec = max(1, round(self.sc.run.record_interval_s / self._h))
        self._orbits = need(system.orbits, "orbits", self.name)
        if system.attitude is not None:   # the attitude-gated thrust needs the gate, once here
            need(system.gate, "gate", self.name)
        self._u = ZERO3
        self._firing = False
        self.n_steps = math.ceil(self.t_end / self._h - 1e-9)
        return self.n_steps

    def step(self, k: int) -> None:
        """Communication step k: from t = k·h to t + h (guidance sample, gate, record, step)."""
        system, pointing, h = self._system, self._pointing, self._h
        t = k * h
        sample = k % self._every_g == 0
        if sample:
            self._u = self._orbits.guidance()
        u = self._u
        accel, eps, fire_now = pointing.fixed_thrust(system, t, u, sample)
        if fire_now and not self._firing:
            self.rec.event(t, "fire_start", eps)
        elif self._firing and not fire_now:
            self.rec.event(t, "fire_end", eps)
        self._firing = fire_now
        if k % self._every_rec == 0:
            self.record_sync(system, t, accel=accel, u=u)
        self._orbits.step(t, h, accel)
        pointing.advance(system, t, h)
        if fire_now:
            self.fire(accel, h, eps)

    def finish(self) -> Outcome:
        """The end of the run after the last step: the closing events and row."""
        t = self.n_steps * self._h
        if self._firing:
            self.rec.event(t, "fire_end")
        self.record_sync(self._system, t, u=self._u)
        self.out.t = t
        return self.out


class AttitudeOnlyAlgorithm(_Base):
    """Attitude-only run (SPEC §4, Figs. 6–8): regulate to the scenario's σ_ref with one step h."""
    name = "attitude-only"

    def run(self, system: System) -> Outcome:
        for t in self.cycles(system):
            self.progress(t)
        return self.out

    def cycles(self, system: System) -> Iterator[float]:
        """Step the attitude loop, yielding the time [s] reached at each recorded row
        (:meth:`run` drains it; :func:`master.engine.timeline.interleave` too)."""
        att = need(system.attitude, "attitude", self.name)
        att.set_reference(self.sc.controller.sigma_ref)
        h = self.h
        n = max(1, math.ceil(self.t_end / h - 1e-9))
        every = max(1, round(self.sc.run.record_interval_s / h))
        self.record_sync(system, 0.0)
        k = 0
        while k < n:
            # the steps up to the next recorded one (k + 1 a multiple of `every`, or the last): one call
            j = min(k + every - 1 - k % every, n - 1)
            att.steps(0.0, h, k, j + 1, n, self.t_end)
            tj, hj = segment_step(0.0, h, j, n, self.t_end)
            t_after = tj + hj
            self.record_sync(system, t_after)
            yield t_after
            k = j + 1
        self.out.t = self.t_end


#: The class of each algorithm a scenario (``run.algorithm``) or ``--algorithm`` can name.
ALGORITHMS: dict[str, type[_Base]] = {"paper": PaperAlgorithm, "fixed-step": FixedStepAlgorithm}
if tuple(ALGORITHMS) != ALGORITHM_NAMES:      # the names are config's (master.config.sections.ALGORITHMS)
    raise ImportError(f"master.engine.algorithms: classes for {tuple(ALGORITHMS)}, but the scenario "
                      f"schema names the algorithms {ALGORITHM_NAMES}")


def algorithm_for(sc: Scenario) -> type[_Base]:
    """The algorithm class that runs a scenario: its mode's, else the one it names."""
    if sc.run.mode == "attitude_only":
        return AttitudeOnlyAlgorithm
    return ALGORITHMS[sc.run.algorithm]
