"""orbatt master: runs FMU sets of coupled orbit–attitude scenarios with fmpy.

The Python API (docs/python_api.md)::

    import master
    r = master.run("paper_coupled", set={"run.orbits": 2})
    r.summary["delta_v_m_s"], r.results["slot_error_m"]

``master.run``, ``master.Run`` and ``master.SpacecraftResults`` are :mod:`master.api`'s,
imported on first use: ``import master.config`` (the bare core test tier: NumPy and SciPy
only) does not load the engine.
"""
from typing import TYPE_CHECKING, Any

from .version import __version__

if TYPE_CHECKING:
    from .api import Run, SpacecraftResults, run

__all__ = ["Run", "SpacecraftResults", "run", "__version__"]


def __getattr__(name: str) -> Any:
    """``master.run``, ``master.Run``, ``master.SpacecraftResults``: from :mod:`master.api` on first use."""
    if name in ("run", "Run", "SpacecraftResults"):
        # deferred: master.api loads the engine (tqdm, the supervisor), which master.config must not need
        from . import api
        return getattr(api, name)
    raise AttributeError(f"module 'master' has no attribute {name!r}")
