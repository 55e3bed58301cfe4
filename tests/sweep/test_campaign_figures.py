"""Campaign figures (master.output.campaign_plots), drawn from made-up rows of
runs.csv (no cluster): no text under 10 pt; a convergence metric shows the share of the runs
that converged and the statistics of those, each with its n, and the runs that never did; the
machine's metrics (wall and CPU time) get no figure; a grid key's means are joined by a line."""
import matplotlib
import pytest

from master.cli import _metric_line
from master.output import campaign_plots as cp

matplotlib.use("Agg")
pytestmark = pytest.mark.sweep

CONV = [8.2, 10.3, 10.9, 11.0, 12.4, 15.2]            # 6 of 8 runs converged


def _rows():
    rows = []
    for i in range(8):
        rows.append({"index": i, "status": "ok", "guidance.k_n": 0.03 + 0.005 * i,
                     "controller.slew_margin_s": [0.0, 10.0, 20.0, 40.0][i % 4],
                     "convergence_orbit": CONV[i] if i < 6 else "", "delta_v_m_s": 1.0 + 0.1 * i,
                     "wall_time_s": 5.0 + i, "cpu_time_s": 4.0 + i})
    rows.append({"index": 8, "status": "boom", "convergence_orbit": "", "delta_v_m_s": ""})
    return rows


@pytest.fixture
def drawn(tmp_path, monkeypatch):
    """plot_campaign on the made-up rows; every figure's texts (content, size in pt) as saved."""
    from matplotlib.figure import Figure
    from matplotlib.text import Text
    texts = {}
    save = Figure.savefig

    def spy(fig, path, *a, **k):
        fig.canvas.draw()
        texts[path.name] = [(t.get_text(), t.get_fontsize()) for t in fig.findobj(Text)
                            if t.get_visible() and t.get_text().strip()]
        return save(fig, path, *a, **k)

    monkeypatch.setattr(Figure, "savefig", spy)
    paths = cp.plot_campaign(tmp_path, _rows(), ["guidance.k_n", "controller.slew_margin_s"],
                             ["convergence_orbit", "delta_v_m_s", "wall_time_s", "cpu_time_s"],
                             grid=["controller.slew_margin_s"])
    return paths, texts


def test_no_text_under_10_pt(drawn):
    paths, texts = drawn
    assert set(texts) == {p.name for p in paths} and all(texts.values())   # every figure was seen
    small = [(name, t, size) for name, ts in texts.items() for t, size in ts if size < 10]
    assert not small, small[:5]


def test_convergence_figure_gives_the_share_and_the_converged_statistics_with_their_n(drawn):
    _, texts = drawn
    words = " ".join(t for t, _ in texts["hist_convergence_orbit.png"])
    assert "converged in 6 of 8 runs (75%)" in words
    assert "of the converged: mean 11.33" in words and "median 10.95" in words and "(n = 6)" in words
    assert "never converged (n = 2)" in words
    scatter = " ".join(t for t, _ in texts["scatter_convergence_orbit.png"])
    assert "never converged (n = 2)" in scatter and "runs (n = 6)" in scatter


def test_machine_metrics_get_no_figure_and_the_console_says_so(drawn, tmp_path):
    paths, _ = drawn
    assert sorted(p.name for p in paths) == ["hist_convergence_orbit.png", "hist_delta_v_m_s.png",
                                             "scatter_convergence_orbit.png", "scatter_delta_v_m_s.png",
                                             "success_rate.png"]
    assert cp.plotted_metrics(["c1.wall_time_s", "c1.delta_v_m_s", "cpu_time_s"]) == ["c1.delta_v_m_s"]
    st = {"n": 8, "missing": 0, "mean": 5.0, "p5": 4.0, "p50": 5.0, "p95": 6.0}
    assert "not plotted" in _metric_line("wall_time_s", st)
    assert "not plotted" not in _metric_line("delta_v_m_s", st)


def test_console_convergence_line_starts_with_the_share():
    st = {"n": 6, "missing": 2, "mean": 11.3, "p5": 8.7, "p50": 10.9, "p95": 14.5}
    line = _metric_line("convergence_orbit", st)
    assert line.startswith("converged in 6 of 8 runs (75%); of those: mean 11.3") and "(n=6)" in line
    none = _metric_line("convergence_orbit", {"n": 0, "missing": 3})
    assert none == "converged in 0 of 3 runs (0%); of those: no value"


def test_grid_key_means_are_joined(tmp_path, monkeypatch):
    from matplotlib.axes import Axes
    lines = []
    plot = Axes.plot

    def spy(ax, *a, **k):
        out = plot(ax, *a, **k)
        lines.extend(out)
        return out

    monkeypatch.setattr(Axes, "plot", spy)
    cp.plot_campaign(tmp_path, _rows(), ["guidance.k_n", "controller.slew_margin_s"], ["delta_v_m_s"],
                     grid=["controller.slew_margin_s"])
    joined = [ln for ln in lines if list(ln.get_xdata()) == [0.0, 10.0, 20.0, 40.0]]
    assert len(joined) == 1          # against the grid key only, not against k_n
    # mean of the two runs at each grid value: ΔV 1.0 + 0.1 i for i = j, j + 4
    assert list(joined[0].get_ydata()) == pytest.approx([1.2, 1.3, 1.4, 1.5])


def test_success_rate_counts_every_sample_failures_included():
    """The success share's denominator is every sample: a run that failed and a
    run that never converged count against it, never left out."""
    rows = [{"index": 0, "status": "ok", "convergence_orbit": "3.0"},
            {"index": 1, "status": "ok", "convergence_orbit": "7.5"},
            {"index": 2, "status": "ok", "convergence_orbit": ""},
            {"index": 3, "status": "FMU error: boom", "convergence_orbit": ""}]
    assert cp.success_share(rows, 2.9) == (0, 4)
    assert cp.success_share(rows, 3.0) == (1, 4)
    assert cp.success_share(rows, 16.0) == (2, 4)


def test_success_and_dv_figures_say_their_counts(tmp_path, monkeypatch):
    from matplotlib.figure import Figure
    from matplotlib.text import Text
    texts = {}
    save = Figure.savefig

    def spy(fig, path, *a, **k):
        fig.canvas.draw()
        texts[path.name] = " ".join(t.get_text() for t in fig.findobj(Text) if t.get_visible())
        return save(fig, path, *a, **k)

    monkeypatch.setattr(Figure, "savefig", spy)
    rows = [{"index": i, "status": "ok", "convergence_orbit": c, "delta_v_m_s": dv, "final_rel_pos_m": d}
            for i, (c, dv, d) in enumerate([("3.0", "1.0", "2.0"), ("", "5.0", "40.0"), ("9.0", "2.0", "6.0")])]
    rows.append({"index": 3, "status": "crashed", "convergence_orbit": "", "delta_v_m_s": "", "final_rel_pos_m": ""})
    paths = cp.plot_campaign(tmp_path, rows, [], ["convergence_orbit", "delta_v_m_s", "final_rel_pos_m"],
                             converged_below_m=10.0, orbits=16.0)
    names = sorted(p.name for p in paths)
    assert "success_rate.png" in names and "dv_vs_final_distance.png" in names
    for p in paths:
        assert p.stat().st_size > 10_000
    # 2 of the 4 samples within 10 m (the crashed one and the never-converged one counted against)
    assert "within 10 m to the end: 2 of 4 samples (50 %)" in texts["success_rate.png"]
    assert "never: 1, failed runs: 1 (counted, not left out)" in texts["success_rate.png"]
    dv = texts["dv_vs_final_distance.png"]
    assert "converged (n = 2)" in dv and "never converged (n = 1)" in dv and "(3 samples with both)" in dv
