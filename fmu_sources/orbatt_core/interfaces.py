"""Interfaces as data: the port table of every FMU and the role contracts.

Each FMU's variables come from one table here, registered in this order, so
value references never move. The master checks FMUs against the role
contracts (SPEC §2) read from the same tables. Plain data: no FMI imports.
"""
import math as _math
from dataclasses import dataclass, field
from typing import Collection, Mapping, Optional, Sequence

from . import perturbed as _pert
from .constants import J2_EARTH, MU_EARTH, PAPER_INERTIA, R_EARTH
from .bounds import Range, non_negative, positive


@dataclass(frozen=True)
class Port:
    """One FMI scalar variable.

    Attributes
    ----------
    name : FMI name, structured (``r[1]``, ``inertia[2,3]``)
    causality : "parameter", "input" or "output"
    unit : SI unit symbol ("" for dimensionless, "1" is not used)
    description : text, starting with the unit in brackets
    start : start value (float or bool)
    type : "Real" or "Boolean"
    variability : "fixed" for parameters, "continuous" otherwise (Boolean: "discrete")
    """
    name: str
    causality: str
    unit: str
    description: str
    start: float = 0.0
    type: str = "Real"
    variability: Optional[str] = None

    @property
    def effective_variability(self) -> str:
        """FMI variability: ``variability`` if set, else "fixed" for parameters, "continuous" for Reals."""
        if self.variability:
            return self.variability
        if self.causality == "parameter":
            return "fixed"
        return "continuous" if self.type == "Real" else "discrete"


AXES = ("1", "2", "3")


def vector(name: str, causality: str, unit: str, text: str,
           start: Sequence[float] = (0.0, 0.0, 0.0)) -> tuple[Port, ...]:
    """Three ports ``name[1..3]`` with descriptions ``[unit] text, component k``."""
    u = f"[{unit}] " if unit else "[-] "
    return tuple(Port(f"{name}[{k}]", causality, unit, f"{u}{text}, component {k}", float(s))
                 for k, s in zip(AXES, start))


def matrix(name: str, causality: str, unit: str, text: str,
           start: Sequence[Sequence[float]]) -> tuple[Port, ...]:
    """Nine ports ``name[i,j]`` (row i, column j) of a 3×3 matrix."""
    u = f"[{unit}] " if unit else "[-] "
    return tuple(Port(f"{name}[{i},{j}]", causality, unit, f"{u}{text}, row {i} column {j}",
                      float(start[i - 1][j - 1]))
                 for i in (1, 2, 3) for j in (1, 2, 3))


def scalar(name: str, causality: str, unit: str, text: str, start: float = 0.0,
           type: str = "Real") -> tuple[Port, ...]:
    """One port ``name`` (a 1-tuple, to add to a table) with description ``[unit] text``."""
    u = f"[{unit}] " if unit else "[-] "
    return (Port(name, causality, unit, f"{u}{text}", start if type != "Real" else float(start), type),)


MU = MU_EARTH
# SPEC §4 target orbit at ν = 0 (a = 6823 km, e = 0.01, i = 28°, Ω = 135°, ω = 90°),
# used only as harmless start values so that each FMU runs on its own.
_R0 = (-4217261.148173217, -4217261.148173217, 3171172.428159252)
_V0 = (5458.952230879047, -5458.952230879047, 0.0)
I3 = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))

KEPLER_ORBIT = (
    scalar("mu", "parameter", "m3/s2", "gravitational parameter of the central body", MU)
    + vector("r0", "parameter", "m", "initial position in N", _R0)
    + vector("v0", "parameter", "m/s", "initial velocity in N", _V0)
    + vector("accel", "input", "m/s2", "thrust acceleration in N, held over the communication step")
    + vector("r", "output", "m", "position in N", _R0)
    + vector("v", "output", "m/s", "velocity in N", _V0)
)

NAASZ_HALL_GUIDANCE = (
    scalar("mu", "parameter", "m3/s2", "gravitational parameter of the central body", MU)
    + scalar("t_thrust", "parameter", "s", "thruster firing length t_t used by the automatic gains", 100.0)
    + scalar("k_n", "parameter", "", "phase (mean-motion) gain K_n, dimensionless", 0.05)
    + scalar("auto_gains", "parameter", "", "true: gains from t_thrust on the desired orbit (paper eqs. 14-18)", True, "Boolean")
    + scalar("k_a", "parameter", "1/s3", "manual gain K_a (used when auto_gains is false)", 0.0)
    + scalar("k_e", "parameter", "m2/s3", "manual gain K_e (used when auto_gains is false)", 0.0)
    + scalar("k_i", "parameter", "m2/s3", "manual gain K_i (used when auto_gains is false)", 0.0)
    + scalar("k_raan", "parameter", "m2/s3", "manual gain K_raan (used when auto_gains is false)", 0.0)
    + scalar("k_argp", "parameter", "m2/s3", "manual gain K_argp (used when auto_gains is false)", 0.0)
    + scalar("accel_max", "parameter", "m/s2", "limit on the commanded acceleration magnitude, 0 = unlimited", 0.0)
    + scalar("offset_a", "parameter", "m", "formation offset: desired minus target semi-major axis", 0.0)
    + scalar("offset_e", "parameter", "", "formation offset: desired minus target eccentricity", 0.0)
    + scalar("offset_i", "parameter", "rad", "formation offset: desired minus target inclination", 0.0)
    + scalar("offset_raan", "parameter", "rad", "formation offset: desired minus target RAAN", 0.0)
    + scalar("offset_argp", "parameter", "rad", "formation offset: desired minus target argument of periapsis", 0.0)
    + scalar("offset_theta", "parameter", "rad", "formation offset: desired minus target argument of latitude", 0.0)
    + vector("chaser_r", "input", "m", "chaser position in N", _R0)
    + vector("chaser_v", "input", "m/s", "chaser velocity in N", _V0)
    + vector("target_r", "input", "m", "target position in N", _R0)
    + vector("target_v", "input", "m/s", "target velocity in N", _V0)
    + vector("accel_cmd", "output", "m/s2", "commanded thrust acceleration in N")
    + vector("accel_rsw", "output", "m/s2", "commanded thrust acceleration in the chaser's O frame (radial, along-track, cross-track)")
    + scalar("accel_norm", "output", "m/s2", "magnitude of the commanded thrust acceleration")
    + scalar("err_a", "output", "m", "chaser minus desired semi-major axis")
    + scalar("err_e", "output", "", "chaser minus desired eccentricity")
    + scalar("err_i", "output", "rad", "chaser minus desired inclination")
    + scalar("err_raan", "output", "rad", "chaser minus desired RAAN, wrapped to (-pi, pi]")
    + scalar("err_argp", "output", "rad", "chaser minus desired argument of periapsis, wrapped to (-pi, pi]")
    + scalar("err_theta", "output", "rad", "chaser minus desired argument of latitude, wrapped to (-pi, pi]")
    + scalar("offset_mean_phase", "parameter", "", "true: offset_theta is held on the mean argument of latitude "
             "M + argp (constant offsets are then a free relative orbit); false: on the true one (SPEC 2.2)",
             False, "Boolean")
)

_OMEGA0 = (0.0, 0.0, 0.0)
WHEEL_RIGID_BODY = (
    matrix("inertia", "parameter", "kg.m2", "inertia I of the whole spacecraft incl. wheels, in B", PAPER_INERTIA)
    + vector("wheel_inertia", "parameter", "kg.m2", "axial inertia I_s of wheel", (0.005, 0.005, 0.005))
    + matrix("wheel_axis", "parameter", "", "wheel axis matrix A, column j = spin axis of wheel j in B", I3)
    + vector("sigma0", "parameter", "", "initial MRP sigma_B/N")
    + vector("omega0", "parameter", "rad/s", "initial body rate omega_B/N in B", _OMEGA0)
    + vector("wheel_speed0", "parameter", "rad/s", "initial wheel speed relative to the body")
    + scalar("max_substep", "parameter", "s", "longest internal RK4 substep", 0.5)
    + vector("wheel_torque", "input", "N.m", "motor torque g_a on wheel")
    + vector("ext_torque", "input", "N.m", "external torque g_e in B")
    + vector("sigma", "output", "", "MRP sigma_B/N (|sigma| <= 1, shadow set switched)")
    + vector("omega", "output", "rad/s", "body rate omega_B/N in B", _OMEGA0)
    + vector("h_body", "output", "N.m.s", "system angular momentum h_B in B")
    + vector("h_wheel", "output", "N.m.s", "wheel axial angular momentum h_a")
    + vector("wheel_speed", "output", "rad/s", "wheel speed omega_s relative to the body")
    + vector("h_inertial", "output", "N.m.s", "system angular momentum in N, [NB] h_B")
    # wheel speed limit, after the paper's ports (their value references stay)
    + scalar("wheel_speed_max", "parameter", "rad/s", "largest wheel speed relative to the body: motor torque is cut as a wheel reaches it (0 = no limit)", 0.0)
    + vector("wheel_torque_applied", "output", "N.m", "motor torque applied to wheel over the last step (wheel_torque, cut at the speed limit)")
)

# slew margin: a margin on the slew estimate, a departure from the paper (defaults: the
# paper's eq. 34 exactly). Appended after each controller's own ports, so no value reference moves.
SLEW_MARGIN = (
    scalar("slew_margin", "parameter", "s", "seconds added to the bang-bang slew estimate "
           "(slew_time = slew_margin_factor * estimate + slew_margin; 0 = the paper's)", 0.0)
    + scalar("slew_margin_factor", "parameter", "", "factor on the bang-bang slew estimate (1 = the paper's)", 1.0)
)

LYAPUNOV_MRP_CONTROLLER = (
    scalar("k1", "parameter", "N.m", "attitude gain k1", 1.0)
    + scalar("k2", "parameter", "N.m.s", "rate gain k2", 2.0)
    + matrix("inertia", "parameter", "kg.m2", "controller's model of the inertia I, in B", PAPER_INERTIA)
    + vector("wheel_inertia", "parameter", "kg.m2", "controller's model of the wheel axial inertia", (0.005, 0.005, 0.005))
    + matrix("wheel_axis", "parameter", "", "controller's model of the wheel axis matrix A", I3)
    + scalar("torque_max", "parameter", "N.m", "per-wheel torque limit (slew estimate; clipping when saturate)", 0.1)
    + scalar("saturate", "parameter", "", "true: clip each wheel torque to +-torque_max", True, "Boolean")
    + vector("sigma", "input", "", "measured MRP sigma_B/N")
    + vector("omega", "input", "rad/s", "measured body rate omega_B/N in B")
    + vector("h_body", "input", "N.m.s", "system angular momentum h_B in B")
    + vector("h_wheel", "input", "N.m.s", "wheel axial angular momentum h_a")
    + vector("sigma_ref", "input", "", "desired attitude MRP sigma_R/N")
    + vector("omega_ref", "input", "rad/s", "desired rate omega_R/N in R")
    + vector("ext_torque", "input", "N.m", "estimate of the external torque g_e in B")
    + vector("wheel_torque", "output", "N.m", "commanded motor torque g_a on wheel")
    + vector("sigma_err", "output", "", "attitude error MRP sigma_B/R")
    + scalar("attitude_error", "output", "rad", "principal angle of sigma_B/R")
    + scalar("slew_time", "output", "s", "bang-bang rest-to-rest slew time estimate for attitude_error "
             "(times slew_margin_factor, plus slew_margin)")
    + SLEW_MARGIN
)


@dataclass(frozen=True)
class Requirement:
    """A variable a role requires: name, causality, unit, type."""
    name: str
    causality: str
    unit: str
    type: str = "Real"


def _req(table: Sequence[Port], names_prefixes: Collection[str],
         causalities: Collection[str] = ("input", "output")) -> tuple[Requirement, ...]:
    return tuple(Requirement(p.name, p.causality, p.unit, p.type) for p in table
                 if p.causality in causalities and p.name.split("[")[0] in names_prefixes)


# ------------------------------------------------------------------ alternative FMUs
# Each starts with the role variables of the paper FMU it can replace (same names,
# causalities, units, start values and order, so the value references of those
# variables match), followed by its own parameters.
COWELL_J2_ORBIT = (
    KEPLER_ORBIT
    + scalar("j2", "parameter", "", "second zonal harmonic J2 of the central body (0 = two-body)", J2_EARTH)
    + scalar("r_eq", "parameter", "m", "equatorial radius R of the J2 term", R_EARTH)
    + scalar("rtol", "parameter", "", "relative tolerance of the RKF7(8) integrator", 1e-12)
    + scalar("atol_m", "parameter", "m", "absolute position tolerance of the integrator (velocity: atol_m times the mean motion)", 1e-6)
)

# Two-body + J2 + drag + SRP: CowellJ2Orbit's table (same variables and order), then the
# force model's parameters (defaults: orbatt_core.perturbed, the paper's 445-km orbit) and
# diagnostic outputs. Zero areas (the default) give CowellJ2Orbit's numbers.
PERTURBED_ORBIT = (
    COWELL_J2_ORBIT
    + scalar("mass", "parameter", "kg", "spacecraft mass m (drag and SRP accelerations)", 100.0)
    + scalar("cd", "parameter", "", "drag coefficient C_D", 2.2)
    + scalar("drag_area", "parameter", "m2", "area A facing the flow (0 = no drag)", 0.0)
    + scalar("rho_ref", "parameter", "kg/m3", "exponential atmosphere: density at h_ref (Vallado Table 8-4, 400-450 km)", _pert.RHO_REF_445KM)
    + scalar("h_ref", "parameter", "m", "exponential atmosphere: reference altitude above r_eq", _pert.H_REF_445KM)
    + scalar("scale_height", "parameter", "m", "exponential atmosphere: scale height H", _pert.SCALE_HEIGHT_445KM)
    + scalar("omega_atm", "parameter", "rad/s", "rotation rate of the atmosphere about z (Earth's: co-rotating; 0 = inertial)", _pert.OMEGA_EARTH)
    + scalar("cr", "parameter", "", "radiation pressure coefficient C_R (1 absorbing, 2 mirror)", 1.5)
    + scalar("srp_area", "parameter", "m2", "area facing the Sun (0 = no SRP)", 0.0)
    + scalar("p_srp", "parameter", "N/m2", "solar radiation pressure (at 1 AU: 4.56e-6)", _pert.P_SRP_1AU)
    + vector("sun_dir", "parameter", "", "direction to the Sun in N at t = 0 (need not be unit)", (1.0, 0.0, 0.0))
    + vector("sun_pole", "parameter", "", "axis the Sun direction turns about, in N (default: ecliptic pole)", _pert.ECLIPTIC_POLE)
    + scalar("sun_rate", "parameter", "rad/s", "rate the Sun direction turns at (0 = fixed; default: 2 pi per tropical year)", _pert.SUN_RATE)
    + vector("accel_drag", "output", "m/s2", "drag acceleration in N at the end of the step")
    + vector("accel_srp", "output", "m/s2", "SRP acceleration in N at the end of the step (no eclipse)")
    + scalar("density", "output", "kg/m3", "atmospheric density at the end of the step", 0.0)
)

MRP_FEEDBACK_CONTROLLER = (
    tuple(p for p in LYAPUNOV_MRP_CONTROLLER if p.name not in ("k1", "k2") and p not in SLEW_MARGIN)
    + scalar("K", "parameter", "N.m", "attitude gain K", 1.0)
    + scalar("P", "parameter", "N.m.s", "rate gain P", 1.5)
    + SLEW_MARGIN
)

# ------------------------------------------------------------------ thrust gate
# The attitude check -> thrust coupling of the fixed-step algorithm (SPEC §3) as an
# FMU, so that masters that only pass signals (ecospy, libcosim, SSP tools) can run
# the coupled system. Logic: orbatt_core.gate.ThrustGateLogic.
THRUST_GATE = (
    vector("thruster_axis", "parameter", "", "thruster axis T in B (need not be unit)", (1.0, 0.0, 0.0))
    + scalar("pointing_limit", "parameter", "rad", "pointing limit: thrust only while the pointing error is at most this",
             _math.radians(5.0))
    + scalar("sample_period", "parameter", "s", "sample period of the guidance command (sampled and held)", 100.0)
    + scalar("deadband", "parameter", "m/s2", "commands of at most this magnitude coast (no thrust, no slew)", 1e-9)
    + vector("accel_cmd", "input", "m/s2", "commanded thrust acceleration in N, from the guidance")
    + vector("sigma", "input", "", "current attitude MRP sigma_B/N, from the attitude dynamics")
    + vector("sigma_ref", "output", "", "desired attitude MRP sigma_R/N for the controller")
    + vector("accel", "output", "m/s2", "thrust acceleration in N for the chaser: held magnitude along the actual thruster axis while firing, else 0")
    + scalar("pointing_error", "output", "rad", "angle between the actual thruster axis and the held command (0 below the deadband)")
    + scalar("firing", "output", "", "1.0 while thrusting, 0.0 otherwise (a Real so that every master can connect and record it)")
)



# ------------------------------------------------------------------ navigation
# Optional roles between the orbits and the guidance, and between the attitude dynamics and
# the controller: the truth in, what the flight software sees out (orbatt_core.navigation).
def _error_channel(name: str, unit: str, what: str, white: str, tau: float) -> tuple[Port, ...]:
    """The four parameters of one error channel (white σ, Gauss–Markov σ and τ, bias)."""
    return (scalar(f"{name}_white_sigma", "parameter", unit, f"{what} error: white noise sigma of one update ({white})")
            + scalar(f"{name}_markov_sigma", "parameter", unit, f"{what} error: steady-state sigma of the first-order Gauss-Markov term")
            + scalar(f"{name}_markov_tau", "parameter", "s", f"{what} error: correlation time of the Gauss-Markov term", tau)
            + vector(f"{name}_bias", "parameter", unit, f"{what} error: constant bias"))


_NAV_COMMON = (
    scalar("update_period", "parameter", "s", "navigation update period T: errors drawn at t = k T and held in between", 1.0)
    + scalar("seed", "parameter", "", "seed of the random numbers (an integer in [0, 2^53])", 0.0)
)

ORBIT_NAVIGATION = (
    _NAV_COMMON
    + scalar("relative", "parameter", "", "true: errors on the chaser relative to the target (the target passes unchanged); false: independent absolute errors on both", True, "Boolean")
    + _error_channel("position", "m", "position", "in N, per component", 3600.0)
    + _error_channel("velocity", "m/s", "velocity", "in N, per component", 3600.0)
    + vector("chaser_r", "input", "m", "chaser position in N (truth)")
    + vector("chaser_v", "input", "m/s", "chaser velocity in N (truth)")
    + vector("target_r", "input", "m", "target position in N (truth)")
    + vector("target_v", "input", "m/s", "target velocity in N (truth)")
    + vector("chaser_r_est", "output", "m", "chaser position in N as navigation gives it")
    + vector("chaser_v_est", "output", "m/s", "chaser velocity in N as navigation gives it")
    + vector("target_r_est", "output", "m", "target position in N as navigation gives it")
    + vector("target_v_est", "output", "m/s", "target velocity in N as navigation gives it")
)

ATTITUDE_NAVIGATION = (
    _NAV_COMMON
    + _error_channel("attitude", "rad", "attitude", "small rotation of the estimated body frame, in B", 600.0)
    + _error_channel("rate", "rad/s", "body rate", "gyro, in B", 600.0)
    + vector("sigma", "input", "", "attitude MRP sigma_B/N (truth)")
    + vector("omega", "input", "rad/s", "body rate omega_B/N in B (truth)")
    + vector("sigma_est", "output", "", "attitude MRP sigma_B^/N as navigation gives it (short set)")
    + vector("omega_est", "output", "rad/s", "body rate in B as navigation gives it")
)


# ------------------------------------------------------------------ direct feedthrough
@dataclass(frozen=True)
class Feed:
    """Outputs that read inputs directly: their values at a time depend on the inputs set at that
    time, with no fmi2DoStep between (FMI 2.0 §2.2.8, ``ModelStructure/Outputs`` dependencies).

    Attributes
    ----------
    outputs : base names of outputs (``sigma_est`` covers ``sigma_est[1..3]``)
    inputs : base names of the inputs each of them reads
    per_component : output ``x[k]`` reads component ``k`` of each input only (vectors of 3)

    An output in no Feed of its model depends on the model's state and parameters only
    (``dependencies=""``): what it shows changes at an fmi2DoStep, never when an input is set.
    """
    outputs: tuple[str, ...]
    inputs: tuple[str, ...]
    per_component: bool = False


def _bases(table: Sequence[Port], causality: str) -> tuple[str, ...]:
    """Base names of a table's ports of one causality, in table order, each once."""
    return tuple(dict.fromkeys(p.name.split("[")[0] for p in table if p.causality == causality))


def _feeds_all(table: Sequence[Port], inputs: Sequence[str]) -> tuple[Feed, ...]:
    """Every output of ``table`` reads every input of ``inputs`` (all their components)."""
    return (Feed(_bases(table, "output"), tuple(inputs)),)


# ------------------------------------------------------------------ the registry
@dataclass(frozen=True)
class ModelSpec:
    """One FMU model of the project: everything the build, the docs, the master and the tests need.

    Attributes
    ----------
    name : model name; the FMU is ``fmus/<name>.fmu``, its slave ``fmu_sources/<name>.py``
    role : the role it fills (a key of :data:`ROLES`)
    ports : its port table, registered in this order (value reference = index)
    description : one paragraph, written into modelDescription.xml
    paper : whether it is the paper's model for its role (the default)
    ranges : allowed ranges of its parameters by base name (``wheel_inertia`` covers
        ``wheel_inertia[1..3]``), checked by the FMU itself and by the scenario loader
    unit_columns : parameter matrices whose columns must be unit vectors (wheel spin axes)
    equations : the equations it implements, one line each (its documentation page)
    feeds : its direct feedthrough (:class:`Feed`); none: every output from the state only.
        The build writes each output's ``dependencies`` from it (:func:`output_dependencies`)
    """
    name: str
    role: str
    ports: tuple[Port, ...]
    description: str
    paper: bool = False
    ranges: Mapping[str, Range] = field(default_factory=dict)
    unit_columns: tuple[str, ...] = ()
    equations: tuple[str, ...] = ()
    feeds: tuple[Feed, ...] = ()


_MU = {"mu": positive("m3/s2")}
_WHEELS = {"wheel_inertia": positive("kg.m2")}
_AXES = ("wheel_axis",)
#: ranges of the slew margin's parameters (both controllers)
_SLEW_RANGES = {"slew_margin": non_negative("s"), "slew_margin_factor": Range("", ge=1.0)}
_COWELL = {**_MU, "r_eq": positive("m"), "rtol": Range("", gt=1e-15, lt=1.0), "atol_m": positive("m")}

_NAV_RANGES = {"update_period": positive("s"), "seed": Range("", ge=0.0, le=2.0 ** 53),
               **{f"{c}_{k}": (positive("s") if k == "markov_tau" else non_negative(u))
                  for c, u in (("position", "m"), ("velocity", "m/s"), ("attitude", "rad"), ("rate", "rad/s"))
                  for k in ("white_sigma", "markov_sigma", "markov_tau")}}
_NAV_EQUATIONS = (
    'e_k = b + m_k + w_k per component, updated at t_k = k T and held; w_k ~ N(0, σ_w²) independent',
    'm_(k+1) = φ m_k + σ_m √(1 − φ²) n_k, φ = exp(−T/τ), m_0 ~ N(0, σ_m²) (exact first-order Gauss–Markov)',
    'E[e] = b, Var[e] = σ_w² + σ_m²; numbers from random.Random(seed), drawn in a fixed order; all zero: the truth bit for bit',
)

_ATTITUDE_ERROR_FEED = Feed(("sigma_err", "attitude_error", "slew_time"), ("sigma", "sigma_ref"))

#: Every model of the project, in build order: the paper's four, the alternatives, the navigation models, the gate.
MODELS = {m.name: m for m in (
    ModelSpec("KeplerOrbit", "orbit", KEPLER_ORBIT, paper=True, description=(
        "Two-body orbit of one spacecraft: exact Kepler arcs with Lagrange f and g "
        "functions in eccentric anomaly (Lennox 2003 eqs. 47-52); a held thrust "
        "acceleration is applied as two half impulses around the arc."), ranges=_MU,
              equations=(
        '1/a = 2/r0 − v0²/μ, n = √(μ/a³), σ0 = r0·v0/√μ',
        'n·Δt = ΔE + (σ0/√a)(1 − cos ΔE) − (1 − r0/a) sin ΔE (Newton on ΔE)',
        'f = 1 − (a/r0)(1 − cos ΔE), g = Δt − √(a³/μ)(ΔE − sin ΔE)',
        'ḟ = −√(μa) sin ΔE/(r r0), ġ = 1 − (a/r)(1 − cos ΔE); r = f r0 + g v0, v = ḟ r0 + ġ v0',
        'held accel over a step h: v += ½·accel·h, coast h, v += ½·accel·h',
              )),
    ModelSpec("NaaszHallGuidance", "guidance", NAASZ_HALL_GUIDANCE, paper=True, description=(
        "Naasz-Hall Lyapunov guidance on classical orbital elements with "
        "mean-motion phase control and automatic gains (Lennox 2003 eqs. 2-18). "
        "Outputs depend directly on the inputs."), ranges={
        **_MU, "t_thrust": positive("s"), "k_n": non_negative(), "k_a": non_negative("1/s3"),
        "k_e": non_negative("m2/s3"), "k_i": non_negative("m2/s3"), "k_raan": non_negative("m2/s3"),
        "k_argp": non_negative("m2/s3"), "accel_max": non_negative("m/s2")},
              equations=(
        "η = [a − ã, e − e*, i − i*, Ω − Ω*, ω − ω*], u = −Gᵀ K η (chaser's RSW frame)",
        'ã = a*(1 + K_n δθ)^(−2/3), δθ = wrap(θ* − θ) (mean-motion phase control)',
        'K_a = h²/(4a⁴(1+e)²)/t_t, K_e = h²/(4p²)/t_t, K_i, K_Ω, K_ω from Lennox eqs. 14–18',
        'valid for e ≥ 1e-4 and |sin i| ≥ 1e-3 (G has 1/e and 1/sin i terms)',
              ),
              feeds=_feeds_all(NAASZ_HALL_GUIDANCE, ("chaser_r", "chaser_v", "target_r", "target_v"))),
    ModelSpec("WheelRigidBody", "attitude", WHEEL_RIGID_BODY, paper=True, description=(
        "Rigid spacecraft with three momentum wheels (Hall, Tsiotras & Shen; "
        "Lennox 2003 eqs. 19-27), MRP attitude with shadow-set switching, RK4."),
              ranges={**_WHEELS, "max_substep": positive("s"), "wheel_speed_max": non_negative("rad/s")},
              unit_columns=_AXES,
              equations=(
        'J = I − A I_s Aᵀ, ω = J⁻¹(h_B − A h_a)',
        'ḣ_B = h_B × ω + g_e, ḣ_a = g_a, σ̇ = ¼[(1−σ²)I₃ + 2[σ̃] + 2σσᵀ]ω',
        'ω_s = I_s⁻¹ h_a − Aᵀω; RK4 substeps ≤ max_substep, shadow set |σ| ≤ 1 after each',
        'wheel_speed_max > 0: before each substep g_a,j is cut so that |ω_s,j| does not pass the limit; applied torque = Δh_a/h',
              )),
    ModelSpec("LyapunovMRPController", "controller", LYAPUNOV_MRP_CONTROLLER, paper=True,
              description=(
                  "Lyapunov MRP attitude controller with wheel torques (Lennox 2003 "
                  "eqs. 35-46) and the bang-bang slew-time estimate (eqs. 29-34). "
                  "Outputs depend directly on the inputs."),
              ranges={**_WHEELS, "k1": positive("N.m"), "k2": positive("N.m.s"), "torque_max": positive("N.m"),
                      **_SLEW_RANGES},
              unit_columns=_AXES,
              equations=(
        'δσ = σ_B/R, δω = ω − [BR]ω_R',
        'g_a = A⁻¹(h_B × ω + g_e + k1 δσ + k2 δω), clipped to ±torque_max when saturate',
        'V = ½δωᵀJδω + 2k1 ln(1 + δσᵀδσ), V̇ = −k2|δω|²',
        'slew_time = slew_margin_factor · 2√(I_max Φ / torque_max) + slew_margin, Φ = 4 atan|δσ| '
        '(paper eq. 34: factor 1, margin 0 s, the defaults)',
              ),
              feeds=(Feed(("wheel_torque",), ("sigma", "omega", "h_body", "sigma_ref", "omega_ref", "ext_torque")),
                     _ATTITUDE_ERROR_FEED)),
    ModelSpec("CowellJ2Orbit", "orbit", COWELL_J2_ORBIT, description=(
        "Orbit of one spacecraft by Cowell's method: two-body gravity plus the J2 zonal "
        "harmonic (Vallado §8.6, §9.6), integrated with an adaptive Runge-Kutta-Fehlberg 7(8) "
        "pair; a held thrust acceleration is applied continuously over the step."), ranges=_COWELL,
              equations=(
        'r̈ = −μ r/|r|³ + a_J2(r) + accel, integrated with Runge–Kutta–Fehlberg 7(8)',
        'a_J2 = −(3/2) J2 μ R²/|r|⁵ [x(1 − 5z²/r²), y(1 − 5z²/r²), z(3 − 5z²/r²)]',
              )),
    ModelSpec("PerturbedOrbit", "orbit", PERTURBED_ORBIT, description=(
        "Orbit of one spacecraft by Cowell's method with the perturbations of low Earth orbit: "
        "two-body gravity, J2, cannonball drag in an exponential atmosphere co-rotating with the "
        "Earth, and cannonball solar radiation pressure with a fixed or slowly turning Sun "
        "direction and no eclipse; RKF7(8) as CowellJ2Orbit, held thrust applied continuously."),
              ranges={**_COWELL, "mass": positive("kg"), "cd": non_negative(), "drag_area": non_negative("m2"),
                      "rho_ref": positive("kg/m3"), "h_ref": Range("m"), "scale_height": positive("m"),
                      "omega_atm": Range("rad/s"), "cr": non_negative(), "srp_area": non_negative("m2"),
                      "p_srp": non_negative("N/m2"), "sun_rate": Range("rad/s")},
              equations=(
        'r̈ = −μ r/|r|³ + a_J2(r) + a_D(r, v) + a_SRP(t) + accel, integrated with Runge–Kutta–Fehlberg 7(8)',
        'a_D = −½ ρ (C_D A/m) |v_rel| v_rel, v_rel = v − ω_atm ẑ × r (Vallado §8.6.2)',
        'ρ = ρ_ref exp(−(|r| − r_eq − h_ref)/H) (exponential atmosphere, Vallado Table 8-4)',
        'a_SRP = −P C_R (A_SRP/m) ŝ(t), ŝ = ŝ₀ turned about the pole by sun_rate·t; no eclipse, Sun at infinity (Montenbruck & Gill §3.4)',
        'ŝ held at the middle of each communication step; zero areas give CowellJ2Orbit exactly',
              )),
    ModelSpec("MRPFeedbackController", "controller", MRP_FEEDBACK_CONTROLLER, description=(
        "MRP feedback (PD) attitude controller with gyroscopic compensation and reference-rate "
        "feed-forward (Schaub & Junkins, ch. 8), wheel torques g_a = -A^-1 L, and the bang-bang "
        "slew-time estimate (Lennox 2003 eq. 34). Outputs depend directly on the inputs."),
              ranges={**_WHEELS, "K": positive("N.m"), "P": positive("N.m.s"), "torque_max": positive("N.m"),
                      **_SLEW_RANGES},
              unit_columns=_AXES,
              equations=(
        'L = −K σ_B/R − P δω + ω × (Jω + A h_a) (Schaub & Junkins §8), g_a = −A⁻¹ L',
        'slew_time = slew_margin_factor · 2√(I_max Φ / torque_max) + slew_margin (paper eq. 34 at the defaults)',
              ),
              feeds=(Feed(("wheel_torque",), ("sigma", "omega", "h_wheel", "sigma_ref", "omega_ref", "ext_torque")),
                     _ATTITUDE_ERROR_FEED)),
    ModelSpec("OrbitNavigation", "orbit_navigation", ORBIT_NAVIGATION, paper=True, description=(
        "Orbit navigation: both spacecraft's positions and velocities as the guidance sees them, the "
        "truth plus seeded errors (white noise, first-order Gauss-Markov, bias) drawn at fixed update "
        "times from one seed, relative (on the chaser) or absolute (on both). Not in the paper, which "
        "assumes perfect knowledge; optional. Outputs depend directly on the inputs."), ranges=_NAV_RANGES,
              equations=_NAV_EQUATIONS + (
        'relative: r̂_c = r_c + e_r, v̂_c = v_c + e_v, target unchanged; absolute: each its own e_r, e_v',
              ),
              feeds=tuple(Feed((f"{x}_est",), (x,), per_component=True)
                           for x in ("chaser_r", "chaser_v", "target_r", "target_v"))),
    ModelSpec("AttitudeNavigation", "attitude_navigation", ATTITUDE_NAVIGATION, paper=True, description=(
        "Attitude navigation (star tracker and gyro): the attitude and body rate as the controller sees "
        "them, the truth turned by a seeded small rotation and the rate plus a seeded error (white noise, "
        "first-order Gauss-Markov, bias) drawn at fixed update times from one seed. Not in the paper, which "
        "assumes perfect knowledge; optional. Outputs depend directly on the inputs."), ranges=_NAV_RANGES,
              equations=_NAV_EQUATIONS + (
        'σ̂ = σ_B̂/B ⊕ σ, σ_B̂/B = tan(|δθ|/4) δθ/|δθ| (δθ = e_attitude, in B); ω̂ = ω + e_rate',
              ),
              feeds=(Feed(("sigma_est",), ("sigma",)), Feed(("omega_est",), ("omega",), per_component=True))),
    ModelSpec("ThrustGate", "gate", THRUST_GATE, paper=True, description=(
        "Thrust gate of the fixed-step coupled algorithm: samples and holds the guidance command "
        "every sample_period, outputs the desired attitude (smallest rotation from the current "
        "attitude that points the thruster axis along the held command) and passes thrust along "
        "the actual thruster axis only while the pointing error is within pointing_limit. "
        "Outputs depend directly on the inputs (and on the sample-and-hold state)."), ranges={
        "pointing_limit": Range("rad", ge=0.0, le=_math.pi), "sample_period": positive("s"),
        "deadband": non_negative("m/s2")},
              equations=(
        'every sample_period: u_held = accel_cmd, σ_ref = smallest rotation pointing T along u_held',
        'ε = ∠([NB]ᵀT, u_held); firing = |u_held| > deadband and ε ≤ pointing_limit',
        'accel = |u_held| [NB]ᵀT while firing, else 0',
              ),
              feeds=_feeds_all(THRUST_GATE, ("accel_cmd", "sigma"))),
)}

#: Role contracts of SPEC §2: the variables the master reads and writes, taken from the
#: paper model's table. Parameters are not required (an alternative may parametrise
#: differently); the master sets the listed parameters when present.
ROLES = {
    "orbit": _req(KEPLER_ORBIT, {"accel", "r", "v"}),
    "guidance": _req(NAASZ_HALL_GUIDANCE, {"chaser_r", "chaser_v", "target_r", "target_v", "accel_cmd"}),
    "attitude": _req(WHEEL_RIGID_BODY, {"wheel_torque", "sigma", "omega", "h_body", "h_wheel"}),
    "controller": _req(LYAPUNOV_MRP_CONTROLLER, {"sigma", "omega", "h_body", "h_wheel", "sigma_ref",
                                                 "wheel_torque", "attitude_error", "slew_time"}),
    "gate": _req(THRUST_GATE, {"accel_cmd", "sigma", "sigma_ref", "accel", "pointing_error", "firing"}),
    "orbit_navigation": _req(ORBIT_NAVIGATION, {"chaser_r", "chaser_v", "target_r", "target_v", "chaser_r_est",
                                                "chaser_v_est", "target_r_est", "target_v_est"}),
    "attitude_navigation": _req(ATTITUDE_NAVIGATION, {"sigma", "omega", "sigma_est", "omega_est"}),
}

#: Parameters a role's paper model has that another model of the role may call otherwise:
#: role → {paper name: (equivalent names, ...)}. The master sets the scenario's value of the
#: paper's parameter on the first equivalent an FMU has with the same unit (the PD law's K and P
#: are the Lyapunov law's k1 and k2: L = −K σ − P δω against g_a = A⁻¹(… + k1 δσ + k2 δω)).
PARAMETER_EQUIVALENTS = {
    "controller": {"k1": ("K",), "k2": ("P",)},
}

# Views of the registry, for the adapters and the tools (derived, never edited by hand).
#: Port table of each model.
PORTS = {m.name: m.ports for m in MODELS.values()}
#: One-paragraph description of each model.
DESCRIPTIONS = {m.name: m.description for m in MODELS.values()}
#: The paper's model for each role.
DEFAULT_MODEL = {m.role: m.name for m in MODELS.values() if m.paper}
#: Every model that fills each role, the paper's model first.
MODELS_BY_ROLE = {role: tuple(sorted((m.name for m in MODELS.values() if m.role == role),
                                     key=lambda n: not MODELS[n].paper)) for role in ROLES}
#: Allowed parameter ranges of each model (``ModelSpec.ranges``).
PARAMETER_RANGES = {m.name: m.ranges for m in MODELS.values()}


def output_dependencies(model: str) -> dict[str, tuple[str, ...]]:
    """Each output of ``model`` (in table order) → the inputs it reads directly, in table order
    (``()``: from the state and the parameters only), from its :attr:`ModelSpec.feeds`.
    ValueError when a Feed names a port the model does not have as output or input."""
    spec = MODELS[model]
    names = {c: [p.name for p in spec.ports if p.causality == c] for c in ("input", "output")}
    of = {c: {b: [n for n in names[c] if n.split("[")[0] == b] for b in _bases(spec.ports, c)}
          for c in ("input", "output")}
    reads: dict[str, set[str]] = {n: set() for n in names["output"]}
    for feed in spec.feeds:
        for c, bases in (("output", feed.outputs), ("input", feed.inputs)):
            missing = [b for b in bases if b not in of[c]]
            if missing:
                raise ValueError(f"{model}: a Feed names {', '.join(missing)}, not {c}s of the model")
        for ob in feed.outputs:
            for k, out in enumerate(of["output"][ob]):
                for ib in feed.inputs:
                    ins = of["input"][ib]
                    if feed.per_component:
                        if len(ins) != len(of["output"][ob]):
                            raise ValueError(f"{model}: per-component Feed {ob} <- {ib} of unequal lengths")
                        ins = [ins[k]]
                    reads[out].update(ins)
    return {out: tuple(n for n in names["input"] if n in reads[out]) for out in names["output"]}
