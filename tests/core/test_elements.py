"""Element conversions (orbatt_core.elements, orbatt_core.frames) against Vallado and round trips."""
import math

import numpy as np
import pytest

from reference import MU, ref_coe2rv
from orbatt_core.elements import Elements, rv2coe, wrap_pi
from orbatt_core.frames import coe2rv, relative_position_rsw, rsw_basis
from orbatt_core.errors import NonEllipticOrbitError, NonFiniteError

pytestmark = pytest.mark.core


def angdiff(x, y):
    return abs(math.remainder(x - y, 2 * math.pi))


def test_vallado_example_2_5():
    """Vallado Ex. 2-5 (RV2COE). e, Ω, ω, ν agree to the printed digits, i to 0.001°.

    p and a: Vallado prints p = 11067.790 km and a = 36127.343 km; the printed
    (rounded) r and v reproduce them only to ≈ 7e-7 relative (we get 11067.798
    and 36127.338 km; an independent evaluation of h²/μ and vis-viva gives the
    same), so p and a are tested to 1e-6 relative.
    """
    r = np.array([6524.834, 6862.875, 6448.296]) * 1e3
    v = np.array([4.901327, 5.533756, -1.976341]) * 1e3
    el = rv2coe(r, v, MU)
    assert round(el.e, 6) == 0.832853
    assert round(math.degrees(el.raan), 3) == 227.898
    assert round(math.degrees(el.argp), 2) == 53.38
    assert round(math.degrees(el.nu), 3) == 92.335
    assert abs(math.degrees(el.i) - 87.870) < 1e-3
    assert abs(el.p / 11067.790e3 - 1) < 1e-6
    assert abs(el.a / 36127.343e3 - 1) < 1e-6
    # independent recomputation of p and a from the same r, v
    h = np.cross(r, v)
    assert abs(el.p / (h @ h / MU) - 1) < 1e-14
    assert abs(el.a / (1 / (2 / np.linalg.norm(r) - v @ v / MU)) - 1) < 1e-14


def random_elements(n, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield (rng.uniform(6600e3, 50000e3), rng.uniform(1e-3, 0.9), rng.uniform(0.01, math.pi - 0.01),
               rng.uniform(0, 2 * math.pi), rng.uniform(0, 2 * math.pi), rng.uniform(0, 2 * math.pi))


def test_coe2rv_matches_rotation_sequence():
    for el in random_elements(100, seed=10):
        r, v = coe2rv(el, MU)
        r_ref, v_ref = ref_coe2rv(*el)
        assert np.allclose(r, r_ref, rtol=0, atol=1e-12 * el[0])
        assert np.allclose(v, v_ref, rtol=0, atol=1e-12 * np.linalg.norm(v_ref))


def test_round_trip_elements_rv_elements():
    for el in random_elements(300, seed=11):
        out = rv2coe(*coe2rv(el, MU), MU)
        assert abs(out.a / el[0] - 1) < 1e-12
        assert abs(out.e - el[1]) < 1e-12
        assert abs(out.i - el[2]) < 1e-12
        assert angdiff(out.raan, el[3]) < 1e-11
        # ω and ν individually lose digits as 1/e; their sum does not
        assert angdiff(out.argp, el[4]) < 1e-11 / el[1]
        assert angdiff(out.nu, el[5]) < 1e-11 / el[1]
        assert angdiff(out.argp + out.nu, el[4] + el[5]) < 1e-11
        assert 0 <= out.raan < 2 * math.pi and 0 <= out.argp < 2 * math.pi and 0 <= out.nu < 2 * math.pi


def test_round_trip_rv_elements_rv_including_circular_and_equatorial():
    cases = list(random_elements(50, seed=12))
    cases += [(7000e3, 0.0, 0.7, 1.0, 0.0, 2.0),       # circular: ω put at the node
              (7000e3, 0.1, 0.0, 0.0, 1.0, 2.0),       # equatorial: Ω put on the x axis
              (7000e3, 0.0, 0.0, 0.0, 0.0, 2.0)]       # both
    for el in cases:
        r, v = ref_coe2rv(*el)
        out = rv2coe(r, v, MU)
        r2, v2 = coe2rv(out, MU)
        assert np.allclose(r2, r, rtol=0, atol=1e-9 * el[0])
        assert np.allclose(v2, v, rtol=0, atol=1e-9 * np.linalg.norm(v))
    assert rv2coe(*ref_coe2rv(7000e3, 0.0, 0.7, 1.0, 0.0, 2.0), MU).argp == 0.0
    assert rv2coe(*ref_coe2rv(7000e3, 0.1, 0.0, 0.0, 1.0, 2.0), MU).raan == 0.0


def test_spec_target_orbit_matches_interface_start_values():
    """The FMUs' start values are the SPEC §4 target orbit at ν = 0."""
    from orbatt_core.interfaces import _R0, _V0
    r, v = ref_coe2rv(6823e3, 0.01, math.radians(28), math.radians(135), math.radians(90), 0.0)
    assert np.allclose(r, _R0, rtol=0, atol=1e-6)
    assert np.allclose(v, _V0, rtol=0, atol=1e-9)


def test_element_properties():
    el = Elements(7000e3, 0.1, 0.5, 1.0, 6.0, 1.0)
    assert el.p == pytest.approx(7000e3 * 0.99, rel=1e-15)
    assert el.theta == pytest.approx(7.0 - 2 * math.pi, rel=1e-15)


def test_rsw_basis_is_the_spec_orbital_frame():
    for el in random_elements(20, seed=13):
        r, v = ref_coe2rv(*el)
        O = rsw_basis(r, v)
        assert np.allclose(O @ O.T, np.eye(3), atol=1e-14)
        assert np.linalg.det(O) == pytest.approx(1.0, abs=1e-14)
        assert np.allclose(O[0], r / np.linalg.norm(r), atol=1e-15)
        h = np.cross(r, v)
        assert np.allclose(O[2], h / np.linalg.norm(h), atol=1e-15)
        assert O[1] @ v > 0          # along-track points along the motion


def test_relative_position_rsw():
    r, v = ref_coe2rv(6823e3, 0.01, 0.5, 1.0, 2.0, 0.3)
    O = rsw_basis(r, v)
    d = np.array([10.0, -20.0, 30.0])
    assert np.allclose(relative_position_rsw(r + O.T @ d, r, v), d, atol=1e-8)


@pytest.mark.parametrize("x, expected", [(0.0, 0.0), (math.pi, math.pi), (-math.pi, math.pi),
                                         (3 * math.pi, math.pi), (2 * math.pi + 0.1, 0.1),
                                         (-0.1, -0.1), (-2 * math.pi - 0.1, -0.1)])
def test_wrap_pi(x, expected):
    assert wrap_pi(x) == pytest.approx(expected, abs=1e-15)
    assert -math.pi < wrap_pi(x) <= math.pi


def test_bad_orbits_refused():
    r = (7000e3, 0.0, 0.0)
    with pytest.raises(NonEllipticOrbitError, match="not elliptic"):
        rv2coe(r, (0.0, 12000.0, 0.0), MU)
    with pytest.raises(NonEllipticOrbitError, match="angular momentum"):
        rv2coe(r, (3000.0, 0.0, 0.0), MU)          # radial
    with pytest.raises(NonFiniteError):
        rv2coe(r, (0.0, math.inf, 0.0), MU)
    with pytest.raises(NonEllipticOrbitError):
        coe2rv((7000e3, 1.2, 0, 0, 0, 0), MU)


def test_rsw_basis_is_numpys_cross_and_norm_to_the_bit():
    """rsw_basis's plain-float cross products give np.cross's bits: the same matrix, byte for byte,
    as the basis built with np.cross and np.vstack (results.csv's O-frame columns keep their digits)."""
    from orbatt_core import frames

    def with_np_cross(r, v):
        r, v = np.asarray(r, float), np.asarray(v, float)
        rhat = r / np.linalg.norm(r)
        h = np.cross(r, v)
        hhat = h / np.linalg.norm(h)
        return np.vstack((rhat, np.cross(hhat, rhat), hhat))
    rng = np.random.default_rng(58)
    for _ in range(5000):
        r, v = tuple(rng.normal(0, 7e6, 3)), tuple(rng.normal(0, 7.5e3, 3))
        got, want = frames.rsw_basis(r, v), with_np_cross(r, v)
        assert got.tobytes() == want.tobytes() and got.shape == (3, 3) and got.dtype == want.dtype
