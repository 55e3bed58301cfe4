"""Formations of N chasers: scenario format, the N-chaser paper master, results per chaser.

Truths: today's single-chaser run (a formation of one must reproduce its
files byte for byte; each chaser of a formation must reproduce its own
single-chaser run, since chasers do not interact), and the stated criterion
of the shipped 4-chaser scenario.
"""
import csv
import dataclasses
import json
import math
from pathlib import Path

import pytest

from master.config.mission import load_mission
from master.config.scenario import load_scenario
from master.engine.timeline import MissionSystem
from master.engine.run import run_scenario
from master.errors import FMUError, ScenarioError
from orbatt_core.elements import Elements
from orbatt_core.formation import RSWSlot, roe_offsets, rsw_slot_roe
from formation_cases import TWO_CHASERS

pytestmark = pytest.mark.system

ROOT = Path(__file__).resolve().parents[2]
SCEN = ROOT / "scenarios"
PAPER = (SCEN / "paper_coupled.toml").read_text()


def formation_file(tmp_path, chasers, base=PAPER, name="f.toml"):
    p = tmp_path / name
    p.write_text(base + "\n" + chasers)
    return p


def same_files(a, b):
    return all((a / f).read_bytes() == (b / f).read_bytes() for f in ("results.csv", "events.csv"))


# ---------------------------------------------------------------- scenario format
def test_chaser_tables_override_shared_defaults(tmp_path):
    f = load_mission(formation_file(tmp_path, """
[[chasers]]
[[chasers]]
name = "b"
chaser = { along_track_lead_km = 1.0 }
spacecraft = { mass_kg = 120.0 }
slot = { along_m = 200.0, cross_m = 100.0 }
parameters = { attitude = { max_substep = 0.25 } }
"""), ["run.orbits=2", "controller.k1_N_m=1.5"])
    (na, a), (nb, b) = f.chasers
    base = load_scenario(SCEN / "paper_coupled.toml", ["run.orbits=2", "controller.k1_N_m=1.5"])
    assert na == "chaser1" and nb == "b"
    assert dataclasses.asdict(a)["chaser"] == dataclasses.asdict(base)["chaser"]
    assert a.guidance == base.guidance and a.spacecraft == base.spacecraft
    assert b.chaser.along_track_lead_km == 1.0 and b.spacecraft.mass_kg == 120.0
    assert b.run.orbits == 2.0 and b.controller.k1_N_m == 1.5        # --set reaches every chaser
    assert b.parameters == {"attitude": {"max_substep": 0.25}}
    el_t = Elements(6823e3, 0.01, math.radians(28.0), math.radians(135.0), math.radians(90.0), 0.0)
    want = roe_offsets(rsw_slot_roe(RSWSlot(0.0, 200.0, 100.0), el_t), el_t)
    assert b.guidance.offset_mean_phase and not a.guidance.offset_mean_phase
    got = (b.guidance.offset_a_m, b.guidance.offset_e, math.radians(b.guidance.offset_i_deg),
           math.radians(b.guidance.offset_raan_deg), math.radians(b.guidance.offset_argp_deg),
           math.radians(b.guidance.offset_theta_deg))
    assert got == pytest.approx(want, rel=1e-12, abs=1e-18)


@pytest.mark.parametrize("entry, fragment", [
    ('[[chasers]]\ncolour = "red"\n', "unknown key(s): colour"),
    ('[[chasers]]\nrun = { orbits = 3 }\n', "[run] is shared by every chaser"),
    ('[[chasers]]\nslot = { along = 3 }\n', "slot: unknown key(s) along"),
    ('[[chasers]]\nslot = { along_m = 3 }\nguidance = { offset_theta_deg = 0.1 }\n', "not both"),
    ('[[chasers]]\nslot = { along_m = 3, a_dex_m = 1 }\n', "RSW offsets or relative orbital elements, not both"),
    ('[[chasers]]\nslot = { along_m = 3 }\nguidance = { offset_mean_phase = true }\n', "not both"),
    ('[[chasers]]\nname = "x"\n[[chasers]]\nname = "x"\n', "used by another chaser"),
    ('[[chasers]]\nname = "a b"\n', "name: expected"),
    ('[[chasers]]\nchaser = { de = -0.5 }\n', "[[chasers]] chaser1: chaser.de"),
    ('[[chasers]]\nspacecraft = { mass = 1 }\n', "unknown key(s) in [spacecraft]: mass"),
])
def test_bad_chaser_tables_are_one_line_errors(tmp_path, entry, fragment):
    with pytest.raises(ScenarioError, match="f.toml") as exc:
        load_mission(formation_file(tmp_path, entry))
    assert fragment in str(exc.value) and "\n" not in str(exc.value)


def test_single_scenario_loader_refuses_a_formation(tmp_path):
    with pytest.raises(ScenarioError, match=r"\[\[chasers\]\] makes a formation"):
        load_scenario(formation_file(tmp_path, "[[chasers]]\n"))


def test_fixed_step_two_chasers_each_equal_their_own_single_run(tmp_path):
    """Fixed-step, N = 2: each chaser gated by its own ThrustGate instance equals its own run."""
    path = formation_file(tmp_path, TWO_CHASERS)
    sets = ["run.orbits=0.4"]
    m = run_scenario(path, tmp_path / "f2", algorithm="fixed-step", overrides=sets, progress=False, plot=False)
    assert m["finished"] and m["algorithm"] == "fixed-step"
    assert {"near.gate", "far.gate"} <= set(m["fmus"]) and m["fmus"]["near.gate"]["model"] == "ThrustGate"
    f = load_mission(path, sets)
    for name, sc in f.chasers:
        m1 = run_scenario(sc, tmp_path / f"alone_{name}", algorithm="fixed-step", progress=False, plot=False)
        assert same_files(tmp_path / f"alone_{name}", tmp_path / "f2" / name), name
        assert m["summary"]["chasers"][name]["delta_v_m_s"] == m1["summary"]["delta_v_m_s"]
    a, b = (m["summary"]["chasers"][n] for n in ("near", "far"))
    assert a["firings"] > 0 and b["firings"] > 0 and a["delta_v_m_s"] != b["delta_v_m_s"]


def test_fmu_swap_for_one_chaser_and_contracts_per_instance(tmp_path):
    f = load_mission(formation_file(tmp_path, '[[chasers]]\nname = "a"\n[[chasers]]\nname = "b"\n'))
    system = MissionSystem(f, {"b.controller": "MRPFeedbackController"})
    try:
        assert system.fmu_info["a.controller"]["model"] == "LyapunovMRPController"
        assert system.fmu_info["b.controller"]["model"] == "MRPFeedbackController"
        assert sorted(system.fmu_info) == sorted(f"{n}.{i}" for n in "ab" for i in
                                                 ("target", "chaser", "guidance", "attitude", "controller"))
    finally:
        system.close()
    with pytest.raises(FMUError, match="no chaser 'c'"):
        MissionSystem(f, {"c.attitude": "WheelRigidBody"})
    with pytest.raises(FMUError, match=r"chaser 'b': FMU 'controller' .* does not fill role 'controller'"):
        MissionSystem(f, {"b.controller": "KeplerOrbit"})


# ---------------------------------------------------------------- the N-chaser master
def test_formation_of_one_is_bit_identical_to_the_single_chaser_run(tmp_path):
    sets = ["run.orbits=2"]
    single = tmp_path / "single"
    m1 = run_scenario(SCEN / "paper_coupled.toml", single, overrides=sets, progress=False, plot=False)
    m = run_scenario(formation_file(tmp_path, "[[chasers]]\n"), tmp_path / "f1", overrides=sets,
                     progress=False, plot=False)
    assert m["chasers"] == ["chaser1"] and m["finished"]
    assert same_files(single, tmp_path / "f1" / "chaser1")
    s = m["summary"]["chasers"]["chaser1"]
    for key in ("delta_v_m_s", "firings", "failed_checks", "max_pointing_error_at_firing_deg",
                "final_slot_error_m", "convergence_time_s"):
        assert s[key] == m1["summary"][key], key
    per = json.loads((tmp_path / "f1" / "chaser1" / "manifest.json").read_text())
    assert per["finished"] and per["summary"] == s


def test_two_chasers_each_equal_their_own_single_run(tmp_path):
    """Different initial differences, slots and attitude values: no chaser influences the other."""
    path = formation_file(tmp_path, TWO_CHASERS)
    sets = ["run.orbits=1.5"]
    m = run_scenario(path, tmp_path / "f2", overrides=sets, progress=False, plot=False)
    assert m["finished"] and m["chasers"] == ["near", "far"]
    f = load_mission(path, sets)
    for name, sc in f.chasers:
        run_scenario(sc, tmp_path / f"alone_{name}", progress=False, plot=False)
        assert same_files(tmp_path / f"alone_{name}", tmp_path / "f2" / name), name
    a, b = (m["summary"]["chasers"][n] for n in ("near", "far"))
    assert a["firings"] > 0 and b["firings"] > 0 and a["delta_v_m_s"] != b["delta_v_m_s"]


def _slot_errors(folder):
    with open(folder / "results.csv", newline="") as fh:
        return [(float(r["time"]), float(r["slot_error_m"]), float(r["rel_pos_along_m"]))
                for r in csv.DictReader(fh) if r["slot_error_m"]]


def test_train4_converges_and_holds(tmp_path):
    """scenarios/formation_train4.toml meets its stated criteria: converged (10 m) by orbit 8, every
    chaser within 2 m of its slot over the last orbit (6.2 m with the first-order slots)
    and ΔV no more than with them (0.2933, 0.1467, 0.1580, 0.3160 m/s)."""
    m = run_scenario(SCEN / "formation_train4.toml", tmp_path / "t4", progress=False, plot=False)
    assert m["finished"] and len(m["chasers"]) == 4
    f = load_mission(SCEN / "formation_train4.toml")
    for name, sc in f.chasers:
        s = m["summary"]["chasers"][name]
        assert s["convergence_orbit"] is not None and s["convergence_orbit"] <= 8.0, (name, s)
        assert s["final_slot_error_m"] < 10.0 and s["firings_above_limit"] == 0, (name, s)
        rows = _slot_errors(tmp_path / "t4" / name)
        held = [e for t, e, _ in rows if t >= s["convergence_time_s"]]
        assert max(held) < 10.0 and len(held) > 100
        assert math.copysign(1.0, rows[-1][2]) == math.copysign(1.0, sc.guidance.offset_theta_deg)
        last = [e for t, e, _ in rows if t > rows[-1][0] - 2 * math.pi * math.sqrt((sc.target.a_km * 1e3) ** 3 / sc.target.mu_m3_s2)]
        assert max(last) <= 2.0 and len(last) > 50, (name, max(last))     # orbit rows: ~90 an orbit
        assert s["delta_v_m_s"] <= {"aft2": 0.2933, "aft1": 0.1467, "fwd1": 0.1580, "fwd2": 0.3160}[name], (name, s)
    assert m["summary"]["all_converged"]


def test_pco3_converges_and_holds(tmp_path):
    """scenarios/formation_pco3.toml: three chasers on a 200 m projected circular
    orbit, each within 10 m of its slot by orbit 8 and within 2 m over the last orbit; over the last
    orbit each is 200 m +- 5 % from the target in the along/cross plane (the free relative orbit's
    shape at e = 0.01 departs from the circle by up to 4 %), 120 deg +- 5 deg from the next."""
    m = run_scenario(SCEN / "formation_pco3.toml", tmp_path / "pco", progress=False, plot=False)
    assert m["finished"] and m["chasers"] == ["pco0", "pco120", "pco240"]
    f = load_mission(SCEN / "formation_pco3.toml")
    phases = {}
    for name, sc in f.chasers:
        s = m["summary"]["chasers"][name]
        assert s["convergence_orbit"] is not None and s["convergence_orbit"] <= 8.0, (name, s)
        assert s["firings_above_limit"] == 0, (name, s)
        with open(tmp_path / "pco" / name / "results.csv", newline="") as fh:
            rows = [r for r in csv.DictReader(fh) if r["slot_error_m"]]
        t_end = float(rows[-1]["time"])
        period = 2 * math.pi * math.sqrt((sc.target.a_km * 1e3) ** 3 / sc.target.mu_m3_s2)
        last = [r for r in rows if float(r["time"]) > t_end - period]
        assert len(last) > 50 and max(float(r["slot_error_m"]) for r in last) <= 2.0, name
        rho = [math.hypot(float(r["rel_pos_along_m"]), float(r["rel_pos_cross_m"])) for r in last]
        assert 190.0 < min(rho) and max(rho) < 210.0, (name, min(rho), max(rho))    # measured 197.7-208.0
        phases[name] = math.atan2(float(rows[-1]["rel_pos_cross_m"]), float(rows[-1]["rel_pos_along_m"]))
    for a, b in (("pco0", "pco120"), ("pco120", "pco240"), ("pco240", "pco0")):
        gap = math.degrees((phases[b] - phases[a]) % (2 * math.pi))
        assert abs(gap - 120.0) < 5.0, (a, b, gap)


def test_a_chaser_that_cannot_start_is_named_and_the_folder_left_alone(tmp_path):
    path = formation_file(tmp_path, '[[chasers]]\nname = "ok"\n[[chasers]]\nname = "bad"\n'
                                    'chaser = { de = -0.00999 }\n')
    (tmp_path / "o").mkdir()
    (tmp_path / "o" / "notes.txt").write_text("mine")
    with pytest.raises(FMUError, match=r"^chaser 'bad': FMU 'guidance' .*eccentricity") as exc:
        run_scenario(path, tmp_path / "o", overrides=["run.orbits=0.2"], progress=False, plot=False)
    assert "\n" not in str(exc.value)
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == ["notes.txt"]


def test_set_reaches_one_chaser_or_all(tmp_path):
    path = formation_file(tmp_path, '[[chasers]]\nname = "a"\n[[chasers]]\nname = "b"\n'
                                    'guidance = { k_n = 0.2 }\n')
    f = load_mission(path, ["guidance.k_n=0.07", "chasers.a.spacecraft.mass_kg=90",
                              "chasers.b.slot.along_m=100"])
    a, b = dict(f.chasers)["a"], dict(f.chasers)["b"]
    assert a.guidance.k_n == 0.07 and b.guidance.k_n == 0.2          # the chaser's own value wins
    assert a.spacecraft.mass_kg == 90.0 and b.spacecraft.mass_kg == 100.0
    el_t = Elements(6823e3, 0.01, math.radians(28.0), math.radians(135.0), math.radians(90.0), 0.0)
    want = roe_offsets(rsw_slot_roe(RSWSlot(along_m=100.0), el_t), el_t)[5]     # the exact map
    assert b.guidance.offset_theta_deg == pytest.approx(math.degrees(want), rel=1e-12)
    assert b.guidance.offset_mean_phase and not a.guidance.offset_mean_phase
    with pytest.raises(ScenarioError, match="one of a, b"):
        load_mission(path, ["chasers.c.spacecraft.mass_kg=90"])
    with pytest.raises(ScenarioError, match=r"\[\[chasers\]\] a: unknown key\(s\) in \[spacecraft\]: mass"):
        load_mission(path, ["chasers.a.spacecraft.mass=90"])


def test_interleave_runs_the_earliest_chaser_next_and_never_goes_back():
    from master.engine.timeline import interleave
    order, seen = [], []

    def loop(name, times):
        for t in times:
            order.append((name, t))
            yield t
    loops = [("a", loop("a", [300.0, 310.0, 900.0])), ("b", loop("b", [100.0, 200.0, 950.0, 960.0]))]
    interleave(loops, seen.append)
    assert order == [("a", 300.0), ("b", 100.0), ("b", 200.0), ("b", 950.0), ("a", 310.0),
                     ("a", 900.0), ("b", 960.0)]
    assert seen == [0.0, 100.0, 200.0, 300.0, 310.0, 900.0, 960.0]   # the timeline's time

    def broken():
        yield 1.0
        raise FMUError("FMU 'guidance': boom")
    with pytest.raises(FMUError, match="^chaser 'x': FMU 'guidance': boom$"):
        interleave([("x", broken())])


# ---------------------------------------------------------------- output folders
def _pair(tmp_path, names, name="pair.toml"):
    return formation_file(tmp_path, "".join(f'[[chasers]]\nname = "{n}"\nchaser = {{ along_track_lead_km = '
                                            f'{0.5 + k} }}\n' for k, n in enumerate(names)), name=name)


def test_orbatt_plot_on_a_formation_folder_draws_the_formation_and_each_chaser(tmp_path):
    from master.cli import main
    from master.output.formation_plots import FORMATION_FIGURES
    from master.output.plots import FIGURE_FILES
    out = tmp_path / "o"
    run_scenario(_pair(tmp_path, "ab"), out, overrides=["run.orbits=0.1"], progress=False, plot=False)
    (out / "notes.txt").write_text("mine")
    assert main(["plot", str(out)]) == 0
    top = json.loads((out / "manifest.json").read_text())
    assert sorted(Path(p).name for p in top["figures"] if Path(p).parent == out) == sorted(FORMATION_FIGURES)
    for n in "ab":
        man = json.loads((out / n / "manifest.json").read_text())
        figs = {Path(p).name for p in man["figures"]}
        assert {"relative_position.png", "pointing_error.png", "mrp.png"} <= figs <= set(FIGURE_FILES)
        assert all((out / n / f).is_file() for f in figs) and figs <= set(man["files"])
        assert man["finished"]                              # the run's manifest, figures added
    assert set(FORMATION_FIGURES) <= set(top["files"]) and "notes.txt" not in top["files"]
    assert (out / "notes.txt").read_text() == "mine"
    assert main(["plot", str(out)]) == 0                    # again: orbatt's own figures are replaced


def test_leftover_chaser_folders_lose_only_what_orbatt_wrote(tmp_path):
    out, sets = tmp_path / "o", ["run.orbits=0.05"]
    run_scenario(_pair(tmp_path, "ab"), out, overrides=sets, progress=False, plot=False)
    (out / "b" / "notes.txt").write_text("mine")
    (out / "keep").mkdir()                                   # not a chaser folder orbatt wrote
    (out / "keep" / "manifest.json").write_text('{"files": ["x.csv"]}')
    (out / "keep" / "x.csv").write_text("1")
    m = run_scenario(_pair(tmp_path, "ac"), out, overrides=sets, progress=False, plot=False)
    assert m["chasers"] == ["a", "c"]
    assert sorted(p.name for p in (out / "b").iterdir()) == ["notes.txt"]
    assert (out / "c" / "results.csv").is_file() and (out / "a" / "results.csv").is_file()
    run_scenario(_pair(tmp_path, "a"), out, overrides=sets, progress=False, plot=False)
    assert not (out / "c").exists()                          # nothing of anyone else's: removed
    assert (out / "keep" / "x.csv").read_text() == "1" and (out / "b" / "notes.txt").is_file()


def test_a_run_that_cannot_start_leaves_the_old_chaser_folders(tmp_path):
    out = tmp_path / "o"
    run_scenario(_pair(tmp_path, "ab"), out, overrides=["run.orbits=0.05"], progress=False, plot=False)
    before = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    bad = formation_file(tmp_path, '[[chasers]]\nname = "c"\nchaser = { de = -0.00999 }\n', name="bad.toml")
    with pytest.raises(FMUError, match="chaser 'c'"):
        run_scenario(bad, out, overrides=["run.orbits=0.05"], progress=False, plot=False)
    assert {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()} == before
