"""Which FMU file an instance runs: project model names, paths, pins, the SHA-256 of a file.

A spec may end in ``@sha256:HEX`` (a pin, :mod:`master.config.pinning`): the
file must have that SHA-256, checked here before anything loads or runs it;
a pinned model name is taken from ``fmus/`` as it is, never rebuilt.
"""
from pathlib import Path

from orbatt_core.interfaces import MODELS

from . import build as build_mod
from .cache import file_sha256
from ..config.pinning import split_pin
from ..config.scenario import DEFAULT_FMUS
from ..config.sections import NAVIGATION_INSTANCES
from ..errors import FMUError


def resolve_pinned(spec, base_dir=None, build=True, where="FMU", report=None):
    """Path of the FMU ``spec`` (see :func:`resolve_fmu`), its pin checked when it has one.

    Raises :class:`FMUError` naming ``where``, the file, the expected and the actual
    SHA-256 when they differ.
    """
    base, expected = split_pin(spec, where)
    try:
        path = resolve_fmu(base, base_dir, build=build and expected is None, report=report)
    except FMUError as exc:          # name the option or scenario key the file came from
        if where == "FMU":
            raise
        raise FMUError(f"{where}: {exc}") from None
    if expected is not None:
        actual = sha256(path)
        if actual != expected:
            raise FMUError(f"{where}: {path}: SHA-256 mismatch, refusing to run it: expected {expected} "
                           f"(pinned), actual {actual}")
    return path


def resolve_fmu(spec, base_dir=None, build=True, report=None):
    """Path of an FMU given as a project model name ('KeplerOrbit') or a path ('x.fmu').

    Model names resolve to the project's ``fmus/`` directory (``ORBATT_FMU_DIR``
    overrides it) and are built first when missing or stale. Relative paths
    resolve against ``base_dir`` (the scenario's folder) or the working directory.
    """
    if not spec.endswith(".fmu"):
        fmu_dir = build_mod.fmu_dir()
        if build and spec in build_mod.MODELS:      # the registry's models only, never any other .py
            mine = build_mod.user_fmu_dir()          # ORBATT_FMU_DIR: the user's files are not rebuilt over
            path, built = build_mod.build_fmu(spec, dest=fmu_dir, replace_changed=not mine,
                                              force_hint=f"run `orbatt build --force {spec}`")
            if built and report is not None:
                report(f"built {path} from its sources (first use, or its sources changed)")
            return path
        path = fmu_dir / f"{spec}.fmu"
        if not path.is_file():
            hint = "run `orbatt build`" if spec in MODELS else \
                f"not a project model ({', '.join(MODELS)}) nor a path ending in .fmu"
            raise FMUError(f"no FMU for model '{spec}': {path} does not exist ({hint})")
        return path
    p = Path(spec).expanduser()
    if not p.is_absolute() and base_dir is not None and not p.is_file():
        p = Path(base_dir) / p
    if not p.is_file():
        raise FMUError(f"FMU file not found: {spec}")
    return p.resolve()


def check_override_instances(overrides, names, where):
    """Refuse an ``--fmu`` override of an instance the run does not have (``where``: what has
    none), in one line; a navigation instance says which switch wires it in."""
    for k in overrides:
        if k not in names:
            hint = ""
            if k in NAVIGATION_INSTANCES:
                switch = NAVIGATION_INSTANCES[k][1]
                hint = (f"; it is wired in only with navigation.{switch} = true "
                        f"(--set navigation.{switch}=true)")
            raise FMUError(f"--fmu {k}=...: {where} has no instance '{k}' "
                           f"(instances: {', '.join(names)}){hint}")


def resolve_instance_fmus(sc, names, fmu_overrides=None, where=None, report=None):
    """{instance: FMU path} for the instances ``names`` of a scenario.

    An ``--fmu`` override (resolved against the working directory) wins over the
    scenario's ``[fmus]`` (resolved against the scenario's folder), which wins over
    the default model. An override for an instance not in ``names`` is refused.
    """
    overrides = dict(fmu_overrides or {})
    check_override_instances(overrides, names, where or "the system")
    base = Path(sc.source).parent if sc.source else None
    out = {}
    for inst in names:
        if inst in overrides:
            spec, where, base_dir = overrides[inst], f"--fmu {inst}", None
        else:
            spec, where, base_dir = sc.fmus.get(inst) or DEFAULT_FMUS[inst], f"{sc.source}: fmus.{inst}", base
        out[inst] = resolve_pinned(spec, base_dir, where=where, report=report)
    return out


def sha256(path):
    """SHA-256 (hex) of the file at ``path`` (:func:`master.fmi.cache.file_sha256`)."""
    return file_sha256(path)
