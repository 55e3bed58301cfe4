"""Scenario values → FMU parameter values (SPEC §2 names, SI units, radians).

The one place where a scenario's units (km, degrees) become the FMUs' (m, rad).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Optional, Sequence

from orbatt_core.frames import coe2rv
from orbatt_core.interfaces import DEFAULT_MODEL, MODELS, PARAMETER_EQUIVALENTS, PORTS
from orbatt_core.vec import Vec3, as_vec3

from ..errors import FMUError
from .pinning import split_pin
from .sections import ARCSEC, DEFAULT_FMUS, INSTANCE_ROLES, EnvironmentConfig, Scenario

D2R = math.pi / 180.0


def initial_orbits(sc: Scenario) -> tuple[tuple[Vec3, Vec3], tuple[Vec3, Vec3]]:
    """(target r, v), (chaser r, v) in N [m, m/s] from the scenario's elements."""
    t, c = sc.target, sc.chaser
    a = t.a_km * 1e3
    el_t = (a, t.e, t.i_deg * D2R, t.raan_deg * D2R, t.argp_deg * D2R, t.nu_deg * D2R)
    dnu = c.along_track_lead_km / t.a_km + c.dnu_deg * D2R
    el_c = (a + c.da_m, t.e + c.de, (t.i_deg + c.di_deg) * D2R, (t.raan_deg + c.draan_deg) * D2R,
            (t.argp_deg + c.dargp_deg) * D2R, t.nu_deg * D2R + dnu)
    rt, vt = coe2rv(el_t, t.mu_m3_s2)
    rc, vc = coe2rv(el_c, t.mu_m3_s2)
    return (as_vec3(rt), as_vec3(vt)), (as_vec3(rc), as_vec3(vc))


def _vec(name: str, values: Sequence[float]) -> dict[str, float]:
    return {f"{name}[{k}]": float(x) for k, x in enumerate(values, 1)}


def _mat(name: str, m: Sequence[Sequence[float]]) -> dict[str, float]:
    return {f"{name}[{i},{j}]": float(m[i - 1][j - 1]) for i in (1, 2, 3) for j in (1, 2, 3)}


#: One FMU parameter (base name, as the paper's model calls it), the scenario keys it is made from
#: ("section.key") and its FMU variable values (``name`` or ``name[i]`` / ``name[i,j]``).
Entry = tuple[str, tuple[str, ...], dict[str, Any]]

_ELEMENTS = ("a_km", "e", "i_deg", "raan_deg", "argp_deg", "nu_deg", "mu_m3_s2")
_CHASER = ("da_m", "de", "di_deg", "draan_deg", "dargp_deg", "dnu_deg", "along_track_lead_km")


#: Orbit models of the project that have no perturbation parameters (their instances get none).
UNPERTURBED_ORBIT_MODELS = tuple(m.name for m in MODELS.values()
                                 if m.role == "orbit" and "drag_area" not in {p.name for p in m.ports})


def orbit_model(sc: Scenario, instance: str) -> str:
    """The model name (or FMU path) the scenario gives an orbit instance, pin removed."""
    return split_pin(sc.fmus.get(instance) or DEFAULT_FMUS[instance])[0]


def uses_perturbations(sc: Scenario, instance: str) -> bool:
    """True if the scenario asks for a perturbing force on the instance: a drag or SRP area
    of its body, or an ``[environment]`` other than the default."""
    body = sc.target if instance == "target" else sc.chaser
    return body.drag_area_m2 > 0.0 or body.srp_area_m2 > 0.0 or sc.environment != EnvironmentConfig()


def takes_perturbations(sc: Scenario, instance: str) -> bool:
    """Whether an orbit instance is given the perturbation parameters: always for a project model
    that has them (PerturbedOrbit), never for one that has not (:data:`UNPERTURBED_ORBIT_MODELS`),
    and for an FMU file when :func:`uses_perturbations` (it gets them if it has the variables;
    the manifest lists those it has not)."""
    model = orbit_model(sc, instance)
    if model in MODELS:
        return model not in UNPERTURBED_ORBIT_MODELS
    return uses_perturbations(sc, instance)


def perturbation_parameters(sc: Scenario, instance: str) -> dict[str, Any]:
    """PerturbedOrbit's force-model parameters (SI) from [environment] and the spacecraft's body.

    The chaser's mass is ``spacecraft.mass_kg``, the target's ``target.mass_kg``; areas and
    coefficients from ``[chaser]`` and ``[target]``."""
    e = sc.environment
    body = sc.target if instance == "target" else sc.chaser
    mass = sc.target.mass_kg if instance == "target" else sc.spacecraft.mass_kg
    return {"j2": e.j2, "r_eq": e.r_eq_km * 1e3, "rho_ref": e.density_kg_m3,
            "h_ref": e.reference_altitude_km * 1e3, "scale_height": e.scale_height_km * 1e3,
            "omega_atm": e.atmosphere_rate_rad_s, "p_srp": e.solar_pressure_N_m2,
            **_vec("sun_dir", e.sun_direction), **_vec("sun_pole", e.sun_pole),
            "sun_rate": e.sun_rate_deg_day * D2R / 86400.0, "mass": mass, "cd": body.drag_coefficient,
            "drag_area": body.drag_area_m2, "cr": body.srp_coefficient, "srp_area": body.srp_area_m2}


def perturbation_entries(sc: Scenario, instance: str) -> list[Entry]:
    """:func:`perturbation_parameters` as entries, each with the scenario keys it comes from."""
    vals = perturbation_parameters(sc, instance)
    body = "target" if instance == "target" else "chaser"
    keys = {"j2": "environment.j2", "r_eq": "environment.r_eq_km", "rho_ref": "environment.density_kg_m3",
            "h_ref": "environment.reference_altitude_km", "scale_height": "environment.scale_height_km",
            "omega_atm": "environment.atmosphere_rate_rad_s", "p_srp": "environment.solar_pressure_N_m2",
            "sun_dir": "environment.sun_direction", "sun_pole": "environment.sun_pole",
            "sun_rate": "environment.sun_rate_deg_day",
            "mass": "target.mass_kg" if instance == "target" else "spacecraft.mass_kg",
            "cd": f"{body}.drag_coefficient", "drag_area": f"{body}.drag_area_m2",
            "cr": f"{body}.srp_coefficient", "srp_area": f"{body}.srp_area_m2"}
    return [(base, (key,), {k: v for k, v in vals.items() if k.split("[", 1)[0] == base})
            for base, key in keys.items()]


def _error_entries(channel: str, keys: tuple[str, str, str, str], scale: float,
                   values: tuple[float, float, float, Sequence[float]]) -> list[Entry]:
    """One navigation error channel's four parameters from its [navigation] keys (× ``scale``: arcsec → rad)."""
    white, markov, tau, bias = values
    k_w, k_m, k_t, k_b = (f"navigation.{k}" for k in keys)
    return [(f"{channel}_white_sigma", (k_w,), {f"{channel}_white_sigma": white * scale}),
            (f"{channel}_markov_sigma", (k_m,), {f"{channel}_markov_sigma": markov * scale}),
            (f"{channel}_markov_tau", (k_t,), {f"{channel}_markov_tau": tau}),
            (f"{channel}_bias", (k_b,), _vec(f"{channel}_bias", [b * scale for b in bias]))]


def navigation_entries(sc: Scenario, instance: str) -> list[Entry]:
    """The navigation FMU's parameters (SI, radians) from [navigation]."""
    n = sc.navigation
    if instance == "nav_orbit":
        return [("update_period", ("navigation.orbit_update_period_s",), {"update_period": n.orbit_update_period_s}),
                ("seed", ("navigation.orbit_seed",), {"seed": n.orbit_seed}),
                ("relative", ("navigation.relative",), {"relative": n.relative}),
                *_error_entries("position", ("position_sigma_m", "position_markov_sigma_m", "position_markov_tau_s",
                                             "position_bias_m"), 1.0,
                                (n.position_sigma_m, n.position_markov_sigma_m, n.position_markov_tau_s,
                                 n.position_bias_m)),
                *_error_entries("velocity", ("velocity_sigma_m_s", "velocity_markov_sigma_m_s",
                                             "velocity_markov_tau_s", "velocity_bias_m_s"), 1.0,
                                (n.velocity_sigma_m_s, n.velocity_markov_sigma_m_s, n.velocity_markov_tau_s,
                                 n.velocity_bias_m_s))]
    return [("update_period", ("navigation.attitude_update_period_s",),
             {"update_period": n.attitude_update_period_s}),
            ("seed", ("navigation.attitude_seed",), {"seed": n.attitude_seed}),
            *_error_entries("attitude", ("attitude_sigma_arcsec", "attitude_markov_sigma_arcsec",
                                         "attitude_markov_tau_s", "attitude_bias_arcsec"), ARCSEC,
                            (n.attitude_sigma_arcsec, n.attitude_markov_sigma_arcsec, n.attitude_markov_tau_s,
                             n.attitude_bias_arcsec)),
            *_error_entries("rate", ("rate_sigma_rad_s", "rate_markov_sigma_rad_s", "rate_markov_tau_s",
                                     "rate_bias_rad_s"), 1.0,
                            (n.rate_sigma_rad_s, n.rate_markov_sigma_rad_s, n.rate_markov_tau_s, n.rate_bias_rad_s))]


def role_entries(sc: Scenario, instance: str) -> list[Entry]:
    """The FMU parameters the scenario gives an instance, each with the scenario keys it comes from."""
    if instance in ("nav_orbit", "nav_attitude"):
        return navigation_entries(sc, instance)
    if instance in ("target", "chaser"):
        (rt, vt), (rc, vc) = initial_orbits(sc)
        r, v = (rt, vt) if instance == "target" else (rc, vc)
        keys = tuple(f"target.{k}" for k in _ELEMENTS) + (
            tuple(f"chaser.{k}" for k in _CHASER) if instance == "chaser" else ())
        return [("mu", ("target.mu_m3_s2",), {"mu": sc.target.mu_m3_s2}),
                ("r0", keys, _vec("r0", r)), ("v0", keys, _vec("v0", v)),
                *(perturbation_entries(sc, instance) if takes_perturbations(sc, instance) else ())]
    if instance == "guidance":
        g = sc.guidance
        return [("mu", ("target.mu_m3_s2",), {"mu": sc.target.mu_m3_s2}),
                *((n, (f"guidance.{k}",), {n: x}) for n, k, x in (
                    ("t_thrust", "t_thrust_s", g.t_thrust_s), ("k_n", "k_n", g.k_n),
                    ("auto_gains", "auto_gains", g.auto_gains), ("k_a", "k_a", g.k_a), ("k_e", "k_e", g.k_e),
                    ("k_i", "k_i", g.k_i), ("k_raan", "k_raan", g.k_raan), ("k_argp", "k_argp", g.k_argp),
                    ("accel_max", "accel_max_m_s2", g.accel_max_m_s2), ("offset_a", "offset_a_m", g.offset_a_m),
                    ("offset_e", "offset_e", g.offset_e), ("offset_i", "offset_i_deg", g.offset_i_deg * D2R),
                    ("offset_raan", "offset_raan_deg", g.offset_raan_deg * D2R),
                    ("offset_argp", "offset_argp_deg", g.offset_argp_deg * D2R),
                    ("offset_theta", "offset_theta_deg", g.offset_theta_deg * D2R),
                    ("offset_mean_phase", "offset_mean_phase", g.offset_mean_phase)))]
    if instance == "gate":
        sp, g = sc.spacecraft, sc.guidance
        return [("thruster_axis", ("spacecraft.thruster_axis_body",), _vec("thruster_axis", sp.thruster_axis_body)),
                ("pointing_limit", ("spacecraft.pointing_limit_deg",), {"pointing_limit": sp.pointing_limit_deg * D2R}),
                ("sample_period", ("run.guidance_period_s",), {"sample_period": sc.run.guidance_period_s}),
                ("deadband", ("guidance.deadband_m_s2",), {"deadband": g.deadband_m_s2})]
    a = sc.attitude
    common: list[Entry] = [
        ("inertia", ("attitude.inertia_kg_m2",), _mat("inertia", a.inertia_kg_m2)),
        ("wheel_inertia", ("attitude.wheel_inertia_kg_m2",), _vec("wheel_inertia", a.wheel_inertia_kg_m2)),
        ("wheel_axis", ("attitude.wheel_axis",), _mat("wheel_axis", a.wheel_axis))]
    if instance == "attitude":
        out: list[Entry] = [
            *common,
            ("sigma0", ("attitude.sigma0",), _vec("sigma0", a.sigma0)),
            ("omega0", ("attitude.omega0_rad_s",), _vec("omega0", a.omega0_rad_s)),
            ("wheel_speed0", ("attitude.wheel_speed0_rad_s",), _vec("wheel_speed0", a.wheel_speed0_rad_s)),
            ("max_substep", ("attitude.max_substep_s",), {"max_substep": a.max_substep_s})]
        if a.wheel_speed_max_rad_s > 0.0:        # only when set: attitude FMUs without it are not told
            out.append(("wheel_speed_max", ("attitude.wheel_speed_max_rad_s",),
                        {"wheel_speed_max": a.wheel_speed_max_rad_s}))
        return out
    c = sc.controller
    return [*common, ("k1", ("controller.k1_N_m",), {"k1": c.k1_N_m}),
            ("k2", ("controller.k2_N_m_s",), {"k2": c.k2_N_m_s}),
            ("torque_max", ("controller.torque_max_N_m",), {"torque_max": c.torque_max_N_m}),
            ("saturate", ("controller.saturate",), {"saturate": c.saturate}),
            *slew_margin_entries(sc)]


def slew_margin_entries(sc: Scenario) -> list[Entry]:
    """The slew margin's parameters, each only when it differs from the
    paper's (0 s, factor 1): a controller FMU without them runs the paper's estimate, untold."""
    c = sc.controller
    out: list[Entry] = []
    if c.slew_margin_s != 0.0:
        out.append(("slew_margin", ("controller.slew_margin_s",), {"slew_margin": c.slew_margin_s}))
    if c.slew_margin_factor != 1.0:
        out.append(("slew_margin_factor", ("controller.slew_margin_factor",),
                    {"slew_margin_factor": c.slew_margin_factor}))
    return out


def role_parameters(sc: Scenario, instance: str) -> dict[str, Any]:
    """FMU parameter values the scenario gives an instance (SPEC §2 names)."""
    return {k: v for _, _, values in role_entries(sc, instance) for k, v in values.items()}


@dataclass(frozen=True)
class FMUParameters:
    """What the master sets on one FMU instance (:func:`fmu_parameters`).

    Attributes
    ----------
    values : dict
        FMU variable name → value: the scenario's values (under the FMU's own names where the
        role contract maps them), then ``[parameters.<instance>]``.
    mapped : dict
        Scenario key → the FMU parameter that took it instead of the paper model's name
        (``controller.k1_N_m`` → ``K``).
    unused_defaults : dict
        Paper parameter name the FMU has no equivalent of → the scenario keys it is made from,
        all left at their defaults (the FMU keeps its own value).
    """
    values: dict[str, Any]
    mapped: dict[str, str] = field(default_factory=dict)
    unused_defaults: dict[str, tuple[str, ...]] = field(default_factory=dict)


def _renamed(values: dict[str, Any], old: str, new: str) -> dict[str, Any]:
    return {new + k[len(old):]: v for k, v in values.items()}


def _has(values: dict[str, Any], units: Mapping[str, str], unit: Optional[str] = None) -> bool:
    return all(k in units and (unit is None or units[k] == unit) for k in values)


def key_value(sc: Scenario, key: str) -> Any:
    """The value of scenario key ``section.key``."""
    section, name = key.split(".", 1)
    v = getattr(getattr(sc, section), name)
    return list(v) if isinstance(v, tuple) else v


def key_origin(sc: Scenario, key: str) -> str:
    """Where a key that was set explicitly was set: ``(from --set)`` or ``(in FILE)``."""
    return "(from --set)" if key in sc.from_set else f"(in {sc.source})"


def fmu_parameters(sc: Scenario, instance: str, units: Mapping[str, str], fmu: str) -> FMUParameters:
    """The parameters to set on an instance whose FMU has the variables ``units`` (name → unit).

    A scenario value goes to the FMU's variable of the paper's name; where the FMU has none,
    to the equivalent the role contract names (:data:`orbatt_core.interfaces.PARAMETER_EQUIVALENTS`,
    same unit); where it has neither, a value set explicitly (in the file or by ``--set``) is an
    error and a default is left out (``unused_defaults``). ``[parameters.<instance>]`` is set
    last: the one instance's value by FMU name wins (e.g. a controller's model of the inertia
    that differs from the attitude FMU's).

    Raises
    ------
    FMUError
        One line naming the scenario key, the FMU (``fmu``: its file or model) and the parameter.
    """
    role = INSTANCE_ROLES[instance]
    paper_units = {p.name: p.unit for p in PORTS[DEFAULT_MODEL[role]]}
    equivalents = PARAMETER_EQUIVALENTS.get(role, {})
    extra = sc.parameters.get(instance, {})
    values: dict[str, Any] = {}
    mapped: dict[str, str] = {}
    unused: dict[str, tuple[str, ...]] = {}
    problems: list[str] = []
    for base, keys, vals in role_entries(sc, instance):
        explicit = [k for k in keys if k in sc.explicit]
        if not _has(vals, units):
            alt = next((a for a in equivalents.get(base, ())
                        if _has(_renamed(vals, base, a), units, paper_units.get(base))), None)
            if alt is None:
                if explicit:
                    what = (f"{explicit[0]} = {key_value(sc, explicit[0])!r} {key_origin(sc, explicit[0])}"
                            if len(explicit) == 1 else
                            f"{', '.join(explicit)} {key_origin(sc, explicit[0])}")
                    eq = f" nor its equivalent {' or '.join(equivalents[base])}" if base in equivalents else ""
                    problems.append(f"{what}: FMU '{instance}' ({fmu}) has no parameter {base}{eq}, so the "
                                    f"value would not be used; remove it, or set the FMU's own parameter in "
                                    f"[parameters.{instance}]")
                else:
                    unused[base] = keys
                continue
            vals = _renamed(vals, base, alt)
            if not all(name in extra for name in vals):      # else [parameters.<instance>] gives it
                mapped.update({k: alt for k in keys})
        values.update(vals)
    if problems:
        raise FMUError(" | ".join(problems))
    values.update(extra)
    return FMUParameters(values, mapped, unused)


def unused_defaults_note(instance: str, fmu: str, p: FMUParameters) -> Optional[str]:
    """The warning for defaults an FMU has no parameter for (None: every value is used)."""
    if not p.unused_defaults:
        return None
    keys = [k for ks in p.unused_defaults.values() for k in ks]
    return (f"FMU '{instance}' ({fmu}) has no parameter {', '.join(p.unused_defaults)}: the scenario's "
            f"default{'s' if len(keys) > 1 else ''} {', '.join(dict.fromkeys(keys))} "
            f"{'are' if len(keys) > 1 else 'is'} not used (the FMU keeps its own values)")


def mapped_note(sc: Scenario, instance: str, fmu: str, p: FMUParameters) -> Optional[str]:
    """The note naming the scenario keys set on the FMU's equivalent parameters (None: none)."""
    if not p.mapped:
        return None
    return (f"FMU '{instance}' ({fmu}) takes " + ", ".join(f"{k} = {key_value(sc, k)!r} as {v}"
                                                          for k, v in p.mapped.items())
            + " (the role contract's equivalent parameters)")
