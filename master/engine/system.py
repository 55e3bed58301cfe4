"""Open the system of a scenario on one of two interchangeable back ends.

* ``fmi`` — :class:`~master.engine.fmi_system.FMISystem`: the scenario's FMUs,
  checked against their role contracts before anything is instantiated;
* ``core`` — :class:`~master.engine.core_system.CoreSystem`: the same physics
  called directly from :mod:`orbatt_core` (the speed reference: no FMI).

Both implement :class:`master.engine.protocol.System`.
"""
from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Callable, Optional

from ..errors import OrbattError
from .protocol import System

if TYPE_CHECKING:
    from ..config.scenario import Scenario

#: Back end name → (module, class), imported on use (the core back end needs no fmpy).
BACKENDS = {"fmi": ("master.engine.fmi_system", "FMISystem"),
            "core": ("master.engine.core_system", "CoreSystem")}


def open_system(sc: Scenario, fmu_overrides: Optional[dict[str, str]] = None, backend: str = "fmi",
                report: Optional[Callable[[str], None]] = None) -> System:
    """The scenario's system on ``backend``; ``report`` receives one-line notes (FMUs built on first use)."""
    try:
        module, cls = BACKENDS[backend]
    except KeyError:
        raise OrbattError(f"unknown back end {backend!r} (known: {', '.join(BACKENDS)})") from None
    return getattr(importlib.import_module(module), cls)(sc, fmu_overrides, report=report)
