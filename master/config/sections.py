"""A scenario's values as frozen dataclasses, the names it may use, and its simulated span.

Every number of SPEC §4 is a field, with its unit in the key (``a_km``,
``i_deg``, ``t_thrust_s``) and its range (:func:`master.config.schema.quantity`).
This module holds the types and the lists of names (modes, algorithms,
instances and their roles) that the loader (:mod:`master.config.scenario`),
the checks, the engine and the SSP export share, and the arithmetic of the
simulated span (:func:`target_period`, :func:`end_time`). It reads no file.
"""
import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Optional

from orbatt_core.constants import J2_EARTH, MU_EARTH, PAPER_INERTIA, R_EARTH
from orbatt_core.interfaces import DEFAULT_MODEL
from orbatt_core.kepler import orbital_period
from orbatt_core.perturbed import (ECLIPTIC_POLE, H_REF_445KM, OMEGA_EARTH, P_SRP_1AU, RHO_REF_445KM,
                                   SCALE_HEIGHT_445KM, SUN_RATE)
from orbatt_core.thruster import ThrusterErrors
from orbatt_core.vec import Mat3, Vec3

from .schema import quantity

#: Run modes a scenario may give (``run.mode``).
MODES = ("coupled", "guidance_only", "attitude_only")
#: Algorithm names a scenario may give (``run.algorithm``, ``--algorithm``); master.engine.algorithms
#: has one class per name and checks its registry against this tuple when it is imported.
ALGORITHMS = ("paper", "fixed-step")


#: [-] default limit on the estimated communication steps of one run (see master.config.work).
MAX_STEPS = 1e8
#: [MB] default limit on the estimated size of results.csv + events.csv of one run.
MAX_OUTPUT_MB = 10_000.0

#: [-] default limit on the [[chasers]] of a formation (each runs four FMUs in the one process)
MAX_CHASERS = 100.0
#: [rad/s] largest initial body rate of a scenario (per axis)
MAX_BODY_RATE = 100.0
#: [rad/s] largest initial wheel speed of a scenario (per wheel)
MAX_WHEEL_SPEED = 1.0e4
#: [s] largest slew margin (an hour: more than half an orbit of the paper's, 94 min)
MAX_SLEW_MARGIN = 3600.0
#: [-] largest factor on the slew estimate
MAX_SLEW_FACTOR = 100.0

#: [deg] largest thruster misalignment of a scenario (a real one is a fraction of a degree)
MAX_MISALIGNMENT_DEG = 30.0
#: [-] largest |thrust scale error| of a scenario
MAX_THRUST_SCALE_ERROR = 0.5
#: [N.s] largest minimum impulse bit of a scenario
MAX_IMPULSE_BIT = 1000.0

_POS: dict[str, float] = {"gt": 0.0}
_NONNEG: dict[str, float] = {"ge": 0.0}


@dataclass(frozen=True)
class RunConfig:
    """What to run and how. ``mode``: coupled | guidance_only (ideal pointing,
    no attitude FMUs) | attitude_only (no orbit FMUs)."""
    mode: str = "coupled"
    algorithm: str = "paper"
    orbits: float = quantity(16.0, "", **_POS)                 # [-] target orbits to simulate (orbit modes)
    duration_s: float = quantity(600.0, "s", **_POS)       # [s] simulated time of attitude_only runs
    attitude_step_s: float = quantity(0.5, "s", **_POS)    # [s] attitude communication step
    record_interval_s: float = quantity(10.0, "s", **_POS)  # [s] recording interval (events always recorded)
    max_slew_s: float = quantity(600.0, "s", **_POS)       # [s] upper bound on the slew interval t1 - t0
    guidance_period_s: float = quantity(100.0, "s", **_POS)  # [s] fixed-step algorithm: guidance sample period
    orbit_step_s: float = quantity(10.0, "s", **_POS)      # [s] fixed-step algorithm: orbit step in guidance_only mode
    max_steps: float = quantity(MAX_STEPS, "", **_POS)         # [-] refuse runs estimated to take more steps
    max_output_mb: float = quantity(MAX_OUTPUT_MB, "MB", **_POS)  # [MB] refuse runs estimated to write more
    max_chasers: float = quantity(MAX_CHASERS, "", **_POS)    # [-] refuse formations with more [[chasers]]
    fmi_call_timeout_s: float = quantity(60.0, "s", **_POS)  # [s] limit on one FMI call (watchdog, docs/output_folder.md)


@dataclass(frozen=True)
class BodyConfig:
    """A spacecraft's body as drag and SRP see it (orbit models with perturbations, e.g.
    PerturbedOrbit); zero areas: no perturbing force."""
    drag_area_m2: float = quantity(0.0, "m2", **_NONNEG)
    drag_coefficient: float = quantity(2.2, "", **_NONNEG)     # C_D
    srp_area_m2: float = quantity(0.0, "m2", **_NONNEG)
    srp_coefficient: float = quantity(1.5, "", **_NONNEG)      # C_R: 1 absorbing, 2 mirror


@dataclass(frozen=True)
class TargetConfig(BodyConfig):
    """Target orbit, classical elements (SPEC §4), and the target's body."""
    a_km: float = quantity(6823.0, "km", **_POS)
    e: float = quantity(0.01, ge=0.0, lt=1.0)
    i_deg: float = quantity(28.0, "deg", ge=0.0, le=180.0)
    raan_deg: float = quantity(135.0, "deg")
    argp_deg: float = quantity(90.0, "deg")
    nu_deg: float = quantity(0.0, "deg")
    mu_m3_s2: float = quantity(MU_EARTH, "m3/s2", **_POS)
    mass_kg: float = quantity(100.0, "kg", **_POS)      # the target's mass (drag and SRP only)


@dataclass(frozen=True)
class ChaserConfig(BodyConfig):
    """Chaser = target elements plus these differences; the chaser's body (its mass is spacecraft.mass_kg)."""
    along_track_lead_km: float = quantity(2.0, "km")    # dν = lead / a_target (SPEC §4 reading)
    da_m: float = quantity(0.0, "m")
    de: float = quantity(0.0)
    di_deg: float = quantity(0.0, "deg")
    draan_deg: float = quantity(0.0, "deg")
    dargp_deg: float = quantity(0.0, "deg")
    dnu_deg: float = quantity(0.0, "deg")


@dataclass(frozen=True)
class EnvironmentConfig:
    """The force model of orbit models with perturbations (PerturbedOrbit), both spacecraft alike.

    Defaults: the exponential atmosphere's band of the paper's 445-km mean altitude
    (Vallado, 4th ed., Table 8-4: 3.725e-12 kg/m3 at 400 km, scale height 58.515 km),
    an atmosphere co-rotating with the Earth, the solar pressure at 1 AU (Montenbruck &
    Gill §3.4), the Sun at the March equinox (along x of N) turning about the ecliptic
    pole at its mean rate. No eclipse: both spacecraft are always in sunlight."""
    j2: float = quantity(J2_EARTH)
    r_eq_km: float = quantity(R_EARTH / 1e3, "km", **_POS)
    density_kg_m3: float = quantity(RHO_REF_445KM, "kg/m3", **_POS)
    reference_altitude_km: float = quantity(H_REF_445KM / 1e3, "km")
    scale_height_km: float = quantity(SCALE_HEIGHT_445KM / 1e3, "km", **_POS)
    atmosphere_rate_rad_s: float = quantity(OMEGA_EARTH, "rad/s")
    solar_pressure_N_m2: float = quantity(P_SRP_1AU, "N/m2", **_NONNEG)
    sun_direction: Vec3 = quantity((1.0, 0.0, 0.0))
    sun_pole: Vec3 = quantity(ECLIPTIC_POLE)
    sun_rate_deg_day: float = quantity(math.degrees(SUN_RATE) * 86400.0, "deg/day")


@dataclass(frozen=True)
class SpacecraftConfig:
    mass_kg: float = quantity(100.0, "kg", **_POS)
    thruster_axis_body: Vec3 = quantity((1.0, 0.0, 0.0))
    pointing_limit_deg: float = quantity(5.0, "deg", gt=0.0, le=180.0)
    # thruster errors (orbatt_core.thruster; all zero: the paper's ideal thruster, today's code path)
    thruster_misalignment_deg: float = quantity(0.0, "deg", ge=0.0, le=MAX_MISALIGNMENT_DEG)
    thruster_misalignment_azimuth_deg: float = quantity(0.0, "deg", ge=-360.0, le=360.0)
    thrust_scale_error: float = quantity(0.0, "", ge=-MAX_THRUST_SCALE_ERROR, le=MAX_THRUST_SCALE_ERROR)
    min_impulse_bit_N_s: float = quantity(0.0, "N.s", ge=0.0, le=MAX_IMPULSE_BIT)

    @property
    def thruster_error_key(self) -> Optional[str]:
        """The first thruster-error key set (None: the ideal thruster), for messages."""
        return next((k for k in ("thruster_misalignment_deg", "thrust_scale_error", "min_impulse_bit_N_s")
                     if getattr(self, k) != 0.0), None)

    @property
    def thruster_errors(self) -> ThrusterErrors:
        """The thruster's errors in SI units (``.active`` False when all are zero)."""
        return ThrusterErrors(math.radians(self.thruster_misalignment_deg),
                              math.radians(self.thruster_misalignment_azimuth_deg),
                              self.thrust_scale_error, self.min_impulse_bit_N_s)


@dataclass(frozen=True)
class GuidanceConfig:
    t_thrust_s: float = quantity(100.0, "s", **_POS)
    k_n: float = quantity(0.05, "", **_NONNEG)
    auto_gains: bool = True
    k_a: float = quantity(0.0, "1/s3", **_NONNEG)
    k_e: float = quantity(0.0, "m2/s3", **_NONNEG)
    k_i: float = quantity(0.0, "m2/s3", **_NONNEG)
    k_raan: float = quantity(0.0, "m2/s3", **_NONNEG)
    k_argp: float = quantity(0.0, "m2/s3", **_NONNEG)
    accel_max_m_s2: float = quantity(0.0, "m/s2", **_NONNEG)
    deadband_m_s2: float = quantity(1e-9, "m/s2", **_NONNEG)
    offset_a_m: float = quantity(0.0, "m")
    offset_e: float = quantity(0.0)
    offset_i_deg: float = quantity(0.0, "deg")
    offset_raan_deg: float = quantity(0.0, "deg")
    offset_argp_deg: float = quantity(0.0, "deg")
    offset_theta_deg: float = quantity(0.0, "deg")
    offset_mean_phase: bool = False     # true: offset_theta on the mean argument of latitude (free slots)


_I_PAPER = PAPER_INERTIA
_EYE = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


@dataclass(frozen=True)
class AttitudeConfig:
    inertia_kg_m2: Mat3 = _I_PAPER                # symmetric positive definite (master.config.checks)
    wheel_inertia_kg_m2: Vec3 = quantity((0.005, 0.005, 0.005), "kg.m2", **_POS)
    wheel_axis: Mat3 = _EYE                       # columns: unit spin axes (master.config.checks)
    sigma0: Vec3 = quantity((0.0, 0.0, 0.0))
    # bounds far above any spacecraft's tumble (< 1 rad/s) and any reaction wheel (about 600 rad/s),
    # and far below rates that overflow the attitude integration (1e300 rad/s gave NaN)
    omega0_rad_s: Vec3 = quantity((0.0, 0.0, 0.0), "rad/s", ge=-MAX_BODY_RATE, le=MAX_BODY_RATE)
    wheel_speed0_rad_s: Vec3 = quantity((0.0, 0.0, 0.0), "rad/s", ge=-MAX_WHEEL_SPEED, le=MAX_WHEEL_SPEED)
    max_substep_s: float = quantity(0.5, "s", **_POS)
    # wheel speed limit, the motor torque cut as a wheel reaches it (0 = no limit)
    wheel_speed_max_rad_s: float = quantity(0.0, "rad/s", ge=0.0, le=MAX_WHEEL_SPEED)


@dataclass(frozen=True)
class ControllerConfig:
    k1_N_m: float = quantity(1.0, "N.m", **_POS)
    k2_N_m_s: float = quantity(2.0, "N.m.s", **_POS)
    torque_max_N_m: float = quantity(0.1, "N.m", **_POS)
    saturate: bool = True
    # slew margin, a departure from the paper (defaults: its eq. 34 exactly): the paper
    # algorithm waits slew_margin_factor × the bang-bang estimate + slew_margin_s before the check
    slew_margin_s: float = quantity(0.0, "s", ge=0.0, le=MAX_SLEW_MARGIN)
    slew_margin_factor: float = quantity(1.0, "", ge=1.0, le=MAX_SLEW_FACTOR)
    sigma_ref: Vec3 = quantity((0.0, 0.0, 0.0))    # attitude_only runs: desired σ_R/N


#: [rad] one arcsecond
ARCSEC = math.pi / (180.0 * 3600.0)


@dataclass(frozen=True)
class NavigationConfig:
    """What the guidance and the controller see: optional navigation FMUs
    between the orbits and the guidance (``orbit = true``: instance ``nav_orbit``) and between
    the attitude dynamics and the controller (``attitude = true``: instance ``nav_attitude``).
    Each error is white noise of one update (``*_sigma_*``) plus a first-order Gauss–Markov term
    (``*_markov_sigma_*``, correlation time ``*_markov_tau_s``) plus a constant bias, drawn at
    the update times k·T from its seed (orbatt_core.navigation). Without ``orbit`` / ``attitude``
    (the default) nothing is wired and a run is today's, bit for bit; with every error zero the
    navigation FMU passes the truth unchanged."""
    orbit: bool = False
    attitude: bool = False
    relative: bool = True          # errors on the chaser relative to the target; false: absolute on both
    orbit_update_period_s: float = quantity(1.0, "s", **_POS)
    orbit_seed: float = quantity(1.0, "", ge=0.0, le=2.0 ** 53)
    position_sigma_m: float = quantity(0.0, "m", **_NONNEG)
    position_markov_sigma_m: float = quantity(0.0, "m", **_NONNEG)
    position_markov_tau_s: float = quantity(3600.0, "s", **_POS)
    position_bias_m: Vec3 = quantity((0.0, 0.0, 0.0), "m")
    velocity_sigma_m_s: float = quantity(0.0, "m/s", **_NONNEG)
    velocity_markov_sigma_m_s: float = quantity(0.0, "m/s", **_NONNEG)
    velocity_markov_tau_s: float = quantity(3600.0, "s", **_POS)
    velocity_bias_m_s: Vec3 = quantity((0.0, 0.0, 0.0), "m/s")
    attitude_update_period_s: float = quantity(0.5, "s", **_POS)
    attitude_seed: float = quantity(2.0, "", ge=0.0, le=2.0 ** 53)
    attitude_sigma_arcsec: float = quantity(0.0, "arcsec", **_NONNEG)
    attitude_markov_sigma_arcsec: float = quantity(0.0, "arcsec", **_NONNEG)
    attitude_markov_tau_s: float = quantity(600.0, "s", **_POS)
    attitude_bias_arcsec: Vec3 = quantity((0.0, 0.0, 0.0), "arcsec")
    rate_sigma_rad_s: float = quantity(0.0, "rad/s", **_NONNEG)
    rate_markov_sigma_rad_s: float = quantity(0.0, "rad/s", **_NONNEG)
    rate_markov_tau_s: float = quantity(600.0, "s", **_POS)
    rate_bias_rad_s: Vec3 = quantity((0.0, 0.0, 0.0), "rad/s")


SECTIONS = {
    "run": RunConfig, "target": TargetConfig, "chaser": ChaserConfig,
    "spacecraft": SpacecraftConfig, "guidance": GuidanceConfig,
    "attitude": AttitudeConfig, "controller": ControllerConfig, "environment": EnvironmentConfig,
    "navigation": NavigationConfig,
}

#: Instance name → role, in the order the master creates them.
INSTANCE_ROLES = {"target": "orbit", "chaser": "orbit", "guidance": "guidance",
                  "attitude": "attitude", "controller": "controller", "gate": "gate",
                  "nav_orbit": "orbit_navigation", "nav_attitude": "attitude_navigation"}

#: The optional navigation instances: instance → (the subsystem it needs, the [navigation] switch).
NAVIGATION_INSTANCES = {"nav_orbit": ("guidance", "orbit"), "nav_attitude": ("controller", "attitude")}

#: Default FMU (project model name) for each instance: the paper's model of its role.
DEFAULT_FMUS = {inst: DEFAULT_MODEL[role] for inst, role in INSTANCE_ROLES.items()}

MODE_INSTANCES = {
    "coupled": ("target", "chaser", "guidance", "attitude", "controller"),
    "guidance_only": ("target", "chaser", "guidance"),
    "attitude_only": ("attitude", "controller"),
}


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    source: Optional[str]
    run: RunConfig
    target: TargetConfig
    chaser: ChaserConfig
    spacecraft: SpacecraftConfig
    guidance: GuidanceConfig
    attitude: AttitudeConfig
    controller: ControllerConfig
    environment: EnvironmentConfig
    navigation: NavigationConfig = NavigationConfig()
    fmus: dict[str, str] = field(default_factory=dict)        # instance -> FMU spec (model name or path)
    parameters: dict[str, dict[str, float]] = field(default_factory=dict)  # instance -> {FMU variable: value}
    warnings: tuple[str, ...] = ()                  # one-line warnings found while checking
    #: "section.key" of every value the file or --set gave (the others are defaults)
    explicit: frozenset[str] = field(default=frozenset(), compare=False)
    #: "section.key" of the values --set gave
    from_set: frozenset[str] = field(default=frozenset(), compare=False)

    @property
    def instances(self) -> tuple[str, ...]:
        """FMU instances of this scenario; the coupled fixed-step algorithm adds the thrust gate."""
        names = MODE_INSTANCES[self.run.mode]
        if self.run.mode == "coupled" and self.run.algorithm == "fixed-step":
            names = names + ("gate",)
        return names + tuple(n for n in NAVIGATION_INSTANCES if self.navigates(n))

    def navigates(self, instance: str) -> bool:
        """Whether the navigation instance ``nav_orbit`` / ``nav_attitude`` is wired in: the
        scenario names it (``navigation.orbit`` / ``navigation.attitude`` true, or an FMU for
        it in [fmus]) and its mode has the subsystem it sits in front of."""
        needs, switch = NAVIGATION_INSTANCES[instance]
        named = bool(getattr(self.navigation, switch)) or instance in self.fmus
        return named and needs in MODE_INSTANCES[self.run.mode]

    def to_dict(self) -> dict[str, Any]:
        """Resolved values as plain data (for the manifest)."""
        d = dataclasses.asdict(self)
        del d["explicit"], d["from_set"]
        return d

    def replace(self, **changes: Any) -> "Scenario":
        """A copy with the given fields replaced (:func:`dataclasses.replace`)."""
        return dataclasses.replace(self, **changes)


def target_period(sc: Scenario) -> float:
    """[s] orbital period of the target from the scenario's a and μ."""
    a = sc.target.a_km * 1e3
    return orbital_period(a, sc.target.mu_m3_s2)


def end_time(sc: Scenario) -> float:
    """[s] simulated span: ``orbits`` target periods, or ``duration_s`` for attitude-only runs."""
    if sc.run.mode == "attitude_only":
        return sc.run.duration_s
    return sc.run.orbits * target_period(sc)
