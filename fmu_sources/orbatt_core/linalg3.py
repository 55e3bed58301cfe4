"""3×3 linear algebra on plain Python floats: inverse, symmetric eigenvalues, condition number.

The FMUs run in whatever CPython the host brings, with nothing but its standard library
(no NumPy), so the few matrix operations of the core are written here on tuples. They run
when an FMU or a core object is set up (:func:`orbatt_core.attitude.make_wheel_body`), never
per step.

Methods
-------
* :func:`inverse3`: LU factorisation with partial pivoting and two triangular solves per
  column of the identity (LAPACK's ``dgesv``, which ``numpy.linalg.inv`` calls).
* :func:`sym_eigvals3`: cyclic Jacobi rotations (Golub & Van Loan, *Matrix Computations*,
  4th ed., Algs. 8.5.1–8.5.3) on the symmetric part ½(M + Mᵀ), with the relative
  off-diagonal test of Demmel & Veselić (1992), so that a positive definite matrix's small
  eigenvalues are accurate relative to themselves, not only to the largest.
* :func:`cond3`: the 2-norm condition number κ₂(M) = σ_max(M) / σ_min(M) (what
  ``numpy.linalg.cond(M)`` gives), as σ_max(M) · σ_max(M⁻¹), each σ_max² the largest
  eigenvalue of a Gram matrix (MᵀM, M⁻ᵀM⁻¹) by :func:`sym_eigvals3`; for a symmetric
  matrix :func:`sym_cond3` gives the same from its eigenvalues, max|λ| / min|λ|.
"""
import math

from .vec import Mat3, MatLike, Vec3

#: Relative off-diagonal size below which a Jacobi rotation is skipped (about half an ulp).
_JACOBI_TOL = 2.0 ** -53
#: Sweeps after which the Jacobi iteration stops whatever the off-diagonal (3×3 takes 3–6).
_JACOBI_MAX_SWEEPS = 50


def transpose3(m: MatLike) -> Mat3:
    """Mᵀ of a 3×3 matrix, as row tuples."""
    return ((m[0][0], m[1][0], m[2][0]), (m[0][1], m[1][1], m[2][1]), (m[0][2], m[1][2], m[2][2]))


def gram3(m: MatLike) -> Mat3:
    """MᵀM of a 3×3 matrix (symmetric positive semi-definite), entry (i, j) = Σₖ m_ki m_kj."""
    def e(i: int, j: int) -> float:
        return m[0][i] * m[0][j] + m[1][i] * m[1][j] + m[2][i] * m[2][j]
    return ((e(0, 0), e(0, 1), e(0, 2)), (e(1, 0), e(1, 1), e(1, 2)), (e(2, 0), e(2, 1), e(2, 2)))


def inverse3(m: MatLike) -> Mat3:
    """M⁻¹ of a 3×3 matrix (units: those of M, inverted), by LU with partial pivoting.

    Gaussian elimination with row interchanges, PM = LU (L unit lower, U upper triangular),
    then for each column e_c of the identity L y = P e_c (forward) and U x = y (back
    substitution): the method of LAPACK's ``dgesv``, which ``numpy.linalg.inv`` calls, and
    backward stable, so the error of M⁻¹ is about κ(M)·ε relative even close to singular
    (the adjugate adj(M)/det M is not: det M's cancellation error can exceed det M itself).
    The caller checks the condition number first (:func:`cond3`).

    Raises
    ------
    ZeroDivisionError
        When a pivot is exactly 0 (M singular).
    """
    a = [[float(m[0][0]), float(m[0][1]), float(m[0][2])],
         [float(m[1][0]), float(m[1][1]), float(m[1][2])],
         [float(m[2][0]), float(m[2][1]), float(m[2][2])]]
    perm = [0, 1, 2]
    for k in range(3):
        p = k
        for i in range(k + 1, 3):
            if abs(a[i][k]) > abs(a[p][k]):
                p = i
        if a[p][k] == 0.0:
            raise ZeroDivisionError("singular matrix: zero pivot")
        if p != k:
            a[k], a[p] = a[p], a[k]
            perm[k], perm[p] = perm[p], perm[k]
        for i in range(k + 1, 3):
            lik = a[i][k] / a[k][k]
            a[i][k] = lik
            for j in range(k + 1, 3):
                a[i][j] -= lik * a[k][j]
    cols = []
    for c in range(3):
        y0 = 1.0 if perm[0] == c else 0.0
        y1 = (1.0 if perm[1] == c else 0.0) - a[1][0] * y0
        y2 = (1.0 if perm[2] == c else 0.0) - a[2][0] * y0 - a[2][1] * y1
        x2 = y2 / a[2][2]
        x1 = (y1 - a[1][2] * x2) / a[1][1]
        x0 = (y0 - a[0][1] * x1 - a[0][2] * x2) / a[0][0]
        cols.append((x0, x1, x2))
    return transpose3(cols)


def sym_eigvals3(m: MatLike) -> Vec3:
    """Eigenvalues of the symmetric part ½(M + Mᵀ) of a 3×3 matrix, ascending (units of M).

    Cyclic Jacobi: each sweep zeroes the off-diagonal entries (0, 1), (0, 2), (1, 2) in turn
    by a plane rotation, t = tan θ the smaller root of t² + 2τt − 1 = 0 with
    τ = (a_qq − a_pp) / (2 a_pq), so that a_pp ← a_pp − t a_pq, a_qq ← a_qq + t a_pq
    (Golub & Van Loan Alg. 8.5.1, in Rutishauser's stable update form). A rotation is
    skipped when |a_pq| ≤ ε·√|a_pp a_qq| (ε = 2⁻⁵³); the iteration ends after a sweep
    without rotations (convergence is quadratic: 3–6 sweeps for 3×3) or after 50. A diagonal
    matrix is returned exactly. Non-finite entries give non-finite eigenvalues.

    Returns
    -------
    tuple of 3 float
        λ₁ ≤ λ₂ ≤ λ₃, as ``numpy.linalg.eigvalsh`` orders them.
    """
    a = [[float(m[i][i]) if i == j else 0.5 * (float(m[i][j]) + float(m[j][i])) for j in range(3)]
         for i in range(3)]
    for _ in range(_JACOBI_MAX_SWEEPS):
        rotated = False
        for p, q, r in ((0, 1, 2), (0, 2, 1), (1, 2, 0)):
            apq = a[p][q]
            app, aqq = a[p][p], a[q][q]
            if not abs(apq) > _JACOBI_TOL * math.sqrt(abs(app * aqq)):
                continue
            rotated = True
            tau = (aqq - app) / (2.0 * apq)
            if abs(tau) < 1e150:
                t = (1.0 if tau >= 0.0 else -1.0) / (abs(tau) + math.sqrt(1.0 + tau * tau))
            else:                                   # τ² would overflow: t ≈ 1/(2τ)
                t = 0.5 / tau
            c = 1.0 / math.sqrt(1.0 + t * t)
            s = t * c
            a[p][p] = app - t * apq
            a[q][q] = aqq + t * apq
            a[p][q] = a[q][p] = 0.0
            arp, arq = a[r][p], a[r][q]
            a[r][p] = a[p][r] = c * arp - s * arq
            a[r][q] = a[q][r] = s * arp + c * arq
        if not rotated:
            break
    l0, l1, l2 = sorted((a[0][0], a[1][1], a[2][2]))
    return (l0, l1, l2)


def sym_cond3(eigenvalues: Vec3) -> float:
    """2-norm condition number max|λ| / min|λ| of a symmetric matrix from its eigenvalues
    (:func:`sym_eigvals3`); ``inf`` when an eigenvalue is 0."""
    lo = min(abs(x) for x in eigenvalues)
    hi = max(abs(x) for x in eigenvalues)
    return hi / lo if lo > 0.0 else math.inf


def cond3(m: MatLike) -> float:
    """2-norm condition number κ₂(M) = σ_max(M) / σ_min(M) of a 3×3 matrix (dimensionless).

    σ_max(M)² is the largest eigenvalue of MᵀM and 1/σ_min(M)² = σ_max(M⁻¹)² the largest of
    M⁻ᵀM⁻¹ (M⁻¹ by :func:`inverse3`), both by :func:`sym_eigvals3`: the largest eigenvalue of
    a Gram matrix is accurate to a few ulp, so κ₂ is accurate to about κ₂·ε relative, like
    ``numpy.linalg.cond`` (from the SVD) and unlike σ_min² from MᵀM alone (accurate only up
    to κ₂ ≈ 1e8).

    Returns
    -------
    float
        ``inf`` when M is exactly singular (a zero pivot); NaN when an entry is not finite.
    """
    try:
        inv = inverse3(m)
    except ZeroDivisionError:
        return math.inf
    return math.sqrt(sym_eigvals3(gram3(m))[2]) * math.sqrt(sym_eigvals3(gram3(inv))[2])
