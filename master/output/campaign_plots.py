"""Figures of a campaign (``orbatt sweep``), drawn from the rows of its runs.csv.

:func:`plot_campaign` writes ``OUT/plots/``: per metric a histogram over the
finished samples (``hist_<metric>.png``) and a scatter against each varied
parameter (``scatter_<metric>.png``); samples without a value (e.g. never
converged) are counted in the title and drawn apart from the others, not dropped:
a convergence metric's histogram gives the share of runs that converged and the
statistics of those, each with its n, and a bar for those that never did.
The metrics of the machine, not of the mission (:data:`MACHINE_METRICS`: wall and
CPU time), stay in runs.csv and summary.csv but get no figure. Text is 10 pt or more.
"""
from __future__ import annotations

import dataclasses
import math
from collections import Counter
from pathlib import Path
from statistics import median
from typing import Any, Optional, Sequence, Union

from ..config.sections import SECTIONS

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
KEY_UNITS = (("_m_s2", "m/s²"), ("_N_m_s", "N·m·s"), ("_m_s", "m/s"), ("_m3_s2", "m³/s²"), ("_kg_m2", "kg·m²"),
             ("_kg_m3", "kg/m³"), ("_N_m", "N·m"), ("_N_s", "N·s"), ("_rad_s", "rad/s"), ("_km", "km"),
             ("_deg", "deg"), ("_arcsec", "arcsec"), ("_rad", "rad"), ("_m2", "m²"), ("_kg", "kg"), ("_m", "m"),
             ("_s", "s"), ("_N", "N"))


def metric_label(metric: str) -> str:
    """Axis label of a metric, with its unit (``<chaser>.<metric>``: the chaser's)."""
    if metric not in METRIC_LABELS and "." in metric:
        chaser, base = metric.rsplit(".", 1)
        return f"{chaser}: {METRIC_LABELS.get(base, base)}"
    return METRIC_LABELS.get(metric, metric)


def _schema_unit(key: str) -> Optional[str]:
    """The unit the scenario schema gives ``section.key`` (the last two parts of a dotted key, so
    ``chasers.<name>.section.key`` too), or None when it is not a scenario field."""
    section, _, name = ".".join(key.split(".")[-2:]).partition(".")
    cls = SECTIONS.get(section)
    for f in dataclasses.fields(cls) if cls is not None else ():
        if f.name == name and "range" in f.metadata:
            return str(f.metadata["range"].unit)
    return None


#: How the schema's unit text is shown on an axis.
_UNIT_SHOWN = {"m2": "m²", "m3/s2": "m³/s²", "kg/m3": "kg/m³", "m/s2": "m/s²", "N/m2": "N/m²", "m2/s3": "m²/s³",
               "1/s3": "1/s³", "N.s": "N·s", "N.m": "N·m", "N.m.s": "N·m·s"}


def parameter_label(key: str) -> str:
    """Axis label of a dotted scenario key with its unit, e.g. ``chaser.along_track_lead_km`` → ``... [km]``:
    the schema's unit for a scenario field, else read from the key's ending."""
    unit = _schema_unit(key)
    if unit is not None:
        return f"{key} [{_UNIT_SHOWN.get(unit, unit) or '–'}]"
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


#: Metrics of the machine that ran a sample, not of the mission: in runs.csv, never plotted.
MACHINE_METRICS = ("wall_time_s", "cpu_time_s")

#: Text sizes of the campaign figures [pt] (nothing under 10 pt, to stay legible).
#: (typed Any: matplotlib's stubs want a dict keyed by literal rcParams names)
FONT: Any = {"font.size": 11, "axes.titlesize": 11, "axes.labelsize": 11, "xtick.labelsize": 10,
             "ytick.labelsize": 10, "legend.fontsize": 10, "figure.titlesize": 12}


def plotted_metrics(metrics: Sequence[str]) -> list[str]:
    """The metrics that get figures: all but :data:`MACHINE_METRICS` (``<chaser>.<metric>`` too)."""
    return [m for m in metrics if m.rsplit(".", 1)[-1] not in MACHINE_METRICS]


def _label_coincident(ax: Any, xs: Sequence[float], ys: Sequence[float]) -> None:
    """Write ×n next to a point where n > 1 runs coincide (they would hide each other)."""
    for (x, y), n in Counter(zip(xs, ys)).items():
        if n > 1:
            ax.annotate(f"×{n}", (x, y), xytext=(4, 2), textcoords="offset points", fontsize=10, color="tab:blue")


def _is_convergence(metric: str) -> bool:
    return metric.rsplit(".", 1)[-1].startswith("convergence_")


def _stats_line(values: Sequence[float]) -> str:
    """mean, median and range of values, with their n."""
    a = sorted(values)
    return (f"mean {sum(a) / len(a):.4g}, median {median(a):.4g}, range {a[0]:.4g} – {a[-1]:.4g} "
            f"(n = {len(a)})")


def _hist_title(m: str, values: Sequence[float], n_ok: int) -> str:
    """Two lines: the share with a value (converged) and the statistics of those."""
    if _is_convergence(m):
        share = f"{len(values) / n_ok:.0%}" if n_ok else "–"
        head = f"{m}: converged in {len(values)} of {n_ok} runs ({share})"
        return head + (f"\nof the converged: {_stats_line(values)}" if values else "\nno run converged")
    missing = n_ok - len(values)
    head = f"{m}: {len(values)} of {n_ok} runs" + (f" ({missing} without a value)" if missing else "")
    return head + (f"\n{_stats_line(values)}" if values else "")


def _histogram(ax: Any, m: str, values: Sequence[float], n_ok: int) -> None:
    """The histogram of the values, its mean and median; for a convergence metric a bar of the
    runs that never converged, right of the others."""
    missing = n_ok - len(values)
    if values:
        lo, hi = min(values), max(values)
        n_bins = max(5, min(30, int(math.sqrt(len(values))) + 1))
        one = max(abs(lo) * 0.1, 0.5)                  # one bin around a single value
        _, edges, _ = ax.hist(values, bins=n_bins if hi > lo else [lo - one / 2, lo + one / 2],
                              color="tab:blue", edgecolor="white", label=f"runs (n = {len(values)})")
        width = float(edges[1] - edges[0])
        mean = sum(values) / len(values)
        ax.axvline(mean, color="k", lw=1.2, label=f"mean {mean:.4g}")
        med = median(values)
        ax.axvline(med, color="k", lw=1.2, ls="--", label=f"median {med:.4g}")
        if _is_convergence(m) and missing:
            x_never = float(edges[-1]) + width
            ax.bar([x_never], [missing], width=width, color="tab:red", edgecolor="white",
                   label=f"never converged (n = {missing})")
            ax.annotate("never", (x_never, missing), xytext=(0, 3), textcoords="offset points",
                        ha="center", va="bottom", fontsize=10, color="tab:red")
        ax.legend(loc="best")
    elif missing:
        ax.bar([0], [missing], color="tab:red", label=f"{'never converged' if _is_convergence(m) else 'no value'} "
                                                    f"(n = {missing})")
        ax.set_xticks([])
        ax.legend(loc="best")


def plot_campaign(out_dir: Union[str, Path], rows: Sequence[Row], params: Sequence[str],
                  metrics: Sequence[str], grid: Sequence[str] = (), converged_below_m: Optional[float] = None,
                  orbits: Optional[float] = None) -> list[Path]:
    """Histogram per metric and, per metric, a scatter against each varied parameter; PNG paths.

    The metrics of :data:`MACHINE_METRICS` get no figure (they describe the computer, not the
    mission). Against a ``[grid]`` key (``grid``) the mean at each grid value is joined by a line.
    With ``convergence_orbit`` among the metrics, ``success_rate.png`` (the share of all samples
    within ``converged_below_m`` [m] to the end from each orbit on, up to ``orbits``); with
    ``delta_v_m_s`` and ``final_rel_pos_m`` too, ``dv_vs_final_distance.png``.
    """
    import matplotlib                   # matplotlib (heavy) is loaded when figures are drawn only
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator
    plots = Path(out_dir) / "plots"
    plots.mkdir(parents=True, exist_ok=True)
    ok = sorted((r for r in rows if r["status"] == "ok"), key=lambda r: r["index"])
    paths: list[Path] = []
    with plt.rc_context(FONT):
        for m in plotted_metrics(metrics):
            values = [(r, finite_float(r.get(m))) for r in ok]
            pairs = [(r, v) for r, v in values if v is not None]
            fig, ax = plt.subplots(figsize=(7, 4.6))
            _histogram(ax, m, [v for _, v in pairs], len(ok))
            ax.set_title(_hist_title(m, [v for _, v in pairs], len(ok)), fontsize=11)
            ax.set_xlabel(metric_label(m))
            ax.set_ylabel("runs")
            ax.yaxis.set_major_locator(MaxNLocator(integer=True))     # counts are whole numbers
            fig.tight_layout()
            p = plots / f"hist_{m}.png"
            fig.savefig(p, dpi=100)
            plt.close(fig)
            paths.append(p)
            if params:
                paths.append(_scatter(plt, plots, m, params, ok, pairs, grid))
        if "convergence_orbit" in metrics:
            paths.append(_success_rate(plt, plots, rows, converged_below_m, orbits))
            if "delta_v_m_s" in metrics and "final_rel_pos_m" in metrics:
                paths.append(_dv_vs_distance(plt, plots, rows, converged_below_m))
    return paths


def success_share(rows: Sequence[Row], orbit: float) -> tuple[int, int]:
    """(samples within the threshold to the end from ``orbit`` on or earlier, all samples): a sample
    that failed (an error row) or never converged counts in the second number, never left out."""
    conv = [finite_float(r.get("convergence_orbit")) if r["status"] == "ok" else None for r in rows]
    return sum(1 for c in conv if c is not None and c <= orbit), len(rows)


def _success_rate(plt: Any, plots: Path, rows: Sequence[Row], threshold: Optional[float],
                  orbits: Optional[float]) -> Path:
    """success_rate.png: the share of all samples within the threshold from orbit x on, against x."""
    conv = sorted(c for c in (finite_float(r.get("convergence_orbit")) for r in rows if r["status"] == "ok")
                  if c is not None)
    n = len(rows)
    end = orbits if orbits is not None else (conv[-1] if conv else 1.0)
    xs = [0.0] + [c for c in conv for _ in (0, 1)] + [end]
    ys = [0.0] + [v for k in range(len(conv)) for v in (k / n, (k + 1) / n)] + [len(conv) / n]
    fig, ax = plt.subplots(figsize=(7.5, 4.6))
    ax.plot(xs, [100 * y for y in ys], color="tab:blue", lw=1.8)
    failed = sum(1 for r in rows if r["status"] != "ok")
    never = n - failed - len(conv)
    ax.axhline(100 * len(conv) / n if n else 0, color="tab:blue", lw=0.8, ls=":")
    within = f"within {threshold:g} m" if threshold is not None else "converged"
    k, n = success_share(rows, end)
    ax.set_title(f"{within} to the end: {k} of {n} samples ({100 * k / n:.0f} %)"
                 f"\nnever: {never}, failed runs: {failed} (counted, not left out)" if n else "no samples",
                 fontsize=11)
    ax.set_xlabel("orbit [target orbits]")
    ax.set_ylabel(f"share of all {n} samples [%]")
    ax.set_xlim(0, end)
    ax.set_ylim(0, 105)
    ax.grid(True, alpha=0.4)
    fig.tight_layout()
    p = plots / "success_rate.png"
    fig.savefig(p, dpi=100)
    plt.close(fig)
    return p


def _dv_vs_distance(plt: Any, plots: Path, rows: Sequence[Row], threshold: Optional[float]) -> Path:
    """dv_vs_final_distance.png: each sample's ΔV against its final distance, converged or not."""
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    groups: dict[bool, list[tuple[float, float]]] = {True: [], False: []}
    for r in rows:
        d, dv = finite_float(r.get("final_rel_pos_m")), finite_float(r.get("delta_v_m_s"))
        if r["status"] == "ok" and d is not None and dv is not None:
            groups[finite_float(r.get("convergence_orbit")) is not None].append((d, dv))
    for conv, style in ((True, dict(color="tab:blue", marker="o")), (False, dict(color="tab:red", marker="^"))):
        pts = groups[conv]
        if pts:
            ax.scatter([d for d, _ in pts], [v for _, v in pts], s=26, **style,
                       label=f"{'converged' if conv else 'never converged'} (n = {len(pts)})")
    if threshold is not None:
        ax.axvline(threshold, color="0.3", lw=0.8, ls="--", label=f"{threshold:g} m")
    for values, scale in (([d for g in groups.values() for d, _ in g], ax.set_xscale),
                          ([v for g in groups.values() for _, v in g], ax.set_yscale)):
        if values and min(values) > 0 and max(values) / min(values) > 30:
            scale("log")          # one far sample would squeeze the rest into a line
    ax.set_xlabel("final |chaser − target| [m]")
    ax.set_ylabel("ΔV [m/s]")
    ax.set_title(f"ΔV against final distance ({sum(len(g) for g in groups.values())} samples with both)", fontsize=11)
    ax.grid(True, alpha=0.4)
    ax.legend(loc="best")
    fig.tight_layout()
    p = plots / "dv_vs_final_distance.png"
    fig.savefig(p, dpi=100)
    plt.close(fig)
    return p


#: Panels per row of a scatter figure (a campaign varying more keys wraps onto more rows).
SCATTER_COLUMNS = 4


def _grid_means(ax: Any, xs: Sequence[float], ys: Sequence[float]) -> None:
    """The mean of the runs at each grid value, joined by a line (a grid key's scatter)."""
    at: dict[float, list[float]] = {}
    for x, y in zip(xs, ys):
        at.setdefault(x, []).append(y)
    if len(at) < 2:
        return
    gx = sorted(at)
    several = any(len(v) > 1 for v in at.values())
    ax.plot(gx, [sum(at[x]) / len(at[x]) for x in gx], "-", color="tab:blue", lw=1, alpha=0.7, zorder=1,
            label="mean at each grid value" if several else None)


def _scatter(plt: Any, plots: Path, m: str, params: Sequence[str], ok: Sequence[Row],
             pairs: Sequence[tuple[Row, float]], grid: Sequence[str] = ()) -> Path:
    """scatter_<metric>.png: the metric against each varied parameter, runs without a value on a
    line of their own above the others."""
    why = "never converged" if _is_convergence(m) else "without a value"
    ncols = min(len(params), SCATTER_COLUMNS)
    nrows = -(-len(params) // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(max(6.5, 5 * ncols), 4.4 * nrows), squeeze=False)
    for ax in axes.flat[len(params):]:
        ax.set_visible(False)                 # the last row's unused panels
    nones = [r for r in ok if finite_float(r.get(m)) is None]
    top = max((v for _, v in pairs), default=1.0)
    bottom = min((v for _, v in pairs), default=0.0)
    y_none = top + 0.12 * (top - bottom or abs(top) or 1.0)
    for ax, key in zip(axes.flat, params):
        xs, cats = _param_axis([r.get(key, "") for r, _ in pairs] + [r.get(key, "") for r in nones])
        ys = [v for _, v in pairs]
        ax.scatter(xs[:len(pairs)], ys, s=24, color="tab:blue", label=f"runs (n = {len(pairs)})")
        _label_coincident(ax, xs[:len(pairs)], ys)
        if key in grid and cats is None:
            _grid_means(ax, xs[:len(pairs)], ys)
        if nones:
            # runs without a value (e.g. never converged) on a line of their own, not dropped
            ax.axhline(y_none, color="tab:red", lw=0.8, ls=":")
            ax.scatter(xs[len(pairs):], [y_none] * len(nones), s=36, marker="^",
                       color="tab:red", label=f"{why} (n = {len(nones)})")
            _label_coincident(ax, xs[len(pairs):], [y_none] * len(nones))
            ax.annotate(why, (0.01, y_none), xycoords=("axes fraction", "data"), xytext=(0, 3),
                        textcoords="offset points", va="bottom", fontsize=10, color="tab:red")
            ax.set_ylim(top=y_none + 0.1 * (y_none - bottom))
            ax.legend(loc="best")
        if cats is not None:
            ax.set_xticks(range(len(cats)))
            ax.set_xticklabels(cats, rotation=20)
        ax.set_xlabel(parameter_label(key))
        ax.set_ylabel(metric_label(m))
    fig.suptitle(f"{m} against each varied parameter ({len(ok)} ok runs)" if len(params) > 1 else
                 f"{m} against {params[0].rsplit('.', 1)[-1]} ({len(ok)} ok runs)")
    fig.tight_layout()
    p = plots / f"scatter_{m}.png"
    fig.savefig(p, dpi=100)
    plt.close(fig)
    return p
