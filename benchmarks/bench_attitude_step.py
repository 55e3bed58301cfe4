"""FMI cost of one attitude step (WheelRigidBody + LyapunovMRPController FMUs), broken down.

One attitude step of the master (``FMIAttitudeLoop.step``) is: controller
torque → attitude inputs, fmi2DoStep(attitude), attitude state → controller
inputs, fmi2DoStep(controller): 2 fmi2GetReal, 2 fmi2SetReal, 2 fmi2DoStep.
The same step is timed five ways, in one process, on the same FMU instances:

* ``master``  – ``FMISystem.attitude.step(t, h)``: what the algorithms call (its six
  FMI calls made by one call into the master's C exchange, master/fmi/exchange.py);
* ``native``  – that one C call alone (no Python around it);
* ``python``  – the same step on the Python exchange (``ORBATT_EXCHANGE=python``:
  the six calls one by one from Python, each marked by the monitor's wrapper);
* ``raw``     – the six C calls alone through :class:`master.fmi.fmu.FastCalls`
  with preallocated arrays (no master Python code around them, no monitor);
* ``pythonfmu`` – ``master`` on a second pair of the same FMUs instantiated with
  ``ORBATT_FMU_FAST_PATH=0`` (the life-cycle library forwards every call to pythonfmu);
* ``slave``   – the six Python methods pythonfmu's C++ layer calls on the two
  slave objects (``get_real``, ``set_real``, ``do_step``), called directly;
* ``core``    – ``CoreSystem.attitude.step(t, h)``: the same physics without FMI
  (Lyapunov control law, RK4, body rate);
* and the slave physics it contains (the same core calls).

Breakdown per step: master side = master − native (the Python around the C call:
unpacking the outputs); C exchange + pythonfmu crossing = native − slave (with the
supervisor's call monitor of ``orbatt run``, :mod:`master.fmi.monitor`, unless
``--unsupervised``); slave adapter = slave − core; FMI cost = master − core. For the
Python exchange: master side = python − raw, ctypes + crossing = raw − slave.

Run:  python benchmarks/bench_attitude_step.py [--n 2000] [--repeat 25]
"""
import argparse
import gc
import math
import os
import platform
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def best_of(runs, n, repeat):
    """{name: best mean CPU time per call [µs]}: ``repeat`` rounds, each running every way for
    ``n`` calls in turn (interleaved, so that a busy machine slows all ways alike).

    CPU time of this process (``time.process_time``), not wall time: on a shared machine
    the time spent waiting for a core is not the cost of the code.
    """
    for fn in runs.values():
        fn(min(n, 500))                     # warm-up
    best = dict.fromkeys(runs, math.inf)
    for _ in range(repeat):
        for name, fn in runs.items():
            t0 = time.process_time()
            fn(n)
            best[name] = min(best[name], (time.process_time() - t0) / n)
    return {name: b * 1e6 for name, b in best.items()}


def _slave_object(model, instance):
    """The Python slave object pythonfmu created for ``instance`` (it lives in this interpreter)."""
    for obj in gc.get_objects():
        if type(obj).__name__ == model and getattr(obj, "instance_name", None) == instance:
            return obj
    raise RuntimeError(f"no {model} slave object for instance {instance!r}")


def make_runners(fmi, core, h, others=None):
    """{name: run(n)} for the master, raw, slave and core ways of stepping the attitude loop, and
    for the attitude loops ``others`` ({name: loop}) stepped as the master's."""
    loop, cloop = fmi.attitude, core.attitude
    att, ctrl = loop.att, loop.ctrl
    clock = {"t": 0.0}

    def stepping(step):
        """run(n): ``step(t, h)`` n times on the shared clock."""
        def run(n):
            t = clock["t"]
            for _ in range(n):
                step(t, h)
                t += h
            clock["t"] = t
        return run

    from master.engine.fmi_system import FMIAttitudeLoop
    from master.engine.topology import coupled_connections
    ploop = FMIAttitudeLoop(att, ctrl, coupled_connections(), native=False)   # same instances
    ploop.set_reference((0.2, -0.1, 0.3))

    runs = {"master": stepping(loop.step)}
    if loop._ex.c_call is not None:
        fn, (ops, start, count), (mon, stop) = loop._ex.c_call

        def native(t, h):
            if fn(ops, start, count, t, h, mon, stop) >= 0:
                raise RuntimeError("an FMI call failed")
        runs["native"] = stepping(native)
    runs["python"] = stepping(ploop.step)
    for name, other in (others or {}).items():
        runs[name] = stepping(other.step)
    core_run = stepping(cloop.step)

    # the raw calls: same value references as the links, one shared array per link
    import ctypes
    from fmpy.fmi2 import fmi2Real, fmi2ValueReference

    def vrs(fmu, names):
        return (fmi2ValueReference * len(names))(*[fmu.vr[x] for x in names])
    v3 = lambda name: [f"{name}[{k}]" for k in (1, 2, 3)]
    state = v3("sigma") + v3("omega") + v3("h_body") + v3("h_wheel")
    t_src, t_dst, s_vr = vrs(ctrl, v3("wheel_torque")), vrs(att, v3("wheel_torque")), vrs(att, state)
    s_dst = vrs(ctrl, state)
    tb, sb = (fmi2Real * 3)(), (fmi2Real * 12)()
    ac, cc = ctypes.c_void_p(att._c), ctypes.c_void_p(ctrl._c)
    n3, n12 = ctypes.c_size_t(3), ctypes.c_size_t(12)
    from master.fmi.fmu import FastCalls
    afast, cfast = FastCalls(att._slave.dll), FastCalls(ctrl._slave.dll)   # not wrapped by the monitor

    def raw(n):
        t = clock["t"]
        cg, cs, cd = cfast.get_real, cfast.set_real, cfast.do_step
        ag, as_, ad = afast.get_real, afast.set_real, afast.do_step
        for _ in range(n):
            if (cg(cc, t_src, n3, tb) | as_(ac, t_dst, n3, tb) | ad(ac, t, h, 1)
                    | ag(ac, s_vr, n12, sb) | cs(cc, s_dst, n12, sb) | cd(cc, t, h, 1)) > 1:
                raise RuntimeError("an FMI call failed")
            t += h
        clock["t"] = t

    so_att, so_ctrl = _slave_object("WheelRigidBody", att.name), _slave_object("LyapunovMRPController", ctrl.name)
    lt_src, lt_dst, ls_vr, ls_dst = list(t_src), list(t_dst), list(s_vr), list(s_dst)

    def slave(n):
        t = clock["t"]
        for _ in range(n):
            g = so_ctrl.get_real(lt_src)
            so_att.set_real(lt_dst, g)
            so_att.do_step(t, h)
            y = so_att.get_real(ls_vr)
            so_ctrl.set_real(ls_dst, y)
            so_ctrl.do_step(t, h)
            t += h
        clock["t"] = t

    return {**runs, "raw": raw, "slave": slave, "core": core_run}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=2000, help="attitude steps per timing run")
    ap.add_argument("--repeat", type=int, default=25, help="timing rounds (the best run of each way is kept)")
    ap.add_argument("--unsupervised", action="store_true",
                    help="without the supervisor's call monitor (orbatt run has it: master.fmi.monitor)")
    args = ap.parse_args(argv)
    import tempfile
    from master.fmi import monitor
    if not args.unsupervised:
        # as in `orbatt run`'s supervised child: every FMI call marks itself in the status record
        status = Path(tempfile.mkdtemp(prefix="orbatt_bench_")) / "status"
        monitor.open_status(status, create=True)
        monitor.activate(status)

    from master.config.scenario import load_scenario
    from master.engine.system import open_system
    from master.fmi.fmu import install_exit_workaround
    install_exit_workaround()
    # attitude-only scenario: both FMUs, the paper's inertia, gains and 0.5 s step;
    # the reference keeps changing so that the controller does real work (no rest state)
    sc = load_scenario(ROOT / "scenarios" / "paper_attitude_only.toml")
    h = sc.run.attitude_step_s
    fmi, core = open_system(sc, backend="fmi"), open_system(sc, backend="core")
    # the same FMUs with the life-cycle library's fast path off (every call through pythonfmu)
    os.environ["ORBATT_FMU_FAST_PATH"] = "0"
    try:
        slow = open_system(sc, backend="fmi")
    finally:
        del os.environ["ORBATT_FMU_FAST_PATH"]
    try:
        for loop in (fmi.attitude, core.attitude, slow.attitude):
            loop.set_reference((0.2, -0.1, 0.3))
        runs = make_runners(fmi, core, h, others={"pythonfmu": slow.attitude})
        res = best_of(runs, args.n, args.repeat)
    finally:
        fmi.close()
        slow.close()
    m, r, s, c = res["master"], res["raw"], res["slave"], res["core"]
    x, p = res.get("native"), res["python"]
    print(f"attitude step, CPU time, {args.n} steps per run, best of {args.repeat}, "
          f"{'without' if args.unsupervised else 'with'} the supervisor's call monitor "
          f"(Python {platform.python_version()}, {platform.machine()}, {os.cpu_count()} CPUs)")
    print(f"master's exchange: {fmi.attitude.exchange}")
    print(f"FMI/core per step: {m / c:.2f}x;  FMI cost per step (master − core): {m - c:.1f} µs")
    print(f"{'way':<10}{'µs/step':>9}")
    for name in ("master", "native", "python", "pythonfmu", "raw", "slave", "core"):
        if name in res:
            print(f"{name:<10}{res[name]:>9.1f}")
    print("breakdown of the FMI cost [µs/step]:")
    if x is not None:
        print(f"  master side (master − native)                  {m - x:7.1f}")
        print(f"  C exchange + crossing into the slaves (native − slave) {x - s:5.1f}   (6 calls, one ctypes call)")
    else:
        print(f"  master side (master − raw)                     {m - r:7.1f}")
        print(f"  ctypes + pythonfmu C++ crossing (raw − slave)  {r - s:7.1f}   (6 calls)")
    print(f"  slave adapter (slave − core)                   {s - c:7.1f}")
    print(f"  total (master − core)                          {m - c:7.1f}")
    print("the same step on the Python exchange (ORBATT_EXCHANGE=python):")
    print(f"  FMI cost (python − core) {p - c:.1f} µs: master side (python − raw) {p - r:.1f}, "
          f"ctypes + crossing (raw − slave) {r - s:.1f}, slave adapter {s - c:.1f}")
    if x is not None:
        print(f"  the native exchange saves {p - m:.1f} µs per step (the master's step {p / m:.2f}x faster)")
    q = res["pythonfmu"]
    print("the same step with the FMUs' fast path off (ORBATT_FMU_FAST_PATH=0: every call through pythonfmu):")
    print(f"  FMI cost (pythonfmu − core) {q - c:.1f} µs; the fast path saves {q - m:.1f} µs per step")

if __name__ == "__main__":
    main()
