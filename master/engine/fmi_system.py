"""The FMI back end: the scenario's FMUs, loaded with fmpy and connected by the topology table.

Every FMU is resolved and checked against its role contract before anything
is instantiated; then all are instantiated, given their parameters and
initialised; then the exchange buffers are built from
:func:`master.engine.topology.coupled_connections`. The three subsystems
implement :mod:`master.engine.protocol`.
"""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Optional, Sequence

from orbatt_core.vec import Vec3, VecLike

from ..config.parameters import FMUParameters, fmu_parameters, mapped_note, unused_defaults_note
from ..config.scenario import INSTANCE_ROLES
from ..errors import FMUError
from ..fmi.contracts import check_role
from ..fmi.exchange import Exchange
from ..fmi.fmu import FMUInstance, read_description
from ..fmi.resolve import resolve_instance_fmus, sha256
from .protocol import RV, AttitudeLoop, Gate, GateOutput, Orbits
from .topology import Connection, coupled_connections, inputs_from

if TYPE_CHECKING:
    from fmpy.model_description import ModelDescription

    from ..config.scenario import Scenario

ZERO3: Vec3 = (0.0, 0.0, 0.0)


def _v3(name: str) -> list[str]:
    return [f"{name}[1]", f"{name}[2]", f"{name}[3]"]


def _rv(x: Sequence[float]) -> RV:
    """(r, v) from the six values r[1..3], v[1..3]."""
    return (x[0], x[1], x[2]), (x[3], x[4], x[5])


class FMIOrbits:
    """Target and chaser orbit FMUs and the guidance FMU (implements ``Orbits``), and the orbit
    navigation FMU between them when the scenario names one (``nav``)."""

    def __init__(self, target: FMUInstance, chaser: FMUInstance, guidance: FMUInstance,
                 connections: tuple[Connection, ...], mu: float, native: Optional[bool] = None,
                 nav: Optional[FMUInstance] = None) -> None:
        self.target, self.chaser, self.guid, self.nav = target, chaser, guidance, nav
        self.mu = mu
        self._target_accel = target.setter(_v3("accel"))
        self._chaser_get = chaser.getter(_v3("r") + _v3("v"))
        self._target_get = target.getter(_v3("r") + _v3("v"))
        # per step: accel → chaser, fmi2DoStep(chaser), chaser r, v; fmi2DoStep(target), target r, v;
        # fmi2DoStep(guidance) (and of the navigation): one call into C where the library is (Exchange)
        ex = Exchange(native)
        self._accel = ex.put(chaser, _v3("accel"))
        ex.step(chaser)
        self._chaser_rv = ex.take(chaser, _v3("r") + _v3("v"))
        ex.step(target)
        self._target_rv = ex.take(target, _v3("r") + _v3("v"))
        ex.step(guidance)
        if nav is not None:
            ex.step(nav)
        self._ex = ex.build()
        self._exchange = ex.run
        self.exchange: str = ex.note
        first = nav if nav is not None else guidance    # what the truth goes into
        links = (inputs_from(connections, chaser.name, first.name)
                 + inputs_from(connections, target.name, first.name))
        self._truth_set = first.setter([dst for _, dst in links])
        self._nav_get: Optional[Callable[[], Sequence[float]]] = None
        if nav is not None:
            to_guidance = inputs_from(connections, nav.name, guidance.name)
            self._nav_get = nav.getter([src for src, _ in to_guidance])
            self._g_set = guidance.setter([dst for _, dst in to_guidance])
        self._g_get = guidance.getter(_v3("accel_cmd"))
        self._target_accel(ZERO3)
        chaser.setter(_v3("accel"))(ZERO3)
        self.chaser_rv: RV = _rv(self._chaser_get())
        self.target_rv: RV = _rv(self._target_get())

    def step(self, t: float, h: float, accel: VecLike) -> None:
        self._accel[:] = (accel[0], accel[1], accel[2])
        self._exchange(t, h)
        self.chaser_rv = _rv(self._chaser_rv[:])
        self.target_rv = _rv(self._target_rv[:])

    def _navigate(self) -> Sequence[float]:
        """The navigation FMU's outputs for the current orbits (chaser r, v, target r, v)."""
        (rc, vc), (rt, vt) = self.chaser_rv, self.target_rv
        self._truth_set(rc + vc + rt + vt)
        assert self._nav_get is not None
        return self._nav_get()

    def guidance(self) -> Vec3:
        if self._nav_get is None:
            (rc, vc), (rt, vt) = self.chaser_rv, self.target_rv
            self._truth_set(rc + vc + rt + vt)
        else:
            self._g_set(self._navigate())
        a = self._g_get()
        return (a[0], a[1], a[2])

    def estimate(self) -> Optional[tuple[RV, RV]]:
        if self._nav_get is None:
            return None
        y = self._navigate()
        return _rv(y[:6]), _rv(y[6:])


class FMIAttitudeLoop:
    """Attitude dynamics FMU and controller FMU, Gauss–Seidel per step (implements ``AttitudeLoop``),
    and the attitude navigation FMU between them when the scenario names one (``nav``)."""

    def __init__(self, attitude: FMUInstance, controller: FMUInstance,
                 connections: tuple[Connection, ...], native: Optional[bool] = None,
                 nav: Optional[FMUInstance] = None) -> None:
        self.att, self.ctrl, self.nav = attitude, controller, nav
        links = inputs_from(connections, attitude.name, controller.name)
        outs = [src for src, _ in links]
        for name in _v3("sigma") + _v3("omega") + _v3("h_wheel"):
            if name not in outs:
                outs.append(name)
        self._i_sigma, self._i_omega, self._i_hw = (outs.index(f"{n}[1]") for n in ("sigma", "omega", "h_wheel"))
        to_att = inputs_from(connections, controller.name, attitude.name)
        # per step: controller torque → attitude inputs, fmi2DoStep(attitude), attitude state →
        # controller inputs, fmi2DoStep(controller), each transfer one fmi2GetReal + fmi2SetReal on a
        # preallocated array; all six calls in one call into C where the library is (Exchange).
        # With navigation: fmi2DoStep(navigation) (its clock to t + h) after the attitude's, σ, ω →
        # navigation, its estimates → controller.
        ex = Exchange(native)
        torque = ex.link(controller, [src for src, _ in to_att], attitude, [dst for _, dst in to_att])
        ex.step(attitude)
        transfers = []
        if nav is not None:
            ex.step(nav)
            to_nav = inputs_from(connections, attitude.name, nav.name)
            transfers.append(ex.link(attitude, [src for src, _ in to_nav], nav, [dst for _, dst in to_nav]))
        state = ex.link(attitude, outs, controller, [dst for _, dst in links])
        if nav is not None:
            from_nav = inputs_from(connections, nav.name, controller.name)
            transfers.append(ex.link(nav, [src for src, _ in from_nav], controller, [dst for _, dst in from_nav]))
        ex.step(controller)
        # after the steps between two rows: the controller's status, which the row reads
        self._status = ex.after(controller, ["attitude_error", "slew_time"])
        self._status_fresh = False
        self._ex = ex.build()
        self._exchange = ex.run
        self._run_steps = ex.run_steps
        self.exchange: str = ex.note
        self._torque, self._state = torque.buffer, state.buffer
        self._estimate = transfers[-1].buffer if transfers else None
        self._ctrl_ref = controller.setter(_v3("sigma_ref"))
        self._ctrl_status = controller.getter(["attitude_error", "slew_time"])
        self._wheels: Optional[Callable[[], Sequence[float]]] = None
        for transfer in transfers[:1]:
            transfer()
        self._unpack(state())
        for transfer in transfers[1:]:
            transfer()
        self.wheel_torque = ZERO3

    def estimate(self) -> Optional[tuple[Vec3, Vec3]]:
        """(σ, ω) as the controller sees them (None: no navigation)."""
        y = self._estimate
        if y is None:
            return None
        return (y[0], y[1], y[2]), (y[3], y[4], y[5])

    def _unpack(self, y: Sequence[float]) -> None:
        i, j, k = self._i_sigma, self._i_omega, self._i_hw
        self.sigma = (y[i], y[i + 1], y[i + 2])
        self.omega = (y[j], y[j + 1], y[j + 2])
        self.h_wheel = (y[k], y[k + 1], y[k + 2])

    def wheels(self) -> tuple[Vec3, Vec3]:
        if self._wheels is None:          # made on first use: only runs that record them ask
            self._wheels = self.att.getter(_v3("wheel_speed") + _v3("wheel_torque_applied"))
        y = self._wheels()
        return (y[0], y[1], y[2]), (y[3], y[4], y[5])

    def set_reference(self, sigma_ref: VecLike) -> None:
        self._ctrl_ref(sigma_ref)
        self._status_fresh = False         # the controller's inputs changed since the steps

    def slew_time(self) -> float:
        return self._status[1] if self._status_fresh else self._ctrl_status()[1]

    def attitude_error(self) -> float:
        return self._status[0] if self._status_fresh else self._ctrl_status()[0]

    def step(self, t: float, h: float) -> None:
        self._status_fresh = False
        self._exchange(t, h)
        g = self._torque
        self.wheel_torque = (g[0], g[1], g[2])
        self._unpack(self._state[:])

    def steps(self, t0: float, h: float, k: int, k_end: int, n: int, t1: float) -> None:
        if k >= k_end:
            return
        self._status_fresh = False
        self._run_steps(t0, h, k, k_end, n, t1)
        self._status_fresh = True
        g = self._torque
        self.wheel_torque = (g[0], g[1], g[2])
        self._unpack(self._state[:])


class FMIGate:
    """The ThrustGate FMU (implements ``Gate``)."""

    def __init__(self, gate: FMUInstance) -> None:
        self.fmu = gate
        self._cmd = gate.setter(_v3("accel_cmd"))
        self._sigma = gate.setter(_v3("sigma"))
        self._get = gate.getter(_v3("sigma_ref") + _v3("accel") + ["pointing_error", "firing"])

    def command(self, accel_cmd: VecLike) -> None:
        self._cmd(accel_cmd)

    def evaluate(self, t: float, sigma: VecLike) -> GateOutput:
        self._sigma(sigma)
        y = self._get()
        return GateOutput((y[0], y[1], y[2]), (y[3], y[4], y[5]), y[6], y[7] > 0.5)

    def step(self, t: float, h: float) -> None:
        self.fmu.do_step(t, h)


def _unit(v: Any) -> str:
    """A model variable's unit, its own or its declared type's ("" for none)."""
    unit = v.declaredType.unit if (not v.unit and v.declaredType is not None) else v.unit
    return unit or ""


class FMISystem:
    """The scenario's FMUs, instantiated with fmpy and connected by role (implements ``System``).

    Parameters
    ----------
    sc : Scenario
    fmu_overrides : dict, optional
        ``{instance: path}`` from ``--fmu``.
    report : callable, optional
        Receives one-line notes (an FMU built on first use).
    """
    backend: str = "fmi"

    def __init__(self, sc: Scenario, fmu_overrides: Optional[dict[str, str]] = None,
                 report: Optional[Callable[[str], None]] = None) -> None:
        self.sc = sc
        self.instances: dict[str, FMUInstance] = {}
        self.fmu_info: dict[str, dict[str, Any]] = {}
        self.skipped_parameters: dict[str, list[str]] = {}
        self.parameters: dict[str, FMUParameters] = {}
        #: warnings (a default no FMU takes) and notes (a value set on an equivalent parameter)
        self.warnings: list[str] = []
        self.notes: list[str] = []
        self.orbits: Optional[Orbits] = None
        self.attitude: Optional[AttitudeLoop] = None
        self.gate: Optional[Gate] = None
        #: how the attitude loop's FMI calls are made (master.fmi.exchange), None without one
        self.exchange: Optional[str] = None
        mds = self._check(sc, fmu_overrides, report)
        try:
            self._instantiate(sc, mds)
            self._connect(sc)
        except BaseException:
            self.close()
            raise

    def _check(self, sc: Scenario, fmu_overrides: Optional[dict[str, str]],
               report: Optional[Callable[[str], None]]) -> dict[str, tuple[Path, ModelDescription]]:
        """Resolve every instance's FMU and check its role contract and parameters; nothing is instantiated."""
        problems: list[str] = []
        mds: dict[str, tuple[Path, ModelDescription]] = {}
        resolved = resolve_instance_fmus(sc, sc.instances, fmu_overrides,
                                         f"the scenario's mode '{sc.run.mode}'", report=report)
        for inst in sc.instances:
            path = resolved[inst]
            md = read_description(path)
            errs = check_role(md, INSTANCE_ROLES[inst], need_variable_step=(sc.run.algorithm == "paper"))
            if errs:
                problems.append(f"FMU '{inst}' ({path}) does not fill role "
                                f"'{INSTANCE_ROLES[inst]}': " + "; ".join(errs))
            units = {v.name: _unit(v) for v in md.modelVariables}
            missing = [f"parameters.{inst}.{var}: FMU '{inst}' ({path.name}) has no variable {var}"
                       for var in sc.parameters.get(inst, {}) if var not in units]
            problems += missing
            if not missing:
                try:
                    self.parameters[inst] = fmu_parameters(sc, inst, units, path.name)
                except FMUError as exc:
                    problems.append(str(exc))
            mds[inst] = (path, md)
        if problems:
            raise FMUError(" | ".join(problems))
        for inst, p in self.parameters.items():
            self.skipped_parameters.update({inst: list(p.unused_defaults)} if p.unused_defaults else {})
            notes = (unused_defaults_note(inst, mds[inst][0].name, p), mapped_note(sc, inst, mds[inst][0].name, p))
            self.warnings += [n for n in notes[:1] if n]
            self.notes += [n for n in notes[1:] if n]
        return mds

    def _instantiate(self, sc: Scenario, mds: dict[str, tuple[Path, ModelDescription]]) -> None:
        """Instantiate every FMU (instances of one file share its extraction), set parameters, initialise."""
        extracted: dict[Path, Path] = {}
        for inst in sc.instances:
            path, md = mds[inst]
            fmu = FMUInstance(path, inst, unzip_dir=extracted.get(path), model_description=md)
            extracted.setdefault(path, fmu.unzip_dir)
            self.instances[inst] = fmu
            self.fmu_info[inst] = {"path": str(path), "sha256": sha256(path), "guid": md.guid,
                                   "model": md.modelName, "generation_tool": md.generationTool}
            fmu.instantiate(0.0)
            for name, value in self.parameters[inst].values.items():
                fmu.set(name, value)
        for fmu in self.instances.values():
            fmu.exit_initialization()

    def _connect(self, sc: Scenario) -> None:
        I = self.instances
        nav_orbit, nav_attitude = I.get("nav_orbit"), I.get("nav_attitude")
        connections = coupled_connections(nav_orbit=nav_orbit.name if nav_orbit else None,
                                          nav_attitude=nav_attitude.name if nav_attitude else None)
        if "chaser" in I:
            self.orbits = FMIOrbits(I["target"], I["chaser"], I["guidance"], connections, sc.target.mu_m3_s2,
                                    nav=nav_orbit)
        if "attitude" in I:
            self.attitude = FMIAttitudeLoop(I["attitude"], I["controller"], connections, nav=nav_attitude)
        if "gate" in I:
            self.gate = FMIGate(I["gate"])
        loop = self.attitude or self.orbits
        if isinstance(loop, (FMIAttitudeLoop, FMIOrbits)):
            self.exchange = loop.exchange

    def close(self) -> None:
        errors = []
        for inst in reversed(list(self.instances)):
            try:
                self.instances[inst].close()
            except Exception as exc:   # keep freeing the others
                errors.append(f"{inst}: {exc}")
        self.instances.clear()
        if errors:
            raise FMUError("while freeing FMU instances: " + "; ".join(errors))
