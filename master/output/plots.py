"""Figures of a run, drawn from its CSV files (never from simulation objects).

They mirror the paper's figures: relative position in the target's O frame
(Figs. 2, 9), a − a* (3, 10), thrust magnitude (4, 11) and direction (5),
MRPs (6), body rates (7), wheel torques (8) and the pointing error at each
firing with the limit drawn (12); plus the attitude error and the wheel
momentum, which a GNC engineer checks first; ``summary.png``: the coupled
run on one annotated page (distance, a − a*, pointing error, wheel momentum);
and ``rbar_vbar.png``: the path in the target's orbit plane, V-bar (along-track)
horizontal and R-bar (radial, up) vertical, the target at the origin.

One function per figure (``fig_<name>(run, plt) -> (Figure, title)``), listed in
:data:`FIGURES` with the condition under which the run has it.
"""
from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Optional, Sequence, Union

import numpy as np
from tqdm import tqdm

from orbatt_core.kepler import orbital_period

from ..errors import OrbattError
from .run_folder import EVENTS_CSV, MANIFEST_JSON, RESULTS_CSV, is_finished, read_manifest

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

REL_COLUMNS = ("rel_pos_radial_m", "rel_pos_along_m", "rel_pos_cross_m")
COMPONENTS = ("radial", "along-track", "cross-track")


def _read_csv(path: Path) -> dict[str, np.ndarray]:
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        return {}
    head, body = rows[0], rows[1:]
    cols: dict[str, np.ndarray] = {}
    for j, name in enumerate(head):
        vals: list[Any] = []
        for r in body:
            x = r[j] if j < len(r) else ""
            try:
                vals.append(float(x) if x != "" else np.nan)
            except ValueError:
                vals.append(x)
        cols[name] = np.array(vals, dtype=object if any(isinstance(v, str) for v in vals) else float)
    return cols


@dataclass
class RunData:
    """What the figures read from a run folder.

    Attributes
    ----------
    res, ev : dict of str → ndarray
        Columns of results.csv and events.csv (empty cells NaN).
    sc : dict
        The scenario as recorded in manifest.json; ``summary`` its summary.
    period : float or None
        [s] target orbital period (None for attitude-only runs): the time axis
        is in target orbits when it is known, else in seconds.
    name, alg : str
        Scenario name and algorithm (figure titles).
    x : ndarray
        The time axis of the rows of results.csv (in target orbits or s, see ``period``).
    """
    out: Path
    res: dict[str, np.ndarray]
    ev: dict[str, np.ndarray]
    sc: dict[str, Any]
    summary: dict[str, Any]
    name: str
    alg: str
    period: Optional[float] = None
    x: np.ndarray = field(default_factory=lambda: np.array([]), repr=False)
    partial: Optional[dict[str, Any]] = None   #: the manifest's partial_summary of a run that did not finish

    @classmethod
    def read(cls, out_dir: Union[str, Path]) -> RunData:
        """The files of the run folder ``out_dir`` (events.csv and manifest.json may be missing)."""
        out = Path(out_dir)
        res = _read_csv(out / RESULTS_CSV)
        ev = _read_csv(out / EVENTS_CSV) if (out / EVENTS_CSV).is_file() else {}
        man = read_manifest(out) if (out / MANIFEST_JSON).is_file() else {}
        sc = man.get("scenario") or {}
        run = cls(out, res, ev, sc, man.get("summary") or {}, sc.get("name", out.name), man.get("algorithm", ""))
        if man and not is_finished(man, default=True):
            run.partial = man.get("partial_summary") or {}
        if run.has_orbit and sc:
            a = sc["target"]["a_km"] * 1e3
            run.period = orbital_period(a, sc["target"]["mu_m3_s2"])
        t = res.get("time", np.array([]))
        run.x = t / run.period if run.period else t
        return run

    @property
    def has_orbit(self) -> bool:
        """Whether results.csv has the orbit columns."""
        return "rel_pos_radial_m" in self.res

    @property
    def has_attitude(self) -> bool:
        """Whether results.csv has the attitude columns."""
        return "sigma[1]" in self.res

    @property
    def xlabel(self) -> str:
        """Label of the time axis (target orbits, or seconds)."""
        return "time [target orbits]" if self.period else "time [s]"

    def col(self, name: str) -> np.ndarray:
        """Column ``name`` of results.csv as floats."""
        return self.res[name].astype(float)

    @property
    def orbit_rows(self) -> np.ndarray:
        """Mask of the rows that carry the orbit columns."""
        return ~np.isnan(self.col("rel_pos_radial_m"))

    @property
    def firing_rows(self) -> np.ndarray:
        """Mask of the orbit rows with thrust."""
        return self.orbit_rows & (self.col("thrust_N") > 0)

    def distance(self) -> np.ndarray:
        """[m] |chaser − target| on every row (NaN where the orbit columns are empty)."""
        return np.sqrt(sum(self.col(c) ** 2 for c in REL_COLUMNS))

    def events_named(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(x, pointing error [deg]) of the events called name."""
        if not self.ev or not len(self.ev.get("time", ())):
            return np.array([]), np.array([])
        m = self.ev["event"] == name
        t = self.ev["time"].astype(float)[m]
        return (t / self.period if self.period else t), self.ev["pointing_error_deg"].astype(float)[m]

    @property
    def pointing_limit(self) -> float:
        """[deg] the scenario's pointing limit."""
        return self.sc.get("spacecraft", {}).get("pointing_limit_deg", 5.0)

    @property
    def converged_below_m(self) -> float:
        """[m] the run's convergence threshold."""
        return self.summary.get("converged_below_m", 10.0)


# ---------------------------------------------------------------- helpers
def _degree_ticks(ax: Axes, lo: float, hi: float) -> None:
    """Plain degree labels (1, 2, 5, 10, 20 ...) on a log axis spanning lo..hi [deg]."""
    from matplotlib.ticker import FixedLocator, NullFormatter, ScalarFormatter   # matplotlib: when drawing only
    cands = [0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1, 2, 3, 5, 10, 20, 30, 50, 100, 180]
    ticks = [c for c in cands if lo <= c <= hi] or [lo, hi]
    ax.yaxis.set_major_locator(FixedLocator(ticks))
    ax.yaxis.set_major_formatter(ScalarFormatter())
    ax.yaxis.set_minor_formatter(NullFormatter())


def _distance_axes(ax: Axes, run: RunData, with_slot: bool = True) -> None:
    """|chaser − target| (and distance to the slot when it differs), log, with the threshold line."""
    m = run.orbit_rows
    xs, rn = run.x[m], run.distance()[m]
    ax.semilogy(xs, rn, color="k", lw=1, label="|chaser − target|")
    if with_slot and "slot_error_m" in run.res:
        se = run.col("slot_error_m")[m]
        if np.nanmax(np.abs(se - rn)) > 1e-3:
            ax.semilogy(xs, se, color="tab:purple", lw=1, label="distance to the formation slot")
    thr = run.converged_below_m
    ax.axhline(thr, color="r", ls="--", lw=1, label=f"{thr:g} m")
    conv = run.summary.get("convergence_orbit")
    if conv is not None and run.period:
        ax.axvline(conv, color="tab:green", ls=":", lw=1)
        # below the threshold line and left of the convergence line: the distance curve is above
        # the threshold there (it crosses it for the last time at the line)
        ax.annotate(f"within {thr:g} m from orbit {conv:.2f} on", (conv, thr), xytext=(-5, -5),
                    textcoords="offset points", ha="right", va="top", fontsize=8, color="tab:green")
    ax.set_ylabel("distance [m]")
    ax.grid(True, which="both", alpha=0.3)


def _pointing_points(ax: Axes, run: RunData, ms: float = 3) -> np.ndarray:
    """ε at each firing (dots) and at each failed check (crosses), with the limit line."""
    xf, pf = run.events_named("fire_start")
    xc, pc = run.events_named("check_fail")
    ax.plot(xf, pf, "o", ms=ms, label=f"at firing ({len(xf)})")
    if len(xc):
        ax.plot(xc, pc, "x", ms=ms + 1, color="0.5", label=f"check failed, no firing ({len(xc)})")
    lim = run.pointing_limit
    ax.axhline(lim, color="r", ls="--", lw=1, label=f"limit {lim:g}°")
    return np.concatenate([pf, pc])


# ---------------------------------------------------------------- the figures
def fig_relative_position(run: RunData, plt: Any) -> tuple[Figure, str]:
    """Paper Figs. 2, 9: along-track, then radial and cross-track on their own scale, then the distance."""
    m = run.orbit_rows
    xs = run.x[m]
    fig, (ax1, ax2, ax3) = plt.subplots(3, 1, figsize=(9, 8.5), sharex=True,
                                        gridspec_kw={"height_ratios": (1, 1, 1.2)})
    ax1.plot(xs, run.col("rel_pos_along_m")[m], color="C1")
    ax1.set_ylabel("along-track [m]")
    for col, lab, c in (("rel_pos_radial_m", "radial", "C0"), ("rel_pos_cross_m", "cross-track", "C2")):
        ax2.plot(xs, run.col(col)[m], color=c, label=lab)
    ax2.set_ylabel("radial, cross-track [m]")
    ax2.legend(loc="upper right", fontsize=8)
    for ax in (ax1, ax2):
        ax.axhline(0.0, color="0.4", lw=0.6)
        ax.grid(True, alpha=0.3)
    _distance_axes(ax3, run)
    ax3.legend(loc="lower left", fontsize=8)
    ax3.set_xlabel(run.xlabel)
    ax1.set_title("chaser − target in the target's O frame (radial r̂, along-track θ̂ = ĥ×r̂, cross-track ĥ; SPEC §1)",
                  fontsize=9)
    return fig, "Relative position in the target's orbital frame"


def fig_semi_major_axis(run: RunData, plt: Any) -> tuple[Figure, str]:
    """Paper Figs. 3, 10: a_chaser − a_target."""
    m = run.orbit_rows
    fig, ax = plt.subplots(figsize=(9, 4))
    ax.plot(run.x[m], run.col("a_chaser_m")[m] - run.col("a_target_m")[m], lw=0.8)
    ax.axhline(0.0, color="0.4", lw=0.6)
    ax.set_ylabel("a_chaser − a_target [m]")
    ax.set_xlabel(run.xlabel)
    ax.grid(True, alpha=0.3)
    return fig, "Semi-major axis difference"


def fig_thrust_magnitude(run: RunData, plt: Any) -> tuple[Figure, str]:
    """Paper Figs. 4, 11: thrust while firing, in mN (the column ``thrust_N`` is in N)."""
    f = run.firing_rows
    fig, ax = plt.subplots(figsize=(9, 4))
    ax.semilogy(run.x[f], run.col("thrust_N")[f] * 1e3, ".", ms=3)
    ax.set_ylabel("thrust while firing [mN]\n(results.csv thrust_N [N] × 10³)")
    ax.set_xlabel(run.xlabel)
    ax.grid(True, which="both", alpha=0.3)
    return fig, "Thrust magnitude at each firing"


def fig_thrust_direction(run: RunData, plt: Any) -> tuple[Figure, str]:
    """Paper Fig. 5: unit thrust vector in the O frame while firing, with the bands explained."""
    f = run.firing_rows
    fig, ax = plt.subplots(figsize=(9, 4.8))
    for col, lab in zip(("thrust_dir_radial", "thrust_dir_along", "thrust_dir_cross"), COMPONENTS):
        ax.plot(run.x[f], run.col(col)[f], ".", ms=3, label=lab)
    ax.set_ylabel("thrust direction\n(unit vector, target O frame)")
    ax.set_xlabel(run.xlabel)
    ax.set_ylim(-1.05, 1.05)
    ax.legend(loc="lower right", fontsize=8)
    ax.grid(True, alpha=0.3)
    if run.has_attitude:
        ax.text(0.0, -0.2, "Bands: thrust is applied along the actual thruster axis, which misses the command by "
                f"the pointing error ε ≤ {run.pointing_limit:g}° of that firing\n(pointing_error.png). When "
                "successive firings settle into a repeating cycle of ε values, each component shows one band "
                "per value.", transform=ax.transAxes, fontsize=7.5, va="top")
    return fig, "Thrust direction while firing"


def _first_slews_window(run: RunData) -> Optional[tuple[float, float]]:
    """x range of the first few slews (about 20 slew starts), for the MRP detail panel."""
    xs, _ = run.events_named("slew_start")
    if len(xs) < 4:
        return None
    return xs[0], xs[min(len(xs) - 1, 20)]


def fig_mrp(run: RunData, plt: Any) -> tuple[Figure, str]:
    """Paper Fig. 6: σ_B/N; for a long run, a detail of the first slews under the whole run."""
    window = _first_slews_window(run) if run.period else None
    n = 2 if window else 1
    fig, axes = plt.subplots(n, 1, figsize=(10, 3.6 * n + 0.4), squeeze=False)
    axes = axes[:, 0]
    for ax in axes:
        for k in (1, 2, 3):
            ax.plot(run.x, run.col(f"sigma[{k}]"), lw=0.7, color=f"C{k - 1}", label=f"σ{k}")
        if run.period:
            ax.set_ylim(-1.05, 1.05)
        ax.set_ylabel("σ_B/N (MRP)")
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=8, title="shadow set\n|σ| ≤ 1",
                   title_fontsize=7)
    axes[-1].set_xlabel(run.xlabel)
    if window:
        lo, hi = window
        axes[0].axvspan(lo, hi, color="0.85", zorder=0)
        axes[1].set_xlim(lo, hi)
        n_slews = int(np.sum((run.events_named("slew_start")[0] >= lo) & (run.events_named("slew_start")[0] < hi)))
        axes[1].set_title(f"detail of the shaded interval ({n_slews} slew starts): each step is a slew; "
                          "a vertical jump is a switch to the shadow set", fontsize=8)
        axes[0].set_xlabel(run.xlabel)
    return fig, "Modified Rodrigues Parameters"


def fig_attitude_error(run: RunData, plt: Any) -> tuple[Figure, str]:
    """Attitude error Φ(σ_B/R), log, down to the smallest value written (no floor)."""
    ae = run.col("attitude_error_deg")
    pos = ae > 0
    fig, ax = plt.subplots(figsize=(9, 4))
    ax.semilogy(run.x[pos], ae[pos], lw=0.8, color="k")
    zeros = int(np.sum(ae == 0))
    if zeros:
        ax.text(0.99, 0.97, f"{zeros} rows with Φ = 0 exactly (not drawn on a log axis)", ha="right",
                va="top", transform=ax.transAxes, fontsize=8)
    ax.set_ylabel("attitude error Φ(σ_B/R) [deg]")
    ax.set_xlabel(run.xlabel)
    ax.grid(True, which="both", alpha=0.3)
    return fig, "Attitude error relative to the desired attitude"


def _three_axes(run: RunData, cols: str, ylabel: str, scale: float, limit: Optional[float] = None,
                limit_label: str = "") -> Figure:
    """One panel per component of a vector column (body rates, wheel torques, wheel momentum)."""
    import matplotlib.pyplot as plt        # matplotlib (heavy) is loaded when figures are drawn only
    fig, axes = plt.subplots(3, 1, figsize=(9, 6.5), sharex=True)
    sym, unit = ylabel.split(" ", 1)
    for k, ax in enumerate(axes, 1):
        ax.plot(run.x, run.col(f"{cols}[{k}]") * scale, lw=0.8, color=f"C{k - 1}")
        if limit is not None:
            for sgn in (1, -1):
                ax.axhline(sgn * limit, color="r", ls="--", lw=0.8)
        ax.set_ylabel(f"{sym}{k} {unit}")
        ax.grid(True, alpha=0.3)
    if limit is not None:
        axes[0].plot([], [], "r--", lw=0.8, label=limit_label)
        axes[0].legend(loc="upper right")
    axes[-1].set_xlabel(run.xlabel)
    return fig


def fig_body_rates(run: RunData, plt: Any) -> tuple[Figure, str]:
    """Paper Fig. 7: ω_B/N in B."""
    return _three_axes(run, "omega", "ω_B/N [rad/s]", 1.0), "Body rates (in B)"


def fig_wheel_torques(run: RunData, plt: Any) -> tuple[Figure, str]:
    """Paper Fig. 8: wheel motor torques g_a, with ±torque_max when the controller saturates."""
    ctrl = run.sc.get("controller", {})
    tmax = ctrl.get("torque_max_N_m") if ctrl.get("saturate") else None
    limit = None if tmax is None else tmax * 1e3
    fig = _three_axes(run, "wheel_torque", "g_a [mN·m]", 1e3, limit,
                      "" if limit is None else f"±torque_max = {limit:g} mN·m")
    return fig, "Wheel motor torques"


def fig_wheel_momentum(run: RunData, plt: Any) -> tuple[Figure, str]:
    """Wheel angular momentum h_a."""
    return _three_axes(run, "h_wheel", "h_a [mN·m·s]", 1e3), "Wheel angular momentum"


def fig_pointing_error(run: RunData, plt: Any) -> tuple[Figure, str]:
    """Paper Fig. 12: ε at each firing and failed check; a linear detail around the limit below."""
    lim = run.pointing_limit
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True, gridspec_kw={"height_ratios": (3, 2)})
    allv = _pointing_points(ax1, run)
    allv = allv[np.isfinite(allv) & (allv > 0)]
    ax1.set_yscale("log")
    if len(allv):
        lo, hi = float(allv.min()) * 0.9, float(allv.max()) * 1.1
        ax1.set_ylim(lo, hi)
        _degree_ticks(ax1, lo, hi)
    ax1.set_ylabel("pointing error ε [deg]")
    ax1.legend(loc="upper right", fontsize=8)
    ax1.grid(True, which="both", alpha=0.3)
    band = 0.25
    _pointing_points(ax2, run, ms=2.5)
    ax2.set_ylim(lim - band, lim + band)
    _, pc = run.events_named("check_fail")
    _, pf = run.events_named("fire_start")
    near_fail = int(np.sum((pc > lim) & (pc <= lim + band)))
    near_fire = int(np.sum((pf > lim - band) & (pf <= lim)))
    ax2.set_title(f"detail within ±{band:g}° of the limit: {near_fail} failed checks just above it, "
                  f"{near_fire} firings just below", fontsize=8)
    ax2.set_ylabel("ε [deg]")
    ax2.set_xlabel(run.xlabel)
    ax2.grid(True, alpha=0.3)
    return fig, "Angle between commanded and actual thrust direction"


def _thrust_events(run: RunData, name: str) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """(x, {column: values}) of the events ``name`` with the thruster-error columns."""
    m = run.ev["event"] == name
    t = run.ev["time"].astype(float)[m]
    cols = ("pointing_error_deg", "thrust_error_deg", "misalignment_deg", "dv_cmd_m_s", "dv_m_s")
    return (t / run.period if run.period else t), {c: run.ev[c].astype(float)[m] for c in cols}


def fig_thruster_errors(run: RunData, plt: Any) -> tuple[Figure, str]:
    """Thruster errors: per firing, the angles between the commanded, the nominal
    and the actual ΔV, and |ΔV| actual against commanded (firings below the minimum impulse bit marked)."""
    x, e = _thrust_events(run, "fire_start")
    xs, es = _thrust_events(run, "min_impulse_skip")
    sp = run.sc.get("spacecraft", {})
    fig, (ax1, ax2, ax3) = plt.subplots(3, 1, figsize=(9, 8.5), sharex=True,
                                        gridspec_kw={"height_ratios": (3, 3, 1.3)})
    ax1.plot(x, e["thrust_error_deg"], "o", ms=3, label="actual ΔV vs command (what the orbit gets)")
    ax1.plot(x, e["pointing_error_deg"], ".", ms=2.5, color="0.45", label="nominal axis vs command (the check's ε)")
    ax1.plot(x, e["misalignment_deg"], "-", lw=1.2, color="C2", label="actual vs nominal ΔV (misalignment)")
    ax1.axhline(run.pointing_limit, color="r", ls="--", lw=1, label=f"pointing limit {run.pointing_limit:g}°")
    ax1.set_ylabel("angle at each firing [deg]")
    top = max([run.pointing_limit] + [float(v) for v in e["thrust_error_deg"] if np.isfinite(v)])
    ax1.set_ylim(0.0, 1.45 * top)            # room for the legend above the points
    ax1.legend(loc="upper right", fontsize=7.5, ncol=2)
    ax1.grid(True, alpha=0.3)
    ax1.set_title(f"misalignment {sp.get('thruster_misalignment_deg', 0.0):g}° at azimuth "
                  f"{sp.get('thruster_misalignment_azimuth_deg', 0.0):g}°, scale error "
                  f"{sp.get('thrust_scale_error', 0.0):+g}, minimum impulse bit "
                  f"{sp.get('min_impulse_bit_N_s', 0.0):g} N·s", fontsize=9, loc="left")
    ax2.semilogy(x, e["dv_cmd_m_s"], "o", ms=4, mfc="none", color="C0", label=f"commanded ({len(x)} fired)")
    ax2.semilogy(x, e["dv_m_s"], ".", ms=2.5, color="C1", label="actual")
    if len(xs):
        ax2.semilogy(xs, es["dv_cmd_m_s"], "x", ms=4, color="C3",
                     label=f"commanded, below the minimum impulse bit: not fired ({len(xs)})")
    bit, mass = sp.get("min_impulse_bit_N_s", 0.0), sp.get("mass_kg", 0.0)
    if bit > 0.0 and mass > 0.0:
        ax2.axhline(bit / mass, color="r", ls="--", lw=1, label=f"minimum impulse bit / mass = {bit / mass:.3g} m/s")
    ax2.set_ylabel("|ΔV| of the firing [m/s]")
    ax2.legend(loc="upper right", fontsize=7.5)
    ax2.grid(True, which="both", alpha=0.3)
    ax3.plot(x, 100.0 * (e["dv_m_s"] / e["dv_cmd_m_s"] - 1.0), ".", ms=3, color="C1")
    ax3.axhline(0.0, color="0.4", lw=0.6)
    ax3.set_ylabel("|ΔV| / |ΔV_cmd| − 1\n[%] (scale error)", fontsize=8)
    ax3.set_xlabel(run.xlabel)
    ax3.grid(True, alpha=0.3)
    return fig, "Thruster errors: actual against commanded ΔV at each firing"


def _summary_text(run: RunData) -> str:
    s = run.summary
    lines = []
    if run.partial is not None:
        p = run.partial
        end = f" at {p['simulated_time_s'] / run.period:.2f} orbits" if run.period and "simulated_time_s" in p else ""
        return "\n".join([f"PARTIAL RUN: it stopped{end} (interrupted or failed)",
                           f"{p.get('firings', '?')} firings, {p.get('failed_checks', '?')} failed checks so far"])
    if s.get("convergence_orbit") is not None:
        lines.append(f"within {run.converged_below_m:g} m of the slot from orbit {s['convergence_orbit']:.2f}")
    elif "final_slot_error_m" in s:
        lines.append(f"not within {run.converged_below_m:g} m of the slot")
    if s.get("final_rel_pos_m") is not None:
        lines.append(f"final |chaser − target| {s['final_rel_pos_m']:.2f} m")
    if "delta_v_m_s" in s:
        lines.append(f"ΔV {s['delta_v_m_s']:.4f} m/s, burn time {s.get('burn_time_s', 0):.0f} s")
    if "firings" in s:
        lines.append(f"{s['firings']} firings, {s.get('failed_checks', 0)} failed checks")
    if "max_pointing_error_at_firing_deg" in s:
        lines.append(f"max ε at firing {s['max_pointing_error_at_firing_deg']:.3f}° "
                     f"({s.get('firings_above_limit', 0)} above the limit)")
    return "\n".join(lines)


#: bins of the summary's min–max bands over the whole run (about 2 pixels each at 110 dpi)
SUMMARY_BINS = 400


def binned(x: np.ndarray, y: np.ndarray, bins: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(bin centre, min, max, mean) of y over ``bins`` equal bins of x (empty bins left out; NaN skipped)."""
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    if not len(x):
        return (np.array([]),) * 4
    edges = np.linspace(float(x.min()), float(x.max()), bins + 1)
    idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, bins - 1)
    count = np.bincount(idx, minlength=bins)
    lo, hi = np.full(bins, np.inf), np.full(bins, -np.inf)
    np.minimum.at(lo, idx, y)
    np.maximum.at(hi, idx, y)
    keep = count > 0
    mean = np.bincount(idx, weights=y, minlength=bins)[keep] / count[keep]
    return 0.5 * (edges[:-1] + edges[1:])[keep], lo[keep], hi[keep], mean


def _band(ax: Axes, x: np.ndarray, y: np.ndarray, color: str, label: str, ls: str = "-") -> Any:
    """y as its min–max band and mean line over :data:`SUMMARY_BINS` bins of the run; the line."""
    xc, lo, hi, mean = binned(x, y, SUMMARY_BINS)
    ax.fill_between(xc, lo, hi, color=color, alpha=0.25, lw=0)
    line, = ax.plot(xc, mean, color=color, lw=1.0, ls=ls, label=label)
    return line


#: slews of more than 90° from which the summary shades their span and adds a detail panel
MIN_REVERSALS = 10


def _reversals(run: RunData) -> tuple[int, float, float]:
    """Slews of more than 90° (the thrust command reversed): (count, first x, last x)."""
    xs, eps = run.events_named("slew_start")
    big = xs[eps > 90.0]
    return (len(big), float(big[0]), float(big[-1])) if len(big) else (0, 0.0, 0.0)


def _detail_window(run: RunData, cycles: int = 3) -> Optional[tuple[float, float]]:
    """x range of ``cycles`` slew-check-fire cycles in the middle of the reversals (or the first ones)."""
    xf, _ = run.events_named("fire_start")
    n, first, last = _reversals(run)
    if len(xf) < cycles + 1:
        return None
    j = int(np.searchsorted(xf, 0.5 * (first + last))) if n else 0
    j = min(j, len(xf) - cycles - 1)
    return float(xf[j]), float(xf[j + cycles])


def _summary_degree_ticks(ax: Axes, lo: float, hi: float, limit: float) -> None:
    """:func:`_degree_ticks`, or over more than two decades only the powers of ten and the limit
    (the 1-2-5 ticks of three decades crowd a short panel)."""
    if hi / lo <= 100.0:
        _degree_ticks(ax, lo, hi)
        return
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullFormatter   # matplotlib: when drawing only
    ticks = sorted({10.0 ** k for k in range(math.floor(math.log10(lo)), math.ceil(math.log10(hi)) + 1)
                    if lo <= 10.0 ** k <= hi} | {limit})
    ax.yaxis.set_major_locator(FixedLocator(ticks))
    ax.yaxis.set_major_formatter(FuncFormatter(lambda y, _: f"{y:g}"))
    ax.yaxis.set_minor_formatter(NullFormatter())


def _detail_panel(ax: Axes, run: RunData, lo: float, hi: float) -> None:
    """The wheel momentum from x = lo to hi as written, with the firings and failed checks."""
    sel = (run.x >= lo) & (run.x <= hi)
    scale = run.period or 1.0
    for k in (1, 2, 3):
        ax.plot((run.x[sel] - lo) * scale, run.col(f"h_wheel[{k}]")[sel] * 1e3, lw=1.0,
                ls="--" if k == 1 else "-", color=f"C{k - 1}", label=f"h_a{k}")
    for name, mk in (("fire_start", "^"), ("check_fail", "x")):
        xe, _ = run.events_named(name)
        xe = xe[(xe >= lo) & (xe <= hi)]
        ax.plot((xe - lo) * scale, np.zeros_like(xe), mk, color="k" if mk == "^" else "0.5", ms=6,
                label="fire start" if mk == "^" else "check failed")
    ax.set_xlim(0.0, (hi - lo) * scale)
    ha = np.concatenate([run.col(f"h_wheel[{k}]")[sel] * 1e3 for k in (1, 2, 3)])
    ha = ha[np.isfinite(ha)]
    if len(ha):                 # headroom above the curves for the legend
        y0, y1 = float(min(ha.min(), 0.0)), float(max(ha.max(), 0.0))
        span = (y1 - y0) or 1.0
        ax.set_ylim(y0 - 0.08 * span, y1 + 0.4 * span)
    ax.set_ylabel("h_a [mN·m·s]")
    ax.set_xlabel(f"time from orbit {lo:.3f} [s]" if run.period else f"time from {lo:.0f} s [s]")
    ax.legend(loc="upper right", fontsize=8, ncol=5)
    ax.set_title("detail of the purple interval: three slew-check-fire cycles, every row written",
                 fontsize=10, loc="left")


def fig_summary(run: RunData, plt: Any) -> tuple[Figure, str]:
    """The coupled run on one page: distance, a − a*, pointing error, wheel momentum, key numbers.

    a − a* and the wheel momentum are drawn as their mean over each 1/400 of the run with the
    min–max band around it: where the command reverses every slew-check-fire cycle (paper_coupled,
    orbits 0–2), both swing every cycle (about 2 minutes) and their lines would fill a solid block.
    That span is shaded, and a last panel shows three such cycles as they are.
    """
    n_rev, first, last = _reversals(run)
    window = _detail_window(run) if n_rev >= MIN_REVERSALS else None
    if window:
        fig, axes = plt.subplots(5, 1, figsize=(9, 13), gridspec_kw={"height_ratios": (1, 1, 1, 1, 0.8)})
        for ax in axes[1:4]:
            ax.sharex(axes[0])
    else:
        fig, axes = plt.subplots(4, 1, figsize=(9, 11), sharex=True)
    _distance_axes(axes[0], run)
    axes[0].legend(loc="lower left", fontsize=8)
    axes[0].set_title("distance to the target", fontsize=10, loc="left")
    m = run.orbit_rows
    da = run.col("a_chaser_m")[m] - run.col("a_target_m")[m]
    _band(axes[1], run.x[m], da, "C0", "a_chaser − a_target")
    axes[1].axhline(0.0, color="0.4", lw=0.6)
    axes[1].set_ylabel("a_chaser − a_target [m]")
    bins = f"1/{SUMMARY_BINS} of the run"
    axes[1].set_title(f"semi-major axis difference (line: mean, band: min–max over each {bins})",
                      fontsize=10, loc="left")
    allv = _pointing_points(axes[2], run, ms=2)
    allv = allv[np.isfinite(allv) & (allv > 0)]
    lo, hi = ((min(float(allv.min()) * 0.9, run.pointing_limit), max(float(allv.max()) * 1.1, run.pointing_limit))
              if len(allv) else (1.0, 1.0))
    if hi / lo > 3.0:               # a log axis over the points and the limit line (it may be far above them)
        axes[2].set_yscale("log")
        _summary_degree_ticks(axes[2], lo, hi, run.pointing_limit)
    axes[2].set_ylabel("pointing error ε [deg]")
    axes[2].legend(loc="upper right", fontsize=8)
    axes[2].set_title("pointing error at each attitude check", fontsize=10, loc="left")
    # h_a1 drawn last (on top, dashed: it is the smallest), the legend in wheel order
    lines = {k: _band(axes[3], run.x, run.col(f"h_wheel[{k}]") * 1e3, f"C{k - 1}", f"h_a{k}",
                      "--" if k == 1 else "-") for k in (3, 2, 1)}
    axes[3].set_ylabel("h_a [mN·m·s]")
    axes[3].legend([lines[k] for k in (1, 2, 3)], [f"h_a{k}" for k in (1, 2, 3)],
                   loc="upper right", fontsize=8, ncol=3)
    axes[3].set_title(f"wheel angular momentum (line: mean, band: min–max over each {bins})",
                      fontsize=10, loc="left")
    axes[3].set_xlabel(run.xlabel)
    if n_rev >= MIN_REVERSALS:
        for ax in axes[1:4]:
            ax.axvspan(first, last, color="0.9", zorder=0)
        axes[1].annotate(f"shaded: first to last of {n_rev} slews of more than 90° (the command reversed)",
                         (0.99, 0.96), xycoords="axes fraction", ha="right", va="top", fontsize=9, color="0.3")
    if window:
        for ax in axes[1:4]:
            ax.axvspan(window[0], window[1], color="tab:purple", alpha=0.3, zorder=0)
        _detail_panel(axes[4], run, *window)
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
    for ax in axes[:3]:
        ax.tick_params(labelbottom=False)
    axes[0].text(0.99, 0.97, _summary_text(run), transform=axes[0].transAxes, ha="right", va="top",
                 fontsize=9, bbox={"boxstyle": "round", "fc": "white", "ec": "0.7", "alpha": 0.9})
    return fig, "Coupled run at a glance"


def _error_panels(run: RunData, groups: Sequence[tuple[Sequence[str], Sequence[str], str, float, float,
                                                      Sequence[float]]]) -> Figure:
    """Estimate − truth, one panel per component, a column per group, each with its ±1σ band about
    its bias. ``groups``: (the three components' labels, the three columns, unit shown, scale from
    the columns' unit to it, σ, the three biases; σ and biases in the unit shown)."""
    import matplotlib.pyplot as plt        # matplotlib (heavy) is loaded when figures are drawn only
    fig, axes = plt.subplots(3, len(groups), figsize=(11, 6.5), sharex=True, squeeze=False)
    for g, (labels, cols, unit, scale, sigma, bias) in enumerate(groups):
        for k in range(3):
            ax = axes[k][g]
            y = run.col(cols[k]) * scale
            m = ~np.isnan(y)
            ax.plot(run.x[m], y[m], lw=0.5, color=f"C{k}", label="estimate − truth")
            if sigma > 0.0:
                ax.axhspan(bias[k] - sigma, bias[k] + sigma, color="0.5", alpha=0.2, lw=0,
                           label=f"bias ± 1σ (σ = {sigma:.3g} {unit})")
            ax.axhline(bias[k], color="k", lw=0.6, ls="--")
            n, mean, std = int(m.sum()), float(np.mean(y[m])) if m.any() else 0.0, float(np.std(y[m])) if m.any() else 0.0
            ax.text(0.01, 0.97, f"mean {mean:.3g}, std {std:.3g} {unit} (n = {n})", transform=ax.transAxes,
                    va="top", fontsize=7.5, bbox=dict(facecolor="white", alpha=0.7, lw=0))
            ax.set_ylabel(f"{labels[k]} [{unit}]", fontsize=8.5)
            ax.grid(True, alpha=0.3)
        axes[0][g].legend(loc="lower right", fontsize=7.5)
        axes[-1][g].set_xlabel(run.xlabel)
    return fig


def _nav(run: RunData) -> dict[str, Any]:
    return run.sc.get("navigation", {})


def fig_navigation_orbit(run: RunData, plt: Any) -> tuple[Figure, str]:
    """The guidance's knowledge error of the relative position and velocity on the RSW axes, with
    the ±1σ band of [navigation] (√2 σ for absolute navigation: two independent errors)."""
    n = _nav(run)
    f = 1.0 if n.get("relative", True) else math.sqrt(2.0)
    sp = f * math.hypot(n.get("position_sigma_m", 0.0), n.get("position_markov_sigma_m", 0.0))
    sv = f * math.hypot(n.get("velocity_sigma_m_s", 0.0), n.get("velocity_markov_sigma_m_s", 0.0))
    axes = ("radial", "along", "cross")
    # the band about 0: a bias in N turns on the RSW axes
    fig = _error_panels(run, (
        ([f"Δr {a}" for a in axes], [f"nav_rel_pos_error_{a}_m" for a in axes], "m", 1.0, sp, (0.0, 0.0, 0.0)),
        ([f"Δv {a}" for a in axes], [f"nav_rel_vel_error_{a}_m_s" for a in axes], "mm/s", 1e3, sv * 1e3,
         (0.0, 0.0, 0.0))))
    return fig, "Relative navigation error (estimate − truth, target's RSW axes)"


def fig_navigation_attitude(run: RunData, plt: Any) -> tuple[Figure, str]:
    """The controller's knowledge error of the attitude (rotation vector, arcsec) and of the body rate,
    in B, with the bias and ±1σ band of [navigation]."""
    n = _nav(run)
    sa = math.hypot(n.get("attitude_sigma_arcsec", 0.0), n.get("attitude_markov_sigma_arcsec", 0.0))
    sr = math.hypot(n.get("rate_sigma_rad_s", 0.0), n.get("rate_markov_sigma_rad_s", 0.0))
    fig = _error_panels(run, (
        ([f"δθ{k}" for k in (1, 2, 3)], [f"nav_attitude_error_arcsec[{k}]" for k in (1, 2, 3)], "arcsec", 1.0, sa,
         n.get("attitude_bias_arcsec", (0.0, 0.0, 0.0))),
        ([f"δω{k}" for k in (1, 2, 3)], [f"nav_rate_error_rad_s[{k}]" for k in (1, 2, 3)], "µrad/s", 1e6, sr * 1e6,
         [b * 1e6 for b in n.get("rate_bias_rad_s", (0.0, 0.0, 0.0))])))
    return fig, "Attitude navigation error (estimate − truth, in B: star tracker and gyro)"


def _slot_is_target(run: RunData) -> bool:
    """Whether the chaser's goal is the target itself (slot error = distance on every row)."""
    if "slot_error_m" not in run.res:
        return True
    m = run.orbit_rows
    return bool(np.nanmax(np.abs(run.col("slot_error_m")[m] - run.distance()[m]), initial=0.0) < 1e-3)


def rbar_vbar_axes(ax: Axes, run: RunData, color: str = "k", label: Optional[str] = None,
                   marks: bool = True, ls: str = "-") -> tuple[np.ndarray, np.ndarray]:
    """The chaser's path in the target's orbit plane: along-track (V-bar) on x, radial (R-bar, up =
    away from the Earth) on y, the target at the origin; start ○ and end ■ marked. Returns (x, y) [m]."""
    m = run.orbit_rows
    v, r = run.col("rel_pos_along_m")[m], run.col("rel_pos_radial_m")[m]
    ax.plot(v, r, color=color, lw=0.8, label=label, ls=ls)
    if marks and len(v):
        ax.plot(v[0], r[0], "o", ms=8, mfc="none", mec=color, mew=1.5, zorder=5)
        ax.plot(v[-1], r[-1], "s", ms=6, color=color, zorder=5)
    return v, r


def _target_mark(ax: Axes) -> None:
    ax.plot(0, 0, marker="P", ms=11, color="firebrick", mec="white", zorder=6, ls="none", label="target")
    ax.axhline(0.0, color="0.55", lw=0.6, zorder=0)
    ax.axvline(0.0, color="0.55", lw=0.6, zorder=0)


def _fit(ax: Axes, xs: np.ndarray, ys: np.ndarray, pad: float = 0.06) -> bool:
    """Axis limits fitting the points, with a margin; the origin too when it is near them
    (within a third of the span). Returns whether the origin is in the frame."""
    xs, ys = xs[np.isfinite(xs)], ys[np.isfinite(ys)]
    if not len(xs):
        return True
    near = all(min(float(v.min()), 0.0) >= float(v.min()) - (float(v.max()) - float(v.min())) / 3
               and max(float(v.max()), 0.0) <= float(v.max()) + (float(v.max()) - float(v.min())) / 3
               for v in (xs, ys))
    for lim, v in ((ax.set_xlim, xs), (ax.set_ylim, ys)):
        lo, hi = float(v.min()), float(v.max())
        if near:
            lo, hi = min(lo, 0.0), max(hi, 0.0)
        span = max(hi - lo, 1e-3)
        lim(lo - pad * span, hi + pad * span)
    return near


def fig_rbar_vbar(run: RunData, plt: Any) -> tuple[Figure, str]:
    """The in-plane view rendezvous engineers read first: V-bar (along-track) horizontal, R-bar
    (radial, up positive) vertical, the target at the origin; the whole path, and a detail (equal
    scales) of the last stretch around the target with the convergence radius."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(13, 6), gridspec_kw={"width_ratios": (1.45, 1)})
    v, r = rbar_vbar_axes(ax1, run)
    _target_mark(ax1)
    if not _fit(ax1, v, r):
        ax1.text(0.99, 0.02, "the target (origin) is outside this frame: see the right panel",
                 transform=ax1.transAxes, ha="right", va="bottom", fontsize=10, color="firebrick")
    ax1.set_title("whole run (scales differ: the axes fit the motion)", fontsize=10)
    thr, at_target = run.converged_below_m, _slot_is_target(run)
    # the detail: a square around the target holding the end and the convergence radius; when
    # that square would hold most of the path anyway, the whole path at equal scales instead
    d = np.hypot(v, r)
    half = max(3.0 * thr, 1.3 * float(d[-1]) if len(d) else 0.0)
    detail = len(d) > 0 and half < 0.5 * float(np.nanmax(d))
    ax2.plot(v, r, color="k", lw=0.8)
    if len(v):
        ax2.plot(v[-1], r[-1], "s", ms=6, color="k", zorder=5)
        if not detail:
            ax2.plot(v[0], r[0], "o", ms=8, mfc="none", mec="k", mew=1.5, zorder=5)
    _target_mark(ax2)
    if at_target:
        ax2.add_patch(Circle((0, 0), thr, fill=False, ls="--", ec="tab:green", lw=1.2))
    if detail:
        ax2.set_xlim(-half, half)
        ax2.set_ylim(-half, half)
        ax2.set_aspect("equal", adjustable="box")
    else:
        ax2.margins(0.06)
        ax2.set_aspect("equal", adjustable="datalim")
    conv = run.summary.get("convergence_orbit")
    when = f"\nwithin {thr:g} m of the target from orbit {conv:.2f} on" if conv is not None and at_target else ""
    ax2.set_title(("around the target, equal scales" if detail else "whole run, equal scales") + when,
                  fontsize=10)
    for ax in (ax1, ax2):
        ax.set_xlabel("V-bar: along-track [m] (+ = direction of flight)", fontsize=11)
        ax.set_ylabel("R-bar: radial [m] (+ = away from the Earth)", fontsize=11)
        ax.tick_params(labelsize=10)
        ax.grid(True, alpha=0.3)
    handles = [Line2D([], [], color="k", lw=0.8, label="chaser (results.csv rel_pos_*)"),
               Line2D([], [], marker="o", ms=8, mfc="none", mec="k", ls="none", label="start"),
               Line2D([], [], marker="s", ms=6, color="k", ls="none", label="end"),
               Line2D([], [], marker="P", ms=11, color="firebrick", ls="none", label="target")]
    if at_target and detail:
        handles.append(Line2D([], [], color="tab:green", ls="--", label=f"{thr:g} m convergence radius"))
    ax1.legend(handles=handles, loc="best", fontsize=10, framealpha=0.9)
    return fig, "R-bar/V-bar view (target's orbit plane)"


def _coupled(run: RunData) -> bool:
    return run.has_orbit and run.has_attitude and bool(run.ev)


#: (file name, does the run have it?, drawing function), in drawing order.
FIGURES = (
    ("summary.png", _coupled, fig_summary),
    ("rbar_vbar.png", lambda r: r.has_orbit, fig_rbar_vbar),
    ("relative_position.png", lambda r: r.has_orbit, fig_relative_position),
    ("semi_major_axis.png", lambda r: r.has_orbit, fig_semi_major_axis),
    ("thrust_magnitude.png", lambda r: r.has_orbit, fig_thrust_magnitude),
    ("thrust_direction.png", lambda r: r.has_orbit, fig_thrust_direction),
    ("mrp.png", lambda r: r.has_attitude, fig_mrp),
    # in orbit runs every slew restarts the error: the pointing error figure tells that story
    ("attitude_error.png", lambda r: r.has_attitude and not r.has_orbit and "attitude_error_deg" in r.res,
     fig_attitude_error),
    ("body_rates.png", lambda r: "omega[1]" in r.res, fig_body_rates),
    ("wheel_torques.png", lambda r: "wheel_torque[1]" in r.res, fig_wheel_torques),
    ("wheel_momentum.png", lambda r: "h_wheel[1]" in r.res, fig_wheel_momentum),
    ("pointing_error.png", _coupled, fig_pointing_error),
    ("thruster_errors.png", lambda r: "misalignment_deg" in r.ev, fig_thruster_errors),
    # only when navigation is configured (its columns are in results.csv)
    ("navigation_orbit.png", lambda r: "nav_rel_pos_error_radial_m" in r.res, fig_navigation_orbit),
    ("navigation_attitude.png", lambda r: "nav_attitude_error_arcsec[1]" in r.res, fig_navigation_attitude),
)


#: every file name plot_run may write (a run claims these names in its folder before it starts)
FIGURE_FILES = tuple(fname for fname, _, _ in FIGURES)


def check_run_folder(out_dir: Union[str, Path]) -> None:
    """Refuse (one line, :class:`~master.errors.OrbattError`) a run folder whose files cannot be drawn:
    results.csv or events.csv missing, empty, not UTF-8, truncated (a last line cut short or rows of
    the wrong length), with a cell that is not a number, or results.csv without rows; manifest.json
    present but not a JSON object or with a scenario of the wrong shape."""
    out = Path(out_dir)
    res = out / RESULTS_CSV
    if not res.is_file():
        raise OrbattError(f"{out}: no results.csv here (give the --out folder of an `orbatt run`)")
    for path, required in ((res, True), (out / EVENTS_CSV, False)):
        if not path.is_file():
            raise OrbattError(f"{path}: missing (every `orbatt run` writes it; the figures mark its events)")
        _check_csv(path, path.read_bytes(), need_rows=required)
    man = out / MANIFEST_JSON
    if man.is_file():
        try:
            data = json.loads(man.read_text(encoding="utf-8"))
        except (ValueError, UnicodeDecodeError, RecursionError):
            data = None
        if not isinstance(data, dict):
            raise OrbattError(f"{man}: not a JSON object (damaged); the figures need the run's scenario")
        _check_manifest_shape(man, data)


def _check_csv(path: Path, data: bytes, need_rows: bool) -> None:
    """One CSV file orbatt wrote: UTF-8, complete lines, the header's width, numbers (but 'event')."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise OrbattError(f"{path}: not UTF-8 text (byte {exc.start}): not a file orbatt wrote") from None
    if not text.strip():
        raise OrbattError(f"{path}: is empty (the run wrote nothing; run it again)")
    if not text.endswith("\n"):
        raise OrbattError(f"{path}: truncated (its last line is cut short): not readable as it is")
    rows = list(csv.reader(text.splitlines()))
    head = rows[0]
    if head[0] != "time":
        raise OrbattError(f"{path}: its first line is not the header orbatt writes (starts with 'time')")
    numeric = [j for j, name in enumerate(head) if name != "event"]
    t_prev = -math.inf
    for n, r in enumerate(rows[1:], 2):
        if len(r) != len(head):
            raise OrbattError(f"{path}: line {n} has {len(r)} fields, the header {len(head)}: damaged")
        for j in numeric:
            try:
                x = float(r[j]) if r[j] != "" else 0.0
            except ValueError:
                x = None
            if x is None or not math.isfinite(x):     # orbatt writes finite numbers or empty cells
                raise OrbattError(f"{path}: line {n}, column {head[j]}: {r[j][:40]!r} is not a finite "
                                  f"number: damaged")
        if need_rows:                                  # results.csv: rows in time order
            t = float(r[0])
            if t < t_prev:
                raise OrbattError(f"{path}: line {n}: time {r[0]} s is before the line above: damaged")
            t_prev = t
    if need_rows and len(rows) < 2:
        raise OrbattError(f"{path}: has a header but no rows (the run ended before its first row)")


def _check_manifest_shape(man: Path, data: dict[str, Any]) -> None:
    """The parts of manifest.json the figures read: tables where tables are, the orbit's numbers."""
    sc = data.get("scenario") or {}
    parts = [("scenario", sc), ("summary", data.get("summary") or {})]
    if isinstance(sc, dict):
        parts += [(f"scenario.{k}", sc[k]) for k in ("run", "target", "spacecraft", "controller") if k in sc]
    for key, value in parts:
        if not isinstance(value, dict):
            raise OrbattError(f"{man}: {key} is not a JSON object (damaged); the figures need it")
    target = sc.get("target", {})
    for key in ("a_km", "mu_m3_s2") if target else ():
        x = target.get(key)
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not x > 0:
            raise OrbattError(f"{man}: scenario.target.{key} is {x!r}, not a positive number (damaged)")


def _figure_progress(progress: Union[None, bool, Callable[[str], None]], total: int, label: str = ""
                     ) -> tuple[Callable[[str], None], Callable[[], None], Callable[[], None]]:
    """(before(name), after(), close()) for the figure loop: progress is None, True (a tqdm bar) or a callable."""
    nothing = (lambda: None)
    if callable(progress):
        return progress, nothing, nothing
    if not progress:
        return (lambda name: None), nothing, nothing
    bar = tqdm(total=total, unit="figure", desc=f"figures {label}".rstrip(), leave=False)
    return (lambda name: bar.set_postfix_str(name)), (lambda: bar.update(1)), bar.close


def plot_run(out_dir: Union[str, Path], progress: Union[None, bool, Callable[[str], None]] = None,
             dest: Union[None, str, Path] = None, label: str = "") -> list[Path]:
    """Write the PNG figures of a run folder; returns their paths, in drawing order.

    Parameters
    ----------
    out_dir : path-like
        A folder written by ``orbatt run`` (results.csv, events.csv, manifest.json).
    progress : None, bool or callable
        True: a tqdm bar over the figures (on stderr); a callable: called with
        each file name before that figure is drawn.
    dest : path-like, optional
        Where to write the PNGs (default: ``out_dir``; a run stages them first).
    label : str
        Shown in the progress bar after "figures" (a formation's chaser name).
    """
    import matplotlib              # matplotlib (heavy) is loaded when figures are drawn only
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run = RunData.read(out_dir)
    todo = [(fname, draw) for fname, applies, draw in FIGURES if applies(run)]
    before, after, close = _figure_progress(progress, len(todo), label)
    paths = []
    try:
        for fname, draw in todo:
            before(fname)
            fig, title = draw(run, plt)
            partial = " — PARTIAL RUN (did not finish)" if run.partial is not None else ""
            fig.suptitle(f"{title} — {run.name} ({run.alg}){partial}", fontsize=11,
                         color="firebrick" if partial else "black")
            fig.tight_layout()
            p = Path(dest or run.out) / fname
            fig.savefig(p, dpi=110)
            plt.close(fig)
            paths.append(p)
            after()
    finally:
        close()
    return paths
