"""FMI adapter layer shared by the orbatt FMU slaves (imports pythonfmu).

``PortSlave`` registers an FMU's ports from its table in
:mod:`orbatt_core.interfaces`, in table order (value reference = row index),
writes SI units into modelDescription.xml, and turns core errors into an FMI
error status with one log line. Physics stays in :mod:`orbatt_core`.
"""
from .slave import Clock, ClockedSlave, PortSlave, UnitReal

__all__ = ["Clock", "ClockedSlave", "PortSlave", "UnitReal"]
