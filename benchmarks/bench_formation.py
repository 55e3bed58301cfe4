"""Benchmark: wall time of a formation of N chasers against N (paper algorithm, FMI back end).

    python benchmarks/bench_formation.py [--orbits 2] [--n 1 2 4 8] [--backend fmi]

Each formation is the paper_coupled system with N chasers in an along-track
train (leads and slots spread over ±N·100 m, so every chaser does real work);
every chaser has its own five FMU instances (master.engine.timeline). Prints
wall time, wall time per chaser, the ratio to N = 1 (linear scaling gives
ratio ≈ N), and the process CPU time (the FMUs run in this process; less
sensitive to a loaded machine than wall time). Not a test: timings depend on the machine.
"""
import argparse
import json
import tempfile
import time
from pathlib import Path

from master.engine.run import run_scenario

ROOT = Path(__file__).resolve().parent.parent


def formation_toml(n):
    """paper_coupled plus n [[chasers]] tables (slots ±100 m apart, starting 300 m beyond them)."""
    text = (ROOT / "scenarios" / "paper_coupled.toml").read_text()
    for k in range(n):
        side = 1.0 if k % 2 == 0 else -1.0
        slot = side * 100.0 * (k // 2 + 1)
        text += (f"\n[[chasers]]\nname = \"c{k + 1}\"\nchaser = {{ along_track_lead_km = "
                 f"{(slot + side * 300.0) / 1e3} }}\nslot = {{ along_m = {slot} }}\n")
    return text


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--orbits", type=float, default=2.0)
    ap.add_argument("--n", type=int, nargs="+", default=[1, 2, 4, 8])
    ap.add_argument("--backend", default="fmi")
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.n:
            path = Path(tmp) / f"formation{n}.toml"
            path.write_text(formation_toml(n))
            t0, c0 = time.perf_counter(), time.process_time()
            m = run_scenario(path, Path(tmp) / f"out{n}", overrides=[f"run.orbits={args.orbits}"],
                             backend=args.backend, progress=False, plot=False)
            rows.append((n, time.perf_counter() - t0, time.process_time() - c0, m["summary"]["firings"]))
    print(f"formation scaling, paper algorithm, {args.backend} back end, {args.orbits:g} orbits")
    print(f"{'N':>3}{'wall [s]':>10}{'wall/N [s]':>12}{'ratio to 1st':>14}"
          f"{'CPU [s]':>10}{'CPU ratio':>11}{'firings':>9}")
    for n, t, c, f in rows:
        print(f"{n:>3}{t:>10.2f}{t / n:>12.2f}{t / rows[0][1]:>14.2f}{c:>10.2f}{c / rows[0][2]:>11.2f}{f:>9}")
    print(json.dumps({"orbits": args.orbits, "backend": args.backend,
                      "wall_s": {str(r[0]): r[1] for r in rows}, "cpu_s": {str(r[0]): r[2] for r in rows}}))


if __name__ == "__main__":
    main()
