"""Sweep tier: Monte Carlo campaigns (``orbatt sweep``) on a dask.distributed LocalCluster.

One small campaign of the guidance-only scenario shortened to 2 orbits: 8
samples dispersing the along-track lead and K_n, with one sample made
non-physical on purpose (a chaser semi-major axis 10 000 km too small, which
``check_physics`` refuses). It runs once on 2 worker processes; the tests then
check its rows, metrics and figures against single ``run_scenario`` calls,
resuming (nothing repeated), recovering rows lost to an interruption on a
cluster reached through its scheduler address (nothing lost, same values with
another number of workers), Ctrl-C, and the refusal of bad campaign files
before anything runs.
"""
import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from master.config.campaign import METRICS, load_campaign
from master.errors import CampaignError
from master.engine.run import run_scenario
from master.campaign.sweep import run_sweep

# one xdist worker runs the module (--dist loadgroup): its module-scoped fixture is made once
pytestmark = [pytest.mark.sweep, pytest.mark.xdist_group("sweep_campaign")]

ROOT = Path(__file__).resolve().parents[2]
BAD_INDEX = 3
N = 8

CAMPAIGN = f"""
scenario = "paper_guidance_only"
samples = {N}
seed = 7
set = ["run.orbits=2"]

[dispersions]
"chaser.along_track_lead_km" = {{ normal = [2.0, 0.2] }}
"guidance.k_n" = {{ uniform = [0.03, 0.07] }}
"chaser.da_m" = {{ cycle = [{", ".join("-1e7" if i == BAD_INDEX else "0.0" for i in range(N))}] }}
"""
PARAMS = ("chaser.along_track_lead_km", "guidance.k_n", "chaser.da_m")


def _rows(out):
    with open(Path(out) / "runs.csv", newline="") as f:
        return list(csv.DictReader(f))


def _by_index(rows):
    return {int(r["index"]): r for r in rows}


def _value(cell):
    return None if cell == "" else float(cell)


@pytest.fixture(scope="module")
def campaign_file(tmp_path_factory):
    d = tmp_path_factory.mktemp("campaign")
    p = d / "mc.toml"
    p.write_text(CAMPAIGN)
    return p


@pytest.fixture(scope="module")
def sweep(campaign_file, tmp_path_factory):
    """The campaign run once on a LocalCluster of 2 worker processes."""
    out = tmp_path_factory.mktemp("sweep") / "out"
    t0 = time.perf_counter()
    res = run_sweep(campaign_file, out, workers=2, progress=False, plot=True)
    res["test_wall_s"] = time.perf_counter() - t0
    return out, res


def test_rows_metrics_and_plots(sweep):
    out, res = sweep
    assert res["total"] == N and res["ran"] == N and res["skipped"] == 0
    assert not res["interrupted"]
    rows = _rows(out)
    assert sorted(int(r["index"]) for r in rows) == list(range(N))
    assert list(rows[0]) == ["index", "status", "scenario_hash", *PARAMS, *METRICS]
    by = _by_index(rows)
    assert len({r["scenario_hash"] for r in rows}) == N
    for i, r in by.items():
        if i == BAD_INDEX:
            continue
        assert r["status"] == "ok", r
        assert float(r["delta_v_m_s"]) > 0.0
        assert int(r["firings"]) > 0
        assert float(r["final_rel_pos_m"]) > 0.0
        assert float(r["wall_time_s"]) > 0.0
        assert (out / "runs" / str(i) / "results.csv").is_file()
        assert (out / "runs" / str(i) / "manifest.json").is_file()
        assert not list((out / "runs" / str(i)).glob("*.png")), "sample runs are written with plot=False"
    # summary: one row per metric with the statistics over the 7 ok runs
    with open(out / "summary.csv", newline="") as f:
        summ = {r["metric"]: r for r in csv.DictReader(f)}
    assert set(summ) == set(METRICS)
    assert list(next(iter(summ.values()))) == ["metric", "n", "missing", "mean", "sd", "min", "p5", "p50",
                                               "p95", "max"]
    dv = [float(by[i]["delta_v_m_s"]) for i in by if i != BAD_INDEX]
    assert int(summ["delta_v_m_s"]["n"]) == N - 1
    assert float(summ["delta_v_m_s"]["mean"]) == pytest.approx(sum(dv) / len(dv), rel=1e-12)
    assert float(summ["delta_v_m_s"]["min"]) == min(dv) and float(summ["delta_v_m_s"]["max"]) == max(dv)
    # figures: a histogram and a scatter (one panel per dispersed parameter) per metric of the
    # mission; the machine's (wall and CPU time) are in runs.csv but get none
    for m in METRICS:
        for name in (f"hist_{m}.png", f"scatter_{m}.png"):
            p = out / "plots" / name
            if m in ("wall_time_s", "cpu_time_s"):
                assert not p.exists(), name
            else:
                assert p.is_file() and p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name


def test_failing_sample_recorded_and_rest_goes_on(sweep):
    out, res = sweep
    by = _by_index(_rows(out))
    bad = by[BAD_INDEX]
    assert bad["status"] != "ok"
    assert "chaser.da_m" in bad["status"] and "inside the Earth" in bad["status"]
    assert all(bad[m] == "" for m in METRICS if m not in ("wall_time_s", "cpu_time_s"))
    assert res["failed"] == 1
    assert sum(r["status"] == "ok" for r in by.values()) == N - 1


def test_metrics_equal_a_single_run(sweep, campaign_file, tmp_path):
    """A sample's row holds exactly what run_scenario gives for the same overrides."""
    out, _ = sweep
    camp = load_campaign(campaign_file)
    samples = camp.generate()
    by = _by_index(_rows(out))
    for i in (0, 5):
        m = run_scenario(camp.scenario_path, tmp_path / str(i), overrides=samples[i].overrides,
                         progress=False, plot=False)
        s = m["summary"]
        row = by[i]
        for k in METRICS:
            if k in ("wall_time_s", "cpu_time_s"):
                continue
            assert _value(row[k]) == s[k], (i, k, row[k], s[k])
        # and the sampled values in the row are the ones the overrides set
        for k in PARAMS:
            assert float(row[k]) == samples[i].values[k]


def test_resume_runs_nothing_again(sweep, campaign_file):
    out, _ = sweep
    before = (out / "runs.csv").read_bytes()
    mtimes = {i: (out / "runs" / str(i) / "manifest.json").stat().st_mtime_ns for i in range(N) if i != BAD_INDEX}
    res = run_sweep(campaign_file, out, workers=2, progress=False, plot=False)
    assert res["ran"] == 0 and res["skipped"] == N and res["failed"] == 1
    assert (out / "runs.csv").read_bytes() == before
    assert mtimes == {i: (out / "runs" / str(i) / "manifest.json").stat().st_mtime_ns for i in mtimes}


def test_cli_reports_a_finished_campaign(sweep, campaign_file, capsys):
    from master.cli import main
    out, _ = sweep
    assert main(["sweep", str(campaign_file), "--out", str(out), "--no-progress", "--no-plot"]) == 0
    text = capsys.readouterr().out
    assert f"{N} of {N} samples finished (0 run now, {N} skipped" in text and "1 failed" in text
    lines = {ln.split()[0]: ln for ln in text.splitlines() if ln.startswith("  ")}
    for m, st in load_campaign_summary(out).items():       # every metric, n = 0 ones included
        if m.startswith("convergence_"):                   # the share first: "converged in n of N runs"
            assert f"converged in {st} of {N - 1} runs" in lines[m], lines.get(m)
        else:
            assert f"n={st}" in lines[m], lines.get(m)


def load_campaign_summary(out):
    """metric → n, from summary.csv."""
    with open(Path(out) / "summary.csv", newline="") as f:
        return {r["metric"]: r["n"] for r in csv.DictReader(f)}


def test_samples_and_set_from_the_command_line(campaign_file):
    """--samples N replaces the file's samples;
    --set is applied to every sample after the file's set; both are checked up front."""
    from master.config.campaign import with_cli_options
    camp = load_campaign(campaign_file)
    small = with_cli_options(camp, samples=3, overrides=["run.orbits=1", "guidance.t_thrust_s=80.0"])
    samples = small.generate()
    assert len(samples) == 3
    for s in samples:
        assert s.overrides[:3] == ("run.orbits=2", "run.orbits=1", "guidance.t_thrust_s=80.0")
        mission, _, err = small.resolve(s)
        if err is None:
            sc = mission.base
            assert sc.run.orbits == 1.0 and sc.guidance.t_thrust_s == 80.0
    for bad, where in ((dict(samples=0), "--samples"), (dict(overrides=["guidance.k_n=0.1"]), "guidance.k_n"),
                       (dict(overrides=["guidance.k_x=1"]), "k_x")):
        with pytest.raises(CampaignError, match=where) as exc:
            with_cli_options(camp, **bad)
        assert "\n" not in str(exc.value)


def test_local_cluster_does_not_warn_when_8787_is_taken():
    """dask's default dashboard port held by someone else: the local cluster starts without
    the "Port 8787 is already in use" UserWarning."""
    import socket
    import warnings
    from master.campaign.sweep import _open_cluster
    holder = socket.socket()
    try:
        holder.bind(("0.0.0.0", 8787))
        holder.listen()
    except OSError:
        pass                              # already taken by another process: the same situation
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            client, cluster = _open_cluster(1, None)
            client.close()
            cluster.close()
    finally:
        holder.close()
    assert not [w for w in caught if "already in use" in str(w.message)]


def test_campaign_plot_labels_carry_units():
    from master.output.campaign_plots import metric_label, parameter_label
    for m in METRICS:
        assert "[" in metric_label(m) and m not in ("",)
    assert parameter_label("chaser.along_track_lead_km").endswith("[km]")
    assert parameter_label("guidance.t_thrust_s").endswith("[s]")
    assert parameter_label("spacecraft.pointing_limit_deg").endswith("[deg]")
    assert parameter_label("guidance.k_n").endswith("[–]")


def test_lost_rows_rerun_on_a_scheduler_with_another_worker_count(sweep, campaign_file, tmp_path):
    """Rows lost (two samples missing, a half-written last line) are run again, through
    --scheduler on a 1-worker cluster, giving the same samples and the same metrics."""
    from dask.distributed import LocalCluster
    out, _ = sweep
    work = tmp_path / "out"
    import shutil
    shutil.copytree(out, work)
    lines = (work / "runs.csv").read_text().splitlines(keepends=True)
    header, body = lines[0], lines[1:]
    ref = _by_index(_rows(out))
    drop = {1, 6}
    kept = [ln for ln in body if int(ln.split(",", 1)[0]) not in drop]
    (work / "runs.csv").write_text(header + "".join(kept) + "2,ok,ab")   # torn write of a row
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None,
                      scheduler_kwargs={"dashboard": False, "dashboard_address": ":0"}) as cluster:
        res = run_sweep(campaign_file, work, scheduler=cluster.scheduler_address, progress=False, plot=False)
    assert res["ran"] == len(drop) and res["skipped"] == N - len(drop)
    rows = _rows(work)
    assert len(rows) == N and sorted(int(r["index"]) for r in rows) == list(range(N))
    new = _by_index(rows)
    for i in range(N):
        for k in ("status", "scenario_hash", *PARAMS, *(m for m in METRICS if m not in ("wall_time_s", "cpu_time_s"))):
            assert new[i][k] == ref[i][k], (i, k)


def test_same_seed_same_samples(campaign_file, tmp_path):
    a, b = load_campaign(campaign_file).generate(), load_campaign(campaign_file).generate()
    assert a == b
    assert [s.index for s in a] == list(range(N))
    assert [s.values["chaser.da_m"] for s in a].count(-1e7) == 1
    other = tmp_path / "other_seed.toml"
    other.write_text(CAMPAIGN.replace("seed = 7", "seed = 8"))
    c = load_campaign(other).generate()
    assert [s.values["guidance.k_n"] for s in c] != [s.values["guidance.k_n"] for s in a]
    # normal / uniform draws are what numpy's default_rng(seed) gives, in file order
    import numpy as np
    rng = np.random.default_rng(7)
    lead = rng.normal(2.0, 0.2, size=N)
    kn = rng.uniform(0.03, 0.07, size=N)
    assert [s.values["chaser.along_track_lead_km"] for s in a] == list(lead)
    assert [s.values["guidance.k_n"] for s in a] == list(kn)
    for s in a:
        assert all(0.03 <= s.values["guidance.k_n"] <= 0.07 for s in a)
        assert s.overrides[0] == "run.orbits=2"


def test_same_samples_recorded_whatever_the_workers(sweep, campaign_file):
    out, _ = sweep
    samples = load_campaign(campaign_file).generate()
    by = _by_index(_rows(out))
    for s in samples:
        for k in PARAMS:
            assert float(by[s.index][k]) == s.values[k]


def test_grid_campaign_samples(tmp_path):
    p = tmp_path / "grid.toml"
    p.write_text('scenario = "paper_guidance_only"\n'
                 '[grid]\n"guidance.k_n" = [0.03, 0.05]\n"spacecraft.mass_kg" = [50.0, 100.0, 150.0]\n')
    s = load_campaign(p).generate()
    assert len(s) == 6
    assert [x.values for x in s][:3] == [{"guidance.k_n": 0.03, "spacecraft.mass_kg": m} for m in (50.0, 100.0, 150.0)]
    p.write_text('samples = 2\n' + p.read_text() + '[dispersions]\n"chaser.along_track_lead_km" = { uniform = [1.0, 3.0] }\n')
    s = load_campaign(p).generate()
    assert len(s) == 12 and s[0].values["guidance.k_n"] == s[1].values["guidance.k_n"] == 0.03


BAD = {
    "unknown top-level key": ('samples = 2\nseeds = 1\n[dispersions]\n"guidance.k_n" = { normal = [0.05, 0.01] }\n',
                              "seeds"),
    "unknown scenario key": ('samples = 2\n[dispersions]\n"guidance.k_x" = { normal = [0.05, 0.01] }\n',
                             "guidance.k_x"),
    "unknown section": ('samples = 2\n[dispersions]\n"thruster.k_n" = { normal = [0.05, 0.01] }\n', "thruster.k_n"),
    "not a dotted key": ('samples = 2\n[dispersions]\n"k_n" = { normal = [0.05, 0.01] }\n', "k_n"),
    "unknown distribution": ('samples = 2\n[dispersions]\n"guidance.k_n" = { gauss = [0.05, 0.01] }\n',
                             "guidance.k_n"),
    "normal with one number": ('samples = 2\n[dispersions]\n"guidance.k_n" = { normal = [0.05] }\n',
                               "guidance.k_n"),
    "negative sd": ('samples = 2\n[dispersions]\n"guidance.k_n" = { normal = [0.05, -0.01] }\n', "guidance.k_n"),
    "uniform lo > hi": ('samples = 2\n[dispersions]\n"guidance.k_n" = { uniform = [0.07, 0.03] }\n',
                        "guidance.k_n"),
    "normal on a string key": ('samples = 2\n[dispersions]\n"run.mode" = { normal = [1.0, 2.0] }\n', "run.mode"),
    "values of the wrong type": ('samples = 2\n[dispersions]\n"guidance.auto_gains" = { values = [1.0, 2.0] }\n',
                                 "guidance.auto_gains"),
    "grid on an unknown key": ('[grid]\n"chaser.lead_km" = [1.0, 2.0]\n', "chaser.lead_km"),
    "unknown fixed override": ('samples = 2\nset = ["run.orbit=3"]\n[dispersions]\n'
                               '"guidance.k_n" = { normal = [0.05, 0.01] }\n', "orbit"),
    "unknown metric": ('samples = 2\nmetrics = ["delta_v"]\n[dispersions]\n'
                       '"guidance.k_n" = { normal = [0.05, 0.01] }\n', "delta_v"),
    "samples missing": ('[dispersions]\n"guidance.k_n" = { normal = [0.05, 0.01] }\n', "samples"),
    "nothing varies": ('samples = 2\n', "nothing varies"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_campaign_refused_before_anything_runs(case, tmp_path):
    text, key = BAD[case]
    p = tmp_path / "bad.toml"
    p.write_text('scenario = "paper_guidance_only"\n' + text)
    out = tmp_path / "out"
    with pytest.raises(CampaignError) as exc:
        run_sweep(p, out, workers=1, progress=False, plot=False)
    msg = str(exc.value)
    assert str(p) in msg and key in msg, msg
    assert "\n" not in msg
    assert not out.exists(), "nothing may be written before the campaign is accepted"


def test_unknown_scenario_refused(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text('scenario = "no_such_scenario"\nsamples = 1\n[dispersions]\n"guidance.k_n" = { values = [0.05] }\n')
    with pytest.raises(CampaignError, match="no_such_scenario"):
        load_campaign(p)


@pytest.mark.parametrize("how", ["SIGINT to the group", "SIGTERM to the process"])
def test_ctrl_c_keeps_finished_runs_and_resume_completes(tmp_path, how):
    """SIGINT to `orbatt sweep` (as a terminal's Ctrl-C: the whole process group) stops it
    with exit status 130, SIGTERM to the sweep process alone (as a service manager or a batch
    system's kill) with 143; the finished rows are kept, no worker process is left behind,
    and the rerun runs exactly the rest."""
    p = tmp_path / "long.toml"
    n = 6
    p.write_text('scenario = "paper_guidance_only"\nsamples = 6\nseed = 2\n'
                 '[dispersions]\n"guidance.k_n" = { uniform = [0.04, 0.06] }\n')
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    # SIGINT back to its default in the child: a test run started in the background of a
    # non-interactive shell (`(cmd &)`) has SIGINT ignored, the sweep inherits that, and Python then
    # never raises KeyboardInterrupt (seen: exit 0 instead of 130 in such a run of .ci/run)
    proc = subprocess.Popen([sys.executable, "-m", "master.cli", "sweep", str(p), "--out", str(out),
                             "--workers", "1", "--no-plot", "--no-progress"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, env=env, cwd=tmp_path,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            runs = out / "runs.csv"
            if runs.is_file() and len(runs.read_text().splitlines()) >= 2:
                break
            if proc.poll() is not None:
                break
            time.sleep(0.1)
        if how.startswith("SIGINT"):
            os.killpg(proc.pid, signal.SIGINT)
        else:
            os.kill(proc.pid, signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
        left = ""
        for _ in range(50):                          # no worker or nanny left in the process group
            left = subprocess.run(["ps", "-o", "pid=,stat=,args=", "-g", str(proc.pid)], capture_output=True,
                                  text=True).stdout.strip()
            if not left:
                break
            time.sleep(0.1)
        assert not left, left
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    kept = _rows(out)
    if how.startswith("SIGINT"):
        assert proc.returncode == 130, err
        assert "interrupted" in err and "Traceback" not in err, err
    else:
        assert proc.returncode == 143, err
        assert "terminated (SIGTERM)" in err and "Traceback" not in err, err
    assert 1 <= len(kept) < n
    assert all(r["status"] == "ok" for r in kept)
    res = run_sweep(p, out, workers=1, progress=False, plot=False)
    assert res["ran"] == n - len(kept) and res["skipped"] == len(kept)
    assert sorted(int(r["index"]) for r in _rows(out)) == list(range(n))


def test_one_sweep_per_output_folder(sweep, campaign_file):
    """A second sweep into an OUT that another one is writing is refused (lock on runs.csv)."""
    from master.campaign.sweep import RunsFile
    out, _ = sweep
    header = (out / "runs.csv").read_text().splitlines()[0].split(",")
    holder = RunsFile(out / "runs.csv", header).open()
    try:
        with pytest.raises(CampaignError, match="another orbatt sweep"):
            run_sweep(campaign_file, out, workers=1, progress=False, plot=False)
    finally:
        holder.close()
    assert run_sweep(campaign_file, out, workers=1, progress=False, plot=False)["ran"] == 0


def test_other_columns_refused(sweep, tmp_path):
    """A campaign with other dispersed keys cannot be appended to an OUT of another campaign."""
    out, _ = sweep
    p = tmp_path / "other.toml"
    p.write_text('scenario = "paper_guidance_only"\nsamples = 2\n[dispersions]\n'
                 '"guidance.t_thrust_s" = { values = [90.0, 110.0] }\n')
    with pytest.raises(CampaignError, match="different campaign"):
        run_sweep(p, out, workers=1, progress=False, plot=False)


def _unit_text(u):
    return u.replace("·", ".").replace(" ", ".").replace("²", "2").replace("³", "3").replace("–", "")


def test_every_scenario_key_is_labelled_with_its_schema_unit():
    """The scatter axes of every numeric scenario key carry the unit the schema gives that key
    (a label guessed from a key ending such as ..._N_s or ..._kg_m3 said [s] or [–] before)."""
    import dataclasses
    from master.config.sections import SECTIONS
    from master.output.campaign_plots import parameter_label
    seen = 0
    for section, cls in SECTIONS.items():
        for f in dataclasses.fields(cls):
            rng = f.metadata.get("range")
            if rng is None or isinstance(f.default, (bool, str)):
                continue
            label = parameter_label(f"{section}.{f.name}")
            unit = label[label.rindex("[") + 1:-1]
            assert _unit_text(unit) == _unit_text(rng.unit), (section, f.name, label, rng.unit)
            seen += 1
    assert seen > 60
