"""Scenarios: TOML files in ``scenarios/`` loaded into frozen dataclasses.

Every number of SPEC §4 is a field, with its unit in the key (``a_km``,
``i_deg``, ``t_thrust_s``). Unknown sections and keys are refused, naming the
file and the key; values are checked for type and physical sense before any
FMU is touched. ``overrides`` (``--set section.key=value``) are applied to
the raw table before checking.
"""
import copy
import dataclasses
import sys
from pathlib import Path
from typing import AbstractSet, Any, Iterable, Optional, Sequence, Union

if sys.version_info >= (3, 11):
    import tomllib
else:  # Python 3.10
    import tomli as tomllib

import numpy as np

from orbatt_core.attitude import make_wheel_body

from ..errors import ScenarioError
from .checks import check_scenario
from .pinning import split_pin
from .schema import build_section
from .sections import (ALGORITHMS, DEFAULT_FMUS, INSTANCE_ROLES, MAX_BODY_RATE, MAX_CHASERS, MAX_OUTPUT_MB,
                       MAX_STEPS, MAX_WHEEL_SPEED, MODE_INSTANCES, MODES, SECTIONS, AttitudeConfig,
                       ChaserConfig, ControllerConfig, GuidanceConfig, RunConfig, Scenario, SpacecraftConfig,
                       TargetConfig, end_time, target_period)

__all__ = ["ALGORITHMS", "DEFAULT_FMUS", "INSTANCE_ROLES", "MAX_BODY_RATE", "MAX_CHASERS", "MAX_OUTPUT_MB",
           "MAX_STEPS", "MAX_WHEEL_SPEED", "MODE_INSTANCES", "MODES", "SECTIONS", "AttitudeConfig",
           "ChaserConfig", "ControllerConfig", "GuidanceConfig", "RunConfig", "Scenario", "SpacecraftConfig",
           "TargetConfig", "apply_overrides", "end_time", "from_table", "load_scenario", "parse_override",
           "read_toml", "scenario_warnings", "target_period", "with_algorithm"]


def parse_override(text: str) -> tuple[list[str], Any]:
    """``section.key=value`` → (["section", "key"], value); the value is read as TOML."""
    if "=" not in text:
        raise ScenarioError(f"--set {text!r}: expected section.key=value")
    key, raw = text.split("=", 1)
    key = key.strip()
    parts = key.split(".")
    if len(parts) < 2 or not all(parts):
        raise ScenarioError(f"--set {text!r}: the key must be section.key, e.g. guidance.k_n=0.1")
    raw = raw.strip()
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw          # bare string, e.g. fmus.chaser=my.fmu
    except RecursionError:
        raise ScenarioError(f"--set {key}=...: the value is nested too deeply") from None
    return parts, value


def apply_overrides(raw: dict[str, Any], overrides: Optional[Iterable[str]]) -> dict[str, Any]:
    """Apply ``section.key=value`` strings to a raw scenario table (copy returned)."""
    raw = copy.deepcopy(raw)
    for text in overrides or ():
        parts, value = parse_override(text)
        top = parts[0]
        if top not in SECTIONS and top not in ("fmus", "parameters"):
            raise ScenarioError(f"--set {text!r}: unknown section [{top}] "
                                f"(known: {', '.join(list(SECTIONS) + ['fmus', 'parameters'])})")
        if top in SECTIONS:
            known = {f.name for f in dataclasses.fields(SECTIONS[top])}
            if len(parts) != 2 or parts[1] not in known:
                raise ScenarioError(f"--set {text!r}: [{top}] has no key {'.'.join(parts[1:])!r} "
                                    f"(known: {', '.join(sorted(known))})")
        node = raw
        for p in parts[:-1]:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise ScenarioError(f"--set {text!r}: {p} is not a table")
        node[parts[-1]] = value
    return raw


def from_table(raw: Any, src: str = "<scenario>", overridden: AbstractSet[str] = frozenset()) -> "Scenario":
    """Build and check a :class:`Scenario` from a raw TOML table."""
    if not isinstance(raw, dict):
        raise ScenarioError(f"{src}: not a TOML table")
    if "chasers" in raw:   # formations are read by master.config.mission (one Scenario per chaser)
        raise ScenarioError(f"{src}: [[chasers]] makes a formation scenario: load it with "
                            f"master.config.mission.load_mission (orbatt run does)")
    allowed = set(SECTIONS) | {"name", "description", "fmus", "parameters"}
    unknown = sorted(set(raw) - allowed)
    if unknown:
        raise ScenarioError(f"{src}: unknown key(s) or section(s): {', '.join(unknown)} "
                            f"(known: {', '.join(sorted(allowed))})")
    parts: dict[str, Any] = {name: build_section(cls, raw.get(name, {}), src, name, overridden)
             for name, cls in SECTIONS.items()}
    name = raw.get("name", Path(src).stem if src else "scenario")
    if not isinstance(name, str) or not name:
        raise ScenarioError(f"{src}: name: expected a non-empty string")
    description = raw.get("description", "")
    if not isinstance(description, str):
        raise ScenarioError(f"{src}: description: expected a string, got {description!r}")
    fmus = raw.get("fmus", {})
    if not isinstance(fmus, dict):
        raise ScenarioError(f"{src}: [fmus] must be a table of instance = \"Model\" or \"path.fmu\"")
    for k, v in fmus.items():
        if k not in INSTANCE_ROLES:
            raise ScenarioError(f"{src}: fmus.{k}: unknown instance (known: {', '.join(INSTANCE_ROLES)})")
        if not isinstance(v, str) or not v:
            raise ScenarioError(f"{src}: fmus.{k}: expected a model name or a path to an .fmu file")
        split_pin(v, f"{src}: fmus.{k}")
    params = raw.get("parameters", {})
    if not isinstance(params, dict) or not all(isinstance(t, dict) for t in params.values()):
        raise ScenarioError(f"{src}: [parameters.<instance>] tables of FMU variable = value expected")
    for k, table in params.items():
        if k not in INSTANCE_ROLES:
            raise ScenarioError(f"{src}: parameters.{k}: unknown instance (known: {', '.join(INSTANCE_ROLES)})")
        for var, value in table.items():
            if isinstance(value, bool) or isinstance(value, (int, float)):
                continue
            raise ScenarioError(f"{src}: parameters.{k}.{var}: expected a number or boolean, got {value!r}")
    explicit = frozenset(f"{s}.{k}" for s in SECTIONS if isinstance(raw.get(s), dict) for k in raw[s])
    sc = Scenario(name=name, description=str(description), source=str(src), fmus=dict(fmus),
                  parameters={k: dict(v) for k, v in params.items()}, explicit=explicit,
                  from_set=frozenset(overridden), **parts)
    check_scenario(sc, src, overridden)
    return sc.replace(warnings=tuple(scenario_warnings(sc, raw, src)))


def scenario_warnings(sc: Scenario, raw: dict[str, Any], src: str) -> list[str]:
    """Values that are allowed but probably not meant (printed by the CLI, kept in the manifest)."""
    out = []
    run = raw.get("run", {}) if isinstance(raw.get("run", {}), dict) else {}
    if sc.run.mode == "attitude_only" and "orbits" in run:
        out.append(f"{src}: run.orbits is ignored in attitude_only mode (the span is run.duration_s)")
    if sc.run.mode != "attitude_only" and "duration_s" in run:
        out.append(f"{src}: run.duration_s is ignored in {sc.run.mode} mode (the span is run.orbits)")
    for inst in sc.parameters:
        if inst not in sc.instances:
            out.append(f"{src}: [parameters.{inst}] is not used: a {sc.run.mode} run with the "
                       f"{sc.run.algorithm} algorithm has no instance '{inst}' ({', '.join(sc.instances)})")
    if sc.run.mode != "guidance_only":
        try:
            a = sc.attitude
            J = np.array(make_wheel_body(a.inertia_kg_m2, a.wheel_inertia_kg_m2, a.wheel_axis).J)
            j_min = float(np.linalg.eigvalsh(J).min())
        except Exception:      # a bad inertia is reported by the attitude FMU itself
            j_min = 0.0
        k2 = sc.controller.k2_N_m_s
        if j_min > 0.0 and k2 > 0.0 and sc.run.attitude_step_s * k2 / j_min > 1.0:
            out.append(f"{src}: run.attitude_step_s = {sc.run.attitude_step_s:g} s is longer than J_min/k2 = "
                       f"{j_min / k2:.3g} s: the sampled attitude loop (rate pole k2/J) will be inaccurate "
                       f"or unstable; SPEC §4 advises <= 0.5 s")
    return out


def read_toml(path: Union[str, Path], error: type[Exception] = ScenarioError,
              what: str = "scenario") -> dict[str, Any]:
    """The table of a TOML file, or ``error`` with one line naming the file."""
    path = Path(path)
    if not path.is_file():
        raise error(f"{what} file not found: {path}")
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: malformed TOML: {exc}") from None
    except RecursionError:
        raise error(f"{path}: malformed TOML: arrays or tables nested too deeply") from None
    except UnicodeDecodeError as exc:
        raise error(f"{path}: not UTF-8 text: {exc}") from None


def load_scenario(path: Union[str, Path], overrides: Optional[Sequence[str]] = ()) -> Scenario:
    """Read a scenario TOML file, apply ``--set`` overrides and check it."""
    path = Path(path)
    raw = read_toml(path)
    if not raw:
        raise ScenarioError(f"{path}: the scenario file is empty (start from one in scenarios/, "
                            f"e.g. scenarios/paper_coupled.toml)")
    raw = apply_overrides(raw, overrides)
    overridden = frozenset(".".join(parse_override(o)[0]) for o in overrides or ())
    return from_table(raw, str(path), overridden)


def with_algorithm(sc: Scenario, algorithm: str) -> Scenario:
    """``sc`` with ``run.algorithm`` replaced (``--algorithm``), checked again (e.g. the guidance period)."""
    if algorithm not in ALGORITHMS:
        raise ScenarioError(f"--algorithm {algorithm!r}: known algorithms are {', '.join(ALGORITHMS)}")
    out = sc.replace(run=dataclasses.replace(sc.run, algorithm=algorithm))
    check_scenario(out, sc.source)
    return out
