"""Campaigns on a formation: a value of one chaser or of all dispersed, metrics
per chaser and the worst over chasers, each equal to a run of the sample's formation."""
import csv
from pathlib import Path

import pytest

from master.campaign.sweep import run_sweep, worst_over_chasers
from master.config.campaign import load_campaign
from master.config.mission import load_mission
from master.engine.run import run_scenario
from master.errors import CampaignError

pytestmark = pytest.mark.sweep

ROOT = Path(__file__).resolve().parents[2]
PAIR = """
[[chasers]]
name = "a"
chaser = { along_track_lead_km = 1.0 }
[[chasers]]
name = "b"
slot = { along_m = 200.0 }
guidance = { t_thrust_s = 80.0 }
"""
CAMPAIGN = """
scenario = "pair.toml"
samples = 3
seed = 3
set = ["run.orbits=1"]
per_chaser = true
metrics = ["convergence_orbit", "final_slot_error_m", "delta_v_m_s", "firings", "wall_time_s"]

[dispersions]
"chasers.b.chaser.along_track_lead_km" = { normal = [-1.0, 0.2] }
"guidance.k_n" = { uniform = [0.03, 0.07] }
"""
CHASER_METRICS = ("convergence_orbit", "final_slot_error_m", "delta_v_m_s", "firings")


def _write(d, campaign=CAMPAIGN, pair=PAIR):
    (d / "pair.toml").write_text((ROOT / "scenarios" / "paper_guidance_only.toml").read_text() + pair)
    (d / "mc.toml").write_text(campaign)
    return d / "mc.toml"


def _cell(x):
    return None if x == "" else float(x)


def test_formation_campaign_rows_equal_runs_of_each_sample(tmp_path):
    camp_file = _write(tmp_path)
    res = run_sweep(camp_file, tmp_path / "out", workers=1, progress=False, plot=False)
    assert res["finished"] == 3 and res["failed"] == 0
    with open(tmp_path / "out" / "runs.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0])[3:] == ["chasers.b.chaser.along_track_lead_km", "guidance.k_n",
                                 *CHASER_METRICS, "wall_time_s",
                                 *(f"{n}.{m}" for n in "ab" for m in CHASER_METRICS)]
    camp = load_campaign(camp_file)
    leads = set()
    for s in camp.generate():
        row = next(r for r in rows if int(r["index"]) == s.index)
        f = load_mission(tmp_path / "pair.toml", s.overrides)
        (_, a), (_, b) = f.chasers
        assert b.chaser.along_track_lead_km == float(row["chasers.b.chaser.along_track_lead_km"])
        assert a.chaser.along_track_lead_km == 1.0 and a.guidance.k_n == b.guidance.k_n == float(row["guidance.k_n"])
        leads.add(b.chaser.along_track_lead_km)
        m = run_scenario(f, tmp_path / f"alone{s.index}", progress=False, plot=False)
        for n in "ab":
            for k in CHASER_METRICS:
                assert _cell(row[f"{n}.{k}"]) == m["summary"]["chasers"][n][k], (s.index, n, k)
        for k in CHASER_METRICS:
            vals = [_cell(row[f"{n}.{k}"]) for n in "ab"]
            want = None if None in vals else max(vals)
            assert _cell(row[k]) == want, (s.index, k)
    assert len(leads) == 3


def test_worst_over_chasers():
    per = {"a": {"convergence_orbit": 3.0, "delta_v_m_s": 0.2, "simulated_time_s": 100.0, "firings": 7},
           "b": {"convergence_orbit": 5.0, "delta_v_m_s": 0.1, "simulated_time_s": 90.0, "firings": 9}}
    assert worst_over_chasers(per) == {"convergence_orbit": 5.0, "delta_v_m_s": 0.2,
                                       "simulated_time_s": 90.0, "firings": 9}
    per["a"]["convergence_orbit"] = None                  # one chaser never converged: the formation never
    assert worst_over_chasers(per)["convergence_orbit"] is None


@pytest.mark.parametrize("dispersion, fragment", [
    ('"guidance.t_thrust_s" = { values = [50.0] }', "chaser(s) b give guidance.t_thrust_s in their"),
    ('"guidance.offset_theta_deg" = { values = [0.001] }', "chaser(s) b give guidance.offset_theta_deg"),
    ('"chasers.c.guidance.k_n" = { values = [0.1] }', "with <name> one of a, b"),
    ('"chasers.a.run.orbits" = { values = [2.0] }', "[run] cannot differ between chasers"),
    ('"chasers.a.guidance.k_x" = { values = [2.0] }', "[guidance] has no key 'k_x'"),
    ('"chasers.a.slot.along" = { values = [2.0] }', "a slot has the keys radial_m"),
    ('"slot.along_m" = { values = [2.0] }', "a slot belongs to one chaser"),
    ('"chasers.a.slot.along_m" = { values = ["x"] }', "expected a finite number"),
])
def test_bad_formation_keys_are_refused_up_front(tmp_path, dispersion, fragment):
    camp = CAMPAIGN.split("[dispersions]")[0] + "[dispersions]\n" + dispersion + "\n"
    with pytest.raises(CampaignError, match="mc.toml") as exc:
        load_campaign(_write(tmp_path, camp))
    assert fragment in str(exc.value) and "\n" not in str(exc.value)


def test_per_chaser_needs_a_formation(tmp_path):
    (tmp_path / "mc.toml").write_text('scenario = "paper_guidance_only"\nper_chaser = true\n'
                                      '[grid]\n"guidance.k_n" = [0.05]\n')
    with pytest.raises(CampaignError, match="per_chaser: the scenario paper_guidance_only.toml has no"):
        load_campaign(tmp_path / "mc.toml")


HOLD = """
scenario = "pair.toml"
samples = 2
seed = 5
set = ["run.orbits=2"]
per_chaser = true
metrics = ["max_slot_error_last_orbit_m", "total_delta_v_m_s", "delta_v_m_s"]

[dispersions]
"chasers.b.chaser.along_track_lead_km" = { normal = [-1.0, 0.2] }
"""


def _last_orbit_max(results_csv, period_s):
    with open(results_csv, newline="") as f:
        rows = [(float(r["time"]), float(r["slot_error_m"])) for r in csv.DictReader(f) if r["slot_error_m"]]
    return max(e for t, e in rows if t > rows[-1][0] - period_s)


def test_formation_metrics_hold_and_total_dv(tmp_path):
    """max_slot_error_last_orbit_m is the largest distance to the slot over the
    last target orbit of results.csv (worst over chasers: the largest), total_delta_v_m_s the sum
    of the chasers' ΔV; neither gets a per-chaser column for the sum."""
    camp_file = _write(tmp_path, HOLD)
    res = run_sweep(camp_file, tmp_path / "out", workers=1, progress=False, plot=False)
    assert res["finished"] == 2 and res["failed"] == 0
    with open(tmp_path / "out" / "runs.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0])[3:] == ["chasers.b.chaser.along_track_lead_km", *json_metrics(HOLD),
                                 *(f"{n}.{m}" for n in "ab" for m in ("max_slot_error_last_orbit_m", "delta_v_m_s"))]
    sc = load_mission(tmp_path / "pair.toml").base
    from master.config.sections import target_period
    period = target_period(sc)
    for row in rows:
        run = tmp_path / "out" / "runs" / row["index"]
        held = {n: _last_orbit_max(run / n / "results.csv", period) for n in "ab"}
        for n in "ab":
            assert float(row[f"{n}.max_slot_error_last_orbit_m"]) == held[n]
        assert float(row["max_slot_error_last_orbit_m"]) == max(held.values())
        assert float(row["total_delta_v_m_s"]) == float(row["a.delta_v_m_s"]) + float(row["b.delta_v_m_s"])
        assert float(row["total_delta_v_m_s"]) > float(row["delta_v_m_s"]) > 0.0


def json_metrics(campaign_text):
    import tomllib
    return tomllib.loads(campaign_text)["metrics"]


@pytest.mark.parametrize("path", sorted((ROOT / "campaigns").glob("*.toml")), ids=lambda p: p.stem)
def test_every_shipped_campaign_resolves(path):
    """A shipped campaign that no longer matches its scenario (a renamed key, a chaser gone, a value
    out of range) fails here, not in a user's hands: every sample resolves to a mission, as
    `orbatt sweep` resolves them before running any."""
    camp = load_campaign(path)
    samples = camp.generate()
    assert len(samples) == camp.n_samples >= 2
    for s in samples:
        mission, _, error = camp.resolve(s)
        assert error is None and mission is not None, (s.index, error)
