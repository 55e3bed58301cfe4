"""FMI cost of one attitude step (WheelRigidBody + LyapunovMRPController FMUs), broken down.

One attitude step of the master is: controller torque → attitude inputs, fmi2DoStep(attitude),
attitude state → controller inputs, fmi2DoStep(controller): 2 fmi2GetReal, 2 fmi2SetReal,
2 fmi2DoStep. The paper's algorithm makes the steps between two recorded rows (20 steps: rows
every 10 s, steps of 0.5 s) in one call, ``AttitudeLoop.steps``. The same step is timed these
ways, in one process, on the same FMU instances:

* ``master``   – ``FMISystem.attitude.steps`` over 20 steps at a time, as the algorithm calls it
  (natively one call into the master's C exchange, master/fmi/exchange.py: the six FMI calls of
  each step, made in C);
* ``master-1`` – ``FMISystem.attitude.step``, one call per step (one C call per step);
* ``native``   – the C call of 20 steps alone (no Python around it);
* ``python``   – the Python exchange (``ORBATT_EXCHANGE=python``: the six calls one by one from
  Python, each marked by the monitor's wrapper);
* ``pythonfmu`` – ``master`` on a second pair of the same FMUs instantiated with
  ``ORBATT_FMU_FAST_PATH=0`` (the life-cycle library forwards every call to pythonfmu);
* ``raw``      – the six C calls through :class:`master.fmi.fmu.FastCalls` from Python with
  preallocated arrays (no monitor);
* ``kernel``   – what the FMUs' life-cycle library calls in Python at each step: the
  controller's kernel ``outputs(x)`` and the attitude's kernel ``step(t, h, x)`` (the
  slaves' :attr:`KERNEL`), their inputs taken from the slaves' values;
* ``slave``    – the six Python methods pythonfmu's C++ layer calls on the two slave objects
  (``get_real``, ``set_real``, ``do_step``), called directly;
* ``core``     – ``CoreSystem.attitude.steps`` over 20 steps at a time: the same physics
  without FMI (Lyapunov control law, RK4, body rate).

Breakdown per step: master side = master − native (the Python around the C call: unpacking
the outputs); C exchange + life-cycle library = native − kernel (with the supervisor's call
monitor of ``orbatt run``, :mod:`master.fmi.monitor`, unless ``--unsupervised``); kernel
adapter = kernel − core; FMI cost = master − core.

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


CHUNK = 20      # steps per AttitudeLoop.steps call: rows every 10 s, steps of 0.5 s


def make_runners(fmi, core, h, others=None):
    """{name: run(n)} for the ways of stepping the attitude loop (module docstring), and for the
    attitude loops ``others`` ({name: loop}) stepped as the master's."""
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

    def chunked(steps):
        """run(n): ``steps(t0, h, k, k + CHUNK, n, t0 + n·h)`` over n steps from the shared clock."""
        def run(n):
            t0 = clock["t"]
            t1 = t0 + n * h
            for k in range(0, n, CHUNK):
                steps(t0, h, k, min(k + CHUNK, n), n, t1)
            clock["t"] = t1
        return run

    from master.engine.fmi_system import FMIAttitudeLoop
    from master.engine.topology import coupled_connections
    ploop = FMIAttitudeLoop(att, ctrl, coupled_connections(), native=False)   # same instances
    ploop.set_reference((0.2, -0.1, 0.3))

    runs = {"master": chunked(loop.steps), "master-1": stepping(loop.step)}
    if loop._ex.c_steps is not None:
        steps_fn, ctx = loop._ex.c_steps

        def native(t0, h, k, k_end, n, t1):
            if steps_fn(ctx, 0, t0, h, k, k_end, n, t1) >= 0:
                raise RuntimeError("an FMI call failed")
        runs["native"] = chunked(native)
    runs["python"] = chunked(ploop.steps)
    for name, other in (others or {}).items():
        runs[name] = chunked(other.steps)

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

    k_att, k_ctrl = so_att.kernel, so_ctrl.kernel
    a_in, c_in = so_att.kernel_inputs, so_ctrl.kernel_inputs

    def kernel(n):
        t = clock["t"]
        for _ in range(n):
            k_ctrl.outputs(c_in())
            k_att.step(t, h, a_in())
            t += h
        clock["t"] = t

    return {**runs, "raw": raw, "kernel": kernel, "slave": slave, "core": chunked(cloop.steps)}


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
    m, m1, r, s, k, c = (res[w] for w in ("master", "master-1", "raw", "slave", "kernel", "core"))
    x, p = res.get("native"), res["python"]
    print(f"attitude step, CPU time, {args.n} steps per run, best of {args.repeat}, "
          f"{'without' if args.unsupervised else 'with'} the supervisor's call monitor "
          f"(Python {platform.python_version()}, {platform.machine()}, {os.cpu_count()} CPUs)")
    print(f"master's exchange: {fmi.attitude.exchange}")
    print(f"FMI/core per step: {m / c:.2f}x;  FMI cost per step (master − core): {m - c:.1f} µs")
    print(f"{'way':<10}{'µs/step':>9}")
    for name in ("master", "master-1", "native", "python", "pythonfmu", "raw", "kernel", "slave", "core"):
        if name in res:
            print(f"{name:<10}{res[name]:>9.1f}")
    print("breakdown of the FMI cost [µs/step]:")
    if x is not None:
        print(f"  master side (master − native)                        {m - x:6.1f}")
        print(f"  C exchange + life-cycle library (native − kernel)    {x - k:6.1f}   (6 FMI calls per step, {CHUNK} steps per C call)")
    print(f"  kernel adapter (kernel − core)                       {k - c:6.1f}")
    print(f"  total (master − core)                                {m - c:6.1f}")
    print(f"one call per step (master-1 − master): {m1 - m:.1f} µs per step more")
    print("the same step on the Python exchange (ORBATT_EXCHANGE=python):")
    print(f"  FMI cost (python − core) {p - c:.1f} µs; the slaves' methods called directly (slave − core) "
          f"{s - c:.1f} µs, the six C calls from Python (raw) {r:.1f} µs")
    if x is not None:
        print(f"  the native exchange saves {p - m:.1f} µs per step (the master's step {p / m:.2f}x faster)")
    q = res["pythonfmu"]
    print("the same step with the FMUs' fast path off (ORBATT_FMU_FAST_PATH=0: every call through pythonfmu):")
    print(f"  FMI cost (pythonfmu − core) {q - c:.1f} µs; the fast path saves {q - m:.1f} µs per step")


if __name__ == "__main__":
    main()
