"""Perturbed orbit propagator (orbatt_core.perturbed) against independent truth.

Truth models: Basilisk 2.12.1 (``exponentialAtmosphere`` + ``zeroWindModel`` +
``dragDynamicEffector``, ``radiationPressure``, degree-2 spherical harmonics, RKF78),
its numbers in ``tests/truth/basilisk_perturbed.json`` made by
``tests/truth/basilisk_perturbed.py`` (which one test re-runs when Basilisk is
installed); the Cowell J2 propagator (zero areas: bit for bit); the work–energy
relation dE/dt = v·a_D; the defining values of the exponential atmosphere; the
Sun's rotation about the ecliptic pole.
"""
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from reference import MU, TARGET_ELEMENTS as TARGET
from orbatt_core import ParameterError, cowell
from orbatt_core import perturbed as P
from orbatt_core.constants import J2_EARTH, R_EARTH
from orbatt_core.frames import coe2rv

pytestmark = pytest.mark.core

TRUTH_DIR = Path(__file__).resolve().parents[1] / "truth"
TRUTH = json.loads((TRUTH_DIR / "basilisk_perturbed.json").read_text())
CASE = TRUTH["case"]
#: [m] astronomical unit (IAU 2012), for the bound on Basilisk's finite Sun distance
AU = 149597870700.0
ZERO = (0.0, 0.0, 0.0)


def _model(p_srp=CASE["p_srp_1au"], **kw):
    args = dict(mu=CASE["mu"], j2=CASE["j2"], r_eq=CASE["r_eq"], rho_ref=CASE["rho_ref"], h_ref=CASE["h_ref"],
                scale_height=CASE["scale_height"], omega_atm=CASE["omega_atm"], mass=CASE["mass"], cd=CASE["cd"],
                drag_area=CASE["drag_area"], p_srp=p_srp, cr=CASE["cr"], srp_area=CASE["srp_area"],
                sun_dir0=CASE["sun_dir"], sun_pole=(0.0, 0.0, 1.0), sun_rate=0.0)
    args.update(kw)
    return P.make_perturbations(**args)


def _hourly(p, hours=24, substeps=6):
    """Positions every hour from the Basilisk start state, in steps of 3600/substeps s."""
    r, v, t, out = TRUTH["start"]["r"], TRUTH["start"]["v"], 0.0, []
    h = 3600.0 / substeps
    for _ in range(hours):
        for _ in range(substeps):
            r, v = P.propagate(r, v, ZERO, t, h, p)
            t += h
        out.append(r)
    return np.array(out)


def test_density_matches_basilisk_and_the_model_definition():
    r0 = TRUTH["start"]["r"]
    rho = P.density(r0, CASE["rho_ref"], CASE["h_ref"], CASE["scale_height"], CASE["r_eq"])
    assert rho == pytest.approx(TRUTH["start"]["density"], rel=1e-13)
    # at the reference altitude the density is rho_ref; one scale height higher, rho_ref/e
    at_ref = (R_EARTH + 400e3, 0.0, 0.0)
    assert P.density(at_ref, 3.725e-12, 400e3, 58.515e3, R_EARTH) == pytest.approx(3.725e-12, rel=1e-15)
    above = (0.0, 0.0, R_EARTH + 400e3 + 58.515e3)
    assert P.density(above, 3.725e-12, 400e3, 58.515e3, R_EARTH) == pytest.approx(3.725e-12 / math.e, rel=1e-14)


def test_drag_acceleration_matches_basilisk():
    """Co-rotating atmosphere (zeroWindModel) and cannonball drag: the same numbers to rounding."""
    start = TRUTH["start"]
    a = np.array(P.accel_drag(start["r"], start["v"], _model()))
    b = np.array(start["accel_drag_N"])
    assert np.linalg.norm(b) > 1e-6                       # the case has drag worth comparing
    assert np.linalg.norm(a - b) <= 1e-12 * np.linalg.norm(b), (a, b)
    # an inertial atmosphere gives a different (larger) drag: the rotation term is in the comparison
    inertial = np.array(P.accel_drag(start["r"], start["v"], _model(omega_atm=0.0)))
    assert np.linalg.norm(inertial - b) > 0.05 * np.linalg.norm(b)


def test_srp_acceleration_matches_basilisk():
    """Basilisk's Sun is at 1 AU (direction from the spacecraft, pressure ∝ 1/d²), ours at
    infinity with Basilisk's pressure there: they differ by at most about 2|r|/AU."""
    start = TRUTH["start"]
    a = np.array(P.accel_srp(0.0, _model(p_srp=CASE["p_srp_at_start"])))
    b = np.array(start["accel_srp_N"])
    bound = 2.0 * np.linalg.norm(start["r"]) / AU
    assert np.linalg.norm(a - b) <= bound * np.linalg.norm(b), (np.linalg.norm(a - b) / np.linalg.norm(b), bound)
    assert np.linalg.norm(a) == pytest.approx(CASE["p_srp_at_start"] * CASE["cr"] * CASE["srp_area"] / CASE["mass"],
                                              rel=1e-14)


def test_one_day_matches_basilisk():
    """One day (15 orbits) of two-body + J2 + drag + SRP against Basilisk's RKF78 runs.

    Basilisk holds the density and wind over its task step (first-order convergence:
    0.29 m at 1 s, 0.145 m at 0.5 s); the Richardson extrapolation of its two runs
    removes that error and is the sharper truth."""
    ours = _hourly(_model())
    runs = {k: np.array(v["r"][1:]) for k, v in TRUTH["trajectories"].items()}
    d1 = np.linalg.norm(ours - runs["1"], axis=1).max()
    d05 = np.linalg.norm(ours - runs["0.5"], axis=1).max()
    dx = np.linalg.norm(ours - (2.0 * runs["0.5"] - runs["1"]), axis=1).max()
    assert d1 < 0.35 and d05 < 0.18, (d1, d05)
    assert d05 < 0.6 * d1                                  # converging towards ours as the task step shrinks
    assert dx < 0.02, f"vs the extrapolated Basilisk trajectory: {dx:.3g} m"
    # the comparison sees each force: leaving one out moves the end point far more
    for kw, at_least in ((dict(drag_area=0.0), 1e3), (dict(srp_area=0.0), 5.0)):
        off = _hourly(_model(**kw), hours=24, substeps=1)
        assert np.linalg.norm(off[-1] - runs["0.5"][-1]) > at_least, kw


def test_zero_areas_are_cowell_bit_for_bit():
    r, v = (tuple(x) for x in coe2rv(TARGET, MU))
    p = P.make_perturbations(MU, J2_EARTH, R_EARTH, P.RHO_REF_445KM, P.H_REF_445KM, P.SCALE_HEIGHT_445KM,
                             P.OMEGA_EARTH, 100.0, 2.2, 0.0, P.P_SRP_1AU, 1.5, 0.0, (1.0, 0.0, 0.0),
                             P.ECLIPTIC_POLE, P.SUN_RATE)
    rc, vc = r, v
    for k, accel in enumerate([ZERO, (1e-4, -2e-5, 3e-5), ZERO]):
        r, v = P.propagate(r, v, accel, 100.0 * k, 100.0, p)
        rc, vc = cowell.propagate(rc, vc, accel, 100.0, MU, J2_EARTH, R_EARTH)
        assert (r, v) == (rc, vc)


def test_drag_work_equals_energy_loss():
    """Drag only, inertial atmosphere: ΔE = ∫ v·a_D dt (trapezoid on 1-s samples) over 600 s."""
    p = _model(j2=0.0, srp_area=0.0, omega_atm=0.0)
    r, v = TRUTH["start"]["r"], TRUTH["start"]["v"]

    def energy(r, v):
        return 0.5 * float(np.dot(v, v)) - MU / float(np.linalg.norm(r))

    e0, work, power = energy(r, v), 0.0, float(np.dot(v, P.accel_drag(r, v, p)))
    for k in range(600):
        r, v = P.propagate(r, v, ZERO, float(k), 1.0, p)
        power_new = float(np.dot(v, P.accel_drag(r, v, p)))
        work += 0.5 * (power + power_new)
        power = power_new
    assert work < -1e-3                                         # J/kg lost: a real effect
    assert energy(r, v) - e0 == pytest.approx(work, rel=1e-6)


def test_sun_direction_turns_along_the_ecliptic():
    p = _model(sun_dir0=(2.0, 0.0, 0.0), sun_pole=P.ECLIPTIC_POLE, sun_rate=P.SUN_RATE)
    eps = math.radians(23.439291)
    assert P.SUN_RATE == pytest.approx(2 * math.pi / (365.24219 * 86400.0), rel=1e-11)   # tropical year
    quarter = 0.5 * math.pi / P.SUN_RATE                       # a quarter turn of the model's Sun
    assert np.allclose(P.sun_direction(0.0, p), (1.0, 0.0, 0.0), atol=1e-16)
    # a quarter year after the March equinox the Sun is at ecliptic longitude 90°: (0, cos ε, sin ε)
    assert np.allclose(P.sun_direction(quarter, p), (0.0, math.cos(eps), math.sin(eps)), atol=1e-12)
    assert np.allclose(P.sun_direction(2 * quarter, p), (-1.0, 0.0, 0.0), atol=1e-12)
    # SRP is along -s: away from the Sun; a fixed Sun stays put
    a = P.accel_srp(quarter, p)
    assert np.dot(a, P.sun_direction(quarter, p)) < 0.0
    fixed = _model(sun_rate=0.0)
    assert P.sun_direction(1e7, fixed) == fixed.sun_dir0


def test_drag_decay_per_orbit_matches_king_hele_and_srp_is_far_smaller():
    """Drag only, inertial atmosphere, no J2: the change of a over one orbit against King-Hele's
    series in c = ae/H (D. King-Hele, *Theory of Satellite Orbits in an Atmosphere*, 1964;
    Vallado §9.6), Δa = −2π (C_D A/m) a² ρ_p e^(−c) [I0 + 2e I1 + ¾e²(I0 + I2)], ρ_p the
    density at perigee; SRP alone changes a by far less."""
    from scipy.special import iv

    from orbatt_core.kepler import semi_major_axis
    p = _model(j2=0.0, srp_area=0.0, omega_atm=0.0)
    r0, v0 = TRUTH["start"]["r"], TRUTH["start"]["v"]          # at perigee (ν = 0)
    a0 = semi_major_axis(r0, v0, MU)
    e = TARGET[1]
    period = 2 * math.pi * math.sqrt(a0 ** 3 / MU)
    r, v = P.propagate(r0, v0, ZERO, 0.0, period, p)
    da = semi_major_axis(r, v, MU) - a0
    c = a0 * e / p.scale_height
    rho_p = P.density(r0, p.rho_ref, p.h_ref, p.scale_height, p.r_eq)
    king_hele = (-2.0 * math.pi * p.drag_area_over_mass * a0 * a0 * rho_p * math.exp(-c)
                 * (iv(0, c) + 2 * e * iv(1, c) + 0.75 * e * e * (iv(0, c) + iv(2, c))))
    assert da == pytest.approx(king_hele, rel=1e-3), (da, king_hele)
    q = _model(j2=0.0, drag_area=0.0)
    r, v = P.propagate(r0, v0, ZERO, 0.0, period, q)
    assert abs(semi_major_axis(r, v, MU) - a0) < 0.05 * abs(da)


@pytest.mark.parametrize("kw, text", [
    (dict(mass=0.0), "mass must be > 0"), (dict(cd=-1.0), "cd must be >= 0"),
    (dict(drag_area=math.nan), "drag_area must be >= 0"), (dict(rho_ref=-1.0), "rho_ref must be > 0"),
    (dict(scale_height=0.0), "scale_height must be > 0"), (dict(sun_dir0=(0.0, 0.0, 0.0)), "sun_dir must be"),
    (dict(sun_rate=math.inf), "sun_rate must be finite"), (dict(srp_area=-1.0), "srp_area must be >= 0")])
def test_make_perturbations_rejects_bad_values(kw, text):
    with pytest.raises(ParameterError, match=text):
        _model(**kw)


def _basilisk_python():
    """An interpreter that can import Basilisk: ORBATT_BSK_PYTHON, or this one; None if neither."""
    env = os.environ.get("ORBATT_BSK_PYTHON")
    if env:
        return env
    try:
        import Basilisk  # noqa: F401
    except ImportError:
        return None
    return sys.executable


@pytest.mark.skipif(_basilisk_python() is None, reason="Basilisk (pip install bsk) not installed; "
                    "set ORBATT_BSK_PYTHON to an interpreter that has it")
def test_committed_truth_is_what_basilisk_gives(tmp_path):
    """The script re-makes tests/truth/basilisk_perturbed.json with the Basilisk at hand."""
    out = tmp_path / "truth.json"
    subprocess.run([_basilisk_python(), str(TRUTH_DIR / "basilisk_perturbed.py"), str(out)], check=True,
                   timeout=600)
    fresh = json.loads(out.read_text())
    assert fresh["case"] == TRUTH["case"]
    for key in ("accel_drag_N", "accel_srp_N", "r", "v"):
        assert np.allclose(fresh["start"][key], TRUTH["start"][key], rtol=1e-10, atol=0.0), key
    for step, traj in TRUTH["trajectories"].items():
        assert np.allclose(fresh["trajectories"][step]["r"], traj["r"], rtol=0.0, atol=1e-3), step
