"""Pinned FMUs: ``SPEC@sha256:HEX`` in ``[fmus]`` or ``--fmu``, and the writer of a pinned scenario copy.

A pin states the SHA-256 the FMU file must have; :mod:`master.fmi.resolve`
refuses a file with another hash before it is instantiated (a pinned model
name is never rebuilt). :func:`master.config.scenario.write_pinned_scenario` writes a copy of a
scenario, with its ``--set`` overrides applied and every FMU the run used
given as ``"/abs/path.fmu@sha256:HEX"``, so that the run can be repeated with
exactly the same binaries (``orbatt run --pin FILE``).
"""
import re
from pathlib import Path
from typing import Any, Mapping, Optional, Sequence, Tuple, Union

from ..errors import ScenarioError
from .schema import toml_value

PIN_SEP = "@sha256:"
#: a SHA-256 in lower-case hex (a pin; an FMU stamp, master.fmi.build)
HEX64 = re.compile(r"[0-9a-f]{64}")


def split_pin(spec: str, where: str = "FMU") -> Tuple[str, Optional[str]]:
    """``"x.fmu@sha256:HEX"`` → ``("x.fmu", "hex")``; a spec without a pin → ``(spec, None)``.

    Raises :class:`ScenarioError` naming ``where`` if the hash is not 64 hex digits.
    """
    if PIN_SEP not in spec:
        return spec, None
    base, digest = spec.rsplit(PIN_SEP, 1)
    digest = digest.strip().lower()
    if not base or not HEX64.fullmatch(digest):
        raise ScenarioError(f"{where}: {spec!r}: expected MODEL_OR_PATH{PIN_SEP}<64 hex digits of the "
                            f"file's SHA-256>")
    return base, digest


def _key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else toml_value(k)


def pinned_table(raw: Mapping[str, Any], fmus: Mapping[str, Tuple[str, str]],
                 algorithm: Optional[str] = None) -> dict[str, Any]:
    """The raw scenario table with ``[fmus]`` pinned: instance → ``(path, sha256)`` of the FMU run."""
    out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in raw.items()}
    out["fmus"] = {**out.get("fmus", {}),
                   **{inst: f"{Path(path).resolve()}{PIN_SEP}{digest}" for inst, (path, digest) in fmus.items()}}
    if algorithm:
        out["run"] = {**out.get("run", {}), "algorithm": algorithm}
    return out


def dumps(table: Mapping[str, Any], header: Sequence[str] = ()) -> str:
    """A scenario table (top-level values, [section] tables, [parameters.<instance>]) as TOML text."""
    lines = [f"# {h}" for h in header]
    lines += [f"{_key(k)} = {toml_value(v)}" for k, v in table.items() if not isinstance(v, dict)]
    for name, sec in table.items():
        if not isinstance(sec, dict):
            continue
        plain = {k: v for k, v in sec.items() if not isinstance(v, dict)}
        if plain or not sec:
            lines += ["", f"[{name}]"] + [f"{_key(k)} = {toml_value(v)}" for k, v in plain.items()]
        for sub, t in sec.items():
            if isinstance(t, dict):
                lines += ["", f"[{name}.{_key(sub)}]"] + [f"{_key(k)} = {toml_value(v)}" for k, v in t.items()]
    return "\n".join(lines) + "\n"
