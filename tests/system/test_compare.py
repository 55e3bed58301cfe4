"""System tier: ``orbatt compare`` and the R-bar/V-bar figure.

Two short real runs (the Lyapunov and the PD controller, 0.5 orbit) are compared: the printed
table and compare.csv hold the manifests' summaries and their difference, the figures are
written, folders that are not orbatt runs are refused with one line naming the folder, and
nothing is written into a run folder.
"""
import csv
import json

import pytest
from test_cli import ROOT, one_line_error, orbatt

pytestmark = pytest.mark.system

COMPARE_PNGS = {"compare_distance.png", "compare_delta_v.png", "compare_pointing_error.png",
                "compare_wheel_momentum.png", "compare_rbar_vbar.png"}


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    """(Lyapunov run folder, PD run folder), 0.5 orbit each, with figures."""
    base = tmp_path_factory.mktemp("runs")
    out = []
    for scen in ("paper_coupled", "paper_coupled_pd"):
        res = orbatt("run", scen, "--set", "run.orbits=0.5", "--out", base / scen, "--no-progress")
        assert res.returncode == 0, res.stderr
        out.append(base / scen)
    return tuple(out)


def _manifest(d):
    return json.loads((d / "manifest.json").read_text())


def _snapshot(d):
    return {p.relative_to(d): p.stat().st_mtime_ns for p in d.rglob("*")}


def test_compare_table_holds_the_summaries_and_their_difference(two_runs, tmp_path):
    a, b = two_runs
    before = [_snapshot(a), _snapshot(b)]
    out = tmp_path / "cmp"
    res = orbatt("compare", a, b, "--labels", "Lyapunov,PD", "--out", out)
    assert res.returncode == 0, res.stderr
    sa, sb = _manifest(a)["summary"], _manifest(b)["summary"]
    with open(out / "compare.csv", newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["quantity", "Lyapunov", "PD", "PD − Lyapunov"]
    table = {r[0]: r[1:] for r in rows[1:]}
    for key in ("delta_v_m_s", "final_rel_pos_m", "firings", "failed_checks", "burn_time_s",
                "max_pointing_error_at_firing_deg"):
        va, vb, d = (float(x) for x in table[key])
        assert va == sa[key] and vb == sb[key], key
        assert d == pytest.approx(sb[key] - sa[key], rel=1e-12, abs=1e-12), key
    assert sa["delta_v_m_s"] != sb["delta_v_m_s"]        # the two controllers differ: the test can tell
    assert "sim_seconds_per_wall_second" not in table    # the machine's speed, not the mission's
    # what differs between the scenarios: the controller FMU and the rate gain
    assert table["scenario.fmus.controller"][:2] == ["LyapunovMRPController", "MRPFeedbackController"]
    assert [float(x) for x in table["scenario.controller.k2_N_m_s"]] == [2.0, 1.5, -0.5]
    assert "scenario.controller.k1_N_m" not in table     # equal in both: not listed
    # the printed table: the same numbers
    line = next(ln for ln in res.stdout.splitlines() if ln.startswith("delta_v_m_s"))
    assert line.split()[1:] == [f"{sa['delta_v_m_s']:.6g}", f"{sb['delta_v_m_s']:.6g}",
                                f"{sb['delta_v_m_s'] - sa['delta_v_m_s']:.6g}"]
    # the figures, and the comparison's manifest listing every file
    pngs = {p.name for p in out.glob("*.png")}
    assert pngs == COMPARE_PNGS
    for p in out.glob("*.png"):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 10_000
    man = json.loads((out / "compare.json").read_text())
    assert set(man["files"]) == COMPARE_PNGS | {"compare.csv", "compare.json"}
    assert man["labels"] == ["Lyapunov", "PD"] and man["compare"] == [str(a), str(b)]
    assert [_snapshot(a), _snapshot(b)] == before        # nothing written into the run folders


def test_compare_no_plot_and_default_labels_and_out(two_runs, tmp_path):
    a, b = two_runs
    res = orbatt("compare", a, b, "--no-plot", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    out = tmp_path / "out" / "compare" / "paper_coupled_vs_paper_coupled_pd"
    assert sorted(p.name for p in out.iterdir()) == ["compare.csv", "compare.json"]
    assert "paper_coupled_pd − paper_coupled" in res.stdout.splitlines()[0]


def test_compare_refuses_what_is_not_a_run(two_runs, tmp_path):
    a, _ = two_runs
    one_line_error(orbatt("compare", a, tmp_path / "nowhere"), str(tmp_path / "nowhere"), "no such folder")
    (tmp_path / "empty").mkdir()
    one_line_error(orbatt("compare", a, tmp_path / "empty"), str(tmp_path / "empty"), "not an orbatt run")
    other = tmp_path / "someone"
    other.mkdir()
    (other / "manifest.json").write_text('{"name": "not ours"}')
    (other / "results.csv").write_text("time,x\n0,1\n")
    one_line_error(orbatt("compare", a, other), str(other), "not a manifest orbatt wrote")
    one_line_error(orbatt("compare", a), "at least two")
    one_line_error(orbatt("compare", a, a), "given twice")
    one_line_error(orbatt("compare", a, two_runs[1], "--labels", "only-one"), "--labels")
    one_line_error(orbatt("compare", a, two_runs[1], "--labels", "A,"), "--labels", "empty")
    one_line_error(orbatt("compare", a, two_runs[1], "--labels", "A,A"), "--labels", "differ")
    camp = tmp_path / "campaign"
    camp.mkdir()
    (camp / "campaign.json").write_text('{"campaign": {}, "files": ["campaign.json"]}')
    one_line_error(orbatt("compare", a, camp), str(camp), "campaign folder", str(camp / "runs" / "0"))


def test_compare_refuses_an_unfinished_run_and_a_formation(two_runs, tmp_path):
    a, b = two_runs
    part = tmp_path / "partial"
    part.mkdir()
    for n in ("results.csv", "events.csv"):
        (part / n).write_bytes((b / n).read_bytes())
    man = _manifest(b) | {"finished": False}
    (part / "manifest.json").write_text(json.dumps(man))
    one_line_error(orbatt("compare", a, part), str(part), "did not finish")
    form = tmp_path / "formation"
    form.mkdir()
    (form / "manifest.json").write_text(json.dumps({"files": ["manifest.json"], "chasers": ["c1", "c2"],
                                                    "finished": True, "summary": {}}))
    one_line_error(orbatt("compare", a, form), str(form), "formation", str(form / "c1"))


def test_compare_never_writes_into_a_run_folder_or_over_a_users_file(two_runs, tmp_path):
    a, b = two_runs
    before = _snapshot(a)
    one_line_error(orbatt("compare", a, b, "--out", a / "cmp"), "inside the run folder")
    one_line_error(orbatt("compare", a, b, "--out", a), "is the run folder")
    one_line_error(orbatt("compare", a, b, "--out", a.parent), "holds the run folder")
    assert _snapshot(a) == before
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "compare.csv").write_text("my own table\n")
    one_line_error(orbatt("compare", a, b, "--out", mine), "compare.csv", "not written by orbatt")
    assert (mine / "compare.csv").read_text() == "my own table\n"
    # a second comparison into the same folder replaces orbatt's own files
    out = tmp_path / "again"
    assert orbatt("compare", a, b, "--out", out).returncode == 0
    assert orbatt("compare", a, b, "--out", out, "--no-plot").returncode == 0
    assert sorted(p.name for p in out.iterdir()) == ["compare.csv", "compare.json"]


def test_compare_help_explains_the_command():
    res = orbatt("compare", "--help")
    assert res.returncode == 0
    for frag in ("RUN", "--out", "--labels", "--no-plot", "compare.csv", "orbatt compare out/paper_coupled",
                 "chaser"):
        assert frag in res.stdout, frag


def test_rbar_vbar_figure_in_the_run_and_plot_and_manifest(two_runs, tmp_path):
    a, _ = two_runs
    assert (a / "rbar_vbar.png").is_file()
    man = _manifest(a)
    assert str(a / "rbar_vbar.png") in man["figures"] and "rbar_vbar.png" in man["files"]
    res = orbatt("plot", a)
    assert res.returncode == 0, res.stderr
    assert str(a / "rbar_vbar.png") in res.stdout.splitlines()
    assert "`rbar_vbar.png`" in (ROOT / "docs" / "output_folder.md").read_text()   # the figures' table


def test_cumulative_delta_v_ends_at_the_manifests_delta_v(two_runs):
    from master.output.compare import cumulative_delta_v
    from master.output.plots import RunData
    for d in two_runs:
        _, dv = cumulative_delta_v(RunData.read(d))
        assert dv[-1] == pytest.approx(_manifest(d)["summary"]["delta_v_m_s"], rel=1e-5)
        assert dv[-1] > 0 and (dv[1:] >= dv[:-1]).all()
