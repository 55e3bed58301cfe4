"""The direct-core back end: the scenario's models called from orbatt_core (no FMI).

The speed and correctness reference of the FMI back end: for every instance it
runs the core model of the project model the scenario names (``[fmus]``, or
``--fmu INSTANCE=Model``; the paper's model by default), with exactly the
parameter values that FMU would get: the start values of the model's port
table (:data:`orbatt_core.interfaces.PORTS`), then the scenario's values
(:func:`master.config.parameters.role_parameters`), then
``[parameters.<instance>]``, each converted as ``fmi2SetReal`` /
``fmi2SetBoolean`` would (a float, a bool). Each core model below reads them
as that model's slave in ``fmu_sources/<Model>.py`` does and makes the same
core calls in the same order, so with the same algorithm a run gives the same
numbers, byte for byte, as through the FMUs (tests/system checks every shipped
scenario). The inputs the master never connects (the attitude's and the
controllers' ``ext_torque``, the controllers' ``omega_ref``) keep their start
values, or the value ``[parameters.<instance>]`` gives them, as in the FMU.

An instance whose FMU is a file (``path.fmu``, a user's FMU) has no core model:
opening the system refuses it in one line naming the instance and the file.
Each subsystem implements :mod:`master.engine.protocol`.
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Any, Callable, Mapping, Optional, Union

from orbatt_core import attitude as att_core
from orbatt_core import navigation, perturbed
from orbatt_core.lyapunov_mrp import ControlOutput, lyapunov_control
from orbatt_core.cowell import check_settings, propagate
from orbatt_core.errors import CoreError
from orbatt_core.formation import OFFSET_NAMES
from orbatt_core.gate import ThrustGateLogic
from orbatt_core.guidance import Gains, naasz_hall
from orbatt_core.interfaces import MODELS, PORTS
from orbatt_core.kepler import propagate_with_accel, semi_major_axis
from orbatt_core.mrp import to_short
from orbatt_core.mrp_feedback import mrp_feedback_control
from orbatt_core.ranges import check_parameters
from orbatt_core.vec import Mat3, Vec3, VecLike

from ..config.parameters import FMUParameters, fmu_parameters, mapped_note, unused_defaults_note
from ..config.pinning import split_pin
from ..config.scenario import DEFAULT_FMUS, INSTANCE_ROLES
from ..errors import FMUError
from ..fmi.exchange import segment_step
from ..fmi.resolve import check_override_instances
from .protocol import RV, GateOutput

if TYPE_CHECKING:
    from ..config.scenario import Scenario

ZERO3: Vec3 = (0.0, 0.0, 0.0)
#: Parameter and input values of one instance by FMU variable name (float, or bool for Booleans).
Values = Mapping[str, Union[float, bool]]


def _vec(v: Values, name: str) -> Vec3:
    """``name[1..3]`` of ``v`` as a tuple (the slaves' ``vec``)."""
    return (float(v[f"{name}[1]"]), float(v[f"{name}[2]"]), float(v[f"{name}[3]"]))


def _mat(v: Values, name: str) -> Mat3:
    """``name[i,j]`` of ``v`` as a 3×3 tuple of rows (the slaves' ``mat``)."""
    def row(i: int) -> Vec3:
        return (float(v[f"{name}[{i},1]"]), float(v[f"{name}[{i},2]"]), float(v[f"{name}[{i},3]"]))
    return (row(1), row(2), row(3))


def model_values(model: str, given: Mapping[str, Any]) -> tuple[dict[str, Union[float, bool]], list[str]]:
    """The values an FMU of ``model`` holds after the master set ``given`` on it, and the names it skipped.

    Parameters
    ----------
    model : str
        A project model (a key of :data:`orbatt_core.interfaces.MODELS`).
    given : mapping
        FMU variable name → value (the scenario's values, then ``[parameters.<instance>]``).

    Returns
    -------
    values : dict
        Every variable of the model's port table: its start value, or the given one
        converted as ``fmi2SetReal`` (float) or ``fmi2SetBoolean`` (bool) converts it.
    skipped : list of str
        Given names the model does not have (the FMI back end skips them too and the
        manifest lists them in ``parameters_not_in_fmu``).
    """
    ports = {p.name: p for p in PORTS[model]}
    values: dict[str, Union[float, bool]] = {n: p.start for n, p in ports.items()}
    skipped = []
    for name, value in given.items():
        port = ports.get(name)
        if port is None:
            skipped.append(name)
        else:
            values[name] = bool(value) if port.type == "Boolean" else float(value)
    return values, skipped


def _checked(model: str, v: Values) -> None:
    """The slave's own parameter check (``check_parameters`` in its ``setup``)."""
    check_parameters(model, PORTS[model], [v[p.name] for p in PORTS[model]])


# ------------------------------------------------------------------ the core models, one per FMU
class KeplerCore:
    """The core of ``KeplerOrbit`` (fmu_sources/KeplerOrbit.py): exact Kepler arcs, thrust as two half impulses.

    Every orbit core model steps as its slave's ``advance(t, h)``: from the communication
    point t [s] over h [s] (only PerturbedOrbit's Sun direction depends on t)."""

    def __init__(self, v: Values) -> None:
        _checked("KeplerOrbit", v)
        self.mu = float(v["mu"])
        self.r, self.v = _vec(v, "r0"), _vec(v, "v0")
        semi_major_axis(self.r, self.v, self.mu)   # refuses a non-elliptic start

    def step(self, t: float, h: float, accel: VecLike) -> None:
        """Advance from t by h [s] with the held thrust acceleration ``accel`` [m/s², N]."""
        self.r, self.v = propagate_with_accel(self.r, self.v, accel, h, self.mu)


class CowellJ2Core:
    """The core of ``CowellJ2Orbit`` (fmu_sources/CowellJ2Orbit.py): two-body + J2, RKF7(8)."""

    def __init__(self, v: Values) -> None:
        _checked("CowellJ2Orbit", v)
        self.mu, self.j2, self.r_eq = float(v["mu"]), float(v["j2"]), float(v["r_eq"])
        self.rtol, self.atol = float(v["rtol"]), float(v["atol_m"])
        check_settings(self.mu, self.j2, self.r_eq, self.rtol, self.atol)
        self.r, self.v = _vec(v, "r0"), _vec(v, "v0")
        semi_major_axis(self.r, self.v, self.mu)   # refuses a non-elliptic start

    def step(self, t: float, h: float, accel: VecLike) -> None:
        """Advance from t by h [s] with the held thrust acceleration ``accel`` [m/s², N]."""
        self.r, self.v = propagate(self.r, self.v, accel, h, self.mu, self.j2, self.r_eq, self.rtol, self.atol)


class PerturbedCore:
    """The core of ``PerturbedOrbit`` (fmu_sources/PerturbedOrbit.py): two-body + J2 + drag + SRP, RKF7(8)."""

    def __init__(self, v: Values) -> None:
        _checked("PerturbedOrbit", v)
        f = {n: float(v[n]) for n in ("mu", "j2", "r_eq", "rho_ref", "h_ref", "scale_height", "omega_atm", "mass",
                                      "cd", "drag_area", "p_srp", "cr", "srp_area", "sun_rate")}
        self.forces = perturbed.make_perturbations(
            f["mu"], f["j2"], f["r_eq"], f["rho_ref"], f["h_ref"], f["scale_height"], f["omega_atm"], f["mass"],
            f["cd"], f["drag_area"], f["p_srp"], f["cr"], f["srp_area"], _vec(v, "sun_dir"), _vec(v, "sun_pole"),
            f["sun_rate"])
        self.rtol, self.atol = float(v["rtol"]), float(v["atol_m"])
        perturbed.check_settings(self.forces, self.rtol, self.atol)
        self.r, self.v = _vec(v, "r0"), _vec(v, "v0")
        semi_major_axis(self.r, self.v, self.forces.mu)   # refuses a non-elliptic start

    def step(self, t: float, h: float, accel: VecLike) -> None:
        """Advance from t by h [s] with the held thrust acceleration ``accel`` [m/s², N]."""
        self.r, self.v = perturbed.propagate(self.r, self.v, accel, t, h, self.forces, self.rtol, self.atol)


class NaaszHallCore:
    """The core of ``NaaszHallGuidance`` (fmu_sources/NaaszHallGuidance.py)."""

    def __init__(self, v: Values) -> None:
        _checked("NaaszHallGuidance", v)
        self.mu, self.t_thrust = float(v["mu"]), float(v["t_thrust"])
        self.k_n, self.accel_max = float(v["k_n"]), float(v["accel_max"])
        self.offsets = tuple(float(v[n]) for n in OFFSET_NAMES)
        self.mean_phase = bool(v["offset_mean_phase"])
        self.gains = None if v["auto_gains"] else Gains(
            float(v["k_a"]), float(v["k_e"]), float(v["k_i"]), float(v["k_raan"]), float(v["k_argp"]), self.k_n)

    def command(self, chaser: RV, target: RV) -> Vec3:
        """[m/s², N] the commanded thrust acceleration for the chaser and target (r [m], v [m/s])."""
        out = naasz_hall(chaser[0], chaser[1], target[0], target[1], self.mu, self.gains, t_thrust=self.t_thrust,
                         k_n=self.k_n, offsets=self.offsets, accel_max=self.accel_max,
                         mean_phase=self.mean_phase)
        return out.accel_n


class WheelRigidBodyCore:
    """The core of ``WheelRigidBody`` (fmu_sources/WheelRigidBody.py): rigid body with three wheels, RK4,
    and the wheel speed limit (``wheel_speed_max`` > 0: each motor torque cut so its wheel does not pass it)."""

    def __init__(self, v: Values) -> None:
        _checked("WheelRigidBody", v)
        self.body = att_core.make_wheel_body(_mat(v, "inertia"), _vec(v, "wheel_inertia"), _mat(v, "wheel_axis"))
        self.max_substep = float(v["max_substep"])
        self.speed_max = float(v["wheel_speed_max"])
        self.applied = ZERO3                           # [N·m] wheel_torque_applied over the last step
        self.ext_torque = _vec(v, "ext_torque")        # an input the master never sets
        self.sigma = to_short(_vec(v, "sigma0"))
        self.h_b, self.h_a = att_core.initial_momenta(self.body, _vec(v, "omega0"), _vec(v, "wheel_speed0"))
        self.omega = att_core.body_rate(self.body, self.h_b, self.h_a)

    def step(self, h: float, wheel_torque: VecLike) -> None:
        """Advance by h [s] with the motor torques ``wheel_torque`` [N·m] held (cut at the wheel speed limit)."""
        h_a0 = self.h_a
        self.sigma, self.h_b, self.h_a = att_core.integrate(self.body, self.sigma, self.h_b, self.h_a, wheel_torque,
                                                            self.ext_torque, h, self.max_substep, self.speed_max)
        self.omega = att_core.body_rate(self.body, self.h_b, self.h_a)
        self.applied = att_core.applied_wheel_torque(h_a0, self.h_a, wheel_torque, h, self.speed_max)

    def wheel_speeds(self) -> Vec3:
        """[rad/s] the wheel speeds relative to the body (the slave's ``wheel_speed`` output)."""
        return att_core.wheel_speeds(self.body, self.h_a, self.omega)


class _ControllerCore:
    """What both controllers read alike: their model of the body, torque limit, slew margin, unconnected inputs."""
    model = ""

    def __init__(self, v: Values) -> None:
        _checked(self.model, v)
        self.body = att_core.make_wheel_body(_mat(v, "inertia"), _vec(v, "wheel_inertia"), _mat(v, "wheel_axis"),
                                             need_axis_inverse=True)
        self.torque_max, self.saturate = float(v["torque_max"]), bool(v["saturate"])
        self.slew_margin, self.slew_factor = float(v["slew_margin"]), float(v["slew_margin_factor"])
        self.sigma_ref = _vec(v, "sigma_ref")          # until the master sets it
        self.omega_ref, self.ext_torque = _vec(v, "omega_ref"), _vec(v, "ext_torque")   # never set by the master

    def control(self, sigma: Vec3, omega: Vec3, h_body: Vec3, h_wheel: Vec3, sigma_ref: Vec3) -> ControlOutput:
        """The controller's outputs for the measured state (σ, ω [rad/s], h_B, h_a [N·m·s]) and σ_ref."""
        raise NotImplementedError


class LyapunovMRPCore(_ControllerCore):
    """The core of ``LyapunovMRPController`` (fmu_sources/LyapunovMRPController.py)."""
    model = "LyapunovMRPController"

    def __init__(self, v: Values) -> None:
        super().__init__(v)
        self.k1, self.k2 = float(v["k1"]), float(v["k2"])

    def control(self, sigma: Vec3, omega: Vec3, h_body: Vec3, h_wheel: Vec3, sigma_ref: Vec3) -> ControlOutput:
        return lyapunov_control(self.body, self.k1, self.k2, sigma, omega, h_body, sigma_ref, self.omega_ref,
                                self.ext_torque, self.torque_max, self.saturate,
                                self.slew_margin, self.slew_factor)


class MRPFeedbackCore(_ControllerCore):
    """The core of ``MRPFeedbackController`` (fmu_sources/MRPFeedbackController.py); uses h_a, not h_B."""
    model = "MRPFeedbackController"

    def __init__(self, v: Values) -> None:
        super().__init__(v)
        self.K, self.P = float(v["K"]), float(v["P"])

    def control(self, sigma: Vec3, omega: Vec3, h_body: Vec3, h_wheel: Vec3, sigma_ref: Vec3) -> ControlOutput:
        return mrp_feedback_control(self.body, self.K, self.P, sigma, omega, h_wheel, sigma_ref, self.omega_ref,
                                    self.ext_torque, self.torque_max, self.saturate,
                                    self.slew_margin, self.slew_factor)


class ThrustGateCore:
    """The core of ``ThrustGate`` (fmu_sources/ThrustGate.py), with the FMU's own clock.

    Like the FMU it knows its time: 0 from the start, then t + h after each step(t, h); and,
    like the FMU at the end of its initialisation, it evaluates its outputs once from its start
    inputs (a provisional sample at t = 0 that the first real evaluation replaces).
    """

    def __init__(self, v: Values) -> None:
        _checked("ThrustGate", v)
        self.logic = ThrustGateLogic(_vec(v, "thruster_axis"), float(v["pointing_limit"]),
                                     float(v["sample_period"]), float(v["deadband"]))
        self.t = 0.0
        self.accel_cmd, self.sigma = _vec(v, "accel_cmd"), _vec(v, "sigma")
        self.logic.outputs(self.t, self.accel_cmd, self.sigma)


class NavigationCore:
    """The core of ``OrbitNavigation`` / ``AttitudeNavigation`` (fmu_sources/OrbitNavigation.py,
    AttitudeNavigation.py), with the FMU's own clock: 0 from the start, t + h after each step."""
    model = ""

    def __init__(self, v: Values) -> None:
        _checked(self.model, v)
        self.logic: Any = (navigation.orbit_navigation(v) if self.model == "OrbitNavigation"
                           else navigation.attitude_navigation(v))
        self.t = 0.0


class OrbitNavigationCore(NavigationCore):
    model = "OrbitNavigation"


class AttitudeNavigationCore(NavigationCore):
    model = "AttitudeNavigation"


#: Project model → its core model class (every model of :data:`orbatt_core.interfaces.MODELS`).
CORE_MODELS: dict[str, type] = {
    "KeplerOrbit": KeplerCore, "CowellJ2Orbit": CowellJ2Core, "PerturbedOrbit": PerturbedCore,
    "NaaszHallGuidance": NaaszHallCore, "WheelRigidBody": WheelRigidBodyCore,
    "LyapunovMRPController": LyapunovMRPCore, "MRPFeedbackController": MRPFeedbackCore, "ThrustGate": ThrustGateCore,
    "OrbitNavigation": OrbitNavigationCore, "AttitudeNavigation": AttitudeNavigationCore,
}


def core_models(sc: Scenario, names: tuple[str, ...],
                fmu_overrides: Optional[Mapping[str, str]] = None) -> dict[str, tuple[str, Optional[str]]]:
    """{instance: (project model, pinned SHA-256 or None)} for the instances ``names``.

    The same choice as the FMI back end (:func:`master.fmi.resolve.resolve_instance_fmus`):
    ``--fmu`` wins over ``[fmus]``, which wins over the role's paper model. Raises
    :class:`FMUError` in one line naming the instance and the file when an instance's FMU is
    a file (it has no core model), and for a name that is no project model.
    """
    overrides = dict(fmu_overrides or {})
    check_override_instances(overrides, names, f"the scenario's mode '{sc.run.mode}'")
    out: dict[str, tuple[str, Optional[str]]] = {}
    for inst in names:
        if inst in overrides:
            spec, where = overrides[inst], f"--fmu {inst}"
        else:
            spec, where = sc.fmus.get(inst) or DEFAULT_FMUS[inst], f"{sc.source}: fmus.{inst}"
        model, pin = split_pin(spec, where)
        if model.endswith(".fmu"):
            raise FMUError(f"{where} = {spec!r}: instance '{inst}' would run the FMU file {model}, which has "
                           f"no core model (--backend core runs the project's models, by name); use --backend fmi")
        if model not in CORE_MODELS:
            raise FMUError(f"{where} = {spec!r}: instance '{inst}' names '{model}', not a project model "
                           f"({', '.join(CORE_MODELS)}); --backend core runs the project's models only")
        role = MODELS[model].role
        if role != INSTANCE_ROLES[inst]:
            raise FMUError(f"{where} = {spec!r}: {model} fills role '{role}', instance '{inst}' needs "
                           f"role '{INSTANCE_ROLES[inst]}'")
        out[inst] = (model, pin)
    return out


# ------------------------------------------------------------------ the subsystems (protocol.py)
class CoreOrbits:
    """Target and chaser orbit models and the guidance model (implements ``Orbits``), and the orbit
    navigation model between them when the scenario names one (``nav``)."""

    def __init__(self, target: Any, chaser: Any, guidance: NaaszHallCore, mu: float,
                 nav: Optional[NavigationCore] = None) -> None:
        self.target, self.chaser, self.guid, self.nav = target, chaser, guidance, nav
        self.mu = mu
        self.target_rv: RV = (target.r, target.v)
        self.chaser_rv: RV = (chaser.r, chaser.v)

    def step(self, t: float, h: float, accel: VecLike) -> None:
        self.chaser.step(t, h, accel)
        self.target.step(t, h, ZERO3)
        self.chaser_rv = (self.chaser.r, self.chaser.v)
        self.target_rv = (self.target.r, self.target.v)
        if self.nav is not None:
            self.nav.t = t + h

    def guidance(self) -> Vec3:
        est = self.estimate()
        if est is None:
            return self.guid.command(self.chaser_rv, self.target_rv)
        return self.guid.command(*est)

    def estimate(self) -> Optional[tuple[RV, RV]]:
        if self.nav is None:
            return None
        return self.nav.logic.estimate(self.nav.t, self.chaser_rv, self.target_rv)


class CoreAttitudeLoop:
    """Attitude model and controller model, Gauss–Seidel per step (implements ``AttitudeLoop``), and
    the attitude navigation model between them when the scenario names one (``nav``): the controller
    then sees its estimate of σ and ω, taken after each step at the step's end as the FMUs do."""

    def __init__(self, attitude: WheelRigidBodyCore, controller: _ControllerCore,
                 nav: Optional[NavigationCore] = None) -> None:
        self.att, self.ctrl, self.nav = attitude, controller, nav
        self._law = controller.control
        self.sigma_ref = controller.sigma_ref
        self.wheel_torque = ZERO3
        self._est: Optional[tuple[Vec3, Vec3]] = None
        self._navigate()

    def _navigate(self) -> None:
        if self.nav is not None:
            self._est = self.nav.logic.estimate(self.nav.t, self.att.sigma, self.att.omega)

    def estimate(self) -> Optional[tuple[Vec3, Vec3]]:
        return self._est

    @property
    def sigma(self) -> Vec3:
        return self.att.sigma

    @property
    def omega(self) -> Vec3:
        return self.att.omega

    @property
    def h_wheel(self) -> Vec3:
        return self.att.h_a

    def _control(self) -> ControlOutput:
        a = self.att
        if self._est is None:
            return self._law(a.sigma, a.omega, a.h_b, a.h_a, self.sigma_ref)
        sigma, omega = self._est
        return self._law(sigma, omega, a.h_b, a.h_a, self.sigma_ref)

    def wheels(self) -> tuple[Vec3, Vec3]:
        return self.att.wheel_speeds(), self.att.applied

    def set_reference(self, sigma_ref: VecLike) -> None:
        self.sigma_ref = (sigma_ref[0], sigma_ref[1], sigma_ref[2])

    def slew_time(self) -> float:
        return self._control().slew_time

    def attitude_error(self) -> float:
        return self._control().attitude_error

    def step(self, t: float, h: float) -> None:
        g = self._control().wheel_torque
        self.att.step(h, g)
        self.wheel_torque = g
        if self.nav is not None:
            self.nav.t = t + h
            self._navigate()

    def steps(self, t0: float, h: float, k: int, k_end: int, n: int, t1: float) -> None:
        step = self.step
        for j in range(k, k_end):
            step(*segment_step(t0, h, j, n, t1))


class CoreGate:
    """The thrust gate model (implements ``Gate``)."""

    def __init__(self, gate: ThrustGateCore) -> None:
        self.core = gate

    def command(self, accel_cmd: VecLike) -> None:
        self.core.accel_cmd = (accel_cmd[0], accel_cmd[1], accel_cmd[2])

    def evaluate(self, t: float, sigma: VecLike) -> GateOutput:
        g = self.core
        g.sigma = (sigma[0], sigma[1], sigma[2])
        return GateOutput(*g.logic.outputs(g.t, g.accel_cmd, g.sigma))   # at the gate's own time, as the FMU

    def step(self, t: float, h: float) -> None:
        self.core.t = t + h


class CoreSystem:
    """The scenario's models on the physics core (implements ``System``).

    Parameters
    ----------
    sc : Scenario
    fmu_overrides : dict, optional
        ``{instance: model}`` from ``--fmu`` (a model name; a file is refused).
    report : callable, optional
        Unused (nothing is built).
    """
    backend: str = "core"

    def __init__(self, sc: Scenario, fmu_overrides: Optional[dict[str, str]] = None,
                 report: Optional[Callable[[str], None]] = None) -> None:
        self.sc = sc
        names = sc.instances
        chosen = core_models(sc, names, fmu_overrides)
        problems = [f"parameters.{inst}.{var}: model {chosen[inst][0]} of instance '{inst}' has no variable {var}"
                    for inst in names for var in sc.parameters.get(inst, {})
                    if var not in {p.name for p in PORTS[chosen[inst][0]]}]
        if problems:
            raise FMUError(" | ".join(problems))
        #: instance → {backend, model} (and the pin a model name carried: no FMU file ran to check it)
        self.fmu_info: dict[str, dict[str, Any]] = {}
        self.skipped_parameters: dict[str, list[str]] = {}
        self.warnings: list[str] = []
        self.notes: list[str] = []
        self.models: dict[str, Any] = {}
        resolved: dict[str, FMUParameters] = {}
        for inst in names:
            model = chosen[inst][0]
            try:
                resolved[inst] = fmu_parameters(sc, inst, {p.name: p.unit for p in PORTS[model]}, model)
            except FMUError as exc:
                problems.append(str(exc))
        if problems:
            raise FMUError(" | ".join(problems))
        self.parameters = resolved
        for inst in names:
            model, pin = chosen[inst]
            p = resolved[inst]
            self.warnings += [n for n in (unused_defaults_note(inst, model, p),) if n]
            self.notes += [n for n in (mapped_note(sc, inst, model, p),) if n]
            values, skipped = model_values(model, p.values)
            skipped += [n for n in p.unused_defaults if n not in skipped]
            try:
                self.models[inst] = CORE_MODELS[model](values)
            except CoreError as exc:
                raise FMUError(f"instance '{inst}' ({model}, core back end): {exc}") from None
            self.fmu_info[inst] = {"backend": "core", "model": model}
            if pin is not None:
                self.fmu_info[inst]["pinned_sha256_not_checked"] = pin
            if skipped:
                self.skipped_parameters[inst] = skipped
        m = self.models
        self.orbits: Optional[CoreOrbits] = (CoreOrbits(m["target"], m["chaser"], m["guidance"], sc.target.mu_m3_s2,
                                                        m.get("nav_orbit")) if "chaser" in m else None)
        self.attitude: Optional[CoreAttitudeLoop] = (CoreAttitudeLoop(m["attitude"], m["controller"],
                                                                      m.get("nav_attitude"))
                                                     if "attitude" in m else None)
        self.gate: Optional[CoreGate] = CoreGate(m["gate"]) if "gate" in m else None

    def close(self) -> None:
        pass
