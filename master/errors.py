"""The master's exceptions: one-line messages naming the file, field, FMU or variable.

Each class carries the exit code ``orbatt`` ends with when it reports it
(docs/output_folder.md lists them all).
"""

#: Exit codes of the ``orbatt`` command (docs/output_folder.md).
EXIT_OK = 0
EXIT_BAD_INPUT = 1
EXIT_USAGE = 2
EXIT_FMU_FAULT = 3
EXIT_INTERRUPTED = 130     # SIGINT (Ctrl-C): 128 + 2
EXIT_TERMINATED = 143      # SIGTERM: 128 + 15


class OrbattError(Exception):
    """Base of every error the CLI reports as one line without a traceback."""
    exit_code: int = EXIT_BAD_INPUT


class ScenarioError(OrbattError):
    """A scenario file is missing, malformed, or has a bad or unknown field."""


class FMUError(OrbattError):
    """An FMU is missing, not loadable, fails its role contract, or reported an error."""


class FMUFault(FMUError):
    """An FMU failed while the simulation ran: an error status, a non-finite output,
    a crash of the process that ran it, or an FMI call that did not return in time."""
    exit_code: int = EXIT_FMU_FAULT


class OutputFolderError(OrbattError):
    """The output folder cannot be used: locked by another orbatt, holds files orbatt did not write."""


class BuildError(OrbattError):
    """Building an FMU from fmu_sources failed."""


class CampaignError(OrbattError):
    """A campaign file (orbatt sweep) is missing, malformed, or has a bad or unknown key."""


class OrbattWarning(UserWarning):
    """A warning of a run (what ``orbatt run`` prints as ``orbatt: warning: ...``), as the Python
    API (:func:`master.run`) gives it: one line naming the file and key."""


class Terminated(BaseException):
    """The process received SIGTERM (raised by the handler :func:`master.engine.supervise`
    installs, so that a run can write its manifest before it ends with exit code 143)."""


class MissingExtra(OrbattError):
    """A command needs an optional dependency that is not installed (an extra of orbatt's)."""


#: extra -> (the module whose import tells it is installed, what needs it)
EXTRAS = {"sweep": ("distributed", "Dask, for campaigns (orbatt sweep)"),
          "api": ("pandas", "pandas, for the Python API's DataFrames"),
          "interop": ("ecospy", "the other FMI masters ecos and libcosim")}


def require_extra(extra: str, what: str, module: "str | None" = None) -> None:
    """Raise MissingExtra, one line, when ``module`` (default: the extra's, :data:`EXTRAS`) cannot
    be imported: ``what`` needs it, and the line names the extra that installs it."""
    import importlib.util
    mod = module or EXTRAS[extra][0]
    try:
        found = importlib.util.find_spec(mod) is not None
    except (ImportError, ValueError):
        found = False
    if not found:
        raise MissingExtra(f"{what} needs {mod}, which is not installed: pip install 'orbatt[{extra}]'")
