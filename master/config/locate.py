"""Where orbatt's shipped files are, and the mission criterion shared by runs and campaigns.

orbatt ships its scenarios, campaigns, the FMUs' slave scripts and the native sources as
package data: in an installed orbatt (a wheel, ``pip install git+URL``, ``pipx``) they are
read with :mod:`importlib.resources` from the ``master`` package (``master/scenarios/``,
``master/campaigns/``, ``master/fmu_sources/``; ``[tool.setuptools.package-dir]`` of
pyproject.toml maps the checkout's top-level folders there). Inside a source checkout
(:func:`checkout`) they are the checkout's own ``scenarios/``, ``campaigns/`` and
``fmu_sources/``, so that an edit there is what runs.
"""
from __future__ import annotations

import importlib.resources
from functools import lru_cache
from pathlib import Path
from typing import Optional

#: [m] distance to the slot below which a chaser counts as converged (SPEC §5).
CONVERGED_M = 10.0


@lru_cache(maxsize=None)
def checkout() -> Optional[Path]:
    """The source checkout this ``master`` package runs from (the folder holding
    pyproject.toml, scenarios/, fmus/ and fmu_sources/), or None for an installed orbatt."""
    root = Path(__file__).resolve().parents[2]
    if not (root / "fmu_sources" / "orbatt_core").is_dir():
        return None
    try:
        import tomllib
    except ImportError:                    # Python 3.10
        import tomli as tomllib
    try:
        project = tomllib.loads((root / "pyproject.toml").read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return None
    return root if project.get("project", {}).get("name") == "orbatt" else None


def shipped(folder: str) -> Path:
    """The folder of shipped files ``folder`` ('scenarios', 'campaigns', 'fmu_sources'): the
    checkout's, or the installed package data's."""
    root = checkout()
    if root is not None:
        return root / folder
    return Path(str(importlib.resources.files("master").joinpath(folder)))


def package_folder(package: str) -> Path:
    """The folder of an importable project package ('orbatt_core', 'orbatt_fmi')."""
    root = checkout()
    if root is not None:
        return root / "fmu_sources" / package
    return Path(str(importlib.resources.files(package)))


def scenario_dir() -> Path:
    """The shipped scenarios' folder."""
    return shipped("scenarios")


def campaign_dir() -> Path:
    """The shipped campaigns' folder."""
    return shipped("campaigns")


def _find(spec: str, base_dir: Optional[Path], shipped_dir: Path) -> Optional[Path]:
    p = Path(spec).expanduser()
    first = p if p.is_absolute() or base_dir is None else Path(base_dir) / p
    cands = [first]
    if not p.suffix:
        cands.append(first.with_name(first.name + ".toml"))
    cands += [shipped_dir / spec, shipped_dir / f"{spec}.toml"]
    for c in cands:
        if c.is_file():
            return c.resolve()
    return None


def find_scenario(spec: str, base_dir: Optional[Path] = None) -> Optional[Path]:
    """The scenario file ``spec`` names, or None.

    ``spec`` is a path (relative to ``base_dir`` if given, else to the working
    directory), with or without ``.toml``, or the name of a shipped scenario.
    """
    return _find(spec, base_dir, scenario_dir())


def find_campaign(spec: str) -> Optional[Path]:
    """The campaign file ``spec`` names (a path, with or without ``.toml``, or the name of a
    shipped campaign), or None."""
    return _find(spec, None, campaign_dir())


def _names(folder: Path) -> list[str]:
    return sorted(q.stem for q in folder.glob("*.toml")) if folder.is_dir() else []


def known_scenarios() -> list[str]:
    """Names of the shipped scenarios."""
    return _names(scenario_dir())


def known_campaigns() -> list[str]:
    """Names of the shipped campaigns."""
    return _names(campaign_dir())
