"""System tier: summary.png of a coupled run. The wheel-momentum legend is in
wheel order; a − a* and h_a are drawn as a mean line and a min–max band over SUMMARY_BINS bins (not
one vertex per row, the solid block of orbits 0–2 of paper_coupled, where the command reverses
every cycle); that span is shaded and a detail panel shows three cycles as written. A run without
reversals (fixed-step) has the four panels only."""
from pathlib import Path

import matplotlib
import pytest

from master.engine.run import run_scenario
from master.output.plots import SUMMARY_BINS, RunData, fig_summary

matplotlib.use("Agg")
pytestmark = pytest.mark.system

COUPLED = Path(__file__).resolve().parents[2] / "scenarios" / "paper_coupled.toml"


def _summary(tmp_path, *over):
    import matplotlib.pyplot as plt
    run_scenario(COUPLED, tmp_path, overrides=["run.orbits=0.5", "run.record_interval_s=2", *over], backend="core", progress=False,
                 plot=False)
    run = RunData.read(tmp_path)
    fig, _ = fig_summary(run, plt)
    return run, fig


def test_paper_summary_legend_order_bands_and_detail(tmp_path):
    from matplotlib.collections import PolyCollection
    import matplotlib.pyplot as plt
    run, fig = _summary(tmp_path)
    axes = fig.axes
    assert len(axes) == 5
    assert [t.get_text() for t in axes[3].get_legend().get_texts()] == ["h_a1", "h_a2", "h_a3"]
    assert len(run.x) > 2 * SUMMARY_BINS               # enough rows that one vertex per row would crowd
    for ax in (axes[1], axes[3]):
        assert all(len(ln.get_xdata()) <= SUMMARY_BINS for ln in ax.get_lines())
        assert sum(isinstance(c, PolyCollection) for c in ax.collections) >= (3 if ax is axes[3] else 1)
    assert "slews of more than 90°" in " ".join(t.get_text() for t in axes[1].texts)
    assert axes[4].get_title(loc="left").startswith("detail of the purple interval")
    assert {t.get_text() for t in axes[4].get_legend().get_texts()} >= {"h_a1", "fire start"}
    plt.close(fig)


def test_fixed_step_summary_has_four_panels(tmp_path):
    import matplotlib.pyplot as plt
    _, fig = _summary(tmp_path, "run.algorithm=fixed-step")
    assert len(fig.axes) == 4
    assert [t.get_text() for t in fig.axes[3].get_legend().get_texts()] == ["h_a1", "h_a2", "h_a3"]
    plt.close(fig)
