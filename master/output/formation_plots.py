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
exactly as the recorder's ``slot_error_m``), with a marker at its mean.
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

if TYPE_CHECKING:
    from matplotlib.figure import Figure


#: (chaser name, its orbit rows by column, its resolved scenario)
Chaser = tuple[str, dict[str, np.ndarray], dict[str, Any]]

D2R = math.pi / 180.0
#: Files :func:`plot_formation` writes.
FORMATION_FIGURES = ("formation_in_plane.png", "formation_cross_track.png", "formation_slot_error.png")


def slot_path(scenario: dict[str, Any], n: int = 90) -> np.ndarray:
    """[m] the slot of one chaser in the target's O frame over one target orbit, shape (n, 3).

    Parameters
    ----------
    scenario : dict
        The chaser's resolved scenario (its manifest's ``scenario``).
    n : int
        Number of points along the orbit.
    """
    t, g = scenario["target"], scenario["guidance"]
    mu, a = t["mu_m3_s2"], t["a_km"] * 1e3
    el = (a, t["e"], t["i_deg"] * D2R, t["raan_deg"] * D2R, t["argp_deg"] * D2R, t["nu_deg"] * D2R)
    offsets = (g["offset_a_m"], g["offset_e"], g["offset_i_deg"] * D2R, g["offset_raan_deg"] * D2R,
               g["offset_argp_deg"] * D2R, g["offset_theta_deg"] * D2R)
    r0, v0 = coe2rv(el, mu)
    period = orbital_period(a, mu)
    out: list[np.ndarray] = []
    for k in range(n):
        rt, vt = kepler_propagate(r0, v0, k * period / n, mu) if k else (r0, v0)
        el_d, _ = desired_elements(rv2coe(rt, vt, mu), offsets, bool(g.get("offset_mean_phase", False)))
        rd, _ = coe2rv(el_d, mu)
        out.append(rsw_basis(rt, vt) @ (np.asarray(rd) - np.asarray(rt)))
    return np.array(out)


def _chasers(out: Path) -> Iterator[Chaser]:
    """Every chaser of the formation folder ``out`` that has its files: name, orbit rows, scenario."""
    man = json.loads((out / "manifest.json").read_text())
    for name in man.get("chasers") or []:
        folder = out / name
        if (folder / "results.csv").is_file() and (folder / "manifest.json").is_file():
            res = _read_csv(folder / "results.csv")
            m = ~np.isnan(res["rel_pos_radial_m"].astype(float))
            sc = json.loads((folder / "manifest.json").read_text())["scenario"]
            yield name, {k: res[k][m].astype(float) for k in
                         ("time", "rel_pos_radial_m", "rel_pos_along_m", "rel_pos_cross_m", "slot_error_m")}, sc


def _view(plt: Any, chasers: Sequence[Chaser], ycol: str, ylabel: str, k_slot: int) -> Figure:
    """Every chaser's path, start and slot, along-track against ``ycol`` (slot column ``k_slot``)."""
    fig, ax = plt.subplots(figsize=(8, 6.5))
    for j, (name, res, sc) in enumerate(chasers):
        colour = f"C{j % 10}"
        ax.plot(res["rel_pos_along_m"], res[ycol], lw=0.6, color=colour, alpha=0.8, label=name)
        ax.plot(res["rel_pos_along_m"][:1], res[ycol][:1], "o", ms=4, color=colour, mfc="none")
        path = slot_path(sc)
        ax.plot(path[:, 1], path[:, k_slot], "k--", lw=0.8)
        ax.plot(path[:, 1].mean(), path[:, k_slot].mean(), "x", color="k", ms=9, mew=2)
    ax.plot(0.0, 0.0, "k*", ms=12, label="target")
    ax.plot([], [], "k--", lw=0.8, label="slot over one orbit (× its mean)")
    ax.plot([], [], "o", color="gray", mfc="none", label="start")
    ax.set_xlabel("along-track [m]")
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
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
    name = json.loads((out / "manifest.json").read_text()).get("formation", {}).get("name", out.name)
    paths: list[Path] = []

    def save(fig: Figure, fname: str, title: str) -> None:
        fig.suptitle(f"{title} — {name}", fontsize=11)
        fig.tight_layout()
        p = Path(dest or out) / fname
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)

    save(_view(plt, chasers, "rel_pos_radial_m", "radial [m]", 0), FORMATION_FIGURES[0],
         "Formation in the target's orbital plane (O frame)")
    save(_view(plt, chasers, "rel_pos_cross_m", "cross-track [m]", 2), FORMATION_FIGURES[1],
         "Formation, cross-track view (O frame)")
    sc0 = chasers[0][2]["target"]
    period = orbital_period(sc0["a_km"] * 1e3, sc0["mu_m3_s2"])
    fig, ax = plt.subplots(figsize=(9, 4.5))
    for j, (cname, res, _) in enumerate(chasers):
        ax.semilogy(res["time"] / period, np.maximum(res["slot_error_m"], 1e-3), lw=0.8,
                    color=f"C{j % 10}", label=cname)
    thr = CONVERGED_M         # the criterion every chaser's summary is measured against
    ax.axhline(thr, color="r", ls="--", lw=1, label=f"{thr:g} m")
    ax.set_xlabel("time [target orbits]")
    ax.set_ylabel("distance to the slot [m]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    save(fig, FORMATION_FIGURES[2], "Distance of each chaser to its slot")
    return paths


def formation_chasers(out_dir: Union[str, Path]) -> Optional[list[str]]:
    """The chaser names of a formation run folder (its manifest's ``chasers``), else None.

    A folder with its own results.csv is a single run (None)."""
    out = Path(out_dir)
    if (out / "results.csv").exists():
        return None
    try:
        man = json.loads((out / "manifest.json").read_text())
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
        def draw(d: Path, f: OutputFolder = folder) -> list[Path]:
            return plot_run(f.path, dest=d, progress=progress or None)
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
