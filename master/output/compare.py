"""``orbatt compare``: two or more finished run folders side by side.

* :func:`read_runs` recognises each folder as an orbatt run (its ``manifest.json`` is a
  manifest orbatt wrote: a ``files`` list naming ``results.csv``, or an earlier release's
  keys) and refuses anything else with one line naming the folder: a missing folder, a
  folder without a manifest, someone else's JSON, a campaign folder, a formation's top
  folder (pass its chaser folders), a run that did not finish.
* :func:`summary_table` lays the manifests' summaries side by side, with the difference of
  each run to the first (the reference), then the scenario values that differ between the
  runs (e.g. ``controller.type``, a gain).
* :func:`write_compare` writes ``compare.csv`` (that table), ``compare.json`` (the
  manifest of the comparison: the runs, labels, files) and the overlaid figures
  ``compare_*.png`` into an output folder with the rules of docs/output_folder.md
  (lock, only its own files).
"""
from __future__ import annotations

import csv
import io
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Optional, Sequence, Union

import numpy as np

from ..errors import OrbattError
from .folder import LEGACY_KEYS, OutputFolder, write_figures
from .plots import RunData, _target_mark, binned, check_run_folder, rbar_vbar_axes
from .run_folder import MANIFEST_JSON, RESULTS_CSV, is_finished

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

#: the summary quantities shown first, in this order (others follow alphabetically)
KEY_ORDER = ("final_rel_pos_m", "final_slot_error_m", "convergence_orbit", "convergence_time_s",
             "converged_below_m", "delta_v_m_s", "burn_time_s", "firings", "failed_checks",
             "max_pointing_error_at_firing_deg", "firings_above_limit", "simulated_time_s")
#: summary values of the machine, not of the mission: left out of the table
MACHINE_KEYS = ("sim_seconds_per_wall_second",)
#: scenario tables whose values are compared (the rest names files or describes the run)
SCENARIO_SKIP = ("description", "source", "parameters", "warnings")
COMPARE_FILES = ("compare.csv", "compare.json")
COLORS = ("k", "tab:red", "tab:blue", "tab:green", "tab:purple", "tab:orange", "tab:brown", "tab:cyan")
STYLES = ("-", "--", "-.", ":")


@dataclass
class Run:
    """One run folder of a comparison: its path, its label and its manifest."""
    path: Path
    label: str
    manifest: dict[str, Any]

    @property
    def summary(self) -> dict[str, Any]:
        return self.manifest.get("summary") or {}


def _manifest_of(d: Path) -> dict[str, Any]:
    """The manifest of run folder ``d``, or a one-line refusal naming ``d``."""
    if not d.exists():
        raise OrbattError(f"{d}: no such folder (give the --out folder of an `orbatt run`)")
    if not d.is_dir():
        raise OrbattError(f"{d}: not a folder (give the --out folder of an `orbatt run`)")
    man = d / MANIFEST_JSON
    if not man.is_file():
        if (d / "campaign.json").is_file():
            raise OrbattError(f"{d}: a campaign folder (`orbatt sweep`), not a run; compare its samples, "
                              f"e.g. {d / 'runs' / '0'}")
        if (d / "compare.json").is_file():
            raise OrbattError(f"{d}: the output of `orbatt compare`, not a run")
        raise OrbattError(f"{d}: not an orbatt run folder (no manifest.json)")
    try:
        data = json.loads(man.read_text(encoding="utf-8"))
    except (OSError, ValueError, UnicodeDecodeError, RecursionError):
        data = None
    if not isinstance(data, dict):
        raise OrbattError(f"{d}: not an orbatt run folder ({man} is not a JSON object)")
    files = data.get("files")
    legacy = files is None and all(k in data for k in LEGACY_KEYS[MANIFEST_JSON])
    if not (isinstance(files, list) or legacy):
        raise OrbattError(f"{d}: not an orbatt run folder ({man} is not a manifest orbatt wrote: "
                          f"no files list)")
    chasers = data.get("chasers")
    if isinstance(chasers, list) and chasers:
        raise OrbattError(f"{d}: a formation run (chasers {', '.join(map(str, chasers))}); compare its "
                          f"chasers' folders, e.g. orbatt compare {d / str(chasers[0])} OTHER/{chasers[0]}")
    if isinstance(files, list) and RESULTS_CSV not in files:
        raise OrbattError(f"{d}: not an orbatt run folder ({man} lists no results.csv)")
    if not is_finished(data):
        raise OrbattError(f"{d}: the run did not finish ({man}: finished is false); its summary is partial")
    if not isinstance(data.get("summary"), dict):
        raise OrbattError(f"{d}: {man} has no summary (damaged)")
    return data


def default_labels(paths: Sequence[Path]) -> list[str]:
    """Short distinct labels: the folder names, with parent parts added until they differ."""
    parts = [Path(os.path.abspath(p)).parts for p in paths]
    for k in range(1, max(len(p) for p in parts) + 1):
        labels = ["/".join(p[-k:]) for p in parts]
        if len(set(labels)) == len(labels):
            return labels
    return [str(p) for p in paths]


def read_runs(paths: Sequence[Union[str, Path]], labels: Optional[Sequence[str]] = None) -> list[Run]:
    """The run folders ``paths`` (at least two) with their labels, each checked (one-line errors)."""
    ps = [Path(p) for p in paths]
    if len(ps) < 2:
        raise OrbattError("compare: give at least two run folders, e.g. orbatt compare out/paper_coupled "
                          "out/paper_coupled_pd")
    real = [os.path.realpath(p) for p in ps]
    for i, r in enumerate(real):
        if r in real[:i]:
            raise OrbattError(f"{ps[i]}: given twice (also as {ps[real.index(r)]})")
    if labels is not None and len(labels) != len(ps):
        raise OrbattError(f"--labels: {len(labels)} label(s) for {len(ps)} run folders; give one per folder")
    if labels is not None and not all(labels):
        raise OrbattError(f"--labels: {','.join(labels)}: a label is empty; give one name per folder")
    if labels is not None and len(set(labels)) != len(labels):
        raise OrbattError(f"--labels: {', '.join(labels)}: each label must differ")
    runs = [Run(p, lab, _manifest_of(p)) for p, lab in zip(ps, labels or default_labels(ps))]
    for run in runs:
        check_run_folder(run.path)          # the CSVs the figures read: one line naming a damaged file
    return runs


# ---------------------------------------------------------------- the table
def _flat(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _number(x: Any) -> Optional[float]:
    return float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) else None


def _cell(x: Any) -> str:
    """A value as the table shows it (numbers to 6 significant digits, None as —)."""
    if x is None:
        return "—"
    if isinstance(x, bool):
        return str(x).lower()
    if isinstance(x, int):
        return str(x)
    if isinstance(x, float):
        return f"{x:.6g}"
    if isinstance(x, list):
        return "[" + ", ".join(_cell(v) for v in x) + "]"
    return str(x)


def _diff(a: Any, b: Any) -> Optional[float]:
    x, y = _number(a), _number(b)
    return None if x is None or y is None else y - x


def summary_table(runs: Sequence[Run]) -> tuple[list[str], list[list[Any]]]:
    """(header, rows) of the comparison: quantity, each run's value, each later run minus the first.

    Rows: the summaries' numbers (KEY_ORDER first, then the rest; the machine's speed left out),
    then ``scenario.<table>.<key>`` for every scenario value that differs between the runs,
    and the algorithm and back end when they differ. Values are the manifests' own (not rounded).
    """
    ref = runs[0].label
    head = ["quantity"] + [r.label for r in runs] + [f"{r.label} − {ref}" for r in runs[1:]]
    keys: list[str] = [k for k in KEY_ORDER if any(k in r.summary for r in runs)]
    keys += sorted({k for r in runs for k, v in r.summary.items()
                    if k not in keys and k not in MACHINE_KEYS and not isinstance(v, (dict, list))})
    rows: list[list[Any]] = [[k] + [r.summary.get(k) for r in runs] for k in keys]
    meta: list[tuple[str, list[Any]]] = [("algorithm", [r.manifest.get("algorithm") for r in runs]),
            ("backend", [r.manifest.get("backend") for r in runs]),
            ("fmu_overrides", [_cell(r.manifest.get("fmu_overrides") or None) for r in runs])]
    flats = [_flat({k: v for k, v in (r.manifest.get("scenario") or {}).items() if k not in SCENARIO_SKIP})
             for r in runs]
    for k in sorted({k for f in flats for k in f}):
        meta.append((f"scenario.{k}", [f.get(k) for f in flats]))
    rows += [[k] + vals for k, vals in meta if any(v != vals[0] for v in vals[1:])]
    return head, [row + [_diff(row[1], v) for v in row[2:]] for row in rows]


def table_text(head: list[str], rows: list[list[Any]]) -> str:
    """The table as aligned text (what ``orbatt compare`` prints)."""
    cells = [head] + [[row[0]] + [_cell(v) for v in row[1:]] for row in rows]
    widths = [max(len(c[j]) for c in cells) for j in range(len(head))]
    lines = ["  ".join(c[j].ljust(widths[j]) if j == 0 else c[j].rjust(widths[j]) for j in range(len(head)))
             for c in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def table_csv(head: list[str], rows: list[list[Any]]) -> str:
    """The table as CSV: numbers at full precision (repr), an empty cell where a value is missing."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(head)
    for row in rows:
        w.writerow([row[0]] + ["" if v is None else repr(v) if isinstance(v, float) else
                               _cell(v) for v in row[1:]])
    return buf.getvalue()


# ---------------------------------------------------------------- the figures
def _mean_positive(x: np.ndarray) -> float:
    x = x[x > 0]
    return float(x.mean()) if len(x) else 0.0


def cumulative_delta_v(run: RunData) -> tuple[np.ndarray, np.ndarray]:
    """(x, [m/s] ΔV so far) of a run: each firing (events fire_start … fire_end) at the thrust of
    the rows at its start, held; without firing events, the thrust of each row held to the next row."""
    t, thrust = run.col("time"), np.nan_to_num(run.col("thrust_N"))
    mass = float(run.sc.get("spacecraft", {}).get("mass_kg", 1.0))
    ev = run.ev
    has = bool(ev) and len(ev.get("time", ())) > 0
    et = ev["time"].astype(float) if has else np.array([])
    fs = et[ev["event"] == "fire_start"] if has else et
    fe = et[ev["event"] == "fire_end"] if has else et
    n = min(len(fs), len(fe))
    if n:
        # the thrust of a firing: the mean of its rows with thrust from its start to its end (a run
        # may write the row before the thrust is applied and the row after at the same time)
        lo, hi = np.searchsorted(t, fs[:n] - 1e-6, "left"), np.searchsorted(t, fe[:n] - 1e-6, "left")
        a = np.array([_mean_positive(thrust[i:max(j, i + 1)]) for i, j in zip(lo, hi)]) / mass
        # a ramp over each firing: (fs, dv), (fe, dv + a·(fe − fs))
        tt = np.ravel(np.column_stack([fs[:n], fe[:n]]))
        dv_end = np.cumsum(a * (fe[:n] - fs[:n]))
        dv = np.ravel(np.column_stack([np.concatenate([[0.0], dv_end[:-1]]), dv_end]))
        end = max(float(t[-1]), float(tt[-1]))
        tt, dv = np.concatenate([[0.0], tt, [end]]), np.concatenate([[0.0], dv, [dv[-1]]])
    else:
        tt = t
        dv = np.concatenate([[0.0], np.cumsum(thrust[:-1] / mass * np.diff(t))])
    return (tt / run.period if run.period else tt), dv


def _style(i: int) -> dict[str, Any]:
    return {"color": COLORS[i % len(COLORS)], "ls": STYLES[(i // len(COLORS) + i) % len(STYLES)]}


def _xlabel(data: Sequence[RunData]) -> str:
    periods = {round(d.period, 6) for d in data if d.period}
    return data[0].xlabel if len(periods) <= 1 else "time [each run's target orbits]"


def fig_distance(runs: Sequence[Run], data: Sequence[RunData], plt: Any) -> tuple[Figure, str]:
    fig, ax = plt.subplots(figsize=(10, 5.5))
    for i, (r, d) in enumerate(zip(runs, data)):
        m = d.orbit_rows
        conv = r.summary.get("convergence_orbit")
        extra = f", within {d.converged_below_m:g} m from orbit {conv:.2f}" if conv is not None else ""
        ax.semilogy(d.x[m], d.distance()[m], lw=1, label=f"{r.label}{extra}", **_style(i))
    for thr in sorted({d.converged_below_m for d in data}):
        ax.axhline(thr, color="0.5", ls="--", lw=1, label=f"{thr:g} m")
    ax.set_ylabel("|chaser − target| [m]")
    return _finish(ax, data, "upper right"), "Distance to the target"


def fig_delta_v(runs: Sequence[Run], data: Sequence[RunData], plt: Any) -> tuple[Figure, str]:
    fig, ax = plt.subplots(figsize=(10, 5.5))
    for i, (r, d) in enumerate(zip(runs, data)):
        x, dv = cumulative_delta_v(d)
        ax.plot(x, dv, lw=1.2, label=f"{r.label}: {r.summary.get('delta_v_m_s', float('nan')):.4f} m/s", **_style(i))
    ax.set_ylabel("ΔV so far [m/s]")
    return _finish(ax, data, "lower right"), "ΔV spent"


def fig_pointing(runs: Sequence[Run], data: Sequence[RunData], plt: Any) -> tuple[Figure, str]:
    from .plots import _degree_ticks
    fig, ax = plt.subplots(figsize=(10, 5.5))
    allv = []
    for i, (r, d) in enumerate(zip(runs, data)):
        c = _style(i)["color"]
        xf, pf = d.events_named("fire_start")
        xc, pc = d.events_named("check_fail")
        ax.plot(xf, pf, "o", ms=2.5, color=c, alpha=0.7, label=f"{r.label}: at firing ({len(xf)})")
        ax.plot(xc, pc, "x", ms=3.5, color=c, alpha=0.5, label=f"{r.label}: check failed ({len(xc)})")
        allv += [pf, pc]
    for lim in sorted({d.pointing_limit for d in data}):
        ax.axhline(lim, color="0.3", ls="--", lw=1, label=f"limit {lim:g}°")
    v = np.concatenate(allv) if allv else np.array([])
    v = v[np.isfinite(v) & (v > 0)]
    ax.set_yscale("log")
    if len(v):
        lo, hi = float(v.min()) * 0.9, float(v.max()) * 1.1
        ax.set_ylim(lo, hi)
        _degree_ticks(ax, lo, hi)
    ax.set_ylabel("pointing error ε at each check [deg]")
    ax.set_xlabel(_xlabel(data))
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.13), fontsize=10, ncol=3)
    return fig, "Pointing error at the attitude checks"


def fig_wheel_momentum(runs: Sequence[Run], data: Sequence[RunData], plt: Any) -> tuple[Figure, str]:
    fig, ax = plt.subplots(figsize=(10, 5.5))
    for i, (r, d) in enumerate(zip(runs, data)):
        h = np.sqrt(sum(d.col(f"h_wheel[{k}]") ** 2 for k in (1, 2, 3))) * 1e3
        xc, _, hi, mean = binned(d.x, h, 160)
        st = _style(i)
        ax.plot(xc, hi, lw=1.3, label=f"{r.label}: peak (max {np.nanmax(h):.3g} mN·m·s)", **st)
        ax.plot(xc, mean, lw=0.9, alpha=0.55, color=st["color"], ls=":", label=f"{r.label}: mean")
    ax.set_ylabel("|h_a| wheel momentum [mN·m·s]")
    ax.set_title("peak and mean of |h_a| in each of 160 equal time bins", fontsize=10)
    return _finish(ax, data, "upper right"), "Wheel angular momentum |h_a|"


def fig_rbar_vbar(runs: Sequence[Run], data: Sequence[RunData], plt: Any) -> tuple[Figure, str]:
    fig, ax = plt.subplots(figsize=(10, 6))
    for i, (r, d) in enumerate(zip(runs, data)):
        rbar_vbar_axes(ax, d, label=r.label, **_style(i))
    _target_mark(ax)
    ax.set_xlabel("V-bar: along-track [m] (+ = direction of flight)")
    ax.set_ylabel("R-bar: radial [m] (+ = away from the Earth)")
    ax.set_title("○ start, ■ end; the target at the origin", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=10)
    return fig, "R-bar/V-bar view"


def _finish(ax: Axes, data: Sequence[RunData], loc: str, ncol: int = 1) -> Figure:
    ax.set_xlabel(_xlabel(data))
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc=loc, fontsize=10, ncol=ncol, framealpha=0.9)    # type: ignore[call-overload]
    fig = ax.get_figure()
    assert fig is not None
    return fig  # type: ignore[return-value]


def _all(pred: Callable[[RunData], bool]) -> Callable[[Sequence[RunData]], bool]:
    return lambda data: all(pred(d) for d in data)


def _coupled(d: RunData) -> bool:
    return d.has_orbit and d.has_attitude and bool(d.ev)


#: (file name, do the runs have it?, drawing function), in drawing order
COMPARE_FIGURES = (
    ("compare_distance.png", _all(lambda d: d.has_orbit), fig_distance),
    ("compare_delta_v.png", _all(lambda d: d.has_orbit), fig_delta_v),
    ("compare_pointing_error.png", _all(_coupled), fig_pointing),
    ("compare_wheel_momentum.png", _all(lambda d: "h_wheel[1]" in d.res), fig_wheel_momentum),
    ("compare_rbar_vbar.png", _all(lambda d: d.has_orbit), fig_rbar_vbar),
)


def plot_compare(runs: Sequence[Run], dest: Union[str, Path]) -> list[Path]:
    """Draw the overlaid figures the runs all have into ``dest``; their paths."""
    import matplotlib              # matplotlib (heavy) is loaded when figures are drawn only
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    data = [RunData.read(r.path) for r in runs]
    names = " vs ".join(r.label for r in runs)
    paths = []
    for fname, applies, draw in COMPARE_FIGURES:
        if not applies(data):
            continue
        fig, title = draw(runs, data, plt)
        fig.suptitle(f"{title} — {names}", fontsize=12)
        for ax in fig.axes:
            ax.tick_params(labelsize=10)
            ax.xaxis.label.set_fontsize(11)
            ax.yaxis.label.set_fontsize(11)
        fig.tight_layout()
        p = Path(dest) / fname
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)
    return paths


# ---------------------------------------------------------------- the output folder
def default_out(runs: Sequence[Run]) -> Path:
    """out/compare/<label>_vs_<label>… (characters other than letters, digits, . _ - become _;
    <first label>_vs_<n>_runs when that name would be long)."""
    safe = ["".join(ch if ch.isalnum() or ch in "._-" else "_" for ch in r.label)[:60] for r in runs]
    name = "_vs_".join(safe)
    return Path("out") / "compare" / (name if len(name) <= 120 else f"{safe[0]}_vs_{len(safe) - 1}_runs")


def check_out(out: Path, runs: Sequence[Run], option: str = "--out") -> None:
    """Refuse an output folder that is one of the runs, inside one, or holds one."""
    o = os.path.realpath(out)
    for r in runs:
        p = os.path.realpath(r.path)
        if os.path.commonpath([o, p]) in (o, p):
            where = "is" if o == p else "is inside" if os.path.commonpath([o, p]) == p else "holds"
            raise OrbattError(f"{option} {out}: {where} the run folder {r.path}; orbatt compare never writes "
                              f"into a run's folder (give another {option})")


def write_compare(runs: Sequence[Run], out: Path, plot: bool = True, option: str = "--out",
                  report: Optional[Callable[[str], None]] = None) -> tuple[str, list[Path]]:
    """Write compare.csv, compare.json and (``plot``) the figures into ``out``; (table text, files)."""
    check_out(out, runs, option)
    head, rows = summary_table(runs)
    with OutputFolder(out, manifest="compare.json", option=option, report=report) as folder:
        earlier = set(folder.owned)
        folder.claim(COMPARE_FILES)
        written = [folder.write_text("compare.csv", table_csv(head, rows))]
        figs = write_figures(folder, lambda stage: plot_compare(runs, stage)) if plot else []
        written += [folder.path / n for n in figs]
        folder.clear(earlier - {p.name for p in written} - {"compare.json"})   # a figure not drawn this time
        man = {"compare": [str(r.path) for r in runs], "labels": [r.label for r in runs],
               "reference": runs[0].label, "figures": [str(folder.path / n) for n in figs]}
        written.append(folder.write_manifest(man))
    return table_text(head, rows), written
