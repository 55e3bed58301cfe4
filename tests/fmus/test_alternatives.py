"""The alternative FMUs CowellJ2Orbit (role orbit) and MRPFeedbackController
(role controller), built, validated and simulated with fmpy.

Truth: exact Kepler arcs (j2 = 0) and the paper's KeplerOrbit FMU driven in
lockstep, the secular J2 node regression −(3/2) n J2 (R/p)² cos i, scipy's
DOP853 for a held thrust, and the SPEC §4 attitude-only scenario closed
around the WheelRigidBody FMU.
"""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from reference import MU, TARGET_ELEMENTS as TARGET
from master.fmi.build import build_fmu
from orbatt_core.constants import J2_EARTH, R_EARTH
from orbatt_core.elements import rv2coe
from orbatt_core.frames import coe2rv
from orbatt_core.interfaces import DEFAULT_MODEL, MODELS, MODELS_BY_ROLE, PAPER_INERTIA, ROLES
from orbatt_core.kepler import kepler_propagate

# one xdist worker runs the module (--dist loadgroup): its module-scoped fixture is made once
pytestmark = [pytest.mark.fmus, pytest.mark.xdist_group("alternatives")]

#: every model of the registry that is not the paper's for its role
ALTERNATIVES = {m.name: m.role for m in MODELS.values() if not m.paper}
NEEDED = ("CowellJ2Orbit", "MRPFeedbackController", "KeplerOrbit", "LyapunovMRPController", "WheelRigidBody")
PERIOD = 2.0 * math.pi * math.sqrt(TARGET[0] ** 3 / MU)


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """{model: .fmu path}: the FMUs this module needs, built fresh into a temporary directory."""
    dest = tmp_path_factory.mktemp("alternative_fmus")
    return {m: build_fmu(m, dest=dest, force=True)[0] for m in NEEDED}


@pytest.fixture(scope="module")
def fmu_extracted(built, tmp_path_factory):
    """Overrides the tier conftest's session fixture for this module, so that its
    ``load_fmu`` factory loads the FMUs built above."""
    from fmpy import extract, read_model_description
    base = tmp_path_factory.mktemp("alternative_fmus_x")
    out = {}
    for m, p in built.items():
        extract(str(p), str(base / m))
        out[m] = (read_model_description(str(p)), base / m)
    return out


@pytest.fixture(scope="module")
def target_state():
    r, v = coe2rv(TARGET, MU)
    return r, v


# ------------------------------------------------------------------ both FMUs
@pytest.mark.parametrize("model", ALTERNATIVES)
def test_validates_without_problems(built, model):
    from fmpy.validation import validate_fmu
    assert validate_fmu(str(built[model])) == []


@pytest.mark.parametrize("model", ALTERNATIVES)
def test_fills_its_role_like_the_paper_fmu(fmu_extracted, model):
    role = ALTERNATIVES[model]
    assert model in MODELS_BY_ROLE[role]
    alt = {v.name: v for v in fmu_extracted[model][0].modelVariables}
    paper_md = fmu_extracted[DEFAULT_MODEL[role]][0]
    for req in ROLES[role]:
        v = alt[req.name]
        assert (v.causality, v.type, v.unit or "") == (req.causality, req.type, req.unit), req.name
    # every input and output of the paper FMU, identical (value references may differ:
    # the master addresses variables by name)
    for p in paper_md.modelVariables:
        if p.causality in ("input", "output"):
            v = alt[p.name]
            assert (v.causality, v.variability, v.type, v.unit, v.start) == \
                   (p.causality, p.variability, p.type, p.unit, p.start), p.name


# ------------------------------------------------------------------ CowellJ2Orbit
def test_cowell_two_body_matches_kepler_fmu_over_15_orbits(load_fmu, target_state):
    r0, v0 = target_state
    cowell, kepler = load_fmu("CowellJ2Orbit"), load_fmu("KeplerOrbit")
    cowell.init(r0=r0, v0=v0, j2=0.0)
    kepler.init(r0=r0, v0=v0)
    n = int(math.ceil(15 * PERIOD / 60.0))
    h = 15 * PERIOD / n
    worst_exact = worst_fmu = 0.0
    for k in range(n):
        cowell.fmu.doStep(k * h, h)
        kepler.fmu.doStep(k * h, h)
        r = cowell.get("r")
        exact, _ = kepler_propagate(r0, v0, (k + 1) * h, MU)
        worst_exact = max(worst_exact, float(np.linalg.norm(r - exact)))
        worst_fmu = max(worst_fmu, float(np.linalg.norm(r - kepler.get("r"))))
    assert worst_exact < 1.0, f"max |r - r_kepler| = {worst_exact:.3g} m"
    assert worst_fmu < 1.0, f"max |r_Cowell - r_KeplerOrbit| = {worst_fmu:.3g} m"


def test_cowell_raan_regression_matches_secular_j2_rate(load_fmu, target_state):
    r0, v0 = target_state
    fmu = load_fmu("CowellJ2Orbit")
    fmu.init(r0=r0, v0=v0)                     # j2, r_eq at their Earth defaults
    n = 15 * 50
    h = 15 * PERIOD / n
    raan = [TARGET[3]]
    for k in range(n):
        fmu.fmu.doStep(k * h, h)
        raan.append(rv2coe(fmu.get("r"), fmu.get("v"), MU).raan)
    slope = np.polyfit(np.arange(n + 1) * h, np.unwrap(raan), 1)[0]
    a, e, i = TARGET[:3]
    expected = -1.5 * math.sqrt(MU / a ** 3) * J2_EARTH * (R_EARTH / (a * (1 - e * e))) ** 2 * math.cos(i)
    assert abs(slope / expected - 1.0) < 0.01, f"{slope:.6e} vs {expected:.6e} rad/s"


def test_cowell_held_thrust_is_continuous_over_the_step(load_fmu, target_state):
    r0, v0 = target_state
    thrust = np.array([2e-3, -1e-3, 5e-4])
    fmu = load_fmu("CowellJ2Orbit")
    fmu.init(r0=r0, v0=v0)
    fmu.set(accel=thrust)
    fmu.fmu.doStep(0.0, 500.0)                 # one long step: impulses would be far off

    def f(_, y):       # two-body + J2 (Vallado ch. 8) + the held thrust, written out here
        r = y[:3]
        rn = np.linalg.norm(r)
        z2 = (r[2] / rn) ** 2
        j2 = -1.5 * J2_EARTH * MU * R_EARTH ** 2 / rn ** 5 * r * np.array([1 - 5 * z2, 1 - 5 * z2, 3 - 5 * z2])
        return [*y[3:], *(-MU * r / rn ** 3 + j2 + thrust)]

    ref = solve_ivp(f, (0.0, 500.0), np.r_[r0, v0], method="DOP853", rtol=1e-13, atol=1e-9)
    assert np.linalg.norm(fmu.get("r") - ref.y[:3, -1]) < 1e-3
    assert np.linalg.norm(fmu.get("v") - ref.y[3:, -1]) < 1e-6


def test_cowell_refuses_a_hyperbolic_start(load_fmu, target_state):
    from fmpy.fmi1 import FMICallException
    r0, v0 = target_state
    fmu = load_fmu("CowellJ2Orbit")
    with pytest.raises(FMICallException):
        fmu.init(r0=r0, v0=1.5 * np.asarray(v0))
    assert any("not elliptic" in m for m in fmu.messages(min_status=3))


def test_cowell_fails_the_step_on_a_non_finite_thrust(load_fmu, target_state):
    from fmpy.fmi1 import FMICallException
    r0, v0 = target_state
    fmu = load_fmu("CowellJ2Orbit")
    fmu.init(r0=r0, v0=v0)
    fmu.set(accel=(math.nan, 0.0, 0.0))
    with pytest.raises(FMICallException):
        fmu.fmu.doStep(0.0, 1.0)
    assert any("thrust acceleration is not finite" in m for m in fmu.messages(min_status=3))
    assert np.all(np.isfinite(fmu.get("r")))


def test_cowell_refuses_bad_tolerances(load_fmu, target_state):
    from fmpy.fmi1 import FMICallException
    fmu = load_fmu("CowellJ2Orbit")
    with pytest.raises(FMICallException):
        fmu.init(rtol=0.0)
    assert any("rtol" in m for m in fmu.messages(min_status=3))


# ------------------------------------------------------------------ controllers
SIGMA0, OMEGA0 = (0.3, -0.4, 0.5), (0.01, -0.02, 0.03)


@pytest.mark.parametrize("saturate", [True, False], ids=["saturated", "unsaturated"])
@pytest.mark.parametrize("controller", MODELS_BY_ROLE["controller"])
def test_attitude_only_scenario_converges_with_each_controller(load_fmu, controller, saturate):
    body, ctrl = load_fmu("WheelRigidBody"), load_fmu(controller)
    body.init(sigma0=SIGMA0, omega0=OMEGA0)
    ctrl.init(saturate=saturate)               # the SPEC §4 inertia, wheels, torque_max = 0.1 N m
    names = ("sigma", "omega", "h_body", "h_wheel")
    get_state = body.refs(*names)
    set_state = ctrl.refs(*names)
    get_torque, set_torque = ctrl.refs("wheel_torque"), body.refs("wheel_torque")
    err_ref = ctrl.refs("attitude_error")
    h, t, peak = 0.5, 0.0, 0.0
    for k in range(1200):                      # 600 s
        ctrl.fmu.setReal(set_state, body.fmu.getReal(get_state))
        g = ctrl.fmu.getReal(get_torque)
        peak = max(peak, max(abs(x) for x in g))
        body.fmu.setReal(set_torque, g)
        body.fmu.doStep(k * h, h)
        ctrl.fmu.doStep(k * h, h)
    ctrl.fmu.setReal(set_state, body.fmu.getReal(get_state))
    err = ctrl.fmu.getReal(err_ref)[0]
    assert err < 1e-6, f"{controller}: attitude error {err:.3g} rad after 600 s"
    assert np.linalg.norm(body.get("omega")) < 1e-6
    assert (peak <= 0.1) if saturate else (peak > 0.1)


def test_pd_controller_outputs_before_the_first_step(load_fmu):
    """Direct feedthrough: slew_time follows sigma_ref as soon as it is set."""
    ctrl = load_fmu("MRPFeedbackController")
    ctrl.init(sigma=(0.0, 0.0, 0.0))
    ctrl.set(sigma_ref=(0.1, 0.2, -0.3))
    phi = 4.0 * math.atan(math.sqrt(0.01 + 0.04 + 0.09))
    i_max = max(np.linalg.eigvalsh(np.array(PAPER_INERTIA)))
    assert ctrl.get("attitude_error") == pytest.approx(phi, rel=1e-12)
    assert ctrl.get("slew_time") == pytest.approx(2.0 * math.sqrt(i_max * phi / 0.1), rel=1e-12)   # eq. 34
    assert np.allclose(np.abs(ctrl.get("wheel_torque")), 0.1)     # saturated toward the target


def test_pd_controller_refuses_singular_wheel_axes(load_fmu):
    from fmpy.fmi1 import FMICallException
    ctrl = load_fmu("MRPFeedbackController")
    with pytest.raises(FMICallException):
        ctrl.init(wheel_axis=np.array([[1.0, 0.0, 1.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]]))
    assert any("singular" in m for m in ctrl.messages(min_status=3))


def test_pd_controller_non_finite_input_fails_instead_of_clipping(load_fmu):
    from fmpy.fmi1 import FMICallException
    ctrl = load_fmu("MRPFeedbackController")
    ctrl.init()
    ctrl.set(omega=(math.nan, 0.0, 0.0))
    torque = ctrl.get("wheel_torque")
    assert np.all(np.isfinite(torque))                       # never a NaN on the bus
    assert any("not finite" in m for m in ctrl.messages(min_status=3))
    with pytest.raises(FMICallException):
        ctrl.fmu.doStep(0.0, 0.5)
