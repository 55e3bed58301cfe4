"""Basilisk truth for PerturbedOrbit: accelerations and one day's propagation.

How the committed truth values (``basilisk_perturbed.json``, next to this file) were made::

    python3 -m venv /work/bsk-venv && /work/bsk-venv/bin/pip install bsk
    /work/bsk-venv/bin/python tests/truth/basilisk_perturbed.py tests/truth/basilisk_perturbed.json

(bsk 2.12.1 from PyPI, Python 3.11). Basilisk (AVSLab, https://avslab.github.io/basilisk/)
is only the independent truth of the tests: the project never imports it, and the tests
use the JSON file, re-made with this script by ``tests/core/test_perturbed.py`` when
Basilisk is importable (``ORBATT_BSK_PYTHON`` names another interpreter that has it).

The set-up, one spacecraft of 100 kg on the paper's target orbit (SPEC §4):

* gravity: Earth with ``sphericalHarmonicsGravityModel`` of degree 2, normalised
  C̄20 = −J2/√5 (J2 = 1.08262668e-3, SPEC §1), μ and R of SPEC §1;
* drag: ``exponentialAtmosphere`` (ρ = baseDensity · exp(−(|r| − R)/H)) with the
  project's 445-km defaults ρ_ref = 3.725e-12 kg/m³ at h_ref = 400 km, H = 58.515 km
  (Vallado Table 8-4), i.e. baseDensity = ρ_ref · exp(h_ref/H); ``zeroWindModel`` for
  an atmosphere co-rotating at ω = 7.292115e-5 rad/s; ``dragDynamicEffector``
  (cannonball) with C_D = 2.2 and A = 1 m²;
* SRP: ``radiationPressure`` (cannonball, no eclipse message) with C_R = 1.5 and
  A = 1 m², the Sun fixed at 1 AU along a fixed unit vector; Basilisk's pressure is
  SOLAR_FLUX_EARTH/SPEED_LIGHT · (AU/d)², which the JSON records (the test gives it
  to PerturbedOrbit as p_srp);
* integrator ``svIntegratorRKF78`` (relTol 1e-12, absTol 1e-6) over one day (86400 s).

Basilisk's environment models write their messages once per task step, and the drag
effector holds that density and wind over the integration step: the trajectory converges
to first order in the task step. Measured against PerturbedOrbit (largest position
difference over the day): 18.4 m at a 60-s task step, 2.89 m at 10 s, 0.57 m at 2 s,
0.29 m at 1 s, 0.145 m at 0.5 s. So the script makes two runs, at 1 s and 0.5 s, and the
test compares with both and with their Richardson extrapolation 2·r(0.5 s) − r(1 s).

Written: the case's constants, the accelerations at the start state (from the effectors'
force outputs, the density from the atmosphere message), and r, v every hour of each run.
"""
import json
import math
import sys

import numpy as np

MU = 3.986004418e14
R_EQ = 6378137.0
J2 = 1.08262668e-3
ELEMENTS = (6823e3, 0.01, math.radians(28.0), math.radians(135.0), math.radians(90.0), 0.0)
MASS, CD, AREA, CR, SRP_AREA = 100.0, 2.2, 1.0, 1.5, 1.0
RHO_REF, H_REF, SCALE_H, OMEGA = 3.725e-12, 400e3, 58.515e3, 7.292115e-5
SUN_DIR = (0.3, 0.8, 0.4)
DAY, OUT_S = 86400.0, 3600.0
#: [s] Basilisk task steps of the two runs (see the module docstring)
TASK_STEPS = (1.0, 0.5)


def coe2rv(a, e, i, raan, argp, nu, mu=MU):
    """Position and velocity from classical elements (perifocal frame rotated by R3(−Ω)R1(−i)R3(−ω))."""
    p = a * (1 - e * e)
    rn = p / (1 + e * math.cos(nu))
    r_pqw = np.array([rn * math.cos(nu), rn * math.sin(nu), 0.0])
    v_pqw = math.sqrt(mu / p) * np.array([-math.sin(nu), e + math.cos(nu), 0.0])
    cO, sO, ci, si, cw, sw = (math.cos(raan), math.sin(raan), math.cos(i), math.sin(i),
                              math.cos(argp), math.sin(argp))
    Q = np.array([[cO * cw - sO * sw * ci, -cO * sw - sO * cw * ci, sO * si],
                  [sO * cw + cO * sw * ci, -sO * sw + cO * cw * ci, -cO * si],
                  [sw * si, cw * si, ci]])
    return Q @ r_pqw, Q @ v_pqw


def run(task_s):
    from Basilisk import __version__ as bsk_version
    from Basilisk.architecture import astroConstants, messaging
    from Basilisk.simulation import (dragDynamicEffector, exponentialAtmosphere, radiationPressure, spacecraft,
                                     svIntegrators, zeroWindModel)
    from Basilisk.utilities import SimulationBaseClass, macros, simIncludeGravBody

    sim = SimulationBaseClass.SimBaseClass()
    proc = sim.CreateNewProcess("p")
    step_ns = macros.sec2nano(task_s)
    proc.addTask(sim.CreateNewTask("t", step_ns))

    sc = spacecraft.Spacecraft()
    sc.ModelTag = "sc"
    sc.hub.mHub = MASS
    r0, v0 = coe2rv(*ELEMENTS)
    sc.hub.r_CN_NInit = r0.tolist()
    sc.hub.v_CN_NInit = v0.tolist()
    integ = svIntegrators.svIntegratorRKF78(sc)
    integ.relTol, integ.absTol = 1e-12, 1e-6
    sc.setIntegrator(integ)
    sim.AddModelToTask("t", sc)

    grav = simIncludeGravBody.gravBodyFactory()
    earth = grav.createEarth()
    earth.isCentralBody = True
    earth.mu = MU
    earth.radEquator = R_EQ
    from Basilisk.simulation import gravityEffector
    sh = gravityEffector.SphericalHarmonicsGravityModel()
    sh.muBody, sh.radEquator, sh.maxDeg = MU, R_EQ, 2
    sh.cBar = [[1.0], [0.0, 0.0], [-J2 / math.sqrt(5.0), 0.0, 0.0]]
    sh.sBar = [[0.0], [0.0, 0.0], [0.0, 0.0, 0.0]]
    earth.gravityModel = sh
    grav.addBodiesTo(sc)

    atmo = exponentialAtmosphere.ExponentialAtmosphere()
    atmo.ModelTag = "atmo"
    atmo.planetRadius = R_EQ
    atmo.scaleHeight = SCALE_H
    atmo.baseDensity = RHO_REF * math.exp(H_REF / SCALE_H)
    atmo.addSpacecraftToModel(sc.scStateOutMsg)
    sim.AddModelToTask("t", atmo)

    wind = zeroWindModel.ZeroWindModel()
    wind.ModelTag = "wind"
    wind.setPlanetOmega_N([0.0, 0.0, OMEGA])
    wind.addSpacecraftToModel(sc.scStateOutMsg)
    planet = messaging.SpicePlanetStateMsgPayload()          # the Earth at the origin, N = planet axes
    planet.PositionVector = [0.0, 0.0, 0.0]
    planet.J20002Pfix = np.eye(3).tolist()
    planet_msg = messaging.SpicePlanetStateMsg().write(planet)
    wind.planetPosInMsg.subscribeTo(planet_msg)
    sim.AddModelToTask("t", wind)

    drag = dragDynamicEffector.DragDynamicEffector()
    drag.ModelTag = "drag"
    drag.coreParams.projectedArea = AREA
    drag.coreParams.dragCoeff = CD
    drag.coreParams.comOffset = [0.0, 0.0, 0.0]
    drag.atmoDensInMsg.subscribeTo(atmo.envOutMsgs[0])
    drag.windVelInMsg.subscribeTo(wind.envOutMsgs[0])
    sc.addDynamicEffector(drag)
    sim.AddModelToTask("t", drag)

    au_m = astroConstants.AU * 1000.0
    s_hat = np.array(SUN_DIR) / np.linalg.norm(SUN_DIR)
    sun = messaging.SpicePlanetStateMsgPayload()
    sun.PositionVector = (au_m * s_hat).tolist()
    sun_msg = messaging.SpicePlanetStateMsg().write(sun)
    srp = radiationPressure.RadiationPressure()
    srp.ModelTag = "srp"
    srp.area = SRP_AREA
    srp.coefficientReflection = CR
    srp.sunEphmInMsg.subscribeTo(sun_msg)
    sc.addDynamicEffector(srp)
    sim.AddModelToTask("t", srp)

    log_sc = sc.scStateOutMsg.recorder(step_ns)
    log_atmo = atmo.envOutMsgs[0].recorder(step_ns)
    sim.AddModelToTask("t", log_sc)
    sim.AddModelToTask("t", log_atmo)

    sim.InitializeSimulation()
    # the accelerations at the start state, from the effectors' own computation
    sim.ConfigureStopTime(0)
    sim.ExecuteSimulation()
    drag.computeForceTorque(0.0, 0.0)
    srp.computeForceTorque(0.0, 0.0)
    # the hub keeps σ_BN = 0 (no torque: comOffset 0, cannonball SRP), so B = N
    a_drag0 = np.array(drag.forceExternal_B).ravel() / MASS
    a_srp0 = np.array(srp.forceExternal_N).ravel() / MASS
    rho0 = float(log_atmo.neutralDensity[-1]) if len(log_atmo.neutralDensity) else None

    sim.ConfigureStopTime(macros.sec2nano(DAY))
    sim.ExecuteSimulation()
    t = np.array(log_sc.times()) * macros.NANO2SEC
    r, v = np.array(log_sc.r_BN_N), np.array(log_sc.v_BN_N)
    keep = [k for k, tk in enumerate(t) if abs(tk / OUT_S - round(tk / OUT_S)) < 1e-9]
    d0 = np.linalg.norm(au_m * s_hat - r0)
    return {
        "basilisk_version": bsk_version,
        "case": {"mu": MU, "r_eq": R_EQ, "j2": J2, "elements": list(ELEMENTS), "mass": MASS, "cd": CD,
                 "drag_area": AREA, "cr": CR, "srp_area": SRP_AREA, "rho_ref": RHO_REF, "h_ref": H_REF,
                 "scale_height": SCALE_H, "omega_atm": OMEGA, "sun_dir": list(s_hat),
                 "p_srp_1au": astroConstants.SOLAR_FLUX_EARTH / astroConstants.SPEED_LIGHT,
                 "p_srp_at_start": astroConstants.SOLAR_FLUX_EARTH / astroConstants.SPEED_LIGHT * (au_m / d0) ** 2},
        "start": {"r": r0.tolist(), "v": v0.tolist(), "density": rho0,
                  "accel_drag_N": a_drag0.tolist(), "accel_srp_N": a_srp0.tolist()},
        "trajectory": {"t": [float(t[k]) for k in keep], "r": [r[k].tolist() for k in keep],
                       "v": [v[k].tolist() for k in keep]},
    }


def truth():
    """Both runs: the start values of the first, and each run's hourly trajectory by task step."""
    runs = [run(s) for s in TASK_STEPS]
    out = {k: runs[0][k] for k in ("basilisk_version", "case", "start")}
    out["task_steps_s"] = list(TASK_STEPS)
    out["trajectories"] = {f"{s:g}": r["trajectory"] for s, r in zip(TASK_STEPS, runs)}
    return out


if __name__ == "__main__":
    out = truth()
    text = json.dumps(out, indent=1)
    if len(sys.argv) > 1:
        with open(sys.argv[1], "w") as f:
            f.write(text + "\n")
    else:
        print(text)
