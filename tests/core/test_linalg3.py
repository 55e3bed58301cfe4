"""The core's 3×3 linear algebra on floats (orbatt_core.linalg3) against NumPy's LAPACK routines.

The FMUs run without NumPy, so the wheel body's J⁻¹, A⁻¹, eigenvalues and condition numbers
are computed by ``linalg3``; these tests hold them to ``numpy.linalg`` (inv, eigvalsh, cond) to
a few ulp of the matrix's scale, over random, graded and nearly singular matrices.
"""
import math
from fractions import Fraction

import numpy as np
import pytest

from orbatt_core import attitude
from orbatt_core.constants import PAPER_INERTIA
from orbatt_core.errors import SingularMatrixError
from orbatt_core.linalg3 import cond3, gram3, inverse3, sym_cond3, sym_eigvals3, transpose3

pytestmark = pytest.mark.core

EPS = np.finfo(float).eps


def _random(rng, n):
    for _ in range(n):
        yield rng.standard_normal((3, 3)) * 10.0 ** rng.uniform(-4, 4)


def test_inverse_matches_lapack_to_kappa_ulp():
    rng = np.random.default_rng(1)
    for m in _random(rng, 3000):
        ref = np.linalg.inv(m)
        err = np.max(np.abs(np.array(inverse3(m.tolist())) - ref)) / np.max(np.abs(ref))
        assert err <= 4 * EPS * np.linalg.cond(m), (m, err)
        assert np.allclose(np.array(inverse3(m.tolist())) @ m, np.eye(3), atol=8 * EPS * np.linalg.cond(m))


def test_inverse_of_the_identity_and_of_permutations_is_exact():
    assert inverse3(((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))) == (
        (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    p = ((0.0, 0.0, 1.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    assert inverse3(p) == transpose3(p)
    with pytest.raises(ZeroDivisionError):
        inverse3(((1.0, 2.0, 3.0), (2.0, 4.0, 6.0), (0.0, 0.0, 1.0)))


def test_symmetric_eigenvalues_match_eigvalsh():
    rng = np.random.default_rng(2)
    for m in _random(rng, 3000):
        s = 0.5 * (m + m.T)
        ref = np.linalg.eigvalsh(s)
        got = np.array(sym_eigvals3(s.tolist()))
        assert np.all(np.diff(got) >= 0)
        assert np.max(np.abs(got - ref)) <= 8 * EPS * np.max(np.abs(ref)), (s, got, ref)
    # of the symmetric part, as the docstring says
    m = np.array([[2.0, 1.0, 0.0], [3.0, 2.0, 0.0], [0.0, 0.0, 1.0]])
    assert np.allclose(sym_eigvals3(m.tolist()), np.linalg.eigvalsh(0.5 * (m + m.T)), rtol=0, atol=4 * EPS)


def test_eigenvalues_of_a_diagonal_matrix_are_exact_and_repeated_ones_are_found():
    assert sym_eigvals3(((2.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 3.0))) == (1.0, 2.0, 3.0)
    q, _ = np.linalg.qr(np.random.default_rng(3).standard_normal((3, 3)))
    got = sym_eigvals3((q @ np.diag([5.0, 5.0, 1.0]) @ q.T).tolist())
    assert got == pytest.approx((1.0, 5.0, 5.0), rel=8 * EPS)


def _char_poly_sign(s, lam):
    """Sign of det(S − λI), exactly (rational arithmetic on the float entries and λ)."""
    f = [[Fraction(s[i][j]) - (Fraction(lam) if i == j else 0) for j in range(3)] for i in range(3)]
    d = (f[0][0] * (f[1][1] * f[2][2] - f[1][2] * f[2][1]) - f[0][1] * (f[1][0] * f[2][2] - f[1][2] * f[2][0])
         + f[0][2] * (f[1][0] * f[2][1] - f[1][1] * f[2][0]))
    return (d > 0) - (d < 0)


def test_small_eigenvalues_of_a_graded_positive_definite_matrix_are_relatively_accurate():
    """Jacobi on a graded positive definite matrix S = D M D (M well conditioned, D spanning
    10 orders): each eigenvalue to 1e-12 of itself, not only to ε of the largest. Checked
    exactly: det(S − λI) changes sign between λ(1 − 1e-12) and λ(1 + 1e-12)."""
    m = np.array([[1.0, 0.5, 0.2], [0.5, 1.0, 0.3], [0.2, 0.3, 1.0]])
    d = np.diag([1.0, 1e-3, 1e-5])
    s = (d @ m @ d).tolist()
    got = sym_eigvals3(s)
    assert got[0] < 1e-9 < got[1] < 1e-5 < got[2]
    for lam in got:
        assert _char_poly_sign(s, lam * (1 - 1e-12)) != _char_poly_sign(s, lam * (1 + 1e-12)), (lam, got)


def test_condition_number_matches_numpy_up_to_nearly_singular():
    rng = np.random.default_rng(5)
    for m in _random(rng, 2000):
        c = np.linalg.cond(m)
        assert cond3(m.tolist()) == pytest.approx(c, rel=16 * EPS * c)
    for kappa in (1e3, 1e8, 1e11, 1e12, 1e13, 1e15):
        u, _ = np.linalg.qr(rng.standard_normal((3, 3)))
        v, _ = np.linalg.qr(rng.standard_normal((3, 3)))
        m = u @ np.diag([1.0, kappa ** -0.5, 1.0 / kappa]) @ v.T
        assert cond3(m.tolist()) == pytest.approx(np.linalg.cond(m), rel=max(1e-9, 20 * EPS * kappa))
    assert cond3(((1.0, 2.0, 3.0), (2.0, 4.0, 6.0), (0.0, 0.0, 1.0))) == math.inf
    assert sym_cond3((-2.0, 1.0, 4.0)) == 4.0 and sym_cond3((0.0, 1.0, 2.0)) == math.inf


def test_gram_and_transpose():
    m = np.arange(9.0).reshape(3, 3) - 3.0
    assert np.array_equal(np.array(gram3(m.tolist())), m.T @ m)
    assert np.array_equal(np.array(transpose3(m.tolist())), m.T)


@pytest.mark.parametrize("axis", [np.eye(3), np.array([[1.0, 0.0, 0.6], [0.0, 1.0, 0.0], [0.0, 0.0, 0.8]]),
                                  np.array([[0.8, 0.0, 0.0], [0.6, 1.0, 0.0], [0.0, 0.0, 1.0]]).T])
def test_wheel_body_matches_the_numpy_formulas(axis):
    """J, J⁻¹, A⁻¹ and I_max of make_wheel_body against NumPy's A @ diag(I_s) @ A.T,
    inv and eigvalsh (the implementation before the FMUs went NumPy-free): J to 1 ulp,
    the inverses to a few ulp, I_max exact for the paper's inertia."""
    I, Is = np.array(PAPER_INERTIA), np.array([0.005, 0.007, 0.004])
    body = attitude.make_wheel_body(I, Is, axis, need_axis_inverse=True)
    J = I - axis @ np.diag(Is) @ axis.T
    assert np.allclose(body.J, J, rtol=2 * EPS, atol=0)
    assert np.allclose(body.Jinv, np.linalg.inv(J), rtol=0, atol=8 * EPS * np.max(np.abs(np.linalg.inv(J))))
    assert np.allclose(body.Ainv, np.linalg.inv(axis), rtol=0, atol=8 * EPS * np.max(np.abs(np.linalg.inv(axis))))
    assert body.i_max == np.linalg.eigvalsh(I).max()
    assert all(type(x) is float for row in body.Jinv for x in row)


def test_wheel_body_refuses_a_nearly_singular_axis_matrix_by_its_condition_number():
    """A axes whose 2-norm condition number is 1e13 (above COND_MAX = 1e12) are refused with
    the condition number in the message; 1e10 is accepted."""
    rng = np.random.default_rng(6)
    u, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    v, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    for kappa, ok in ((1e10, True), (1e13, False)):
        a = u @ np.diag([1.0, 1.0, 1.0 / kappa]) @ v.T
        if ok:
            attitude.make_wheel_body(PAPER_INERTIA, (0.005,) * 3, a, need_axis_inverse=True)
        else:
            with pytest.raises(SingularMatrixError, match=r"condition number 1(\.0\d)?e\+13"):
                attitude.make_wheel_body(PAPER_INERTIA, (0.005,) * 3, a, need_axis_inverse=True)
