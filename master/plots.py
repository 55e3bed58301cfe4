"""Figures of a run, drawn from its CSV files (never from simulation objects).

They mirror the paper's figures: relative position in the target's O frame
(Figs. 2, 9), a − a* (3, 10), thrust magnitude (4, 11) and direction (5),
MRPs (6), body rates (7), wheel torques (8) and the pointing error at each
firing with the limit drawn (12).
"""
import csv
import json
import math
from pathlib import Path

import numpy as np


def _read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        return {}
    head, body = rows[0], rows[1:]
    cols = {}
    for j, name in enumerate(head):
        vals = []
        for r in body:
            x = r[j] if j < len(r) else ""
            try:
                vals.append(float(x) if x != "" else np.nan)
            except ValueError:
                vals.append(x)
        cols[name] = np.array(vals, dtype=object if any(isinstance(v, str) for v in vals) else float)
    return cols


def plot_run(out_dir):
    """Write the PNG figures of a run folder; returns their paths."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    res = _read_csv(out / "results.csv")
    ev = _read_csv(out / "events.csv") if (out / "events.csv").is_file() else {}
    man = json.loads((out / "manifest.json").read_text()) if (out / "manifest.json").is_file() else {}
    sc = man.get("scenario", {})
    name = sc.get("name", out.name)
    alg = man.get("algorithm", "")
    t = res.get("time", np.array([]))
    has_orbit = "rel_pos_radial_m" in res
    period = None
    if has_orbit and sc:
        a = sc["target"]["a_km"] * 1e3
        period = 2 * math.pi * math.sqrt(a ** 3 / sc["target"]["mu_m3_s2"])
    x = t / period if period else t
    xlabel = "time [target orbits]" if period else "time [s]"
    paths = []

    def save(fig, fname, title):
        fig.suptitle(f"{title} — {name} ({alg})", fontsize=11)
        fig.tight_layout()
        p = out / fname
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)

    if has_orbit:
        m = ~np.isnan(res["rel_pos_radial_m"].astype(float))
        xs = x[m]
        fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
        for col, lab in (("rel_pos_radial_m", "radial"), ("rel_pos_along_m", "along-track"),
                         ("rel_pos_cross_m", "cross-track")):
            ax1.plot(xs, res[col][m], label=lab)
        ax1.set_ylabel("chaser − target [m]")
        ax1.legend()
        ax1.grid(True, alpha=0.3)
        rn = np.sqrt(sum(res[c][m].astype(float) ** 2 for c in ("rel_pos_radial_m", "rel_pos_along_m", "rel_pos_cross_m")))
        ax2.semilogy(xs, np.maximum(rn, 1e-3), color="k")
        ax2.axhline(10.0, color="r", ls="--", lw=1, label="10 m")
        ax2.set_ylabel("|relative position| [m]")
        ax2.set_xlabel(xlabel)
        ax2.legend()
        ax2.grid(True, which="both", alpha=0.3)
        save(fig, "relative_position.png", "Relative position in the target's orbital frame")

        fig, ax = plt.subplots(figsize=(9, 4))
        ax.plot(xs, res["a_chaser_m"][m] - res["a_target_m"][m])
        ax.set_ylabel("a − a* [m]")
        ax.set_xlabel(xlabel)
        ax.grid(True, alpha=0.3)
        save(fig, "semi_major_axis.png", "Semi-major axis, chaser minus target")

        fig, ax = plt.subplots(figsize=(9, 4))
        ax.step(xs, res["thrust_N"][m] * 1e3, where="post")
        ax.set_ylabel("thrust [mN]")
        ax.set_xlabel(xlabel)
        ax.grid(True, alpha=0.3)
        save(fig, "thrust_magnitude.png", "Thrust magnitude")

        fig, ax = plt.subplots(figsize=(9, 4))
        fire = m & (res["thrust_N"].astype(float) > 0)
        for col, lab in (("thrust_dir_radial", "radial"), ("thrust_dir_along", "along-track"),
                         ("thrust_dir_cross", "cross-track")):
            ax.plot(x[fire], res[col][fire], ".", ms=3, label=lab)
        ax.set_ylabel("thrust direction (unit vector, target O frame)")
        ax.set_xlabel(xlabel)
        ax.set_ylim(-1.05, 1.05)
        ax.legend()
        ax.grid(True, alpha=0.3)
        save(fig, "thrust_direction.png", "Thrust direction while firing")

    if "sigma[1]" in res:
        for cols, fname, ylabel, title, scale in (
                (["sigma[1]", "sigma[2]", "sigma[3]"], "mrp.png", "σ_B/N", "Modified Rodrigues Parameters", 1.0),
                (["omega[1]", "omega[2]", "omega[3]"], "body_rates.png", "ω_B/N in B [rad/s]", "Body rates", 1.0),
                (["wheel_torque[1]", "wheel_torque[2]", "wheel_torque[3]"], "wheel_torques.png",
                 "wheel motor torque [mN·m]", "Wheel torques", 1e3)):
            fig, ax = plt.subplots(figsize=(9, 4))
            for k, c in enumerate(cols, 1):
                ax.plot(x, res[c] * scale, lw=0.8, label=f"{k}")
            ax.set_ylabel(ylabel)
            ax.set_xlabel(xlabel)
            ax.legend(title="axis")
            ax.grid(True, alpha=0.3)
            save(fig, fname, title)

    if ev and has_orbit and "sigma[1]" in res:
        names = ev.get("event", np.array([]))
        et = ev.get("time", np.array([])).astype(float)
        pe = ev.get("pointing_error_deg", np.array([])).astype(float) if len(et) else np.array([])
        limit = sc.get("spacecraft", {}).get("pointing_limit_deg", 5.0)
        ex = et / period if period else et
        fig, ax = plt.subplots(figsize=(9, 4))
        f = names == "fire_start"
        c = names == "check_fail"
        ax.plot(ex[f], pe[f], "o", ms=3, label=f"at firing ({int(f.sum())})")
        if c.any():
            ax.plot(ex[c], pe[c], "x", ms=4, color="0.5", label=f"check failed, no firing ({int(c.sum())})")
        ax.axhline(limit, color="r", ls="--", label=f"limit {limit:g}°")
        ax.set_yscale("log")
        ax.set_ylabel("pointing error ε [deg]")
        ax.set_xlabel(xlabel)
        ax.legend()
        ax.grid(True, which="both", alpha=0.3)
        save(fig, "pointing_error.png", "Angle between commanded and actual thrust direction")
    return paths
