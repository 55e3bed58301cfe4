"""FMI overhead per communication step: each paper FMU through fmpy vs the same core call.

For every FMU, one communication step is: set its inputs, fmi2DoStep, get its
outputs. It is timed four ways, interleaved, in CPU time of this process
(``time.process_time``: on a shared machine the wait for a core is not the cost):

* ``fmpy``   – FMU2Slave.setReal / doStep / getReal (fmpy's high-level calls:
  they build the value-reference and value arrays at every call);
* ``public`` – fmpy's public low-level calls FMU2Slave.fmi2SetReal / fmi2DoStep /
  fmi2GetReal with value-reference and value arrays built once;
* ``fast``   – the same three C functions through :class:`master.fmi.fmu.FastCalls`
  (the master's fast path) with the same arrays: ``public − fast`` is what the
  fast path buys per step;
* ``direct`` – the physics-core function the slave calls (no FMI), e.g.
  kepler.propagate_with_accel or attitude.integrate.

Run:  python benchmarks/bench_fmi_overhead.py [--n 3000] [--repeat 15]
"""
import argparse
import ctypes
import math
import platform
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

import numpy as np  # noqa: E402
from fmpy import calloc, extract, free, read_model_description  # noqa: E402
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,  # noqa: E402
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2Real, fmi2ValueReference)

from master.fmi.fmu import FastCalls, install_exit_workaround  # noqa: E402
from orbatt_core import attitude  # noqa: E402
from orbatt_core.lyapunov_mrp import lyapunov_control  # noqa: E402
from orbatt_core.frames import coe2rv  # noqa: E402
from orbatt_core.guidance import naasz_hall  # noqa: E402
from orbatt_core.kepler import propagate_with_accel  # noqa: E402

MU = 3.986004418e14
TARGET = (6823e3, 0.01, math.radians(28), math.radians(135), math.radians(90), 0.0)
CHASER = TARGET[:5] + (-2.0 / 6823.0,)
INERTIA = ((1.5, 0.05, 0.0), (0.05, 1.7, 0.1), (0.0, 0.1, 2.0))
WHEEL_IS = (0.005, 0.005, 0.005)
EYE = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


from bench_attitude_step import best_of  # noqa: E402  (one timing loop for the benchmarks)


def vec(name):
    return [f"{name}[{k}]" for k in (1, 2, 3)]


class Bench:
    """One FMU instance, its step inputs/outputs and the equivalent direct core call."""

    def __init__(self, model, fmu_path, workdir, params, inputs, outputs, step, direct):
        self.model = model
        md = read_model_description(str(fmu_path))
        d = extract(str(fmu_path), str(workdir / model))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        cb = fmi2CallbackFunctions()
        self.errors = []
        cb.logger = fmi2CallbackLoggerTYPE(
            lambda env, inst, status, cat, msg: self.errors.append(msg.decode()) if status >= 2 else None)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._cb = cb
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                             instanceName=model)
        self.fmu.instantiate(callbacks=cb)
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        names, values = zip(*params.items()) if params else ((), ())
        if names:
            self.fmu.setReal([self.vr[n] for n in names], list(values))
        self.fmu.exitInitializationMode()
        self.in_vr = [self.vr[n] for n in inputs]
        self.in_values = [float(x) for x in inputs.values()]
        self.out_vr = [self.vr[n] for n in outputs]
        self.step = step
        self.direct = direct
        self.t = 0.0

    def run_fmpy(self, n):
        f, ivr, ival, ovr, h = self.fmu, self.in_vr, self.in_values, self.out_vr, self.step
        t = self.t
        for _ in range(n):
            f.setReal(ivr, ival)
            f.doStep(t, h)
            f.getReal(ovr)
            t += h
        self.t = t

    def _arrays(self):
        ni, no = len(self.in_vr), len(self.out_vr)
        return (ni, (fmi2ValueReference * ni)(*self.in_vr), (fmi2Real * ni)(*self.in_values),
                no, (fmi2ValueReference * no)(*self.out_vr), (fmi2Real * no)())

    def run_public(self, n):
        f, c = self.fmu, self.fmu.component
        set_real, do_step, get_real = f.fmi2SetReal, f.fmi2DoStep, f.fmi2GetReal
        ni, ivr, ival, no, ovr, oval = self._arrays()
        h = self.step
        t = self.t
        for _ in range(n):       # each raises FMICallException on a failed status
            set_real(c, ivr, ni, ival)
            do_step(c, t, h, 1)
            get_real(c, ovr, no, oval)
            t += h
        self.t = t

    def run_fast(self, n):
        fast = FastCalls(self.fmu.dll)
        set_real, do_step, get_real = fast.set_real, fast.do_step, fast.get_real
        c = ctypes.c_void_p(self.fmu.component)
        ni, ivr, ival, no, ovr, oval = self._arrays()
        ni, no = ctypes.c_size_t(ni), ctypes.c_size_t(no)
        h = self.step
        t = self.t
        for _ in range(n):
            if set_real(c, ivr, ni, ival) > 1 or do_step(c, t, h, 1) > 1 or get_real(c, ovr, no, oval) > 1:
                raise RuntimeError(f"{self.model}: FMI call failed")
            t += h
        self.t = t

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


def make_benches(paths, workdir):
    rt, vt = (tuple(float(x) for x in a) for a in coe2rv(TARGET, MU))
    rc, vc = (tuple(float(x) for x in a) for a in coe2rv(CHASER, MU))
    accel = (1e-4, -2e-4, 5e-5)
    benches = []

    # --- KeplerOrbit: one 10 s coast with a held thrust acceleration
    state = {"r": rc, "v": vc}

    def kepler_direct(n):
        r, v = state["r"], state["v"]
        for _ in range(n):
            r, v = propagate_with_accel(r, v, accel, 10.0, MU)
        state["r"], state["v"] = r, v

    benches.append(Bench("KeplerOrbit", paths["KeplerOrbit"], workdir,
                         dict(zip(vec("r0") + vec("v0"), rc + vc)), dict(zip(vec("accel"), accel)),
                         vec("r") + vec("v"), 10.0, kepler_direct))

    # --- NaaszHallGuidance: command from chaser and target states (automatic gains, K_n = 0.05)
    def guidance_direct(n):
        for _ in range(n):
            out = naasz_hall(rc, vc, rt, vt, MU, t_thrust=100.0, k_n=0.05)
            tuple(out.accel_n)

    benches.append(Bench("NaaszHallGuidance", paths["NaaszHallGuidance"], workdir, {},
                         dict(zip(vec("chaser_r") + vec("chaser_v") + vec("target_r") + vec("target_v"),
                                  rc + vc + rt + vt)),
                         vec("accel_cmd"), 10.0, guidance_direct))

    # --- WheelRigidBody: one 0.5 s attitude step (max_substep 0.5 s: one RK4 step)
    body = attitude.make_wheel_body(INERTIA, WHEEL_IS, EYE)
    h_b0, h_a0 = attitude.initial_momenta(body, (0.01, -0.02, 0.03), (0.0, 0.0, 0.0))
    att = {"s": (0.3, -0.4, 0.5), "hb": h_b0, "ha": h_a0}
    # torque-free (a held wheel torque would spin the body up over 10⁴ s); RK4 work is the same
    g_a, g_e = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)

    def wheel_direct(n):
        s, hb, ha = att["s"], att["hb"], att["ha"]
        for _ in range(n):
            s, hb, ha = attitude.integrate(body, s, hb, ha, g_a, g_e, 0.5, 0.5)
            attitude.body_rate(body, hb, ha)
        att["s"], att["hb"], att["ha"] = s, hb, ha

    benches.append(Bench("WheelRigidBody", paths["WheelRigidBody"], workdir,
                         dict(zip(vec("sigma0") + vec("omega0"), (0.3, -0.4, 0.5, 0.01, -0.02, 0.03)),
                              max_substep=0.5),
                         dict(zip(vec("wheel_torque"), g_a)),
                         vec("sigma") + vec("omega") + vec("h_body") + vec("h_wheel"), 0.5, wheel_direct))

    # --- LyapunovMRPController: wheel torques from the measured state (saturating)
    cbody = attitude.make_wheel_body(INERTIA, WHEEL_IS, EYE, need_axis_inverse=True)
    meas = dict(zip(vec("sigma") + vec("omega") + vec("h_body") + vec("h_wheel"),
                    (0.3, -0.4, 0.5, 0.01, -0.02, 0.03) + tuple(h_b0) + tuple(h_a0)))

    def controller_direct(n):
        s, w = (0.3, -0.4, 0.5), (0.01, -0.02, 0.03)
        for _ in range(n):
            lyapunov_control(cbody, 1.0, 2.0, s, w, h_b0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                             (0.0, 0.0, 0.0), 0.1, True)

    benches.append(Bench("LyapunovMRPController", paths["LyapunovMRPController"], workdir, {}, meas,
                         vec("wheel_torque"), 0.5, controller_direct))
    return benches


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=3000, help="communication steps per timing run")
    ap.add_argument("--repeat", type=int, default=15, help="timing rounds (the best run of each way is kept)")
    args = ap.parse_args(argv)
    install_exit_workaround()

    from master.fmi.build import build_all
    models = ("KeplerOrbit", "NaaszHallGuidance", "WheelRigidBody", "LyapunovMRPController")
    paths = {Path(p).stem: Path(p) for p in build_all(models=models, report=lambda *_: None)}
    workdir = Path(tempfile.mkdtemp(prefix="orbatt_bench_"))
    benches = make_benches(paths, workdir)
    try:
        rows = []
        for b in benches:
            t = best_of({"fmpy": b.run_fmpy, "public": b.run_public, "fast": b.run_fast, "direct": b.direct},
                        args.n, args.repeat)
            if b.errors:
                raise RuntimeError(f"{b.model}: {b.errors[-1]}")
            rows.append((b.model, len(b.in_vr), len(b.out_vr), t))
    finally:
        for b in benches:
            b.close()
        shutil.rmtree(workdir, ignore_errors=True)

    print(f"orbatt FMI overhead, CPU time, {args.n} communication steps per run, best of {args.repeat} "
          f"(Python {platform.python_version()}, numpy {np.__version__}, {platform.machine()})")
    print("one step = set inputs + fmi2DoStep + get outputs; direct = the core call alone")
    head = (f"{'FMU':<23}{'in':>4}{'out':>4}{'fmpy':>8}{'public':>8}{'fast':>8}{'direct':>8}"
            f"{'public−fast':>13}{'FMI cost':>10}   [µs per step]")
    print(head)
    print("-" * len(head))
    for model, ni, no, t in rows:
        print(f"{model:<23}{ni:>4}{no:>4}{t['fmpy']:>8.1f}{t['public']:>8.1f}{t['fast']:>8.1f}{t['direct']:>8.1f}"
              f"{t['public'] - t['fast']:>13.2f}{t['fast'] - t['direct']:>10.1f}")
    print("public−fast: what FastCalls buys over fmpy's public low-level calls (3 calls per step);")
    print("FMI cost = fast − direct: pythonfmu's C++/Python call boundary and the slave's variable handling.")


if __name__ == "__main__":
    main()
