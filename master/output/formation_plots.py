"""Figures of a formation run, drawn from its files (never from simulation objects).

A formation run folder holds ``manifest.json`` (with the list ``chasers``)
and one folder per chaser in the single-run format
(:mod:`master.engine.run`); :func:`master.output.plots.plot_run` draws
each chaser's own figures, :func:`plot_formation` the formation's:

* ``formation_in_plane.png`` — every chaser's relative position in the
  target's O frame, along-track (x) against radial (y);
* ``formation_cross_track.png`` — along-track against cross-track;
* ``formation_slot_error.png`` — every chaser's distance to its slot against time.

Slots are drawn as the path the slot itself follows over one target orbit
(desired elements = target elements + the chaser's guidance offsets, SPEC §2.2,
held on the mean argument of latitude for a relative-orbit slot, exactly as the
recorder's ``slot_error_m``), in the chaser's colour, with an × where the slot
is at the end of the run (the phase of a projected circular orbit shows). The
slot error figure gives each chaser a colour, line style and marker, and a
linear panel of the last orbit.
"""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterator, Optional, Sequence, Union

import numpy as np

from orbatt_core.elements import rv2coe
from orbatt_core.frames import coe2rv, rsw_basis
from orbatt_core.guidance import desired_elements
from orbatt_core.kepler import kepler_propagate, orbital_period

from ..config.locate import CONVERGED_M
from .folder import OutputFolder, write_figures
from .plots import _read_csv, plot_run
from .run_folder import MANIFEST_JSON, RESULTS_CSV, read_manifest

if TYPE_CHECKING:
    from matplotlib.figure import Figure


#: (chaser name, its orbit rows by column, its resolved scenario)
Chaser = tuple[str, dict[str, np.ndarray], dict[str, Any]]

D2R = math.pi / 180.0
#: Files :func:`plot_formation` writes.
FORMATION_FIGURES = ("formation_in_plane.png", "formation_cross_track.png", "formation_slot_error.png")


def slot_path(scenario: dict[str, Any], n: int = 90, times: Optional[Sequence[float]] = None) -> np.ndarray:
    """[m] the slot of one chaser in the target's O frame over one target orbit, shape (n, 3).

    Parameters
    ----------
    scenario : dict
        The chaser's resolved scenario (its manifest's ``scenario``).
    n : int
        Number of points along the orbit.
    times : sequence of float, optional
        [s] the times (from the start, two-body target) to evaluate instead; shape (len(times), 3).
    """
    t, g = scenario["target"], scenario["guidance"]
    mu, a = t["mu_m3_s2"], t["a_km"] * 1e3
    el = (a, t["e"], t["i_deg"] * D2R, t["raan_deg"] * D2R, t["argp_deg"] * D2R, t["nu_deg"] * D2R)
    offsets = (g["offset_a_m"], g["offset_e"], g["offset_i_deg"] * D2R, g["offset_raan_deg"] * D2R,
               g["offset_argp_deg"] * D2R, g["offset_theta_deg"] * D2R)
    r0, v0 = coe2rv(el, mu)
    period = orbital_period(a, mu)
    out: list[np.ndarray] = []
    for dt in (times if times is not None else [k * period / n for k in range(n)]):
        rt, vt = kepler_propagate(r0, v0, dt, mu) if dt else (r0, v0)
        el_d, _ = desired_elements(rv2coe(rt, vt, mu), offsets, bool(g.get("offset_mean_phase", False)))
        rd, _ = coe2rv(el_d, mu)
        out.append(rsw_basis(rt, vt) @ (np.asarray(rd) - np.asarray(rt)))
    return np.array(out)


def _chasers(out: Path) -> Iterator[Chaser]:
    """Every chaser of the formation folder ``out`` that has its files: name, orbit rows, scenario."""
    man = read_manifest(out)
    for name in man.get("chasers") or []:
        folder = out / name
        if (folder / RESULTS_CSV).is_file() and (folder / MANIFEST_JSON).is_file():
            res = _read_csv(folder / RESULTS_CSV)
            m = ~np.isnan(res["rel_pos_radial_m"].astype(float))
            sc = read_manifest(folder)["scenario"]
            yield name, {k: res[k][m].astype(float) for k in
                         ("time", "rel_pos_radial_m", "rel_pos_along_m", "rel_pos_cross_m", "slot_error_m")}, sc


#: Line styles and markers that tell the chasers apart where their lines overlay (with the colour C<j>).
STYLES = ("-", "--", ":", "-.")
MARKERS = ("o", "s", "^", "D", "v", "P", "X", "<", ">", "h")
#: [-] largest ratio of the two axes' spans drawn at equal scale (beyond it each axis fits its motion).
EQUAL_SCALE_RATIO = 4.0


def _last_orbit(res: dict[str, np.ndarray], period: float) -> np.ndarray:
    """Mask of the rows of the last target orbit."""
    return res["time"] > res["time"][-1] - period


def _view(plt: Any, chasers: Sequence[Chaser], ycol: str, ylabel: str, k_slot: int, period: float) -> Figure:
    """Every chaser's path, start and slot, along-track against ``ycol`` (slot column ``k_slot``).

    Each chaser has its colour; its slot (the path over one orbit, dashed, and an × at its mean,
    labelled with the chaser's name) takes the same colour; the approach is thin, the last orbit
    thick. The axes are at equal scale only when their spans differ by less than
    :data:`EQUAL_SCALE_RATIO`; otherwise each fits the motion (a train's radial motion of ±20 m
    is not drawn on the ±600 m of its along-track spread).
    """
    fig, ax = plt.subplots(figsize=(8, 6.5))
    xs, ys = [np.zeros(1)], [np.zeros(1)]
    for j, (name, res, sc) in enumerate(chasers):
        colour, marker = f"C{j % 10}", MARKERS[j % len(MARKERS)]
        x, y = res["rel_pos_along_m"], res[ycol]
        last = _last_orbit(res, period)
        ax.plot(x, y, lw=0.5, color=colour, alpha=0.45)
        ax.plot(x[last], y[last], lw=1.6, color=colour, label=f"{name} (last orbit)")
        ax.plot(x[:1], y[:1], marker, ms=6, color=colour, mfc="none", mew=1.2)
        path = slot_path(sc)
        ax.plot(path[:, 1], path[:, k_slot], "--", color=colour, lw=0.9)
        end = slot_path(sc, times=[float(res["time"][-1])])[0]
        mx, my = end[1], end[k_slot]
        ax.plot(mx, my, "x", color=colour, ms=10, mew=2.2)
        ax.plot(x[-1:], y[-1:], marker, ms=4, color=colour)
        ax.annotate(name, (mx, my), xytext=(5, 6), textcoords="offset points", fontsize=8, color=colour)
        xs += [x, path[:, 1]]
        ys += [y, path[:, k_slot]]
    ax.plot(0.0, 0.0, "k*", ms=12, label="target")
    ax.plot([], [], "--", color="gray", lw=0.9, label="slot over one orbit, chaser's colour")
    ax.plot([], [], "x", color="gray", ms=8, mew=2, label="slot at the end (● chaser at the end)")
    ax.plot([], [], "o", color="gray", mfc="none", label="start (chaser's marker)")
    ax.set_xlabel("along-track [m]")
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    span_x = float(np.ptp(np.concatenate(xs)))
    span_y = float(np.ptp(np.concatenate(ys)))
    if max(span_x, span_y) <= EQUAL_SCALE_RATIO * max(min(span_x, span_y), 1e-9):
        ax.set_aspect("equal", adjustable="datalim")
    return fig


def plot_formation(out_dir: Union[str, Path], dest: Union[None, str, Path] = None) -> list[Path]:
    """Write the formation figures (:data:`FORMATION_FIGURES`) of a formation run folder.

    Parameters
    ----------
    out_dir : path-like
        The formation run folder (read).
    dest : path-like, optional
        Where to write the figures (default ``out_dir``).

    Returns
    -------
    list of Path
    """
    import matplotlib              # matplotlib (heavy) is loaded when figures are drawn only
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    chasers = list(_chasers(out))
    if not chasers:
        return []
    name = read_manifest(out).get("formation", {}).get("name", out.name)
    paths: list[Path] = []

    def save(fig: Figure, fname: str, title: str) -> None:
        fig.suptitle(f"{title} — {name}", fontsize=11)
        fig.tight_layout()
        p = Path(dest or out) / fname
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)

    sc0 = chasers[0][2]["target"]
    period = orbital_period(sc0["a_km"] * 1e3, sc0["mu_m3_s2"])
    save(_view(plt, chasers, "rel_pos_radial_m", "radial [m]", 0, period), FORMATION_FIGURES[0],
         "Formation in the target's orbital plane (O frame)")
    save(_view(plt, chasers, "rel_pos_cross_m", "cross-track [m]", 2, period), FORMATION_FIGURES[1],
         "Formation, along-track / cross-track view (O frame)")
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(12, 4.5), gridspec_kw={"width_ratios": (2, 1)})
    for j, (cname, res, _) in enumerate(chasers):
        style = dict(color=f"C{j % 10}", ls=STYLES[j % len(STYLES)], marker=MARKERS[j % len(MARKERS)],
                     markevery=max(1, len(res["time"]) // 12), ms=4, mfc="none")
        ax.semilogy(res["time"] / period, np.maximum(res["slot_error_m"], 1e-3), lw=1.0, label=cname, **style)
        last = _last_orbit(res, period)
        ax2.plot(res["time"][last] / period, res["slot_error_m"][last], lw=1.0,
                 label=f"{cname}: max {float(res['slot_error_m'][last].max()):.3g} m", **style)
    thr = CONVERGED_M         # the criterion every chaser's summary is measured against
    ax.axhline(thr, color="r", ls="--", lw=1, label=f"{thr:g} m")
    ax.set_xlabel("time [target orbits]")
    ax.set_ylabel("distance to the slot [m]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax2.set_xlabel("time [target orbits]")
    ax2.set_ylabel("distance to the slot [m], last orbit")
    ax2.set_ylim(bottom=0.0)
    ax2.grid(True, alpha=0.3)
    ax2.legend(fontsize=8)
    save(fig, FORMATION_FIGURES[2], "Distance of each chaser to its slot")
    return paths


def formation_chasers(out_dir: Union[str, Path]) -> Optional[list[str]]:
    """The chaser names of a formation run folder (its manifest's ``chasers``), else None.

    A folder with its own results.csv is a single run (None)."""
    out = Path(out_dir)
    if (out / RESULTS_CSV).exists():
        return None
    try:
        man = read_manifest(out)
    except (OSError, ValueError, UnicodeDecodeError):
        return None
    names = man.get("chasers") if isinstance(man, dict) else None
    return list(names) if isinstance(names, list) else None


def draw_spacecraft_figures(folders: dict[str, OutputFolder], progress: Optional[bool] = None,
                            manifests: Optional[dict[str, dict[str, Any]]] = None) -> list[str]:
    """Every spacecraft's figures into its folder (:func:`master.output.plots.plot_run`), each
    listed in its manifest (the folder of a mission of one spacecraft is the run's own).

    Parameters
    ----------
    folders : dict
        Spacecraft name → its :class:`~master.output.folder.OutputFolder`.
    progress : bool or None
        Progress bars of :func:`master.output.plots.plot_run`.
    manifests : dict, optional
        Spacecraft name → its manifest (a run's, in memory); read from each folder when not given.

    Returns
    -------
    list of str
        The paths of every figure written.
    """
    paths: list[str] = []
    for name, folder in folders.items():
        label = name if len(folders) > 1 else ""        # the bar says whose figures it draws
        def draw(d: Path, f: OutputFolder = folder, label: str = label) -> list[Path]:
            return plot_run(f.path, dest=d, progress=progress or None, label=label)
        names = write_figures(folder, draw)
        man = manifests[name] if manifests is not None else json.loads(folder.read_bytes(folder.manifest))
        man["figures"] = [str(folder.path / n) for n in names]
        folder.owned.add(folder.manifest)
        folder.write_manifest(man)
        paths += man["figures"]
    return paths


def draw_formation_folder(top: OutputFolder, folders: dict[str, OutputFolder], progress: Optional[bool] = None,
                          manifests: Optional[dict[str, dict[str, Any]]] = None) -> list[str]:
    """Every chaser's figures (:func:`draw_spacecraft_figures`, same parameters), then the
    formation's into ``top``, the formation's folder (:data:`FORMATION_FIGURES`); every path written."""
    paths = draw_spacecraft_figures(folders, progress, manifests)
    return paths + [str(top.path / n) for n in write_figures(top, lambda d: plot_formation(top.path, dest=d))]
