"""System tier: the slew margin (controller.slew_margin_s / slew_margin_factor)
in the coupled paper algorithm.

Margin 0 is the paper's algorithm: the FMU given slew_margin = 0, slew_margin_factor = 1 writes
results byte-identical to the run that never mentions them. A positive margin waits longer
before the attitude check, so fewer checks fail: measured on the first half orbit of
paper_coupled (core and FMI back ends alike), 65 failed checks with no margin, 20 with 10 s,
0 with 20 s (on the whole 16-orbit run: 810, 130, 0).
"""
import csv
from pathlib import Path

import pytest

from master.engine.run import run_scenario

pytestmark = pytest.mark.system

ROOT = Path(__file__).resolve().parents[2]
COUPLED = ROOT / "scenarios" / "paper_coupled.toml"
SHORT = ["run.orbits=0.5"]


def _cells(path):
    with open(path, newline="") as f:
        return list(csv.reader(f))


def _run(out, overrides=(), backend="fmi", scenario=COUPLED):
    return run_scenario(scenario, out, overrides=SHORT + list(overrides), backend=backend, progress=False,
                        plot=False)


def test_margin_zero_given_to_the_fmu_is_the_paper_byte_for_byte(tmp_path):
    """The values reach the FMU ([parameters.controller] sets them whatever their value) and
    change nothing: results.csv and events.csv are the paper run's, byte for byte."""
    given = tmp_path / "given.toml"
    given.write_text(COUPLED.read_text() + "\n[parameters.controller]\nslew_margin = 0.0\n"
                     "slew_margin_factor = 1.0\n")
    _run(tmp_path / "paper")
    _run(tmp_path / "given", scenario=given)
    for name in ("results.csv", "events.csv"):
        assert (tmp_path / "paper" / name).read_bytes() == (tmp_path / "given" / name).read_bytes(), name


def test_a_positive_margin_reduces_failed_checks_and_both_back_ends_agree(tmp_path):
    paper = _run(tmp_path / "paper", backend="core")["summary"]
    runs = {b: _run(tmp_path / b, ["controller.slew_margin_s=10"], backend=b) for b in ("fmi", "core")}
    margin = runs["fmi"]["summary"]
    # measured: 65 failed checks without a margin, 20 with 10 s
    assert paper["failed_checks"] > 40 and margin["failed_checks"] < paper["failed_checks"] / 2, (paper, margin)
    assert margin["firings_above_limit"] == 0
    assert runs["fmi"]["scenario"]["controller"]["slew_margin_s"] == 10.0
    for name in ("results.csv", "events.csv"):
        assert _cells(tmp_path / "fmi" / name) == _cells(tmp_path / "core" / name), name
    # the recorded estimate is the paper's plus the margin: the first slew of the run
    first = {b: _cells(tmp_path / b / "events.csv")[1] for b in ("paper", "fmi")}
    assert first["paper"][1] == first["fmi"][1] == "slew_start"
    assert float(first["fmi"][3]) == pytest.approx(float(first["paper"][3]) + 10.0, abs=1e-4)


def test_a_factor_reduces_failed_checks_too(tmp_path):
    paper = _run(tmp_path / "paper", backend="core")["summary"]
    wide = _run(tmp_path / "wide", ["controller.slew_margin_factor=2"], backend="core")["summary"]
    assert wide["failed_checks"] < paper["failed_checks"], (paper, wide)
