"""The Python API: ``master.run`` for notebooks and scripts (docs/python_api.md).

:func:`run` is ``orbatt run`` as a function. It goes through the CLI's own steps
(:func:`resolve_scenario`, :func:`~master.config.mission.load_mission`,
:func:`execute`: :func:`~master.engine.supervise.run_mission_supervised`, which runs
:func:`~master.engine.run.run_mission` in a supervised child process), so the
results, the checks and the one-line messages are the CLI's. Bad input raises the
:class:`~master.errors.OrbattError` subclass the CLI reports, with the same message;
warnings are :class:`~master.errors.OrbattWarning` (Python's ``warnings``).

With ``out=None`` the run writes into a temporary folder that is removed before
:func:`run` returns: the results are in the returned :class:`Run` only.
"""
from __future__ import annotations

import contextlib
import json
import math
import os
import sys
import tempfile
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Mapping, Optional, Sequence, Union

import numpy as np

from .config.locate import find_scenario, known_scenarios
from .config.mission import Mission, load_mission, mission_from_table
from .engine.supervise import run_mission_supervised
from .errors import OrbattError, OrbattWarning
from .output.results import read_table
from .output.run_folder import EVENTS_CSV, RESULTS_CSV, read_manifest

if TYPE_CHECKING:
    import pandas

#: What :func:`run` takes as a scenario: a shipped scenario's name, a TOML file, or a table.
ScenarioLike = Union[str, "os.PathLike[str]", Mapping[str, Any]]
#: A file name: str or path-like.
PathLike = Union[str, "os.PathLike[str]"]
#: ``set=``: {"section.key": value} or the CLI's ``"section.key=value"`` strings.
Overrides = Union[Mapping[str, Any], Sequence[str], None]

#: How a scenario given as a table is named in messages and in the manifest's ``scenario_file``.
TABLE_SOURCE = "<scenario table>"


def resolve_scenario(name: PathLike) -> Path:
    """The scenario file ``name`` gives: an existing file, or a scenario of scenarios/ (``orbatt run SCENARIO``).

    Raises
    ------
    OrbattError
        ``scenario not found: NAME (a TOML file, or one of: ...)``.
    """
    p = Path(name)
    if p.is_file():
        return p
    found = find_scenario(os.fspath(name))
    if found is None:
        raise OrbattError(f"scenario not found: {os.fspath(name)} (a TOML file, or one of: "
                          f"{', '.join(known_scenarios())})")
    return found


def check_fmu_overrides(pairs: Sequence[tuple[str, str, str]]) -> dict[str, str]:
    """``--fmu`` values as (instance, FMU, the option as given) → {instance: FMU}; each instance
    once, both parts given (the option names itself in the message)."""
    out: dict[str, str] = {}
    for key, value, given in pairs:
        k, v = key.strip(), value.strip()
        if not k or not v:
            raise OrbattError(f"--fmu {given!r}: expected INSTANCE=path.fmu with both parts given, "
                              f"e.g. --fmu chaser=my_orbit.fmu")
        if k in out:
            raise OrbattError(f"--fmu {given!r}: instance '{k}' is given twice (also --fmu {k}={out[k]})")
        out[k] = v
    return out


def parse_fmu_overrides(items: Optional[Sequence[str]]) -> dict[str, str]:
    """``--fmu INSTANCE=path`` options as {instance: path} (each instance once)."""
    pairs = []
    for it in items or ():
        if "=" not in it:
            raise OrbattError(f"--fmu {it!r}: expected INSTANCE=path.fmu, e.g. --fmu chaser=my_orbit.fmu")
        k, v = it.split("=", 1)
        pairs.append((k, v, it))
    return check_fmu_overrides(pairs)


def _toml_value(key: str, value: Any) -> str:
    """``value`` as the TOML text of a ``--set key=...`` value."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        x = float(value)
        if math.isnan(x):
            return "nan"
        return repr(x) if math.isfinite(x) else ("inf" if x > 0 else "-inf")
    if isinstance(value, (str, os.PathLike)):
        return json.dumps(os.fspath(value))       # a TOML basic string
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(key, v) for v in value) + "]"
    raise OrbattError(f"set={{{key!r}: {value!r}}}: expected a number, true/false, a string or a list "
                      f"(got {type(value).__name__})")


def override_strings(overrides: Overrides) -> tuple[str, ...]:
    """``set=`` as the CLI's ``--set section.key=value`` strings (a mapping's values written as TOML)."""
    if overrides is None:
        return ()
    if isinstance(overrides, str):
        return (overrides,)
    if isinstance(overrides, Mapping):
        return tuple(f"{k}={_toml_value(k, v)}" for k, v in overrides.items())
    return tuple(overrides)


def load(scenario: ScenarioLike, overrides: Overrides = None, algorithm: Optional[str] = None) -> Mission:
    """The checked :class:`~master.config.mission.Mission` of a scenario name, file or table, with
    ``overrides`` (``--set``) and ``algorithm`` (``--algorithm``) applied, as ``orbatt run`` loads it."""
    sets = override_strings(overrides)
    if isinstance(scenario, Mapping):
        return mission_from_table(dict(scenario), TABLE_SOURCE, sets, algorithm)
    return load_mission(resolve_scenario(scenario), sets, algorithm)


def execute(mission: Mission, out: Path, fmu_overrides: Mapping[str, str], backend: str = "fmi",
            fmi_timeout_s: Optional[float] = None, report: Optional[Callable[[str], None]] = None,
            progress: bool = False, plot: bool = True) -> dict[str, Any]:
    """Run a loaded mission into ``out`` as ``orbatt run`` does (supervised child process, staged
    over an earlier run's results); returns the manifest (a formation's: the top-level one)."""
    return run_mission_supervised(mission, out, fmi_timeout_s=fmi_timeout_s or mission.base.run.fmi_call_timeout_s,
                                  report=report, fmu_overrides=dict(fmu_overrides), backend=backend,
                                  progress=progress, plot=plot)


@dataclass(frozen=True)
class SpacecraftResults:
    """One spacecraft's results: its folder's results.csv, events.csv and manifest.json.

    Attributes
    ----------
    name : str
        ``chaser`` for a scenario without ``[[chasers]]``, else the chaser's name.
    results, events : numpy.ndarray
        Structured arrays, one field per CSV column (``results["time"]``,
        ``results["slot_error_m"]``, ``events["event"]``, ...); empty cells are NaN.
    manifest : dict
        Its manifest.json.
    """
    name: str
    results: np.ndarray = field(repr=False)
    events: np.ndarray = field(repr=False)
    manifest: dict[str, Any] = field(repr=False)

    @property
    def summary(self) -> dict[str, Any]:
        """The mission figures of the run (manifest ``summary``; SPEC §5)."""
        return dict(self.manifest.get("summary") or {})

    def results_df(self) -> "pandas.DataFrame":
        """``results`` as a pandas DataFrame (needs pandas, which orbatt does not require)."""
        return _pandas().DataFrame(self.results)

    def events_df(self) -> "pandas.DataFrame":
        """``events`` as a pandas DataFrame (needs pandas)."""
        return _pandas().DataFrame(self.events)


@dataclass(frozen=True)
class Run:
    """What :func:`run` returns: the results of every spacecraft, the summary and the manifest.

    Attributes
    ----------
    manifest : dict
        The run's manifest.json (a formation's: the top-level one, with the per-chaser
        summaries).
    spacecraft : dict of str → SpacecraftResults
        Every spacecraft's results, in the scenario's order: ``{"chaser": ...}`` for a scenario
        without ``[[chasers]]``, else one entry per chaser.
    formation : bool
        Whether the scenario has ``[[chasers]]``.
    out : pathlib.Path or None
        The output folder (None: ``out=None``, nothing kept on disk).
    """
    manifest: dict[str, Any] = field(repr=False)
    spacecraft: dict[str, SpacecraftResults]
    formation: bool
    out: Optional[Path]

    @property
    def summary(self) -> dict[str, Any]:
        """The manifest's ``summary`` (a formation's has a ``chasers`` entry per chaser)."""
        return dict(self.manifest.get("summary") or {})

    @property
    def chasers(self) -> dict[str, SpacecraftResults]:
        """The formation's chasers (the same as :attr:`spacecraft`)."""
        return self.spacecraft

    def _one(self) -> SpacecraftResults:
        if self.formation:
            raise OrbattError(f"a formation has results per chaser: run.chasers[name].results "
                              f"(chasers: {', '.join(self.spacecraft)})")
        return next(iter(self.spacecraft.values()))

    @property
    def results(self) -> np.ndarray:
        """results.csv as a structured array (a formation: ``chasers[name].results``)."""
        return self._one().results

    @property
    def events(self) -> np.ndarray:
        """events.csv as a structured array (a formation: ``chasers[name].events``)."""
        return self._one().events

    def results_df(self) -> "pandas.DataFrame":
        """results.csv as a pandas DataFrame; a formation's has the index (spacecraft, row)."""
        if not self.formation:
            return self._one().results_df()
        pd = _pandas()
        return pd.concat({n: s.results_df() for n, s in self.spacecraft.items()}, names=["spacecraft", "row"])

    def events_df(self) -> "pandas.DataFrame":
        """events.csv as a pandas DataFrame; a formation's has the index (spacecraft, row)."""
        if not self.formation:
            return self._one().events_df()
        pd = _pandas()
        return pd.concat({n: s.events_df() for n, s in self.spacecraft.items()}, names=["spacecraft", "row"])


def _pandas() -> Any:
    """The pandas module, or ImportError saying that the arrays need none."""
    try:
        # optional: orbatt never requires pandas (the results are NumPy arrays without it)
        import pandas
    except ImportError:
        raise ImportError("pandas is not installed (pip install 'orbatt[api]'); without it use .results "
                          "and .events, NumPy structured arrays") from None
    return pandas


def _report(line: str) -> None:
    """The run's notes: ``warning: ...`` as an :class:`OrbattWarning`, the rest on stderr as the CLI's."""
    if line.startswith("warning: "):
        warnings.warn(line[len("warning: "):], OrbattWarning, stacklevel=2)
    else:
        print(f"orbatt: {line}", file=sys.stderr)


def _read_run(folder: Path, mission: Mission) -> tuple[dict[str, Any], dict[str, SpacecraftResults]]:
    """The manifest and every spacecraft's files of a finished run in ``folder``, as written."""
    def manifest(sub: Path) -> dict[str, Any]:
        return read_manifest(sub)
    out: dict[str, SpacecraftResults] = {}
    for name in mission.names:
        sub = folder / mission.folder(name)
        out[name] = SpacecraftResults(name, read_table(sub / RESULTS_CSV), read_table(sub / EVENTS_CSV),
                                      manifest(sub))
    return manifest(folder), out


def run(scenario: ScenarioLike, *, set: Overrides = None, fmus: Optional[Mapping[str, PathLike]] = None,
        algorithm: Optional[str] = None, backend: str = "fmi", out: Optional[PathLike] = None,
        plot: Optional[bool] = None, fmi_timeout_s: Optional[float] = None, progress: bool = False) -> Run:
    """Run a scenario as ``orbatt run`` does and return its results.

    Parameters
    ----------
    scenario : str, path-like or mapping
        A shipped scenario's name (``"paper_coupled"``), a TOML file, or a scenario table
        (a dict as ``tomllib.load`` gives; named ``<scenario table>`` in messages).
    set : mapping or sequence of str, optional
        ``--set``: ``{"run.orbits": 2, "guidance.k_n": 0.1}`` or ``["run.orbits=2"]``;
        a formation's chaser: ``"chasers.<name>.section.key"``.
    fmus : mapping, optional
        ``--fmu``: instance (or ``<chaser>.<instance>``) → FMU file, e.g.
        ``{"controller": "fmus/MRPFeedbackController.fmu"}``.
    algorithm : str, optional
        ``--algorithm`` (default: the scenario's ``run.algorithm``).
    backend : {"fmi", "core"}
        ``--backend``: the FMUs, or the physics core called directly.
    out : path-like, optional
        ``--out``: the output folder, with the CLI's guarantees (only orbatt's files replaced,
        an earlier run's kept until this one has finished). None (default): a temporary
        folder, removed before this returns; nothing is written anywhere else.
    plot : bool, optional
        Draw the figures (default: when ``out`` is given).
    fmi_timeout_s : float, optional
        ``--fmi-timeout`` [s] (default: the scenario's ``run.fmi_call_timeout_s``).
    progress : bool
        Show the progress bar on stderr.

    Returns
    -------
    Run
        ``.results``, ``.events`` (NumPy structured arrays; a formation's per chaser in
        ``.chasers``), ``.summary``, ``.manifest``; ``.results_df()`` with pandas.

    Raises
    ------
    OrbattError
        The subclass and one-line message ``orbatt run`` reports (``ScenarioError`` for a bad
        key or value, ``FMUError``, ``FMUFault`` for an FMU that crashed or hung, ...).
    KeyboardInterrupt
        Ctrl-C (the kernel's interrupt), after the run's files say so.
    """
    if backend not in ("fmi", "core"):
        raise OrbattError(f"backend={backend!r}: expected 'fmi' or 'core'")
    mission = load(scenario, set, algorithm)
    for w in mission.warnings:
        warnings.warn(w, OrbattWarning, stacklevel=2)
    fmu_map = check_fmu_overrides([(k, os.fspath(v), f"{k}={os.fspath(v)}") for k, v in (fmus or {}).items()])
    draw = out is not None if plot is None else plot
    with contextlib.ExitStack() as stack:
        folder = Path(out) if out is not None else \
            Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="orbatt-run-"))) / "run"
        execute(mission, folder, fmu_map, backend, fmi_timeout_s, _report, progress, draw)
        manifest, spacecraft = _read_run(folder, mission)
    # the warnings of the run itself (the child printed them on its own stderr, which a notebook
    # does not show): every manifest warning is an OrbattWarning once
    for w in manifest.get("warnings") or ():
        if w not in mission.warnings:
            warnings.warn(w, OrbattWarning, stacklevel=2)
    return Run(manifest, spacecraft, mission.formation, None if out is None else folder)
