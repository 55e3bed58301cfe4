"""The system C compiler, for the two small C libraries of orbatt.

``orbatt build`` compiles the FMUs' life-cycle library (``fmu_sources/native/lifecycle.c``,
:mod:`master.fmi.build`); the master compiles its exchange library
(``master/fmi/native/exchange.c``, :mod:`master.fmi.exchange`). Both use
:func:`compile_shared`: ``$CC``, else ``cc``, else ``gcc`` on PATH, strict warnings,
and one-line :class:`~master.errors.BuildError` messages.
"""
import os
import shutil
import subprocess
from pathlib import Path
from typing import Optional, Sequence

from ..errors import BuildError

#: flags of every orbatt library: C11, optimised, warnings are errors, only marked symbols exported
COMMON_FLAGS = ("-std=c11", "-O2", "-ffp-contract=off", "-Wall", "-Wextra", "-Werror", "-fPIC", "-fvisibility=hidden", "-shared")


def find_compiler() -> Optional[str]:
    """``$CC``, else ``cc``, else ``gcc`` on PATH (None when there is none)."""
    return os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")


def compile_shared(source: Path, out: Path, what: str, flags: Sequence[str] = (),
                   libs: Sequence[str] = ()) -> list[str]:
    """Compile the C file ``source`` into the shared library ``out``; returns the command run.

    ``what`` names the library in messages. Raises BuildError (one line) when no compiler
    is found, it cannot be run, or compilation fails (with the compiler's first error line).
    """
    cc = find_compiler()
    if not cc:
        raise BuildError(f"compiling {source} ({what}) needs a C compiler: none found (no $CC, no cc "
                         "or gcc on PATH); install one, e.g. apt-get install -y gcc")
    cmd = [cc, *COMMON_FLAGS, *flags, "-o", str(out), str(source), *libs]
    try:
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    except (OSError, subprocess.SubprocessError) as exc:
        raise BuildError(f"cannot run the C compiler {cc} on {source}: {exc}") from exc
    if r.returncode != 0:
        first = next((ln for ln in r.stderr.splitlines() if "error" in ln),
                     r.stderr.strip()[:300] or "no message")
        raise BuildError(f"compiling {source} with {cc} failed (exit {r.returncode}): {first}")
    return cmd
