"""Scenario values → FMU parameter values (SPEC §2 names, SI units, radians).

The one place where a scenario's units (km, degrees) become the FMUs' (m, rad).
"""
from __future__ import annotations

import math
from typing import Any, Sequence

from orbatt_core.frames import coe2rv
from orbatt_core.interfaces import MODELS
from orbatt_core.vec import Vec3, as_vec3

from .pinning import split_pin
from .sections import DEFAULT_FMUS, EnvironmentConfig, Scenario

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


def role_parameters(sc: Scenario, instance: str) -> dict[str, Any]:
    """FMU parameter values the scenario gives an instance (SPEC §2 names).

    An orbit instance for which :func:`takes_perturbations` holds also gets
    :func:`perturbation_parameters`."""
    if instance in ("target", "chaser"):
        (rt, vt), (rc, vc) = initial_orbits(sc)
        r, v = (rt, vt) if instance == "target" else (rc, vc)
        out = {"mu": sc.target.mu_m3_s2, **_vec("r0", r), **_vec("v0", v)}
        if takes_perturbations(sc, instance):
            out.update(perturbation_parameters(sc, instance))
        return out
    if instance == "guidance":
        g = sc.guidance
        return {"mu": sc.target.mu_m3_s2, "t_thrust": g.t_thrust_s, "k_n": g.k_n,
                "auto_gains": g.auto_gains, "k_a": g.k_a, "k_e": g.k_e, "k_i": g.k_i,
                "k_raan": g.k_raan, "k_argp": g.k_argp, "accel_max": g.accel_max_m_s2,
                "offset_a": g.offset_a_m, "offset_e": g.offset_e, "offset_i": g.offset_i_deg * D2R,
                "offset_raan": g.offset_raan_deg * D2R, "offset_argp": g.offset_argp_deg * D2R,
                "offset_theta": g.offset_theta_deg * D2R, "offset_mean_phase": g.offset_mean_phase}
    if instance == "gate":
        sp, g = sc.spacecraft, sc.guidance
        return {**_vec("thruster_axis", sp.thruster_axis_body), "pointing_limit": sp.pointing_limit_deg * D2R,
                "sample_period": sc.run.guidance_period_s, "deadband": g.deadband_m_s2}
    a = sc.attitude
    common = {**_mat("inertia", a.inertia_kg_m2), **_vec("wheel_inertia", a.wheel_inertia_kg_m2),
              **_mat("wheel_axis", a.wheel_axis)}
    if instance == "attitude":
        out = {**common, **_vec("sigma0", a.sigma0), **_vec("omega0", a.omega0_rad_s),
               **_vec("wheel_speed0", a.wheel_speed0_rad_s), "max_substep": a.max_substep_s}
        if a.wheel_speed_max_rad_s > 0.0:        # only when set: attitude FMUs without it are not told
            out["wheel_speed_max"] = a.wheel_speed_max_rad_s
        return out
    c = sc.controller
    return {**common, "k1": c.k1_N_m, "k2": c.k2_N_m_s, "torque_max": c.torque_max_N_m,
            "saturate": c.saturate}
