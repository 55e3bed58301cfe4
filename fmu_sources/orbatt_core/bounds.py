"""Intervals of allowed values (:class:`Range`) and the wheel-axis check, with no registry.

The model registry (:mod:`orbatt_core.interfaces`) builds its parameter tables
from these; :mod:`orbatt_core.ranges` checks values against those tables.
"""
import math
from dataclasses import dataclass
from typing import Optional, Sequence

from .errors import ParameterError

#: Tolerance on the length of a wheel spin axis (columns of the wheel axis matrix A).
UNIT_AXIS_TOL = 1e-5


@dataclass(frozen=True)
class Range:
    """An interval of allowed values; every bound is optional, values must be finite.

    Attributes
    ----------
    unit : unit symbol shown in messages ("" for dimensionless)
    gt, ge : exclusive / inclusive lower bound
    lt, le : exclusive / inclusive upper bound
    """
    unit: str = ""
    gt: Optional[float] = None
    ge: Optional[float] = None
    lt: Optional[float] = None
    le: Optional[float] = None

    def contains(self, x: float) -> bool:
        """True if ``x`` is a finite number inside the range."""
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
            return False
        return ((self.gt is None or x > self.gt) and (self.ge is None or x >= self.ge)
                and (self.lt is None or x < self.lt) and (self.le is None or x <= self.le))

    def describe(self) -> str:
        """The range in words: ``> 0 s``, ``in [0, 1)``, ``finite``."""
        u = f" {self.unit}" if self.unit else ""
        lo = (f"({self.gt:g}" if self.gt is not None else f"[{self.ge:g}" if self.ge is not None else None)
        hi = (f"{self.lt:g})" if self.lt is not None else f"{self.le:g}]" if self.le is not None else None)
        if lo and hi:
            return f"in {lo}, {hi}{u}"
        if lo:
            return f"{'>' if lo[0] == '(' else '>='} {lo[1:]}{u}"
        if hi:
            return f"{'<' if hi[-1] == ')' else '<='} {hi[:-1]}{u}"
        return "finite"

    def check(self, name: str, value: float) -> None:
        """Raise :class:`ParameterError` naming ``name`` unless ``value`` is in the range."""
        if not self.contains(value):
            u = f" {self.unit}" if self.unit and isinstance(value, (int, float)) else ""
            raise ParameterError(f"{name} must be {self.describe()}, got {value!r}{u}")


def positive(unit: str = "") -> Range:
    """Range ``> 0``."""
    return Range(unit, gt=0.0)


def non_negative(unit: str = "") -> Range:
    """Range ``>= 0``."""
    return Range(unit, ge=0.0)


def check_unit_columns(name: Optional[str], matrix: Sequence[Sequence[float]], tol: float = UNIT_AXIS_TOL) -> None:
    """Raise :class:`ParameterError` unless every column of the 3×3 ``matrix`` has length 1 ± ``tol``.

    The message starts with ``name`` (none: with "column j").
    """
    for j in range(3):
        n = math.sqrt(sum(float(matrix[i][j]) ** 2 for i in range(3)))
        if not abs(n - 1.0) <= tol:
            raise ParameterError(f"{name + ' ' if name else ''}column {j + 1} has length {n:.6g}: each wheel "
                                 f"spin axis must be a unit vector (length 1 within {tol:g})")
