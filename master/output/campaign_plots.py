"""Figures of a campaign (``orbatt sweep``), drawn from the rows of its runs.csv.

:func:`plot_campaign` writes ``OUT/plots/``: per metric a histogram over the
finished samples (``hist_<metric>.png``) and a scatter against each varied
parameter (``scatter_<metric>.png``); samples without a value (e.g. never
converged) are counted in the title and drawn above the others, not dropped.
"""
from __future__ import annotations

import math
from collections import Counter
from pathlib import Path
from typing import Any, Optional, Sequence, Union

#: A row of runs.csv: column → value (``index`` an int).
Row = dict[str, Any]


def finite_float(x: Any) -> Optional[float]:
    """``x`` as a finite float, or None."""
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


#: Axis label of each metric (with its unit).
METRIC_LABELS = {
    "convergence_orbit": "convergence [target orbits]", "convergence_time_s": "convergence time [s]",
    "final_rel_pos_m": "final |relative position| [m]", "final_slot_error_m": "final distance to the slot [m]",
    "delta_v_m_s": "ΔV [m/s]",
    "burn_time_s": "burn time [s]", "firings": "firings [count]", "failed_checks": "failed checks [count]",
    "max_pointing_error_at_firing_deg": "max pointing error at firing [deg]",
    "firings_above_limit": "firings above the pointing limit [count]",
    "simulated_time_s": "simulated time [s]", "wall_time_s": "wall time of the run [s]",
    "cpu_time_s": "CPU time of the worker [s]"}

#: Units read from the end of a scenario key (the project puts the unit in every key that has one).
KEY_UNITS = (("_m_s2", "m/s²"), ("_m_s", "m/s"), ("_m3_s2", "m³/s²"), ("_kg_m2", "kg·m²"), ("_N_m", "N·m"),
             ("_rad_s", "rad/s"), ("_km", "km"), ("_deg", "deg"), ("_kg", "kg"), ("_m", "m"), ("_s", "s"),
             ("_N", "N"))


def metric_label(metric: str) -> str:
    """Axis label of a metric, with its unit (``<chaser>.<metric>``: the chaser's)."""
    if metric not in METRIC_LABELS and "." in metric:
        chaser, base = metric.rsplit(".", 1)
        return f"{chaser}: {METRIC_LABELS.get(base, base)}"
    return METRIC_LABELS.get(metric, metric)


def parameter_label(key: str) -> str:
    """Axis label of a dotted scenario key, e.g. ``chaser.along_track_lead_km`` → ``... [km]``."""
    for suffix, unit in KEY_UNITS:
        if key.endswith(suffix):
            return f"{key} [{unit}]"
    return f"{key} [–]"


def _param_axis(values: Sequence[Any]) -> tuple[list[Any], Optional[list[Any]]]:
    """Numeric x values for a parameter column, with tick labels for categorical ones."""
    nums = [finite_float(v) for v in values]
    if all(v is not None for v in nums):
        return nums, None
    cats = sorted(set(values), key=str)
    return [cats.index(v) for v in values], cats


def _label_coincident(ax: Any, xs: Sequence[float], ys: Sequence[float]) -> None:
    """Write ×n next to a point where n > 1 runs coincide (they would hide each other)."""
    for (x, y), n in Counter(zip(xs, ys)).items():
        if n > 1:
            ax.annotate(f"×{n}", (x, y), xytext=(4, 2), textcoords="offset points", fontsize=7, color="tab:blue")


def plot_campaign(out_dir: Union[str, Path], rows: Sequence[Row], params: Sequence[str],
                  metrics: Sequence[str]) -> list[Path]:
    """Histogram per metric and, per metric, a scatter against each varied parameter; PNG paths."""
    import matplotlib                   # matplotlib (heavy) is loaded when figures are drawn only
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator
    plots = Path(out_dir) / "plots"
    plots.mkdir(parents=True, exist_ok=True)
    ok = sorted((r for r in rows if r["status"] == "ok"), key=lambda r: r["index"])
    paths: list[Path] = []
    for m in metrics:
        values = [(r, finite_float(r.get(m))) for r in ok]
        pairs = [(r, v) for r, v in values if v is not None]
        fig, ax = plt.subplots(figsize=(5, 3.5))
        if pairs:
            ax.hist([v for _, v in pairs], bins=max(5, min(30, int(math.sqrt(len(pairs))) + 1)),
                    color="tab:blue", edgecolor="white")
        missing = len(ok) - len(pairs)
        why = "never converged" if m.startswith("convergence_") else "without a value"
        ax.set_title(f"{m} ({len(pairs)} runs" + (f", {missing} {why}" if missing else "") + ")",
                     fontsize=9)
        ax.set_xlabel(metric_label(m))
        ax.set_ylabel("runs")
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))     # counts are whole numbers
        fig.tight_layout()
        p = plots / f"hist_{m}.png"
        fig.savefig(p, dpi=90)
        plt.close(fig)
        paths.append(p)
        if not params:
            continue
        fig, axes = plt.subplots(1, len(params), figsize=(4 * len(params), 3.3), squeeze=False)
        nones = [r for r in ok if finite_float(r.get(m)) is None]
        top = max((v for _, v in pairs), default=1.0)
        for ax, key in zip(axes[0], params):
            xs, cats = _param_axis([r.get(key, "") for r, _ in pairs + [(r, None) for r in nones]])
            ys = [v for _, v in pairs]
            ax.scatter(xs[:len(pairs)], ys, s=14, color="tab:blue", label="runs")
            _label_coincident(ax, xs[:len(pairs)], ys)
            if nones:
                # runs without a value (e.g. never converged) are drawn above the others, not dropped
                ax.scatter(xs[len(pairs):], [top * 1.05 + 1e-12] * len(nones), s=22, marker="^",
                           color="tab:red", label=f"{why} ({len(nones)})")
                ax.legend(fontsize=7, loc="best")
            if cats is not None:
                ax.set_xticks(range(len(cats)))
                ax.set_xticklabels(cats, fontsize=7, rotation=20)
            ax.set_xlabel(parameter_label(key), fontsize=8)
            ax.set_ylabel(metric_label(m), fontsize=8)
        fig.suptitle(f"{m} against each dispersed parameter ({len(ok)} ok runs)", fontsize=9)
        fig.tight_layout()
        p = plots / f"scatter_{m}.png"
        fig.savefig(p, dpi=90)
        plt.close(fig)
        paths.append(p)
    return paths
