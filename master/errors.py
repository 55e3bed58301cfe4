"""The master's exceptions: one-line messages naming the file, field, FMU or variable."""


class OrbattError(Exception):
    """Base of every error the CLI reports as one line without a traceback."""


class ScenarioError(OrbattError):
    """A scenario file is missing, malformed, or has a bad or unknown field."""


class FMUError(OrbattError):
    """An FMU is missing, not loadable, fails its role contract, or reported an error."""


class BuildError(OrbattError):
    """Building an FMU from fmu_sources failed."""


class CampaignError(OrbattError):
    """A campaign file (orbatt sweep) is missing, malformed, or has a bad or unknown key."""
