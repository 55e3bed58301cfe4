"""The run folder's format in one place: its file names and its finished flag
(docs/output_folder.md). Every module that writes or reads a run's files names them from here.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Mapping, Union

#: [one row per recorded time] the run's time series (master.output.results.Recorder writes it)
RESULTS_CSV = "results.csv"
#: [one row per event] slews, checks, firings
EVENTS_CSV = "events.csv"
#: the run's record: scenario, FMUs, versions, summary, the finished flag
MANIFEST_JSON = "manifest.json"
#: Files a run writes into its output folder (besides the figures, plots.FIGURE_FILES).
RUN_FILES = (RESULTS_CSV, EVENTS_CSV, MANIFEST_JSON)
#: the manifest's key that is true only once the run ended and every file is whole
FINISHED = "finished"


def is_finished(manifest: Mapping[str, Any], default: bool = False) -> bool:
    """True when ``manifest`` (a run's manifest.json, read) says the run finished; ``default``
    for a manifest without the key (a release that wrote none)."""
    return bool(manifest.get(FINISHED, default))


def read_manifest(folder: Union[str, Path]) -> dict[str, Any]:
    """The manifest.json of the run folder ``folder``, read (OSError, ValueError as json raises)."""
    return dict(json.loads((Path(folder) / MANIFEST_JSON).read_text(encoding="utf-8")))
