"""Small 3-vector helpers on plain Python floats.

The attitude loop calls these hundreds of thousands of times per run; on
3-vectors, plain float arithmetic is several times faster than NumPy calls.
"""
import math


def dot(a, b):
    """Dot product of two 3-vectors."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a, b):
    """Cross product a × b of two 3-vectors, as a tuple."""
    return (a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0])


def norm(a):
    """Euclidean norm of a 3-vector."""
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


def matvec(m, v):
    """Product of a 3×3 matrix (row-major nested sequence) and a 3-vector."""
    return (m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
            m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
            m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2])


def matTvec(m, v):
    """Product of the transpose of a 3×3 matrix and a 3-vector."""
    return (m[0][0] * v[0] + m[1][0] * v[1] + m[2][0] * v[2],
            m[0][1] * v[0] + m[1][1] * v[1] + m[2][1] * v[2],
            m[0][2] * v[0] + m[1][2] * v[1] + m[2][2] * v[2])


def as_matrix3(m):
    """A 3×3 matrix as a tuple of three row tuples of floats."""
    return tuple(tuple(float(x) for x in row) for row in m)


def all_finite(values):
    """True when every value of the flat sequence is a finite float."""
    return all(math.isfinite(x) for x in values)
