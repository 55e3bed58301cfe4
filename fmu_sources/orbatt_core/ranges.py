"""Allowed ranges of the FMUs' parameters, and the checks that raise :class:`ParameterError`.

Each model's table is part of its entry in the registry
(:data:`orbatt_core.interfaces.MODELS`, ``ModelSpec.ranges``), in the FMUs' own
names and SI units (base names: a range for ``wheel_inertia`` applies to
``wheel_inertia[1..3]``). The FMU slaves check
their parameters against it when they initialise; the master checks a
scenario's ``[parameters.<instance>]`` values against the same table when it
loads the scenario, so a bad value is refused before any FMU runs.

Every message is one line naming the variable, the value and the allowed
range, e.g. ``k2 must be > 0 N.m.s, got -2.0 N.m.s``.
"""
from typing import Mapping, Sequence

from .bounds import UNIT_AXIS_TOL, Range, check_unit_columns, non_negative, positive
from .interfaces import MODELS, Port

__all__ = ["UNIT_AXIS_TOL", "Range", "check_parameters", "check_unit_columns", "check_values",
           "non_negative", "positive"]


def check_values(model: str, values: Mapping[str, float]) -> None:
    """Check FMU parameter values given by name (``mu``, ``wheel_inertia[2]``) against ``model``'s table.

    Names without a range are not checked; a unit-column matrix is checked when
    all nine of its entries are given.
    """
    spec = MODELS.get(model)
    ranges = spec.ranges if spec is not None else {}
    for name, value in values.items():
        rng = ranges.get(name.split("[", 1)[0])
        if rng is not None:
            rng.check(name, value)
    for mat in (spec.unit_columns if spec is not None else ()):
        keys = [[f"{mat}[{i},{j}]" for j in (1, 2, 3)] for i in (1, 2, 3)]
        if all(k in values for row in keys for k in row):
            check_unit_columns(mat, [[values[k] for k in row] for row in keys])


def check_parameters(model: str, ports: Sequence[Port], values: Sequence[float]) -> None:
    """Check an FMU's parameters: ``ports`` its port table, ``values[i]`` the value of port i.

    Called by the FMU slaves in ``setup``; raises :class:`ParameterError`.
    """
    check_values(model, {p.name: values[i] for i, p in enumerate(ports) if p.causality == "parameter"})
