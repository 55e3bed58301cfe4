"""Pure physics core of orbatt (no FMI imports).

Everything numeric in the project lives here as plain functions on floats and
tuples: Kepler f and g, element conversions, the Gauss variational equations
and the Naasz–Hall guidance law, MRP algebra, wheel rigid-body dynamics (with
the 3×3 linear algebra of ``linalg3``), the Lyapunov attitude controller and the
bang-bang slew estimate.

The package is shipped inside every FMU (as a pythonfmu project folder) and is
imported directly by the master, the tests and the benchmarks. What the FMUs
ship uses only the standard library, so that an FMU runs in any CPython 3 with
nothing installed; the modules of :data:`MASTER_ONLY` (NumPy, for the master)
are left out of the FMUs.

References
----------
S. E. Lennox, "Coupled Orbital and Attitude Control Simulation", Virginia Tech,
2003 (equation numbers in docstrings refer to this paper); the project's
``SPEC.md`` restates the equations.
"""

from .errors import (
    CoreError,
    ParameterError,
    NonEllipticOrbitError,
    KeplerConvergenceError,
    GuidanceSingularityError,
    SingularMatrixError,
    NonFiniteError,
    IntegrationError,
)

#: orbatt's version, the one source: the FMUs' modelDescription ``version``, ``master.__version__``,
#: ``orbatt --version`` and the wheel's metadata (pyproject.toml's [tool.setuptools.dynamic]) all read it
__version__ = "0.2.0"

#: Modules of this package that use NumPy and only the master imports; ``orbatt build``
#: leaves them out of the FMUs (every other module uses only the standard library).
MASTER_ONLY = ("frames",)

__all__ = [
    "CoreError",
    "ParameterError",
    "NonEllipticOrbitError",
    "KeplerConvergenceError",
    "GuidanceSingularityError",
    "SingularMatrixError",
    "NonFiniteError",
    "IntegrationError",
]
