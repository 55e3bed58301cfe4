"""Benchmark: the whole ``orbatt run paper_coupled --no-plot`` process through the FMUs vs the
same run with ``--backend core`` (the same algorithm calling the physics core directly,
same step sizes), side by side.

    python benchmarks/bench_coupled.py [--orbits 16] [--algorithm paper] [--repeat 3]

Each round runs both back ends, one after the other, as separate processes
(``python -m master.cli run SCENARIO --no-plot --no-progress``: Python start-up,
imports, FMU loading and results writing included). For each it reports the
wall time and the CPU time of the process (user + system, from ``getrusage``;
on a shared machine the wall time also counts the wait for a core). Best of
``--repeat`` rounds; the ratio FMI / core is given for the best round and
computed from the two runs of that one round, then for every round (with their
median) and as best FMI CPU over best core CPU: on a shared machine whose speed
changes within seconds, one round's ratio alone can be off by 30 %. Not a test: timings depend on
the machine.
"""
import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def run_once(scenario, out, backend, orbits, algorithm):
    """(wall [s], CPU [s], manifest) of one ``orbatt run`` process."""
    cmd = [sys.executable, "-m", "master.cli", "run", scenario, "--no-plot", "--no-progress",
           "--out", str(out), "--backend", backend, "--set", f"run.orbits={orbits}"]
    if algorithm:
        cmd += ["--algorithm", algorithm]
    wall, cpu = run_process(cmd)
    return wall, cpu, json.loads((Path(out) / "manifest.json").read_text())


def run_process(cmd, cwd=ROOT):
    """(wall [s], CPU [s] of the process tree, from ``getrusage``) of one child process, which
    must succeed (else this process exits with its stderr)."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode:
        sys.exit(f"{' '.join(map(str, cmd))} failed (exit {proc.returncode}):\n{proc.stderr}")
    return wall, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--orbits", type=float, default=16.0)
    ap.add_argument("--algorithm", default=None, help="default: the scenario's")
    ap.add_argument("--scenario", default="paper_coupled")
    ap.add_argument("--repeat", type=int, default=3, help="rounds (each runs both back ends)")
    args = ap.parse_args()
    rounds = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.repeat):
            res = {b: run_once(args.scenario, Path(tmp) / f"{b}{k}", b, args.orbits, args.algorithm)
                   for b in ("fmi", "core")}
            rounds.append(res)
    best = min(rounds, key=lambda r: r["fmi"][0])
    sim = best["fmi"][2]["summary"]["simulated_time_s"]
    print(f"scenario {args.scenario}, {args.orbits:g} orbits ({sim:.0f} s simulated), whole process, "
          f"best of {args.repeat} rounds by FMI wall time ({os.cpu_count()} CPUs, load average "
          f"{os.getloadavg()[0]:.1f})")
    fw, fc, fm = best["fmi"]
    cw, cc, cm = best["core"]
    print(f"FMI / core (same round): wall {fw / cw:.2f}x, CPU {fc / cc:.2f}x;  "
          f"FMI real-time factor: wall {sim / fw:.0f}x, CPU {sim / fc:.0f}x")
    print(f"{'back end':<10}{'wall [s]':>10}{'CPU [s]':>10}{'sim s / wall s':>16}{'sim s / CPU s':>15}"
          f"{'firings':>9}{'conv. orbit':>13}")
    for name, (w, c, m) in (("fmi", best["fmi"]), ("core", best["core"])):
        s = m["summary"]
        co = s.get("convergence_orbit")
        print(f"{name:<10}{w:>10.2f}{c:>10.2f}{sim / w:>16.0f}{sim / c:>15.0f}{s['firings']:>9}"
              f"{'' if co is None else f'{co:.3f}':>13}")
    print("all rounds (fmi wall, core wall) [s]: "
          + ", ".join(f"({r['fmi'][0]:.2f}, {r['core'][0]:.2f})" for r in rounds))
    # a shared machine's speed changes within seconds: the ratio of each round, and their median
    ratios = sorted(r["fmi"][1] / r["core"][1] for r in rounds)
    print("FMI / core CPU per round: " + ", ".join(f"{x:.2f}" for x in ratios)
          + f";  median {ratios[len(ratios) // 2]:.2f}x;  best FMI CPU / best core CPU "
          f"{min(r['fmi'][1] for r in rounds) / min(r['core'][1] for r in rounds):.2f}x")
    print(json.dumps({"fmi_wall_s": fw, "fmi_cpu_s": fc, "core_wall_s": cw, "core_cpu_s": cc,
                      "ratio_wall": fw / cw, "ratio_cpu": fc / cc, "fmi_rtf_wall": sim / fw}))


if __name__ == "__main__":
    main()
