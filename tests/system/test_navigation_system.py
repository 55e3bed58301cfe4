"""System tier: navigation in the coupled run.

Truth: today's run (zero errors with navigation wired in give today's numbers, cell for
cell, in every column they share, and byte-identical events); the FMU back end against the
core back end (the same numbers with errors, both algorithms); the [navigation] values (the
errors recorded in results.csv have the configured bias and σ); SPEC §3's connection list
with the navigation FMUs in front of the guidance and the controller (the SSP export).
"""
import csv
import math
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest

from master.config.scenario import load_scenario
from master.engine.run import run_scenario
from master.engine.topology import coupled_connections
from master.errors import ScenarioError
from master.output.results import NAV_ATTITUDE_COLUMNS, NAV_ORBIT_COLUMNS

pytestmark = pytest.mark.system

ROOT = Path(__file__).resolve().parents[2]
COUPLED = ROOT / "scenarios" / "paper_coupled.toml"
ON = ["navigation.orbit=true", "navigation.attitude=true"]
NOISE = ON + ["navigation.position_sigma_m=0.2", "navigation.position_markov_sigma_m=0.3",
              "navigation.velocity_sigma_m_s=1e-3", "navigation.attitude_sigma_arcsec=10",
              "navigation.attitude_bias_arcsec=[5.0, 0.0, -5.0]", "navigation.rate_sigma_rad_s=1e-5",
              "navigation.rate_markov_sigma_rad_s=1e-6", "navigation.rate_markov_tau_s=300"]


def _table(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def _run(tmp_path, name, over, backend="fmi", algorithm=None):
    return run_scenario(COUPLED, tmp_path / name, overrides=["run.orbits=0.5", *over], backend=backend,
                        algorithm=algorithm, progress=False, plot=False)


def test_zero_errors_give_todays_run(tmp_path):
    _run(tmp_path, "today", [])
    _run(tmp_path, "nav", ON)
    head0, rows0 = _table(tmp_path / "today" / "results.csv")
    head1, rows1 = _table(tmp_path / "nav" / "results.csv")
    assert head1 == head0 + NAV_ORBIT_COLUMNS + NAV_ATTITUDE_COLUMNS
    assert [r[:len(head0)] for r in rows1] == rows0
    n = len(head0)
    assert {c for r in rows1 for c in r[n:]} <= {"0", "-0", ""}
    assert (tmp_path / "today" / "events.csv").read_bytes() == (tmp_path / "nav" / "events.csv").read_bytes()


@pytest.mark.parametrize("algorithm", ["paper", "fixed-step"])
def test_fmu_and_core_back_ends_agree_with_errors(tmp_path, algorithm):
    for b in ("fmi", "core"):
        _run(tmp_path, b, NOISE, backend=b, algorithm=algorithm)
    for name in ("results.csv", "events.csv"):
        assert (tmp_path / "fmi" / name).read_bytes() == (tmp_path / "core" / name).read_bytes(), name
    _run(tmp_path, "today", [], algorithm=algorithm)
    assert (tmp_path / "fmi" / "events.csv").read_bytes() != (tmp_path / "today" / "events.csv").read_bytes()


def test_recorded_errors_have_the_configured_statistics(tmp_path):
    _run(tmp_path, "r", NOISE)
    head, rows = _table(tmp_path / "r" / "results.csv")
    col = {h: np.array([float(r[i]) for r in rows if r[i]]) for i, h in enumerate(head)}
    att = np.array([col[c] for c in NAV_ATTITUDE_COLUMNS[:3]])
    n = att.shape[1]
    assert n > 300
    for k, bias in enumerate((5.0, 0.0, -5.0)):
        assert abs(att[k].mean() - bias) < 5 * 10.0 / math.sqrt(n)
        assert abs(att[k].std() / 10.0 - 1.0) < 5 / math.sqrt(2 * n)
    pos = np.array([col[c] for c in NAV_ORBIT_COLUMNS[:3]])
    # σ = √(0.2² + 0.3²) = 0.36 m per component (the Markov term, τ 3600 s, is far from
    # averaged out over half an orbit: a loose band)
    assert 0.1 < float(np.sqrt(np.mean(pos ** 2))) < 0.8


def test_navigation_values_without_navigation_are_refused():
    with pytest.raises(ScenarioError, match=r"navigation.position_sigma_m .*only with navigation.orbit = true"):
        load_scenario(COUPLED, ["navigation.position_sigma_m=1"])
    with pytest.raises(ScenarioError, match=r"navigation.attitude_seed.*integer"):
        load_scenario(COUPLED, ["navigation.attitude=true", "navigation.attitude_seed=1.5"])
    with pytest.raises(ScenarioError, match=r"navigation.orbit.*attitude_only"):
        load_scenario(COUPLED, ["run.mode=\"attitude_only\"", "navigation.orbit=true"])
    sc = load_scenario(COUPLED, ["run.mode=\"guidance_only\"", "navigation.orbit=true"])
    assert sc.instances == ("target", "chaser", "guidance", "nav_orbit")
    assert load_scenario(COUPLED).instances == ("target", "chaser", "guidance", "attitude", "controller")


def test_ssp_export_includes_the_navigation(tmp_path, fmu_paths):
    from master.interop.ssp import export_ssp
    out = tmp_path / "nav.ssp"
    info = export_ssp(COUPLED, out, overrides=["run.orbits=0.02", "run.algorithm=\"fixed-step\"", *ON])
    assert {"nav_orbit", "nav_attitude"} <= set(info["fmus"])
    with zipfile.ZipFile(out) as z:
        root = ET.fromstring(z.read("SystemStructure.ssd"))
    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription"}
    got = [(c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
           for c in root.iter(f"{{{ns['ssd']}}}Connection")]
    want = [(c.src, a, c.dst, b) for c in coupled_connections(nav_orbit="nav_orbit", nav_attitude="nav_attitude")
            for a, b in c.scalar_pairs()]
    assert got == want
    # SPEC §3's links through the navigation: nothing of the truth reaches the guidance or the controller's σ, ω
    assert ("chaser", "r[1]", "guidance", "chaser_r[1]") not in got
    assert ("nav_orbit", "chaser_r_est[1]", "guidance", "chaser_r[1]") in got
    assert ("nav_attitude", "sigma_est[2]", "controller", "sigma[2]") in got
    assert ("attitude", "sigma[1]", "gate", "sigma[1]") in got
    assert ("attitude", "h_body[1]", "controller", "h_body[1]") in got


def test_figures_only_with_navigation(tmp_path):
    from master.output.plots import FIGURES, RunData
    _run(tmp_path, "nav", NOISE)
    _run(tmp_path, "today", [])
    nav_figs = {"navigation_orbit.png", "navigation_attitude.png"}
    for name, with_nav in (("nav", True), ("today", False)):
        run = RunData.read(tmp_path / name)
        drawn = {f for f, has, _ in FIGURES if has(run)}
        assert (nav_figs <= drawn) if with_nav else not (nav_figs & drawn)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from master.output.plots import fig_navigation_attitude, fig_navigation_orbit
    run = RunData.read(tmp_path / "nav")
    fig, _ = fig_navigation_attitude(run, plt)
    # the ±1σ band about the bias: 5 ± 10 arcsec on the first axis
    band = fig.axes[0].patches[0]
    assert (band.get_y(), band.get_y() + band.get_height()) == pytest.approx((-5.0, 15.0))
    plt.close(fig)
    fig, _ = fig_navigation_orbit(run, plt)
    plt.close(fig)


def test_a_users_navigation_fmu_swaps_in_with_fmu(tmp_path, fmu_paths):
    """--fmu nav_attitude=FILE runs that file in the role (here a copy of ours: the same numbers);
    a file that does not fill the role is refused naming the instance and the role."""
    import shutil
    mine = tmp_path / "my_nav.fmu"
    shutil.copy(fmu_paths["AttitudeNavigation"], mine)
    _run(tmp_path, "ours", NOISE)
    run_scenario(COUPLED, tmp_path / "mine", overrides=["run.orbits=0.5", *NOISE],
                 fmu_overrides={"nav_attitude": str(mine)}, progress=False, plot=False)
    assert (tmp_path / "ours" / "results.csv").read_bytes() == (tmp_path / "mine" / "results.csv").read_bytes()
    from master.errors import FMUError
    with pytest.raises(FMUError, match=r"FMU 'nav_attitude' .* does not fill role 'attitude_navigation'"):
        run_scenario(COUPLED, tmp_path / "bad", overrides=["run.orbits=0.5", *NOISE],
                     fmu_overrides={"nav_attitude": str(fmu_paths["OrbitNavigation"])}, progress=False, plot=False)


def test_formation_chasers_get_their_own_navigation_noise(tmp_path):
    """Each chaser's navigation errors are its own draws (shared seed + k, k its place in the file),
    a chaser's own [navigation] values and seed are kept; the chasers' recorded errors differ."""
    from master.config.mission import load_mission
    text = (ROOT / "scenarios" / "paper_coupled.toml").read_text() + """
[[chasers]]
name = "a"
[[chasers]]
name = "b"
chaser = { along_track_lead_km = -1.0 }
[[chasers]]
name = "c"
navigation = { orbit_seed = 77, position_sigma_m = 0.5 }
"""
    text = text.replace("[fmus]", "[navigation]\norbit = true\norbit_seed = 10\nposition_sigma_m = 0.2\n\n[fmus]", 1)
    (tmp_path / "three.toml").write_text(text)
    m = load_mission(tmp_path / "three.toml", ["run.orbits=0.05"])
    nav = {n: sc.navigation for n, sc in m.chasers}
    assert [nav[n].orbit_seed for n in "abc"] == [10.0, 11.0, 77.0]
    assert [nav[n].position_sigma_m for n in "abc"] == [0.2, 0.2, 0.5]
    assert all(nav[n].attitude_seed == 2.0 for n in "abc")      # attitude navigation is off: untouched
    run_scenario(m, tmp_path / "out", progress=False, plot=False)
    cols = {}
    for n in "abc":
        header, rows = _table(tmp_path / "out" / n / "results.csv")
        k = header.index("nav_rel_pos_error_radial_m")
        cols[n] = [r[k] for r in rows if r[k]]
        assert len(cols[n]) > 10
    assert cols["a"] != cols["b"] and cols["a"] != cols["c"] and cols["b"] != cols["c"]


def test_swapping_a_navigation_fmu_that_is_not_wired_in_says_how(tmp_path):
    """--fmu nav_orbit=... on a run without navigation is refused in one line that names the switch."""
    import subprocess
    import sys
    res = subprocess.run([sys.executable, "-m", "master.cli", "run", "paper_coupled", "--no-plot", "--no-progress",
                          "--fmu", f"nav_orbit={ROOT / 'fmus' / 'OrbitNavigation.fmu'}", "--out", str(tmp_path / "o")],
                         capture_output=True, text=True, timeout=120)
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 1 and len(lines) == 1, res.stderr
    assert "no instance 'nav_orbit'" in lines[0] and "--set navigation.orbit=true" in lines[0]
    assert not (tmp_path / "o").exists()
