"""Results written while the run goes: results.csv, events.csv, manifest.json.

Rows are flushed as they are written, so a run that fails or is interrupted
keeps everything up to that point; the manifest is written at the start
(``"finished": false``) and rewritten at the end with the outcome.
"""
from __future__ import annotations

import csv
import datetime as _dt
import functools
import json
import math
import platform
import subprocess
import sys
import time
from collections import deque
from importlib import metadata
from pathlib import Path
from typing import IO, Any, Literal, NoReturn, Optional, Protocol, Sequence, Union

import numpy as np

from orbatt_core.elements import rv2coe
from orbatt_core.frames import coe2rv, relative_position_rsw, rsw_basis
from orbatt_core.guidance import desired_elements
from orbatt_core.kepler import semi_major_axis
from orbatt_core.navigation import attitude_error as knowledge_error
from orbatt_core.vec import Vec3, VecLike, angle_between, norm

from ..config.locate import CONVERGED_M
from ..errors import OrbattError
from .folder import OutputFolder
from .run_folder import EVENTS_CSV, MANIFEST_JSON, RESULTS_CSV



class OrbitState(Protocol):
    """What the Recorder reads of the orbits at a row's time (:class:`master.engine.protocol.Orbits` has it)."""

    @property
    def target_rv(self) -> tuple[Vec3, Vec3]:
        """Target (r [m], v [m/s]) in N."""

    @property
    def chaser_rv(self) -> tuple[Vec3, Vec3]:
        """Chaser (r [m], v [m/s]) in N."""

    @property
    def mu(self) -> float:
        """[m³/s²] gravitational parameter."""

    def estimate(self) -> Optional[tuple[tuple[Vec3, Vec3], tuple[Vec3, Vec3]]]:
        """(chaser (r, v), target (r, v)) as the guidance sees them; read only with orbit navigation."""


class AttitudeState(Protocol):
    """What the Recorder reads of the attitude loop (:class:`master.engine.protocol.AttitudeLoop` has it)."""

    @property
    def sigma(self) -> Vec3:
        """MRP σ_B/N [-]."""

    @property
    def omega(self) -> Vec3:
        """[rad/s] body rate in B."""

    @property
    def wheel_torque(self) -> Vec3:
        """[N.m] wheel torques."""

    @property
    def h_wheel(self) -> Vec3:
        """[N.m.s] wheel momentum."""

    def wheels(self) -> tuple[Vec3, Vec3]:
        """([rad/s] wheel speeds relative to the body, [N.m] torques applied over the last step);
        read only with a wheel speed limit."""

    def estimate(self) -> Optional[tuple[Vec3, Vec3]]:
        """(σ, ω [rad/s]) as the controller sees them; read only with attitude navigation."""

ORBIT_COLUMNS = ["rel_pos_radial_m", "rel_pos_along_m", "rel_pos_cross_m", "slot_error_m",
                 "a_chaser_m", "a_target_m",
                 "thrust_N", "thrust_dir_radial", "thrust_dir_along", "thrust_dir_cross",
                 "accel_cmd_m_s2"]
ATTITUDE_COLUMNS = ["sigma[1]", "sigma[2]", "sigma[3]", "omega[1]", "omega[2]", "omega[3]",
                    "wheel_torque[1]", "wheel_torque[2]", "wheel_torque[3]",
                    "h_wheel[1]", "h_wheel[2]", "h_wheel[3]", "attitude_error_deg"]
#: with a wheel speed limit (attitude.wheel_speed_max_rad_s > 0): the wheels as they are
WHEEL_COLUMNS = ["wheel_speed[1]", "wheel_speed[2]", "wheel_speed[3]",
                 "wheel_torque_applied[1]", "wheel_torque_applied[2]", "wheel_torque_applied[3]"]
#: with orbit navigation ([navigation] orbit = true): the guidance's knowledge error of the chaser's
#: position and velocity relative to the target (estimate − truth), on the target's RSW axes
NAV_ORBIT_COLUMNS = ["nav_rel_pos_error_radial_m", "nav_rel_pos_error_along_m", "nav_rel_pos_error_cross_m",
                     "nav_rel_vel_error_radial_m_s", "nav_rel_vel_error_along_m_s", "nav_rel_vel_error_cross_m_s"]
#: with attitude navigation ([navigation] attitude = true): the controller's knowledge error, the
#: rotation vector of σ_B̂/B (in B, arcsec) and ω̂ − ω (in B, rad/s)
NAV_ATTITUDE_COLUMNS = ["nav_attitude_error_arcsec[1]", "nav_attitude_error_arcsec[2]", "nav_attitude_error_arcsec[3]",
                        "nav_rate_error_rad_s[1]", "nav_rate_error_rad_s[2]", "nav_rate_error_rad_s[3]"]
EVENT_COLUMNS = ["time", "event", "pointing_error_deg", "slew_time_s"]

EVENTS = ("slew_start", "check_pass", "check_fail", "fire_start", "fire_end", "coast")
#: with thruster errors (spacecraft.thruster_* / thrust_scale_error / min_impulse_bit_N_s): per firing
#: (fire_start) and per firing not fired (min_impulse_skip, below the minimum impulse bit), the
#: commanded ΔV u·t_t and the actual ΔV in N [m/s], their magnitudes, the angle between them and the
#: angle of the actual ΔV from the nominal one (nominal axis, no scale error: the misalignment)
THRUST_EVENT_COLUMNS = ["dv_cmd_N[1]", "dv_cmd_N[2]", "dv_cmd_N[3]", "dv_N[1]", "dv_N[2]", "dv_N[3]",
                        "dv_cmd_m_s", "dv_m_s", "thrust_error_deg", "misalignment_deg"]
THRUST_EVENTS = ("min_impulse_skip",)


def package_versions() -> dict[str, Any]:
    """Versions of Python, the platform, orbatt and the packages a run depends on (None: not
    installed); run from a git checkout, also ``orbatt_git_commit`` (the HEAD commit) and
    ``orbatt_git_dirty`` (tracked files changed since it), and only then."""
    from ..version import __version__
    out: dict[str, Any] = {"python": sys.version.split()[0], "platform": platform.platform(),
                           "orbatt": __version__}
    for pkg in ("fmpy", "pythonfmu", "numpy", "scipy", "matplotlib"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = None
    out.update(git_commit())
    return out


@functools.lru_cache(maxsize=1)
def git_commit() -> dict[str, Any]:
    """{'orbatt_git_commit': HEAD, 'orbatt_git_dirty': bool} of the checkout orbatt runs from; {} for
    an installed orbatt, or where git is missing or fails (per process)."""
    from ..config.locate import checkout
    root = checkout()
    if root is None or not (root / ".git").exists():
        return {}
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                              timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return {}
    return {"orbatt_git_commit": head, "orbatt_git_dirty": bool(dirty)} if len(head) >= 40 else {}


def now() -> str:
    """The current UTC time, ISO 8601 to the second."""
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


def time_cell(t: float) -> str:
    """Time [s] as written to results.csv and events.csv: rounded to the microsecond.

    ``repr`` of the rounded float: the shortest text that reads back to exactly
    that value (``7.985914`` instead of ``7.9859135650173005``). One µs is far
    below any step of a run (the smallest attitude step is 0.25 s), so the
    cell is lossless for every use of the file.
    """
    return repr(round(float(t), 6))


class Convergence:
    """Convergence to the slot, tracked row by row as results.csv is written.

    Parameters
    ----------
    threshold_m : float
        [m] distance to the slot below which the chaser counts as converged.
    window_s : float, optional
        [s] length of the trailing window of ``max_slot_error_last_orbit_m``: the
        rows with t > t_last − window_s (the target's orbital period: "over the
        last orbit", as tests/system/test_formations.py and the formation figures
        take it). None: that entry is not given.

    Attributes
    ----------
    time_s : float or None
        [s] time after which the distance to the slot stays below the
        threshold (None: it is not below it on the last row).
    final_slot_error_m, final_rel_pos_m : float or None
        [m] distance to the slot and |chaser − target| on the last orbit row.

    Notes
    -----
    The distances are the values as written to the file (``%.6f``), so the
    result is exactly what reading results.csv back would give.
    """

    def __init__(self, threshold_m: float, window_s: Optional[float] = None) -> None:
        self.threshold_m = float(threshold_m)
        self.window_s = window_s
        self.time_s: Optional[float] = None
        self.final_slot_error_m: Optional[float] = None
        self.final_rel_pos_m: Optional[float] = None
        self._window: deque[tuple[float, float]] = deque()     # (t, slot error) of the trailing window

    def update(self, t: float, slot_error_m: float, rel_pos_m: float) -> None:
        """Take one orbit row: time t [s], distance to the slot and |relative position| [m]."""
        self.final_slot_error_m, self.final_rel_pos_m = slot_error_m, rel_pos_m
        if self.window_s is not None:
            w = self._window
            w.append((float(t), slot_error_m))
            while w[0][0] <= t - self.window_s:
                w.popleft()
        if slot_error_m >= self.threshold_m:
            self.time_s = None
        elif self.time_s is None:
            self.time_s = float(t)

    def summary(self, period_s: float) -> dict[str, Optional[float]]:
        """The manifest's convergence entries; ``period_s`` [s] the target's orbital period."""
        t = self.time_s
        return {"converged_below_m": self.threshold_m, "convergence_time_s": t,
                "convergence_orbit": None if t is None else t / period_s,
                "final_slot_error_m": self.final_slot_error_m,
                "final_rel_pos_m": self.final_rel_pos_m,
                **({"max_slot_error_last_orbit_m": max((e for _, e in self._window), default=None)}
                   if self.window_s is not None else {})}


def slot_position_rsw(r_target: VecLike, v_target: VecLike, mu: float, offsets: Sequence[float],
                      mean_phase: bool = False) -> np.ndarray:
    """[m] the formation slot relative to the target, in the target's O frame (radial, along, cross).

    The slot is where the desired elements (target elements + the guidance's
    offsets, SPEC §2.2, held on the mean argument of latitude when ``mean_phase``)
    put the chaser now; zero for a rendezvous. For a slot of relative orbital
    elements (:mod:`orbatt_core.formation`) that is the moving point of the free
    relative orbit.
    """
    if not any(offsets):
        return np.zeros(3)
    el_d, _ = desired_elements(rv2coe(r_target, v_target, mu), offsets, mean_phase)
    r_slot, _ = coe2rv(el_d, mu)
    return relative_position_rsw(r_slot, r_target, v_target)


class Recorder:
    """Writes the CSV files of a run as it goes, and tracks convergence meanwhile.

    Parameters
    ----------
    out_dir : path-like
        Folder of the files (created unless ``folder`` is given).
    has_orbits, has_attitude : bool
        Which column groups exist (columns of absent FMUs are left out).
    mass_kg : float
        [kg] chaser mass, for thrust in N.
    flush_every : int
        Rows between flushes of the files.
    offsets : sequence of 6 float
        The guidance's formation offsets (see :func:`slot_position_rsw`).
    mean_phase : bool
        The guidance's ``offset_mean_phase`` (see :func:`slot_position_rsw`).
    converged_below_m : float
        [m] threshold of :attr:`convergence`.
    folder : OutputFolder, optional
        Creates the files (exclusively, never through a symlink); else they are opened in out_dir.

    Attributes
    ----------
    convergence : Convergence
        Updated on every orbit row; ``rec.convergence.summary(period_s)`` gives
        the manifest's convergence entries without reading results.csv again.
    rows, last_time, events
        Rows written, time [s] of the last one, count of each event.
    """

    #: [s] wall time after which written rows are flushed (a crash loses at most this much)
    FLUSH_WALL_S: float = 1.0

    def __init__(self, out_dir: Union[str, Path], has_orbits: bool, has_attitude: bool, mass_kg: float = 1.0,
                 flush_every: int = 200, offsets: Sequence[float] = (0.0,) * 6,
                 converged_below_m: float = CONVERGED_M, folder: Optional[OutputFolder] = None,
                 wheel_speed_max: float = 0.0, mean_phase: bool = False, thruster_errors: bool = False,
                 window_s: Optional[float] = None, nav_orbit: bool = False, nav_attitude: bool = False) -> None:
        self.dir = Path(out_dir)
        if folder is None:
            self.dir.mkdir(parents=True, exist_ok=True)
        self.has_orbits, self.has_attitude = has_orbits, has_attitude
        self.mass = mass_kg
        self.offsets = tuple(offsets)
        self.wheel_limit = has_attitude and wheel_speed_max > 0.0
        self.wheel_speed_max = wheel_speed_max
        #: [rad/s] largest |wheel speed| recorded; rows with a wheel within 0.1 % of the limit (wheel limit only)
        self.max_wheel_speed, self.limited_rows = 0.0, 0
        self.mean_phase = mean_phase
        self.thruster_errors = thruster_errors
        #: thruster errors only: [m/s] commanded ΔV of the firings (fired or not), [rad] largest angle
        #: between an actual and its commanded ΔV
        self.dv_commanded, self.max_thrust_error = 0.0, 0.0
        self.columns = ["time"] + (ORBIT_COLUMNS if has_orbits else []) \
            + (ATTITUDE_COLUMNS if has_attitude else []) \
            + (["pointing_error_deg"] if has_orbits and has_attitude else []) \
            + (WHEEL_COLUMNS if self.wheel_limit else [])
        # navigation's columns only when it is wired in (without it, today's files byte for byte)
        self.nav_orbit, self.nav_attitude = has_orbits and nav_orbit, has_attitude and nav_attitude
        self.columns += (NAV_ORBIT_COLUMNS if self.nav_orbit else []) + (NAV_ATTITUDE_COLUMNS if self.nav_attitude else [])
        # with an OutputFolder: new files created exclusively, never through a symlink
        # line-buffered: every row is in the file when written (a crash loses no written row)
        def new(name: str) -> IO[str]:
            if folder is not None:
                return folder.create(name, "w", newline="", buffering=1)
            return open(self.dir / name, "w", newline="", buffering=1)
        self._f = new(RESULTS_CSV)
        self._w = csv.writer(self._f)
        self._w.writerow(self.columns)
        self._ef = new(EVENTS_CSV)
        self._ew = csv.writer(self._ef)
        self._ew.writerow(EVENT_COLUMNS + (THRUST_EVENT_COLUMNS if thruster_errors else []))
        self._f.flush()
        self._ef.flush()
        self._flushed_at = time.monotonic()
        self.rows = 0
        self.last_time = 0.0
        self.events = {e: 0 for e in EVENTS + (THRUST_EVENTS if thruster_errors else ())}
        self.convergence = Convergence(converged_below_m, window_s)
        self._since_flush = 0
        self._failed = False
        self.flush_every = flush_every

    def row(self, t: float, orbits: Optional[OrbitState] = None, attitude: Optional[AttitudeState] = None,
            thrust_accel: VecLike = (0.0, 0.0, 0.0), accel_cmd_norm: Optional[float] = None,
            pointing_error: Optional[float] = None, attitude_error: Optional[float] = None) -> None:
        """One row at time t [s] from the subsystems' current values.

        ``orbits`` None leaves the orbit columns empty (the orbit FMUs are not at
        time t); ``thrust_accel`` [m/s², N] is the acceleration applied from t on;
        ``pointing_error``, ``attitude_error`` [rad]."""
        vals = [time_cell(t)]
        basis: Optional[np.ndarray] = None
        if self.has_orbits:
            if orbits is not None:
                basis = rsw_basis(*orbits.target_rv)      # the target's O frame, once a row
                vals += self._orbit_cells(t, orbits, basis, thrust_accel, accel_cmd_norm)
            else:
                vals += [""] * len(ORBIT_COLUMNS)
        if self.has_attitude:
            if attitude is None:
                raise TypeError("Recorder.row: this recorder has attitude columns, and no attitude was given")
            # σ, ω (10 digits), wheel torque, h_wheel (8): the cells f"{x:.10g}" / f"{x:.8g}" would give, in one call
            vals.append(_ATTITUDE_CELLS % (*attitude.sigma, *attitude.omega, *attitude.wheel_torque, *attitude.h_wheel))
            vals.append(_deg_cell(attitude_error))
        if self.has_orbits and self.has_attitude:
            vals.append(_deg_cell(pointing_error))
        if self.wheel_limit and attitude is not None:
            speed, applied = attitude.wheels()
            vals += [f"{x:.8g}" for x in speed] + [f"{x:.8g}" for x in applied]
            self.max_wheel_speed = max(self.max_wheel_speed, *(abs(x) for x in speed))
            self.limited_rows += any(abs(x) >= 0.999 * self.wheel_speed_max for x in speed)
        if self.nav_orbit:
            vals += self._nav_orbit_cells(orbits, basis) if orbits is not None and basis is not None \
                else [""] * len(NAV_ORBIT_COLUMNS)
        if self.nav_attitude and attitude is not None:
            est = attitude.estimate()
            if est is None:
                raise TypeError("Recorder.row: this recorder has navigation columns, and the attitude has no estimate")
            vals += [f"{x * _ARCSEC_PER_RAD:.6g}" for x in knowledge_error(est[0], attitude.sigma)]
            vals += [f"{e - x:.6g}" for e, x in zip(est[1], attitude.omega)]
        try:
            # the line csv.writer would write (no cell is quoted: numbers and empty cells only)
            self._f.write(",".join(vals) + "\r\n")
        except OSError as exc:
            self._write_failed(RESULTS_CSV, exc)
        self.rows += 1
        self.last_time = float(t)
        self._since_flush += 1
        if self._since_flush >= self.flush_every or time.monotonic() - self._flushed_at > self.FLUSH_WALL_S:
            self.flush()

    def _orbit_cells(self, t: float, orbits: OrbitState, basis: np.ndarray, thrust_accel: VecLike,
                     accel_cmd_norm: Optional[float]) -> list[str]:
        """The orbit columns at time t (relative position, slot error, a, thrust), from the core;
        ``basis``: the target's O frame (:func:`rsw_basis`)."""
        (rc, vc), (rt, vt) = orbits.chaser_rv, orbits.target_rv
        mu = orbits.mu
        rel = basis @ (np.asarray(rc, float) - np.asarray(rt, float))
        slot_err = float(np.linalg.norm(rel - slot_position_rsw(rt, vt, mu, self.offsets, self.mean_phase)))
        acc = np.asarray(thrust_accel, float)
        an = float(np.linalg.norm(acc))
        d = basis @ acc / an if an > 0.0 else np.zeros(3)
        rel_cells = [f"{x:.6f}" for x in rel]
        slot_cell = f"{slot_err:.6f}"
        # convergence from the values as written (what reading the file back gives)
        self.convergence.update(t, float(slot_cell), math.sqrt(sum(float(c) ** 2 for c in rel_cells)))
        return (rel_cells + [slot_cell]
                + [f"{semi_major_axis(rc, vc, mu):.4f}", f"{semi_major_axis(rt, vt, mu):.4f}",
                   f"{self.mass * an:.6e}"] + [f"{x:.6f}" for x in d]
                + ["" if accel_cmd_norm is None else f"{accel_cmd_norm:.6e}"])

    @staticmethod
    def _nav_orbit_cells(orbits: OrbitState, basis: np.ndarray) -> list[str]:
        """The orbit navigation's relative position and velocity errors on the target's RSW axes
        (``basis``: the target's O frame, :func:`rsw_basis`, at this row)."""
        est = orbits.estimate()
        if est is None:
            raise TypeError("Recorder.row: this recorder has navigation columns, and the orbits have no estimate")
        (rc, vc), (rt, vt) = orbits.chaser_rv, orbits.target_rv
        (erc, evc), (ert, evt) = est
        dr = (np.subtract(erc, ert) - np.subtract(rc, rt))
        dv = (np.subtract(evc, evt) - np.subtract(vc, vt))
        return [f"{x:.6g}" for x in basis @ dr] + [f"{x:.6g}" for x in basis @ dv]

    def event(self, t: float, name: str, pointing_error: Optional[float] = None,
              slew_time: Optional[float] = None, thrust: Optional[tuple[Vec3, Vec3, Vec3]] = None) -> None:
        """One row of events.csv: ``name`` one of EVENTS at t [s]; pointing_error [rad], slew_time [s];
        with thruster errors, ``thrust`` = (commanded, actual, nominal) ΔV [m/s, N] of a firing."""
        self.events[name] += 1
        cells = [time_cell(t), name, _deg_cell(pointing_error), "" if slew_time is None else f"{slew_time:.6g}"]
        if self.thruster_errors:
            cells += [""] * len(THRUST_EVENT_COLUMNS) if thrust is None else self._thrust_cells(*thrust)
        try:
            self._ew.writerow(cells)
        except OSError as exc:
            self._write_failed(EVENTS_CSV, exc)

    def _thrust_cells(self, dv_cmd: Vec3, dv: Vec3, dv_nominal: Vec3) -> list[str]:
        """THRUST_EVENT_COLUMNS of one firing (ΔV not fired: zero, angles empty)."""
        n_cmd, n = norm(dv_cmd), norm(dv)
        self.dv_commanded += n_cmd
        err = mis = None
        if n > 0.0:
            err, mis = angle_between(dv, dv_cmd), angle_between(dv, dv_nominal)
            self.max_thrust_error = max(self.max_thrust_error, err)
        return ([f"{x:.9e}" for x in dv_cmd] + [f"{x:.9e}" for x in dv] + [f"{n_cmd:.9e}", f"{n:.9e}"]
                + [_deg_cell(err), _deg_cell(mis)])

    def _write_failed(self, name: str, exc: OSError) -> NoReturn:
        """A write that failed (a full disk, a file size limit): one line naming the file."""
        self._failed = True
        raise OrbattError(f"{self.dir / name}: cannot write ({exc.strerror or exc}, e.g. a full disk); "
                          f"the rows written before are kept") from None

    def flush(self) -> None:
        """Flush both files now (a failed write names the file and marks the manifest)."""
        for name, f in ((RESULTS_CSV, self._f), (EVENTS_CSV, self._ef)):
            try:
                f.flush()
            except OSError as exc:
                self._write_failed(name, exc)
        self._since_flush = 0
        self._flushed_at = time.monotonic()

    def __enter__(self) -> "Recorder":
        return self

    def __exit__(self, *exc: object) -> Literal[False]:
        self.close()
        return False

    def close(self) -> None:
        """Flush and close both files (safe to call more than once; after a failed write, the
        unwritten rest is dropped instead of failing again)."""
        for name, f in ((RESULTS_CSV, self._f), (EVENTS_CSV, self._ef)):
            if not f.closed:
                try:
                    f.close()
                except OSError as exc:
                    if not self._failed:
                        self._write_failed(name, exc)


_ARCSEC_PER_RAD = 180.0 * 3600.0 / math.pi


#: the attitude cells of a row: σ, ω with 10 significant digits, the wheel torque and h_wheel with 8
_ATTITUDE_CELLS = ",".join(["%.10g"] * 6 + ["%.8g"] * 6)


def _deg_cell(angle_rad: Optional[float]) -> str:
    return "" if angle_rad is None else f"{math.degrees(angle_rad):.6g}"


def convergence_from_csv(results_csv: Union[str, Path], threshold_m: float = CONVERGED_M,
                         window_s: Optional[float] = None) -> Convergence:
    """:class:`Convergence` of a results.csv already written (e.g. for another threshold)."""
    conv = Convergence(threshold_m, window_s)
    with open(results_csv, newline="") as f:
        for row in csv.DictReader(f):
            if row.get("slot_error_m"):
                rel = math.sqrt(sum(float(row[c]) ** 2 for c in ORBIT_COLUMNS[:3]))
                conv.update(float(row["time"]), float(row["slot_error_m"]), rel)
    return conv



def read_table(path: Union[str, Path]) -> np.ndarray:
    """A results.csv or events.csv as a NumPy structured array, one field per column in file order.

    A column whose every cell reads as a number is ``float64`` (an empty cell is NaN; each value
    is ``float()`` of the text as written, so exactly what the file says); any other column is a
    string (``<U``) column, e.g. events.csv's ``event``. A file with a header and no row gives an
    array of length 0 with float fields.
    """
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    if not rows:
        raise OrbattError(f"{path}: empty file (expected a header line)")
    head, body = rows[0], rows[1:]
    cols: list[np.ndarray] = []
    for j in range(len(head)):
        cells = [r[j] if j < len(r) else "" for r in body]
        try:
            cols.append(np.array([float(c) if c != "" else math.nan for c in cells], dtype=np.float64))
        except ValueError:
            cols.append(np.array(cells, dtype=str))
    dtype = np.dtype([(name, c.dtype) for name, c in zip(head, cols)])
    out = np.empty(len(body), dtype=dtype)
    for name, c in zip(head, cols):
        out[name] = c
    return out

def write_manifest(out_dir: Union[str, Path], data: dict[str, Any], folder: Optional[OutputFolder] = None) -> Path:
    """Write manifest.json: through ``folder`` (an OutputFolder: a fresh temporary file renamed
    atomically, ``files`` listed), else into out_dir the same way (O_EXCL, no symlink followed)."""
    if folder is not None:
        return folder.write_manifest(data)
    with OutputFolder(out_dir, lock=False) as f:
        f.owned.add(MANIFEST_JSON)           # the caller's own manifest
        return f.write_text(MANIFEST_JSON, json.dumps(data, indent=2, default=str) + "\n")
