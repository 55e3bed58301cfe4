"""Benchmark: the attitude-only loop in Basilisk and in orbatt, side by side, same trajectory.

    python benchmarks/bench_basilisk.py [--repeat 2] [--duration 89741.6] [--bsk-python PATH]

The work is ``orbatt run paper_attitude_only --set run.duration_s=89741.6 --no-plot``:
16 orbits of the coupled scenario's target (89,742 s), a rigid body with three balanced
momentum wheels, the Lyapunov MRP law g_a = A⁻¹(h_B × ω + k1 σ + k2 ω) sampled every 0.5 s
and held, RK4 at that step, per-wheel torques clipped at ±torque_max. All numbers are read
from the scenario file (``master.config``), so both sides run what orbatt runs.

The same loop in Basilisk (bsk, the optional extra ``pip install -e '.[peers]'``), set up as in
Basilisk's example ``examples/scenarioAttitudeFeedbackRW.py`` (one task, message recorders) but
without gravity, navigation errors or jitter:

* ``spacecraft.Spacecraft`` (RK4, Basilisk's default integrator) whose hub inertia is
  the paper's total I (wheels included), with three ``BalancedWheels`` from
  ``simIncludeRW.rwFactory`` (type ``custom``, Js = I_s) along the columns of A, at the
  hub's centre of mass, starting at the scenario's wheel speeds.
* ``simpleNav`` (no noise) → ``attTrackingError`` against σ_R = 0 (a constant
  ``AttRefMsg``) → ``mrpFeedback`` with K = k1, P = k2, no integral term, and
  ``controlLawType = 1`` (the gyroscopic term ω × H with the body rate ω, not the
  reference rate), with the vehicle configuration J = I − A I_s Aᵀ and the wheels'
  speeds, so that H = Jω + Σ Js(Ω + ĝ_sᵀω)ĝ_s = h_B → ``rwMotorTorque`` (all three
  body axes) → the wheels, which clip at u_max = torque_max.
* One 0.5 s task; the wheels and the hub run first, so each step integrates with the
  command computed from the state at its start, as orbatt's zero-order hold.
* Recorders on the spacecraft state (σ_B/N, ω_B/N) at every step, kept in memory.

Each round runs three processes, in turn: the Basilisk script (this file with
``--basilisk-child``: Python start-up, Basilisk's imports, set-up, the simulation, the
10 s samples written as JSON), ``python -m master.cli run paper_attitude_only --set
run.duration_s=… --no-plot --no-progress`` through the FMUs (start-up, the supervised child,
FMU loading, results.csv with a row every 1 s), and the same with ``--backend core``. For each:
the wall time of the whole process, its CPU time (``getrusage`` of the children) and the
simulation alone (Basilisk: around ``ExecuteSimulation``; orbatt: the manifest's
``wall_time_s``, the stepping loop with its writing of results.csv). Best of ``--repeat``
rounds by each figure, and the ratios orbatt / Basilisk of those bests; then each round's
own ratio of the whole-process walls and their median (on a shared machine the speed
changes within seconds, so one round's ratio can be far off).

Agreement: σ_B/N and ω_B/N every 10 s, Basilisk against orbatt, through the FMUs and on
the core, must agree to ``--tolerance`` (1e-12) in every component, else the benchmark
exits with status 1 and says where. orbatt's side is a second run of the same scenario in
this process that keeps the full-precision values (results.csv has 10 significant digits);
its results.csv must be byte-identical to the timed process's. Not a test: the timings depend
on the machine; ``tests/system/test_basilisk.py`` checks the agreement over a short run.
"""
import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_coupled import ROOT, run_process  # noqa: E402  (the same timed child process)

SCENARIO = "paper_attitude_only"
#: [s] 16 orbits of paper_coupled's target (the benchmark's work)
DURATION_S = 89741.6
#: [s] the agreement check's sampling
SAMPLE_S = 10.0
TOLERANCE = 1e-12


# ----------------------------------------------------------------------------- orbatt side

def loop_parameters(scenario=SCENARIO, duration_s=DURATION_S):
    """The loop's numbers as orbatt reads them from the scenario (JSON-ready), for Basilisk."""
    sys.path.insert(0, str(ROOT))
    from master.config.scenario import load_scenario
    sc = load_scenario(ROOT / "scenarios" / f"{scenario}.toml", [f"run.duration_s={duration_s!r}"])
    a, c, r = sc.attitude, sc.controller, sc.run
    if any(x != 0.0 for x in c.sigma_ref):
        raise SystemExit(f"{scenario}: the Basilisk loop regulates to sigma_ref = 0, "
                         f"the scenario has {list(c.sigma_ref)}")
    if a.max_substep_s < r.attitude_step_s:
        raise SystemExit(f"{scenario}: Basilisk takes one RK4 step per task step; the scenario has "
                         f"max_substep_s {a.max_substep_s} < attitude_step_s {r.attitude_step_s}")
    return {"inertia": [list(row) for row in a.inertia_kg_m2], "wheel_inertia": list(a.wheel_inertia_kg_m2),
            "axis": [list(row) for row in a.wheel_axis], "sigma0": list(a.sigma0),
            "omega0": list(a.omega0_rad_s), "wheel_speed0": list(a.wheel_speed0_rad_s),
            "k1": c.k1_N_m, "k2": c.k2_N_m_s,
            "torque_max": c.torque_max_N_m if c.saturate else -1.0,
            "step_s": r.attitude_step_s, "duration_s": r.duration_s, "sample_s": SAMPLE_S,
            "control_law_type": 1}


def orbatt_trajectory(out, scenario=SCENARIO, duration_s=DURATION_S, backend="fmi"):
    """(t, σ, ω) every SAMPLE_S of an orbatt run in this process, at full precision.

    The run is the scenario's own (system, algorithm and Recorder, which writes
    ``out/results.csv`` as ``orbatt run`` does); the Recorder only also keeps σ, ω."""
    sys.path.insert(0, str(ROOT))
    from master.config.scenario import load_scenario
    from master.engine.algorithms import algorithm_for
    from master.engine.system import open_system
    from master.output.results import Recorder

    samples = []

    class Keep(Recorder):
        def row(self, t, orbits=None, attitude=None, **kw):
            if attitude is not None and math.remainder(t, SAMPLE_S) == 0.0:
                samples.append((t, tuple(attitude.sigma), tuple(attitude.omega)))
            super().row(t, orbits, attitude, **kw)

    sc = load_scenario(ROOT / "scenarios" / f"{scenario}.toml", [f"run.duration_s={duration_s!r}"])
    system = open_system(sc, backend=backend)
    try:
        with Keep(out, False, True, sc.spacecraft.mass_kg) as rec:
            algorithm_for(sc)(sc, rec).run(system)
    finally:
        system.close()
    return samples


def orbatt_process(out, backend, scenario=SCENARIO, duration_s=DURATION_S):
    """{"wall", "cpu", "sim"} of one ``orbatt run`` process (the README's command line)."""
    cmd = [sys.executable, "-m", "master.cli", "run", scenario, "--set", f"run.duration_s={duration_s!r}",
           "--no-plot", "--no-progress", "--out", str(out), "--backend", backend]
    wall, cpu = run_process(cmd)
    manifest = json.loads((Path(out) / "manifest.json").read_text())
    return {"wall": wall, "cpu": cpu, "sim": manifest["wall_time_s"]}


# ----------------------------------------------------------------------------- Basilisk side

def basilisk_loop(p):
    """Run the loop in Basilisk; {"setup_s", "sim_s", "samples": [(t, σ, ω), ...]} every p["sample_s"].

    ``p`` as :func:`loop_parameters` returns it. Imports only Basilisk and NumPy, so that
    it also runs in an environment without orbatt (``--bsk-python``)."""
    t_setup = time.perf_counter()
    import numpy as np
    from Basilisk.architecture import messaging
    from Basilisk.fswAlgorithms import attTrackingError, mrpFeedback, rwMotorTorque
    from Basilisk.simulation import reactionWheelStateEffector, simpleNav, spacecraft
    from Basilisk.utilities import SimulationBaseClass, macros, simIncludeRW

    inertia = np.array(p["inertia"], float)
    js = np.array(p["wheel_inertia"], float)
    axis = np.array(p["axis"], float)                  # wheel j's spin axis is column j
    # J = I − A I_s Aᵀ, summed as orbatt's make_wheel_body: I_ij − Σ_k A_ik I_s,k A_jk
    J = np.array([[inertia[i, j] - sum(axis[i, k] * js[k] * axis[j, k] for k in range(3))
                   for j in range(3)] for i in range(3)])
    step_ns = macros.sec2nano(p["step_s"])

    sim = SimulationBaseClass.SimBaseClass()
    proc = sim.CreateNewProcess("dyn")
    proc.addTask(sim.CreateNewTask("loop", step_ns))

    sc = spacecraft.Spacecraft()
    sc.ModelTag = "hub"
    sc.hub.mHub = 1.0
    sc.hub.r_BcB_B = [[0.0], [0.0], [0.0]]
    sc.hub.IHubPntBc_B = inertia.tolist()              # the whole spacecraft's, wheels included
    sc.hub.sigma_BNInit = [[x] for x in p["sigma0"]]
    sc.hub.omega_BN_BInit = [[x] for x in p["omega0"]]

    factory = simIncludeRW.rwFactory()
    for k in range(3):
        rw = factory.create("custom", axis[:, k].tolist(), Js=float(js[k]),
                            Omega=float(p["wheel_speed0"][k]) / macros.RPM,
                            RWModel=messaging.BalancedWheels, u_max=float(p["torque_max"]),
                            useMaxTorque=p["torque_max"] > 0.0)
    wheels = reactionWheelStateEffector.ReactionWheelStateEffector()
    wheels.ModelTag = "wheels"
    factory.addToSpacecraft(sc.ModelTag, wheels, sc)
    # priorities: higher first; the wheels read the command and the hub integrates to t,
    # then the flight software computes the command for the next step from the state at t
    sim.AddModelToTask("loop", wheels, None, 3)
    sim.AddModelToTask("loop", sc, None, 2)

    nav = simpleNav.SimpleNav()
    nav.ModelTag = "nav"
    nav.scStateInMsg.subscribeTo(sc.scStateOutMsg)
    sim.AddModelToTask("loop", nav, None, 1)

    ref = messaging.AttRefMsgPayload()                 # σ_R/N = 0, ω_R/N = 0
    ref_msg = messaging.AttRefMsg().write(ref)
    err = attTrackingError.attTrackingError()
    err.ModelTag = "attError"
    err.attNavInMsg.subscribeTo(nav.attOutMsg)
    err.attRefInMsg.subscribeTo(ref_msg)
    sim.AddModelToTask("loop", err, None, 0)

    vc = messaging.VehicleConfigMsgPayload()
    vc.ISCPntB_B = J.flatten().tolist()
    vc_msg = messaging.VehicleConfigMsg().write(vc)
    rw_params = factory.getConfigMessage()
    ctrl = mrpFeedback.mrpFeedback()
    ctrl.ModelTag = "mrpFeedback"
    ctrl.K = p["k1"]
    ctrl.P = p["k2"]
    ctrl.Ki = -1.0                                     # no integral feedback
    ctrl.controlLawType = p["control_law_type"]        # 1: ω × H with the body rate
    ctrl.guidInMsg.subscribeTo(err.attGuidOutMsg)
    ctrl.vehConfigInMsg.subscribeTo(vc_msg)
    ctrl.rwParamsInMsg.subscribeTo(rw_params)
    ctrl.rwSpeedsInMsg.subscribeTo(wheels.rwSpeedOutMsg)
    sim.AddModelToTask("loop", ctrl, None, -1)

    motor = rwMotorTorque.rwMotorTorque()
    motor.ModelTag = "rwMotorTorque"
    motor.controlAxes_B = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    motor.vehControlInMsg.subscribeTo(ctrl.cmdTorqueOutMsg)
    motor.rwParamsInMsg.subscribeTo(rw_params)
    wheels.rwMotorCmdInMsg.subscribeTo(motor.rwMotorTorqueOutMsg)
    sim.AddModelToTask("loop", motor, None, -2)

    log = sc.scStateOutMsg.recorder()                  # every step, in memory
    sim.AddModelToTask("loop", log, None, -3)

    sim.InitializeSimulation()
    # the last whole step at or before the end (orbatt's last step may be shorter)
    n_steps = int(math.floor(p["duration_s"] / p["step_s"] + 1e-9))
    sim.ConfigureStopTime(n_steps * step_ns)
    t_sim = time.perf_counter()
    sim.ExecuteSimulation()
    t_end = time.perf_counter()

    times = log.times()
    sigma, omega = log.sigma_BN, log.omega_BN_B
    every = round(p["sample_s"] / p["step_s"])
    if times[0] != 0 or times[every] != macros.sec2nano(p["sample_s"]):
        raise SystemExit(f"Basilisk recorder times {times[:3]} ... are not every {p['step_s']} s from 0")
    samples = [(float(times[i]) * 1e-9, sigma[i].tolist(), omega[i].tolist())
               for i in range(0, len(times), every)]
    return {"setup_s": t_sim - t_setup, "sim_s": t_end - t_sim, "steps": len(times) - 1, "samples": samples}


def basilisk_process(params, out, python):
    """{"wall", "cpu", "sim", "setup", "samples"} of one Basilisk process (this file as the child)."""
    pfile = Path(out).with_suffix(".params.json")
    pfile.write_text(json.dumps(params))
    wall, cpu = run_process([python, str(Path(__file__).resolve()), "--basilisk-child", str(pfile), str(out)])
    res = json.loads(Path(out).read_text())
    return {"wall": wall, "cpu": cpu, "sim": res["sim_s"], "setup": res["setup_s"], "steps": res["steps"],
            "samples": res["samples"]}


# ----------------------------------------------------------------------------- comparison

def max_difference(bsk, orb):
    """(largest |Basilisk − orbatt| over σ and ω components, at t [s], samples compared).

    Both are lists of (t, σ, ω); every time of the shorter must be in both, at the same index."""
    n = min(len(bsk), len(orb))
    if n < 2:
        raise SystemExit(f"too few samples to compare (Basilisk {len(bsk)}, orbatt {len(orb)})")
    worst, at = 0.0, 0.0
    for (tb, sb, wb), (to, so, wo) in zip(bsk[:n], orb[:n]):
        if abs(tb - to) > 1e-6:
            raise SystemExit(f"sample times differ: Basilisk {tb} s, orbatt {to} s")
        d = max(abs(x - y) for x, y in zip(list(sb) + list(wb), list(so) + list(wo)))
        if not d <= worst:                             # NaN counts as worse than anything
            worst, at = d, to
    return worst, at, n


def check_agreement(bsk, orb, what, tolerance):
    """The figure of :func:`max_difference`; exits with status 1 above ``tolerance``."""
    d, at, n = max_difference(bsk, orb)
    line = (f"agreement, Basilisk vs orbatt {what}: largest |difference| in σ_B/N and ω_B/N over {n} "
            f"samples every {SAMPLE_S:g} s (0 to {orb[n - 1][0]:.0f} s): {d:.3g} at t = {at:g} s")
    if not d <= tolerance:
        print(line, file=sys.stderr)
        raise SystemExit(f"FAILED: the trajectories disagree by more than {tolerance:g}")
    print(line + f" (≤ {tolerance:g})")
    return d


# ----------------------------------------------------------------------------- main

def _best(rounds, side, key):
    return min(r[side][key] for r in rounds)


def _has_basilisk(python):
    return subprocess.run([python, "-c", "import Basilisk.simulation.spacecraft"], capture_output=True).returncode == 0


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=2, help="rounds (each runs the three processes)")
    ap.add_argument("--duration", type=float, default=DURATION_S, help="[s] simulated time")
    ap.add_argument("--bsk-python", default=sys.executable,
                    help="the Python that has bsk (default: this one, with pip install -e '.[peers]')")
    ap.add_argument("--tolerance", type=float, default=TOLERANCE)
    args = ap.parse_args()
    if not _has_basilisk(args.bsk_python):
        raise SystemExit(f"{args.bsk_python} cannot import Basilisk: pip install -e '.[peers]' "
                         f"(or name a Python that has bsk with --bsk-python)")
    params = loop_parameters(SCENARIO, args.duration)
    run_process([sys.executable, "-m", "master.cli", "build"])   # not timed: only what changed
    rounds = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for k in range(args.repeat):
            # the order turns each round, so that a busy spell does not always hit the same side
            order = ("bsk", "fmi", "core")[k % 3:] + ("bsk", "fmi", "core")[:k % 3]
            res = {}
            for side in order:
                if side == "bsk":
                    res[side] = basilisk_process(params, tmp / f"bsk{k}.json", args.bsk_python)
                else:
                    res[side] = orbatt_process(tmp / f"{side}{k}", side, SCENARIO, args.duration)
            rounds.append(res)
            print(f"round {k + 1}: " + ", ".join(f"{s} {res[s]['wall']:.2f} s (sim {res[s]['sim']:.2f} s)"
                                                for s in ("bsk", "fmi", "core")), flush=True)
        load_after = os.getloadavg()
        # the agreement, from the runs' own trajectories
        samples = rounds[0]["bsk"]["samples"]
        for r in rounds[1:]:
            if r["bsk"]["samples"] != samples:
                raise SystemExit("FAILED: two Basilisk runs gave different trajectories")
        diffs = {}
        for backend in ("fmi", "core"):
            kept = orbatt_trajectory(tmp / f"check-{backend}", SCENARIO, args.duration, backend)
            timed = (tmp / f"{backend}0" / "results.csv").read_bytes()
            if (tmp / f"check-{backend}" / "results.csv").read_bytes() != timed:
                raise SystemExit(f"FAILED: the agreement run's results.csv ({backend}) differs from the timed run's")
            diffs[backend] = check_agreement(samples, kept, "FMUs" if backend == "fmi" else "core", args.tolerance)

    bests = {side: {key: _best(rounds, side, key) for key in ("wall", "cpu", "sim")} for side in ("bsk", "fmi", "core")}
    b, f, c = bests["bsk"], bests["fmi"], bests["core"]
    print(f"\n{SCENARIO}, {args.duration:g} s simulated ({rounds[0]['bsk']['steps']} Basilisk steps of "
          f"{params['step_s']:g} s), best of {args.repeat} rounds; {os.cpu_count()} CPUs, load average "
          f"{load_after[0]:.2f} {load_after[1]:.2f} {load_after[2]:.2f} (at the end)")
    print(f"{'':<34}{'wall [s]':>10}{'CPU [s]':>10}{'simulation [s]':>16}")
    for name, side in (("Basilisk (records every step)", "bsk"), ("orbatt, FMUs (results.csv, 1 s)", "fmi"),
                       ("orbatt, --backend core", "core")):
        print(f"{name:<34}{bests[side]['wall']:>10.2f}{bests[side]['cpu']:>10.2f}{bests[side]['sim']:>16.2f}")
    print(f"Basilisk set-up (imports, building the simulation) {min(r['bsk']['setup'] for r in rounds):.2f} s")
    print(f"best / best: orbatt FMUs / Basilisk: whole process {f['wall'] / b['wall']:.2f}x (CPU {f['cpu'] / b['cpu']:.2f}x), "
          f"simulation alone {f['sim'] / b['sim']:.2f}x;  core / Basilisk: whole process {c['wall'] / b['wall']:.2f}x "
          f"(CPU {c['cpu'] / b['cpu']:.2f}x), simulation alone {c['sim'] / b['sim']:.2f}x")
    # a shared machine's speed changes within seconds: each round's own ratio, and their median
    per_round = sorted(r["fmi"]["wall"] / r["bsk"]["wall"] for r in rounds)
    print("orbatt FMUs / Basilisk whole-process wall per round: " + ", ".join(f"{x:.2f}" for x in per_round)
          + f";  median {statistics.median(per_round):.2f}x")
    print("all rounds (Basilisk, FMUs, core) wall [s]: "
          + ", ".join(f"({r['bsk']['wall']:.2f}, {r['fmi']['wall']:.2f}, {r['core']['wall']:.2f})" for r in rounds))
    print(json.dumps({"bsk_wall_s": b["wall"], "bsk_sim_s": b["sim"], "fmi_wall_s": f["wall"], "fmi_sim_s": f["sim"],
                      "core_wall_s": c["wall"], "core_sim_s": c["sim"], "ratio_fmi_bsk_wall": f["wall"] / b["wall"],
                      "max_difference_fmi": diffs["fmi"], "max_difference_core": diffs["core"]}))


def _child(params_file, out_file):
    res = basilisk_loop(json.loads(Path(params_file).read_text()))
    Path(out_file).write_text(json.dumps(res))


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] == "--basilisk-child":
        _child(sys.argv[2], sys.argv[3])
    else:
        main()
