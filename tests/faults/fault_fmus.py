"""Small misbehaving FMUs, built in the tests with pythonfmu as a user's broken FMU would be.

Every FMU here fills the ``orbit`` role (its ports are copied from
``orbatt_core.interfaces.KEPLER_ORBIT``), propagates a real two-body orbit
until its fault time and then misbehaves, so that it can be swapped in with
``--fmu chaser=...`` (or ``[fmus] chaser = ...`` in a scenario).

Faults (``build_faulty(kind)``):

* ``exit``        – ``os._exit(7)`` in fmi2DoStep
* ``segfault``    – reads address 0 (``ctypes.string_at(0)``) in fmi2DoStep
* ``sleep``       – sleeps an hour in fmi2DoStep
* ``hang_init``   – sleeps an hour in fmi2ExitInitializationMode
* ``init_error``  – logs an error and raises in fmi2ExitInitializationMode
* ``nan``         – outputs NaN after the fault time
* ``raise``       – raises RuntimeError in fmi2DoStep
* ``good``        – no fault (control case)

``build_no_resources()`` is the good FMU with its ``resources/`` folder removed.
"""
import os
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path


ROOT = Path(__file__).resolve().parents[2]
SOURCES = ROOT / "fmu_sources"

#: [s] simulated time from which the FMUs misbehave (after a few recorded rows)
FAULT_T = 1500.0

_FAULTS = {
    "good": "",
    "exit": "os._exit(7)",
    "segfault": "ctypes.string_at(0)",
    "sleep": "time.sleep(3600)",
    "raise": "raise RuntimeError('faulty orbit: deliberate failure')",
    "nan": "self.nan = True",
}

_TEMPLATE = '''
"""Deliberately misbehaving orbit FMU ({kind}) for orbatt's fault tests."""
import ctypes
import math
import os
import time

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability
from pythonfmu.enums import Fmi2Status
from pythonfmu.variables import Real

from orbatt_core.kepler import propagate_with_accel

PORTS = {ports!r}
UNITS = {units!r}
FAULT_T = {fault_t!r}


class UnitReal(Real):
    def __init__(self, name, unit, **kw):
        super().__init__(name, **kw)
        self.unit = unit

    def to_xml(self):
        node = super().to_xml()
        node.find("Real").set("unit", self.unit)
        return node


class {cls}(Fmi2Slave):
    author = "orbatt tests"
    description = "misbehaving orbit FMU: {kind}"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.vals = [p[2] for p in PORTS]
        self.ix = {{p[0]: i for i, p in enumerate(PORTS)}}
        self.nan = False
        for i, (name, causality, start, unit) in enumerate(PORTS):
            kw = dict(causality=getattr(Fmi2Causality, causality), getter=lambda i=i: self.value(i))
            if causality == "output":
                kw.update(variability=Fmi2Variability.continuous, initial=Fmi2Initial.exact)
            else:
                kw.update(setter=lambda x, i=i: self.vals.__setitem__(i, x),
                          variability=Fmi2Variability.fixed if causality == "parameter"
                          else Fmi2Variability.continuous)
            self.register_variable(UnitReal(name, unit, start=start, **kw))

    def to_xml(self, model_options=dict()):
        from xml.etree.ElementTree import Element, SubElement
        root = super().to_xml(model_options)
        ud = Element("UnitDefinitions")
        for u, exps in UNITS.items():
            SubElement(SubElement(ud, "Unit", {{"name": u}}), "BaseUnit", {{k: str(e) for k, e in exps.items()}})
        root.insert(list(root).index(root.find("CoSimulation")) + 1, ud)
        return root

    def value(self, i):
        return float("nan") if self.nan and PORTS[i][1] == "output" else self.vals[i]

    def vec(self, name):
        return tuple(self.vals[self.ix[f"{{name}}[{{k}}]"]] for k in (1, 2, 3))

    def put(self, name, xs):
        for k, x in enumerate(xs, 1):
            self.vals[self.ix[f"{{name}}[{{k}}]"]] = float(x)

    def exit_initialization_mode(self):
        {init_fault}
        self.put("r", self.vec("r0"))
        self.put("v", self.vec("v0"))

    def do_step(self, current_time, step_size):
        if current_time + step_size > FAULT_T:
            {step_fault}
        r, v = propagate_with_accel(self.vec("r"), self.vec("v"), self.vec("accel"), step_size,
                                    self.vals[self.ix["mu"]])
        self.put("r", r)
        self.put("v", v)
        return True
'''


def _ports():
    sys.path.insert(0, str(SOURCES)) if str(SOURCES) not in sys.path else None
    from orbatt_core.interfaces import KEPLER_ORBIT
    return tuple((p.name, p.causality, float(p.start), p.unit) for p in KEPLER_ORBIT)


def _units():
    from orbatt_core.units import unit_exponents
    return {u: unit_exponents(u) for u in sorted({p[3] for p in _ports()})}


def slave_source(kind):
    """Python source of the misbehaving slave ``kind`` (a key of the module docstring)."""
    init_fault = {"hang_init": "time.sleep(3600)",
                  "init_error": "self.log('faulty orbit: cannot initialise', Fmi2Status.error); "
                                "raise RuntimeError('faulty orbit: cannot initialise')"}.get(kind, "pass")
    step_fault = _FAULTS.get(kind, "") or "pass"
    cls = "Faulty" + "".join(w.capitalize() for w in kind.split("_"))
    return cls, textwrap.dedent(_TEMPLATE).format(kind=kind, cls=cls, ports=_ports(), units=_units(), fault_t=FAULT_T,
                                                  init_fault=init_fault, step_fault=step_fault)


def build_fmu_file(kind, dest):
    """Build the FMU of fault ``kind`` into folder ``dest`` (in a subprocess: pythonfmu's builder
    is run as a user would run it); return its path."""
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    cls, src = slave_source(kind)
    script = dest / f"{cls}.py"
    script.write_text(src)
    subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(script), "-d", str(dest),
                    str(SOURCES / "orbatt_core")], check=True, capture_output=True, cwd=dest)
    return dest / f"{cls}.fmu"


def strip_resources(src, dst):
    """Copy FMU ``src`` to ``dst`` without its resources/ folder."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            if not item.filename.startswith("resources/"):
                zout.writestr(item, zin.read(item.filename))
    return Path(dst)


def orbatt(*args, cwd=None, timeout=180, env=None):
    """Run the ``orbatt`` command line in a subprocess; CompletedProcess (text)."""
    e = dict(os.environ, **(env or {}))
    e.pop("PYTHONWARNINGS", None)
    return subprocess.run([sys.executable, "-m", "master.cli", *map(str, args)], cwd=cwd or ROOT,
                          capture_output=True, text=True, timeout=timeout, env=e)


def one_error_line(proc):
    """The stderr lines that start with 'orbatt: error:' (asserting there is no traceback)."""
    assert "Traceback" not in proc.stderr, proc.stderr
    return [ln for ln in proc.stderr.splitlines() if ln.startswith("orbatt: error:")]
