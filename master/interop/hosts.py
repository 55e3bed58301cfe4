"""Run the exported system (or one FMU) in other FMI masters: ecos (ecospy) and libcosim (libcosimpy).

Both are optional dependencies (``pip install '.[interop]'``; ecospy needs the
Debian package ``libtbb12``). Every function imports its master lazily.

* :func:`run_ssp_ecos`, :func:`run_ssp_libcosim` — an SSP archive from
  :func:`master.interop.ssp.export_ssp`, stepped ``n_steps`` times with the archive's
  communication step, recording variables every ``every`` steps;
* :func:`run_fmu_ecos`, :func:`run_fmu_libcosim`, :func:`run_fmu_fmpy` — one
  FMU on its own with parameter/input start values (tests compare the three);
* :func:`embedded_python_env` — environment variables with which a non-Python
  host (the ``ecos`` command line tool, ``cosim``) can run our pythonfmu FMUs.

Command line (each master in its own process, e.g. from the benchmark)::

    python -m master.interop ecos|libcosim SSP OUT.json [--steps N] [--every K]

records :func:`record_for` the archive (every chaser's variables for an exported formation).
    python -m master.interop env        # shell lines for a non-Python host

Time in libcosim is integer nanoseconds; steps are counted, never accumulated.
"""
import argparse
import json
import os
import subprocess
import sys
import sysconfig
import time
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path
from typing import Any, Mapping, Optional, Sequence, Union

from ..errors import require_extra

#: A path to an archive or an FMU.
PathLike = Union[str, Path]

#: Variables recorded by default from the exported coupled system.
DEFAULT_RECORD = tuple(
    [f"chaser.r[{k}]" for k in (1, 2, 3)] + [f"chaser.v[{k}]" for k in (1, 2, 3)]
    + [f"target.r[{k}]" for k in (1, 2, 3)] + [f"target.v[{k}]" for k in (1, 2, 3)]
    + [f"attitude.sigma[{k}]" for k in (1, 2, 3)] + [f"attitude.omega[{k}]" for k in (1, 2, 3)]
    + [f"gate.accel[{k}]" for k in (1, 2, 3)] + ["gate.firing", "gate.pointing_error"]
)


#: XML namespaces of an SSP 1.0 SystemStructure.ssd (and the OSP annotation).
SSP_NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
    "oms": "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd",
}


def read_experiment(ssp_path: PathLike) -> tuple[float, float, Optional[float]]:
    """(start time, stop time, step size) [s] of an SSP archive's DefaultExperiment.

    The step is the ``osp:FixedStepAlgorithm baseStepSize`` annotation (None when absent).
    No orbatt_core/orbatt_fmi import: a process that only runs other masters loads
    the copies shipped inside the FMUs.
    """
    with zipfile.ZipFile(ssp_path) as z:
        root = ET.fromstring(z.read("SystemStructure.ssd"))
    ns = SSP_NS
    exp = root.find(f"{{{ns['ssd']}}}DefaultExperiment")
    if exp is None:
        raise ValueError(f"{ssp_path}: no ssd:DefaultExperiment")
    stop = exp.get("stopTime")
    if stop is None:
        raise ValueError(f"{ssp_path}: ssd:DefaultExperiment has no stopTime")
    fs = exp.find(f".//{{{ns['osp']}}}FixedStepAlgorithm")
    base = fs.get("baseStepSize") if fs is not None else None
    step = float(base) if base is not None else None
    return float(exp.get("startTime", 0.0)), float(stop), step


def _archive_step(ssp_path: PathLike, step: Optional[float]) -> float:
    """[s] the step of :func:`read_experiment`, or ValueError when the archive gives none."""
    if step is None:
        raise ValueError(f"{ssp_path}: no osp:FixedStepAlgorithm baseStepSize (the communication step)")
    return step


def _split(name: str) -> tuple[str, str]:
    """(instance, variable) of ``<instance>.<variable>``; the instance may hold dots (a formation's
    ``<chaser>.<instance>``), the variable may not (no variable of our FMUs has one)."""
    inst, var = name.rsplit(".", 1)
    return inst, var


def record_for(ssp_path: PathLike) -> tuple[str, ...]:
    """Variables to record from an archive: :data:`DEFAULT_RECORD` of its one coupled system, or
    of every chaser's (``<chaser>.`` + each name) when its components are ``<chaser>.<instance>``
    (an exported formation, :func:`master.interop.ssp.export_ssp`)."""
    with zipfile.ZipFile(ssp_path) as z:
        root = ET.fromstring(z.read("SystemStructure.ssd"))
    names = [c.get("name", "") for c in root.iter(f"{{{SSP_NS['ssd']}}}Component")]
    prefixes = list(dict.fromkeys(n.rsplit(".", 1)[0] + "." for n in names if "." in n))
    return tuple(p + n for p in prefixes for n in DEFAULT_RECORD) if prefixes else DEFAULT_RECORD


def embedded_python_env(python: Optional[str] = None) -> dict[str, str]:
    """Environment for a C/C++ FMI host that loads our pythonfmu FMUs.

    The pythonfmu binary does not link libpython: it uses the Python C API of
    the process that loads it. A Python host (fmpy, ecospy, libcosimpy) has
    it; any other host needs ``LD_PRELOAD`` of the shared libpython, and
    ``PYTHONHOME`` = the *base* installation (``sys.base_prefix``; a virtual
    environment has no standard library, so never the venv itself) —
    otherwise the embedded interpreter takes the standard library of whatever
    ``python3`` is first on PATH and may crash. ``PYTHONPATH`` = the venv's
    site-packages makes its packages importable: our FMUs ship
    orbatt_core/orbatt_fmi/pythonfmu in resources/ but import numpy, which
    must come from the environment (without it pythonfmu cannot instantiate
    the slave and the host crashes).

    Parameters
    ----------
    python : str, optional
        Interpreter whose libpython to use (default: this one).

    Returns
    -------
    dict
        ``LD_PRELOAD``, ``PYTHONHOME``, ``PYTHONPATH``.
    """
    if python and Path(python).resolve() != Path(sys.executable).resolve():
        code = "import json, sys; from master.interop.hosts import embedded_python_env; print(json.dumps(embedded_python_env()))"
        env: dict[str, str] = json.loads(subprocess.check_output([python, "-c", code], text=True))
        return env
    libdir = sysconfig.get_config_var("LIBDIR")
    soname = sysconfig.get_config_var("INSTSONAME") or sysconfig.get_config_var("LDLIBRARY")
    if not sysconfig.get_config_var("Py_ENABLE_SHARED"):
        raise RuntimeError(f"{sys.executable} was built without a shared libpython "
                           f"(--enable-shared); a C/C++ host cannot load pythonfmu FMUs with it")
    return {"LD_PRELOAD": os.path.join(libdir, soname), "PYTHONHOME": sys.base_prefix,
            "PYTHONPATH": sysconfig.get_paths()["purelib"]}


# ---------------------------------------------------------------- SSP runs
def _result(names: Sequence[str], times: list[float], rows: list[list[float]], wall: float, load_wall: float,
            master: str) -> dict[str, Any]:
    """The result dict of an SSP run (what ``python -m master.interop`` writes as JSON)."""
    return {"master": master, "names": list(names), "time": times, "values": rows,
            "wall_time_s": wall, "load_time_s": load_wall}


def run_ssp_ecos(ssp_path: PathLike, n_steps: int, step_size: float, record: Sequence[str] = DEFAULT_RECORD,
                 every: int = 1, parameter_set: str = "initialValues", log_level: str = "warn") -> dict[str, Any]:
    """Run an SSP archive in ecos; returns a dict (``names``, ``time`` [s], ``values`` rows, wall times).

    ecos does not read the step from the archive: ``step_size`` [s] is passed
    to it (take it from :func:`master.interop.ssp.read_experiment`). The parameter
    set must be named to be applied.
    """
    require_extra("interop", "running an SSP archive in ecos", "ecospy")
    from ecospy import EcosSimulation
    from ecospy.lib import EcosLib
    EcosLib.set_log_level(log_level)
    t0 = time.perf_counter()
    sim = EcosSimulation(ssp_path=str(ssp_path), step_size=float(step_size))
    try:
        ok = sim.init(parameter_set=parameter_set)
        if ok is False:
            raise RuntimeError(f"ecos: init failed: {EcosLib.get_last_error()}")
        ids = ["::".join(_split(n)) for n in record]
        get = sim.get_real
        load = time.perf_counter() - t0
        t1 = time.perf_counter()
        times, rows = [0.0], [[get(i) for i in ids]]
        k = 0
        while k < n_steps:
            m = min(every, n_steps - k)
            sim.step(m)
            k += m
            times.append(k * step_size)
            rows.append([get(i) for i in ids])
        wall = time.perf_counter() - t1
        sim.terminate()
    finally:
        sim.free()
    return _result(record, times, rows, wall, load, "ecos")


def run_ssp_libcosim(ssp_path: PathLike, n_steps: int, record: Sequence[str] = DEFAULT_RECORD,
                     every: int = 1) -> dict[str, Any]:
    """Run an SSP archive in libcosim (step from the archive's OSP annotation); same result dict."""
    require_extra("interop", "running an SSP archive in libcosim", "libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    log_output_level(CosimLogLevel.WARNING)
    step = _archive_step(ssp_path, read_experiment(ssp_path)[2])
    t0 = time.perf_counter()
    ex = CosimExecution.from_ssp_file(str(ssp_path))
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    idx = {s.name.decode(): s.index for s in ex.slave_infos()}
    refs: dict[str, dict[str, int]] = {}
    for name in record:
        inst, var = _split(name)
        if inst not in refs:
            refs[inst] = {v.name.decode(): v.reference for v in ex.slave_variables(idx[inst])}
    groups: dict[str, tuple[list[int], list[int]]] = {}
    for j, name in enumerate(record):
        inst, var = _split(name)
        groups.setdefault(inst, ([], []))
        groups[inst][0].append(j)
        groups[inst][1].append(refs[inst][var])

    def snapshot() -> list[float]:
        row = [0.0] * len(record)
        for inst, (js, vrs) in groups.items():
            for j, x in zip(js, obs.last_real_values(idx[inst], vrs)):
                row[j] = x
        return row

    load = time.perf_counter() - t0
    t1 = time.perf_counter()
    # the first step initialises the execution; the observer has values from then on
    times: list[float] = []
    rows: list[list[float]] = []
    k = 0
    first = True
    while k < n_steps:
        m = 1 if first else min(every - k % every, n_steps - k)
        if not ex.step(m):
            from libcosimpy._internal import get_last_error_message
            raise RuntimeError(f"libcosim: step failed at step {k}: {get_last_error_message()}")
        k += m
        if first or k % every == 0 or k == n_steps:
            times.append(ex.status().current_time / 1e9)
            rows.append(snapshot())
        first = False
    wall = time.perf_counter() - t1
    if times and abs(times[-1] - n_steps * step) > 1e-6:
        raise RuntimeError(f"libcosim: time {times[-1]} s after {n_steps} steps of {step} s")
    return _result(record, times, rows, wall, load, "libcosim")


# ---------------------------------------------------------------- one FMU
def _variables(fmu_path: PathLike) -> dict[str, Any]:
    """The FMU's model variables by name (fmpy's ScalarVariable)."""
    from fmpy import read_model_description
    md = read_model_description(str(fmu_path))
    return {v.name: v for v in md.modelVariables}


def run_fmu_fmpy(fmu_path: PathLike, start_values: Mapping[str, float], outputs: Sequence[str], step: float,
                 n_steps: int) -> dict[str, list[float]]:
    """One FMU in fmpy (``simulate_fmu``); ``{name: [value at t = 0, h, ..., n·h]}`` for each output."""
    from fmpy import simulate_fmu
    r = simulate_fmu(str(fmu_path), start_time=0.0, stop_time=n_steps * step, step_size=step,
                     output_interval=step, start_values=dict(start_values), output=list(outputs),
                     fmi_call_logger=None)
    out = {n: [float(x) for x in r[n]] for n in outputs}
    out["time"] = [float(x) for x in r["time"]]
    return out


def run_fmu_ecos(fmu_path: PathLike, start_values: Mapping[str, float], outputs: Sequence[str], step: float,
                 n_steps: int, instance: str = "model") -> dict[str, list[float]]:
    """One FMU in ecos: start values as a parameter set applied at initialisation."""
    require_extra("interop", "running an FMU in ecos", "ecospy")
    from ecospy import EcosSimulation, EcosSimulationStructure
    from ecospy.lib import EcosLib
    EcosLib.set_log_level("warn")
    variables = _variables(fmu_path)
    ss = EcosSimulationStructure()
    ss.add_model(instance, str(fmu_path))
    params: dict[str, Union[bool, float]] = {}
    for n, x in start_values.items():
        params[f"{instance}::{n}"] = bool(x) if variables[n].type == "Boolean" else float(x)
    if params:
        ss.add_parameter_set("start", params)
    sim = EcosSimulation(structure=ss, step_size=float(step))
    try:
        sim.init(parameter_set="start" if params else None)
        out = {n: [sim.get_real(f"{instance}::{n}")] for n in outputs}
        times = [0.0]
        for k in range(1, n_steps + 1):
            sim.step(1)
            times.append(k * step)
            for n in outputs:
                out[n].append(sim.get_real(f"{instance}::{n}"))
        sim.terminate()
    finally:
        sim.free()
    out["time"] = times
    return out


def run_fmu_libcosim(fmu_path: PathLike, start_values: Mapping[str, float], outputs: Sequence[str], step: float,
                     n_steps: int, instance: str = "model") -> dict[str, list[float]]:
    """One FMU in libcosim: start values as initial values; outputs from a last-value observer."""
    require_extra("interop", "running an FMU in libcosim", "libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave
    log_output_level(CosimLogLevel.WARNING)
    variables = _variables(fmu_path)
    ex = CosimExecution.from_step_size(round(step * 1e9))
    slave = CosimLocalSlave(fmu_path=str(fmu_path), instance_name=instance)
    i = ex.add_local_slave(slave)
    for n, x in start_values.items():
        v = variables[n]
        ok = (ex.boolean_initial_value(i, v.valueReference, bool(x)) if v.type == "Boolean"
              else ex.real_initial_value(i, v.valueReference, float(x)))
        if not ok:
            raise RuntimeError(f"libcosim: cannot set the initial value of {n}")
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    vrs = [variables[n].valueReference for n in outputs]
    out: dict[str, list[float]] = {n: [] for n in outputs}
    times: list[float] = []
    for k in range(1, n_steps + 1):
        if not ex.step(1):
            raise RuntimeError(f"libcosim: step {k} failed")
        times.append(ex.status().current_time / 1e9)
        for n, x in zip(outputs, obs.last_real_values(i, vrs)):
            out[n].append(x)
    out["time"] = times
    return out


# ---------------------------------------------------------------- command line
def main(argv: Optional[Sequence[str]] = None) -> int:
    """``python -m master.interop``: run an SSP archive in ecos or libcosim, or print the host environment."""
    p = argparse.ArgumentParser(prog="python -m master.interop", description=(__doc__ or "").split("\n\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    for name in ("ecos", "libcosim"):
        s = sub.add_parser(name, help=f"run an SSP archive in {name}")
        s.add_argument("ssp")
        s.add_argument("out", help="JSON file for the recorded values")
        s.add_argument("--steps", type=int, help="number of steps (default: the archive's span)")
        s.add_argument("--every", type=int, default=20, help="record every K steps")
    sub.add_parser("env", help="print shell lines that let a C/C++ host run the pythonfmu FMUs")
    a = p.parse_args(argv)
    from ..fmi.fmu import install_exit_workaround   # fmpy (heavy): loaded when a master is run only
    install_exit_workaround()   # the hosts load pythonfmu FMUs in this process
    if a.cmd == "env":
        for k, v in embedded_python_env().items():
            print(f"export {k}={v}")
        return 0
    start, stop, archive_step = read_experiment(a.ssp)
    step = _archive_step(a.ssp, archive_step)
    n = a.steps if a.steps else round((stop - start) / step)
    record = record_for(a.ssp)
    if a.cmd == "ecos":
        res = run_ssp_ecos(a.ssp, n, step, record=record, every=a.every)
    else:
        res = run_ssp_libcosim(a.ssp, n, record=record, every=a.every)
    Path(a.out).write_text(json.dumps(res))
    print(f"{a.cmd}: {n} steps of {step} s in {res['wall_time_s']:.2f} s (+ {res['load_time_s']:.2f} s loading)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
