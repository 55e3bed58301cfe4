"""A careless user and a hostile input against every subcommand and input channel.

Table-driven: each :class:`Case` is one bad input or fault (a scenario file,
``--set``, ``--fmu``, ``[parameters.<instance>]``, a campaign, a formation,
a damaged FMU, a hostile output folder) given to ``orbatt run``, ``plot``,
``check``, ``export-ssp``, ``sweep`` or ``build``. Each case asserts:

* the documented exit code (master/errors.py, docs/output_folder.md);
* exactly one error line on stderr naming the file / field / FMU / variable
  (the case's fragments), and no traceback;
* no hang (an alarm in-process, a timeout for a subprocess);
* nothing in the case's folder changed outside ``--out`` (a victim file that
  planted symlinks point to, the scenario and FMU files), and for refused
  inputs nothing changed at all: an earlier run in ``--out`` (``prior``) and
  someone else's files there are kept byte for byte, no lock, temporary file
  or staging folder is left, and the private TMPDIR is empty.

Most cases call :func:`master.cli.main` in-process (a refused input returns in
well under a second); the cases where a process boundary matters (a run that
starts the supervised child and fails in it, a limit on file size) run
``python -m master.cli`` in a subprocess.
"""
import contextlib
import hashlib
import json
import os
import resource
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional

import pytest

import hostile_inputs as H
from fault_fmus import orbatt
from master.cli import main
from master.errors import EXIT_BAD_INPUT as BAD, EXIT_FMU_FAULT as FAULT, EXIT_USAGE as USAGE

# one xdist worker runs the module (--dist loadgroup): its module-scoped fixture is made once
pytestmark = [pytest.mark.faults, pytest.mark.xdist_group("hostile_inputs")]

ROOT, FMUS, TINY = H.ROOT, H.FMUS, H.TINY
#: [s] no refused input may take longer (in-process alarm; subprocess timeout)
LIMIT_S = 90


@dataclass(frozen=True)
class Case:
    """One hostile input: ``argv`` (``{T}`` case folder, ``{O}`` its --out, ``{F}`` fmus/,
    ``{V}`` a victim file outside --out), ``files`` written first (name → text or bytes),
    ``setup(t)`` run after (may return an undo function), the exit ``code``, the ``names``
    the error line must contain; ``proc``: run in a subprocess; ``prior``: --out holds an
    earlier run that must be kept; ``ran``: the run started and --out may hold its results."""
    id: str
    argv: tuple
    names: tuple = ()
    code: int = BAD
    files: tuple = ()
    setup: Optional[Callable] = None
    proc: bool = False
    prior: bool = False
    ran: bool = False


def S(id, toml, *names, code=BAD, extra=(), prior=False, file=True, **kw):
    """A scenario file case: ``orbatt run {T}/s.toml`` (plus ``extra`` arguments); ``file``: the
    line names s.toml (else an FMU, an option, ... named in ``names``)."""
    return Case(id, ("run", "{T}/s.toml", "--no-plot", "--out", "{O}", *extra), ("s.toml",) * file + names,
                code, files=(("s.toml", toml),), prior=prior, **kw)


def SET(id, *sets, names=(), scenario="paper_coupled", code=BAD, prior=True):
    """A ``--set`` case on a shipped scenario, with an earlier run in --out that must be kept."""
    args = tuple(a for s in sets for a in ("--set", s))
    return Case(id, ("run", scenario, *args, "--no-plot", "--out", "{O}"), names, code, prior=prior)


def FMU(id, instance, builder, *names, code=BAD, prior=True, scenario="paper_guidance_only"):
    """A ``--fmu INSTANCE=FILE`` case with the file made by ``builder(t)``."""
    def setup(t):
        made = builder(t)
        (t / "fmu_path").write_text(str(made))
    return Case(id, ("run", scenario, "--fmu", f"{instance}=@fmu", "--no-plot", "--out", "{O}"),
                names, code, setup=setup, prior=prior)


def CHECK(id, builder, *names, code=BAD, extra=()):
    def setup(t):
        (t / "fmu_path").write_text(str(builder(t)))
    return Case(id, ("check", "@fmu", *extra), names, code, setup=setup)


def CAMP(id, toml, *names, code=BAD, extra=(), file=True):
    return Case(id, ("sweep", "{T}/c.toml", "--out", "{O}", "--no-plot", "--no-progress", "--workers", "1",
                     *extra), ("c.toml",) * file + names, code, files=(("c.toml", toml),))


def FORM(id, body, *names, code=BAD, extra=(), file=True):
    """A formation case: the tiny scenario, coupled, with ``body`` ([[chasers]] or a top-level key)."""
    base = TINY.replace("guidance_only", "coupled")
    return S(id, base + body if body.startswith("[[") else body + base, *names, code=code, extra=extra, file=file)


def SSP(id, argv, names, code=BAD, files=(), setup=None):
    return Case(id, ("export-ssp", *argv), names, code, files=files, setup=setup)


CAMPAIGN = 'scenario = "paper_guidance_only"\nset = ["run.orbits=0.02"]\n'
GRID = '[grid]\n"guidance.k_n" = [0.04, 0.05]\n'


def _user_file(name, data=b"my own file\n"):
    def setup(t):
        (t / "out").mkdir(exist_ok=True)
        p = t / "out" / name
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(data)
    return setup


def _lock(pid, host=None):
    def setup(t):
        (t / "out").mkdir(exist_ok=True)
        (t / "out" / ".orbatt.lock").write_text(f"{pid} {host or socket.gethostname()}\n")
    return setup


def _link(name, target="{V}"):
    return lambda t: H.symlink_out(t, name, target.format(V=t / "outside" / "victim.txt", T=t))


def _read_only_out(t):
    (t / "out").mkdir(exist_ok=True)
    return H.make_read_only(t / "out")


def _manifest(text):
    def setup(t):
        (t / "out").mkdir(exist_ok=True)
        (t / "out" / "manifest.json").write_text(text)
        (t / "out" / "results.csv").write_text("t_s,x\n0,1\n")
    return setup


def _plot_folder(edit):
    """A run folder (a copy of the earlier run) damaged by ``edit(folder)`` for ``orbatt plot``."""
    def setup(t):
        edit(t / "out")
    return setup


def _write(name, data):
    def edit(d):
        (d / name).write_bytes(data if isinstance(data, bytes) else data.encode())
    return edit


def _truncate(name, frac=0.5):
    def edit(d):
        b = (d / name).read_bytes()
        (d / name).write_bytes(b[: int(len(b) * frac)])
    return edit


def _replace_cell(path, line, column, text):
    """Replace cell ``column`` of line ``line`` (1 = the header) of a CSV file."""
    lines = path.read_text().split("\n")
    cells = lines[line - 1].split(",")
    cells[column] = text
    lines[line - 1] = ",".join(cells)
    path.write_text("\n".join(lines))


def _remove(name):
    return lambda d: (d / name).unlink()


def _many_chasers(n):
    return "".join(f'[[chasers]]\nname = "c{k}"\nchaser = {{ along_track_lead_km = {0.1 + k * 1e-3} }}\n'
                   for k in range(n))


GOOD_FORMATION = '[[chasers]]\nname = "a"\n[[chasers]]\nname = "b"\nchaser = { along_track_lead_km = 1.0 }\n'

CASES = [
    # ---------------------------------------------------------------- scenario TOML: syntax
    S("toml-syntax", "[run\norbits = 1\n", "malformed TOML"),
    S("toml-empty", "", "empty"),
    S("toml-comments-only", "# nothing here\n", "empty"),
    S("toml-not-utf8", b"[run]\norbits = 1 # \xff\xfe\n", "UTF-8"),
    S("toml-bom", "\ufeff[run]\norbits = 1\n", "malformed TOML"),
    S("toml-duplicate-key", "[run]\norbits = 1\norbits = 2\n", "malformed TOML"),
    S("toml-nul-byte", "[run]\norbits = 1\x00\n", "malformed TOML"),
    S("toml-deep-arrays", "[run]\norbits = " + "[" * 100_000 + "]" * 100_000 + "\n", "nested too deeply"),
    S("toml-deep-tables", "[run]\norbits = " + "{a=" * 5000 + "1" + "}" * 5000 + "\n", "nested too deeply"),
    # ---------------------------------------------------------------- wrong types
    S("type-orbits-string", '[run]\norbits = "two"\n', "run.orbits", "expected a number"),
    S("type-orbits-bool", "[run]\norbits = true\n", "run.orbits", "expected a number"),
    S("type-orbits-array", "[run]\norbits = [1, 2]\n", "run.orbits", "expected a number"),
    S("type-orbits-date", "[run]\norbits = 1979-05-27\n", "run.orbits", "expected a number"),
    S("type-mode-number", "[run]\nmode = 3\n", "run.mode", "expected a string"),
    S("type-saturate-int", "[controller]\nsaturate = 1\n", "controller.saturate", "true or false"),
    S("type-auto-gains-string", '[guidance]\nauto_gains = "yes"\n', "guidance.auto_gains", "true or false"),
    S("type-axis-string", '[spacecraft]\nthruster_axis_body = "x"\n', "spacecraft.thruster_axis_body"),
    S("type-axis-mixed", '[spacecraft]\nthruster_axis_body = [1, "a", 0]\n', "spacecraft.thruster_axis_body"),
    S("type-name-number", "name = 5\n" + TINY, "name"),
    S("type-name-empty", 'name = ""\n' + TINY, "name"),
    S("type-description-table", "description = { a = 1 }\n" + TINY, "description", "string"),
    S("type-description-number", "description = 42\n" + TINY, "description", "string"),
    # ---------------------------------------------------------------- NaN / inf
    S("nan-orbits", "[run]\norbits = nan\n", "run.orbits", "finite"),
    S("inf-a", "[target]\na_km = inf\n", "target.a_km", "finite"),
    S("neg-inf-mass", "[spacecraft]\nmass_kg = -inf\n", "spacecraft.mass_kg", "finite"),
    S("nan-in-vector", "[attitude]\nsigma0 = [0.0, nan, 0.0]\n", "attitude.sigma0", "finite"),
    S("nan-in-matrix", "[attitude]\ninertia_kg_m2 = [[nan, 0, 0], [0, 1, 0], [0, 0, 1]]\n",
      "attitude.inertia_kg_m2", "finite"),
    S("inf-parameter", TINY + "[parameters.target]\nmu = inf\n", "parameters.target.mu"),
    S("nan-parameter", TINY + "[parameters.guidance]\nk_n = nan\n", "parameters.guidance.k_n"),
    # ---------------------------------------------------------------- huge / tiny values
    S("huge-orbits", "[run]\norbits = 1e9\n", "run.orbits", "run.max_steps"),
    S("huge-orbits-1e308", "[run]\norbits = 1e308\n", "run.orbits", "run.max_steps"),
    S("tiny-record-interval", "[run]\nrecord_interval_s = 1e-9\n", "run.record_interval_s", "run.max_steps"),
    S("tiny-attitude-step", "[run]\nattitude_step_s = 1e-12\n", "run.attitude_step_s", "run.max_steps"),
    S("tiny-slew", "[run]\nmax_slew_s = 1e-9\n", "run.max_slew_s", "run.max_steps"),
    S("huge-duration", '[run]\nmode = "attitude_only"\nduration_s = 1e12\n', "run.duration_s", "run.max_steps"),
    S("tiny-mu", "[target]\nmu_m3_s2 = 1e-30\n", "target.mu_m3_s2"),
    S("huge-a", "[target]\na_km = 1e30\n", "target.a_km"),
    S("huge-omega0", TINY.replace("guidance_only", "attitude_only").replace("orbits = 0.02", "duration_s = 10")
      + "[attitude]\nomega0_rad_s = [1e300, 0, 0]\n", "attitude.omega0_rad_s"),
    S("huge-wheel-speed", TINY.replace("guidance_only", "attitude_only").replace("orbits = 0.02", "duration_s = 10")
      + "[attitude]\nwheel_speed0_rad_s = [0, 1e300, 0]\n", "attitude.wheel_speed0_rad_s"),
    S("tiny-substep", TINY.replace("guidance_only", "attitude_only").replace("orbits = 0.02", "duration_s = 10")
      + "[attitude]\nmax_substep_s = 1e-12\n", "attitude.max_substep_s"),
    S("tiny-substep-parameter", TINY.replace("guidance_only", "attitude_only").replace("orbits = 0.02",
      "duration_s = 10") + "[parameters.attitude]\nmax_substep = 1e-12\n", "parameters.attitude.max_substep"),
    S("max-steps-zero", "[run]\nmax_steps = 0\n", "run.max_steps"),
    # ---------------------------------------------------------------- physics out of range
    S("neg-orbits", "[run]\norbits = -1\n", "run.orbits", "> 0"),
    S("zero-orbits", "[run]\norbits = 0\n", "run.orbits", "> 0"),
    S("inside-earth", "[target]\na_km = 6000\n", "target.a_km", "inside the Earth"),
    S("inside-earth-rounded-mu", "[target]\na_km = 6300\nmu_m3_s2 = 4e14\n", "target.a_km", "inside the Earth"),
    S("neg-a-rounded-mu", "[target]\na_km = -7000\nmu_m3_s2 = 3.986e14\n", "target.a_km", "> 0"),
    S("e-one", "[target]\ne = 1.0\n", "target.e"),
    S("e-negative", "[target]\ne = -0.1\n", "target.e"),
    S("i-200", "[target]\ni_deg = 200\n", "target.i_deg"),
    S("mu-zero", "[target]\nmu_m3_s2 = 0\n", "target.mu_m3_s2"),
    S("mu-negative", "[target]\nmu_m3_s2 = -3.986e14\n", "target.mu_m3_s2"),
    S("chaser-hyperbolic", "[chaser]\nde = 0.995\n", "chaser.de"),
    S("chaser-inside-earth", "[chaser]\nda_m = -1e6\n", "chaser.da_m", "inside the Earth"),
    S("chaser-inclination", "[chaser]\ndi_deg = 170\n", "chaser.di_deg"),
    S("mass-zero", "[spacecraft]\nmass_kg = 0\n", "spacecraft.mass_kg"),
    S("thruster-zero", "[spacecraft]\nthruster_axis_body = [0, 0, 0]\n", "spacecraft.thruster_axis_body"),
    S("thruster-overflow", "[spacecraft]\nthruster_axis_body = [1e300, 0, 0]\n", "spacecraft.thruster_axis_body"),
    S("lead-huge", "[chaser]\nalong_track_lead_km = 1e300\n", "chaser.along_track_lead_km", "half"),
    S("offset-a-huge", "[guidance]\noffset_a_m = 1e300\n", "guidance.offset_a_m"),
    S("offset-a-inside-earth", "[guidance]\noffset_a_m = -1e6\n", "guidance.offset_a_m", "inside the Earth"),
    S("offset-e-hyperbolic", "[guidance]\noffset_e = 1.5\n", "guidance.offset_e"),
    S("pointing-zero", "[spacecraft]\npointing_limit_deg = 0\n", "spacecraft.pointing_limit_deg"),
    S("misalignment-huge", "[spacecraft]\nthruster_misalignment_deg = 90\n", "spacecraft.thruster_misalignment_deg"),
    S("scale-error-nan", "[spacecraft]\nthrust_scale_error = nan\n", "spacecraft.thrust_scale_error"),
    S("impulse-bit-negative", "[spacecraft]\nmin_impulse_bit_N_s = -0.01\n", "spacecraft.min_impulse_bit_N_s"),
    SET("thruster-errors-fixed-step", "spacecraft.thruster_misalignment_deg=0.5", "run.algorithm=fixed-step",
        names=("spacecraft.thruster_misalignment_deg", "fixed-step")),
    S("thrust-zero", "[guidance]\nt_thrust_s = 0\n", "guidance.t_thrust_s"),
    S("k-n-negative", "[guidance]\nk_n = -0.05\n", "guidance.k_n"),
    S("k-a-negative", "[guidance]\nauto_gains = false\nk_a = -1\n", "guidance.k_a"),
    S("accel-negative", "[guidance]\naccel_max_m_s2 = -1\n", "guidance.accel_max_m_s2"),
    S("inertia-asymmetric", "[attitude]\ninertia_kg_m2 = [[1, 0.5, 0], [0, 1, 0], [0, 0, 1]]\n",
      "attitude.inertia_kg_m2", "symmetric"),
    S("inertia-negative", "[attitude]\ninertia_kg_m2 = [[-1, 0, 0], [0, 1, 0], [0, 0, 1]]\n",
      "attitude.inertia_kg_m2", "positive definite"),
    S("wheel-inertia-zero", "[attitude]\nwheel_inertia_kg_m2 = [0, 0, 0]\n", "attitude.wheel_inertia_kg_m2"),
    S("wheel-axis-non-unit", "[attitude]\nwheel_axis = [[2, 0, 0], [0, 1, 0], [0, 0, 1]]\n", "attitude.wheel_axis"),
    S("wheel-axis-singular", "[attitude]\nwheel_axis = [[1, 1, 0], [0, 0, 0], [0, 0, 1]]\n", "attitude.wheel_axis"),
    S("k1-zero", "[controller]\nk1_N_m = 0\n", "controller.k1_N_m"),
    S("k2-negative", "[controller]\nk2_N_m_s = -2\n", "controller.k2_N_m_s"),
    S("torque-negative", "[controller]\ntorque_max_N_m = -0.1\n", "controller.torque_max_N_m"),
    S("fmi-timeout-zero", "[run]\nfmi_call_timeout_s = 0\n", "run.fmi_call_timeout_s"),
    S("period-not-multiple", '[run]\nalgorithm = "fixed-step"\nguidance_period_s = 100.3\n', "run.guidance_period_s"),
    S("orbit-step-above-period", '[run]\nmode = "guidance_only"\nalgorithm = "fixed-step"\norbit_step_s = 200\n',
      "run.guidance_period_s"),
    S("mode-unknown", '[run]\nmode = "sideways"\n', "run.mode"),
    S("algorithm-unknown", '[run]\nalgorithm = "magic"\n', "run.algorithm"),
    # ---------------------------------------------------------------- unknown keys, wrong nesting, lengths, unicode
    S("unknown-section", TINY + "[rocket]\nthrust = 1\n", "rocket"),
    S("unknown-key", "[run]\norbitz = 1\n", "orbitz", "[run]"),
    S("unicode-key", '[run]\n"örbits" = 1\n', "örbits"),
    S("unicode-bare-key", "[run]\nörbits = 1\n", "malformed TOML"),
    S("unicode-value", '[run]\nmode = "gυidance_only"\n', "run.mode"),
    S("section-as-value", "run = 5\n", "[run]", "table"),
    S("key-as-table", "[run.orbits]\nx = 1\n", "run.orbits"),
    S("section-as-array", "[[run]]\norbits = 1\n", "[run]"),
    S("vector-short", "[spacecraft]\nthruster_axis_body = [1, 0]\n", "spacecraft.thruster_axis_body", "3"),
    S("vector-long", "[spacecraft]\nthruster_axis_body = [1, 0, 0, 0]\n", "spacecraft.thruster_axis_body", "3"),
    S("matrix-2x2", "[attitude]\ninertia_kg_m2 = [[1, 0], [0, 1]]\n", "attitude.inertia_kg_m2", "3×3"),
    S("matrix-flat", "[attitude]\nwheel_axis = [1, 0, 0, 0, 1, 0, 0, 0, 1]\n", "attitude.wheel_axis", "3×3"),
    # ---------------------------------------------------------------- [fmus] and [parameters.<instance>]
    S("fmus-number", TINY + "[fmus]\nchaser = 5\n", "fmus.chaser"),
    S("fmus-empty", TINY + '[fmus]\nchaser = ""\n', "fmus.chaser"),
    S("fmus-unknown-instance", TINY + '[fmus]\nwizard = "KeplerOrbit"\n', "fmus.wizard"),
    S("fmus-unknown-model", TINY + '[fmus]\nchaser = "NoSuchModel"\n', "fmus.chaser", "NoSuchModel"),
    S("fmus-model-path-traversal", TINY + '[fmus]\nchaser = "../tests/faults/fault_fmus"\n', "fmus.chaser",
      "not a project model"),
    S("fmus-missing-file", TINY + '[fmus]\nchaser = "/nonexistent/my.fmu"\n', "fmus.chaser", "/nonexistent/my.fmu"),
    S("fmus-wrong-role", TINY + '[fmus]\nchaser = "NaaszHallGuidance"\n', "'chaser'", "NaaszHallGuidance",
      file=False),
    S("fmus-not-table", 'fmus = "KeplerOrbit"\n' + TINY, "[fmus]"),
    S("fmus-bad-pin", TINY + '[fmus]\nchaser = "KeplerOrbit@sha256:beef"\n', "fmus.chaser", "64 hex"),
    S("param-mu-negative", TINY + "[parameters.target]\nmu = -3.986e14\n", "parameters.target.mu", "> 0"),
    S("param-string", TINY + '[parameters.target]\nmu = "big"\n', "parameters.target.mu", "number"),
    S("param-unknown-variable", TINY + "[parameters.target]\nmass = 1\n", "parameters.target.mass", file=False),
    S("param-unknown-instance", TINY + "[parameters.wizard]\nx = 1\n", "parameters.wizard"),
    S("param-not-table", TINY + "[parameters]\ntarget = 5\n", "parameters"),
    S("param-array", TINY + "[parameters.target]\nmu = [1, 2]\n", "parameters.target.mu"),
    S("param-k2-negative", TINY.replace("guidance_only", "coupled") + "[parameters.controller]\nk2 = -2\n",
      "parameters.controller.k2"),
    # ---------------------------------------------------------------- --set
    SET("set-no-equals", "run.orbits", names=("--set", "run.orbits")),
    SET("set-no-section", "orbits=1", names=("--set", "orbits=1")),
    SET("set-empty-section", ".orbits=1", names=("--set",)),
    SET("set-unknown-section", "rocket.thrust=1", names=("--set", "rocket")),
    SET("set-unknown-key", "run.orbitz=1", names=("--set", "orbitz")),
    SET("set-bare-word", "run.orbits=abc", names=("run.orbits", "--set")),
    SET("set-array", "run.orbits=[1,2]", names=("run.orbits", "--set")),
    SET("set-nan", "run.orbits=nan", names=("run.orbits", "finite")),
    SET("set-1e999", "target.a_km=1e999", names=("target.a_km", "finite")),
    SET("set-deep-key", "run.orbits.x=1", names=("--set", "orbits.x")),
    SET("set-param-not-table", "parameters.target=5", names=("parameters",)),
    SET("set-fmus-empty", "fmus.chaser=", names=("fmus.chaser",)),
    SET("set-k2-negative", "controller.k2_N_m_s=-2", names=("controller.k2_N_m_s", "(from --set)")),
    SET("set-wheel-axis", "attitude.wheel_axis=[[1,0,0],[0,1,0],[0,0.5,1]]", names=("attitude.wheel_axis",)),
    SET("set-param-mu", "parameters.target.mu=-1", scenario="paper_guidance_only",
        names=("parameters.target.mu",)),
    SET("set-orbits-huge", "run.orbits=1e9", names=("run.orbits", "run.max_steps")),
    SET("set-unicode", "run.mode=\"ατ\"", names=("run.mode",)),
    SET("set-deep", "run.orbits=" + "[" * 100_000 + "]" * 100_000, names=("--set", "run.orbits", "nested")),
    # ---------------------------------------------------------------- --fmu
    Case("fmu-empty-path", ("run", "paper_guidance_only", "--fmu", "chaser=", "--out", "{O}"), ("--fmu", "both")),
    Case("fmu-empty-instance", ("run", "paper_guidance_only", "--fmu", "=x.fmu", "--out", "{O}"), ("--fmu", "both")),
    Case("fmu-no-equals", ("run", "paper_guidance_only", "--fmu", "chaser", "--out", "{O}"), ("--fmu", "chaser")),
    Case("fmu-twice", ("run", "paper_guidance_only", "--fmu", "chaser={F}/KeplerOrbit.fmu", "--fmu",
                       "chaser={F}/CowellJ2Orbit.fmu", "--out", "{O}"), ("--fmu", "twice")),
    Case("fmu-unknown-instance", ("run", "paper_guidance_only", "--fmu", "wizard={F}/KeplerOrbit.fmu", "--out",
                                  "{O}"), ("wizard",)),
    Case("fmu-instance-not-in-mode", ("run", "paper_guidance_only", "--fmu", "attitude={F}/WheelRigidBody.fmu",
                                      "--out", "{O}"), ("attitude",)),
    Case("fmu-missing-file", ("run", "paper_guidance_only", "--fmu", "chaser={T}/nope.fmu", "--out", "{O}"),
         ("nope.fmu",), prior=True),
    Case("fmu-bad-hash", ("run", "paper_guidance_only", "--fmu", "chaser={F}/KeplerOrbit.fmu@sha256:" + "0" * 64,
                          "--out", "{O}"), ("chaser", "SHA-256"), prior=True),
    FMU("fmu-truncated", "chaser", H.truncated_fmu, "truncated.fmu"),
    FMU("fmu-empty-file", "chaser", H.empty_fmu, "empty.fmu"),
    FMU("fmu-text-file", "chaser", H.text_fmu, "notes.fmu"),
    FMU("fmu-no-model-description", "chaser", H.no_md_fmu, "nomd.fmu"),
    FMU("fmu-damaged-xml", "chaser", H.bad_xml_fmu, "badxml.fmu"),
    FMU("fmu-fmi3", "chaser", H.fmi3_fmu, "fmi3.fmu", "3.0"),
    FMU("fmu-missing-variable", "chaser", H.renamed_var_fmu, "'chaser'", "r[1]"),
    FMU("fmu-damaged-structure", "chaser", H.missing_var_fmu, "missing_r1.fmu"),
    FMU("fmu-model-exchange-only", "chaser", H.model_exchange_fmu, "me_only.fmu", "co-simulation"),
    FMU("fmu-wrong-causality", "chaser", H.wrong_causality_fmu, "'chaser'", "r[1]"),
    FMU("fmu-no-linux-binary", "chaser", H.no_linux_binary_fmu, "win_only.fmu"),
    FMU("fmu-zip-slip", "chaser", H.traversal_fmu, "zipslip.fmu"),
    FMU("fmu-wrong-role", "chaser", H.guidance_as_orbit, "chaser", "NaaszHallGuidance"),
    FMU("fmu-folder", "chaser", H.fmu_folder, "folder.fmu"),
    FMU("fmu-c-no-role", "chaser", H.c_fmu, "CGain.fmu"),
    FMU("fmu-c-broken", "guidance", H.c_fmu_broken, "CBroken.fmu"),
    # ---------------------------------------------------------------- check
    Case("check-missing", ("check", "{T}/nope.fmu"), ("nope.fmu",)),
    CHECK("check-truncated", H.truncated_fmu, "truncated.fmu"),
    CHECK("check-empty", H.empty_fmu, "empty.fmu"),
    CHECK("check-text", H.text_fmu, "notes.fmu"),
    CHECK("check-no-md", H.no_md_fmu, "nomd.fmu"),
    CHECK("check-bad-xml", H.bad_xml_fmu, "badxml.fmu"),
    CHECK("check-fmi3", H.fmi3_fmu, "fmi3.fmu", "3.0"),
    CHECK("check-fmi3-static", H.fmi3_fmu, "fmi3.fmu", "3.0", extra=("--static",)),
    CHECK("check-missing-variable", H.renamed_var_fmu, "renamed_r1.fmu", "r[1]", extra=("--role", "orbit")),
    CHECK("check-damaged-structure", H.missing_var_fmu, "missing_r1.fmu"),
    CHECK("check-model-exchange-only", H.model_exchange_fmu, "me_only.fmu"),
    CHECK("check-no-linux-binary", H.no_linux_binary_fmu, "win_only.fmu"),
    CHECK("check-zip-slip", H.traversal_fmu, "zipslip.fmu"),
    CHECK("check-folder", H.fmu_folder, "folder.fmu"),
    CHECK("check-c-no-role", H.c_fmu, "CGain.fmu", extra=("--static",)),
    CHECK("check-c-broken", H.c_fmu_broken, "CBroken.fmu"),
    CHECK("check-c-crash", H.c_fmu_crash, "CCrash.fmu"),
    Case("check-wrong-role", ("check", "{F}/KeplerOrbit.fmu", "--role", "controller", "--static"),
         ("KeplerOrbit.fmu", "sigma[1]")),
    Case("check-unknown-role", ("check", "{F}/KeplerOrbit.fmu", "--role", "wizard"), ("--role",), USAGE),
    Case("check-timeout-zero", ("check", "{F}/KeplerOrbit.fmu", "--fmi-timeout", "0"), ("--fmi-timeout",), USAGE),
    # ---------------------------------------------------------------- plot
    Case("plot-missing-folder", ("plot", "{T}/nope"), ("nope",)),
    Case("plot-a-file", ("plot", "{T}/s.toml"), ("s.toml",), files=(("s.toml", TINY),)),
    Case("plot-empty-folder", ("plot", "{O}"), ("out",), setup=lambda t: (t / "out").mkdir()),
    Case("plot-results-empty", ("plot", "{O}"), ("results.csv", "empty"), prior=True,
         setup=_plot_folder(_write("results.csv", b""))),
    Case("plot-results-truncated", ("plot", "{O}"), ("results.csv",), prior=True,
         setup=_plot_folder(_truncate("results.csv", 0.6))),
    Case("plot-results-header-only", ("plot", "{O}"), ("results.csv",), prior=True,
         setup=_plot_folder(lambda d: (d / "results.csv").write_bytes(
             (d / "results.csv").read_bytes().split(b"\n", 1)[0] + b"\n"))),
    Case("plot-results-garbage-numbers", ("plot", "{O}"), ("results.csv",), prior=True,
         setup=_plot_folder(lambda d: (d / "results.csv").write_bytes(
             (d / "results.csv").read_bytes().replace(b"\n0", b"\nxyz", 1)))),
    Case("plot-results-inf", ("plot", "{O}"), ("results.csv", "finite"), prior=True,
         setup=_plot_folder(lambda d: _replace_cell(d / "results.csv", 2, 1, "inf"))),
    Case("plot-results-time-backwards", ("plot", "{O}"), ("results.csv", "before the line above"), prior=True,
         setup=_plot_folder(lambda d: _replace_cell(d / "results.csv", 3, 0, "-5"))),
    Case("plot-results-missing", ("plot", "{O}"), ("results.csv",), prior=True,
         setup=_plot_folder(_remove("results.csv"))),
    Case("plot-events-missing", ("plot", "{O}"), ("events.csv",), prior=True,
         setup=_plot_folder(_remove("events.csv"))),
    Case("plot-manifest-corrupt", ("plot", "{O}"), ("manifest.json",), prior=True,
         setup=_plot_folder(_truncate("manifest.json"))),
    Case("plot-manifest-list", ("plot", "{O}"), ("manifest.json",), prior=True,
         setup=_plot_folder(_write("manifest.json", "[1, 2]"))),
    Case("plot-manifest-not-utf8", ("plot", "{O}"), ("manifest.json",), prior=True,
         setup=_plot_folder(_write("manifest.json", b'{"a": "\xff"}'))),
    Case("plot-manifest-scenario-wrong-type", ("plot", "{O}"), ("manifest.json",), prior=True,
         setup=_plot_folder(lambda d: (d / "manifest.json").write_text(json.dumps(
             {**json.loads((d / "manifest.json").read_text()), "scenario": "x"})))),
    Case("plot-manifest-deep", ("plot", "{O}"), ("manifest.json",), prior=True,
         setup=_plot_folder(_write("manifest.json", "[" * 100_000 + "]" * 100_000))),
    Case("plot-locked", ("plot", "{O}"), ("out", "process 1"), prior=True, setup=_lock(1)),
    Case("plot-read-only", ("plot", "{O}"), ("out",), prior=True, setup=_read_only_out),
    # ---------------------------------------------------------------- run: output folders
    Case("out-is-a-file", ("run", "paper_guidance_only", "--out", "{T}/s.toml"), ("s.toml",),
         files=(("s.toml", TINY),)),
    Case("out-under-a-file", ("run", "paper_guidance_only", "--out", "{T}/s.toml/sub"), ("s.toml",),
         files=(("s.toml", TINY),)),
    Case("out-read-only", ("run", "{T}/s.toml", "--no-plot", "--out", "{O}"), ("out",),
         files=(("s.toml", TINY),), setup=_read_only_out),
    Case("out-user-results", ("run", "{T}/s.toml", "--no-plot", "--out", "{O}"), ("results.csv", "not written"),
         files=(("s.toml", TINY),), setup=_user_file("results.csv")),
    Case("out-user-events-folder", ("run", "{T}/s.toml", "--no-plot", "--out", "{O}"), ("events.csv",),
         files=(("s.toml", TINY),), setup=lambda t: (t / "out" / "events.csv").mkdir(parents=True)),
    Case("out-own-results-now-a-folder", ("run", "{T}/s.toml", "--no-plot", "--out", "{O}"),
         ("results.csv", "is a folder"), files=(("s.toml", TINY),), prior=True,
         setup=lambda t: ((t / "out" / "results.csv").unlink(), (t / "out" / "results.csv").mkdir(),
                          (t / "out" / "results.csv" / "mine").write_text("x"))),
    Case("plot-own-figure-now-a-folder", ("plot", "{O}"), ("thrust_magnitude.png", "is a folder"), prior=True,
         setup=lambda t: ((t / "out" / "thrust_magnitude.png").unlink(),
                          (t / "out" / "thrust_magnitude.png").mkdir())),
    Case("out-user-manifest", ("run", "{T}/s.toml", "--no-plot", "--out", "{O}"), ("manifest.json",),
         files=(("s.toml", TINY),), setup=_user_file("manifest.json", b'{"mine": true}\n')),
    Case("out-corrupt-manifest-own-results", ("run", "{T}/s.toml", "--no-plot", "--out", "{O}"),
         ("results.csv", "manifest.json"), files=(("s.toml", TINY),), setup=_manifest("{not json")),
    Case("out-link-manifest", ("run", "{T}/s.toml", "--no-plot", "--out", "{O}"), ("manifest.json",),
         files=(("s.toml", TINY),), setup=_link("manifest.json")),
    Case("out-link-results", ("run", "{T}/s.toml", "--no-plot", "--out", "{O}"), ("results.csv",),
         files=(("s.toml", TINY),), setup=_link("results.csv")),
    Case("out-locked-live", ("run", "{T}/s.toml", "--no-plot", "--out", "{O}"), ("process 1", ".orbatt.lock"),
         files=(("s.toml", TINY),), prior=True, setup=_lock(1)),
    Case("out-locked-other-host", ("run", "{T}/s.toml", "--no-plot", "--out", "{O}"), ("elsewhere",),
         files=(("s.toml", TINY),), prior=True, setup=_lock(4242, "elsewhere")),
    Case("out-lock-garbage", ("run", "{T}/s.toml", "--no-plot", "--out", "{O}"), (".orbatt.lock",),
         files=(("s.toml", TINY),), prior=True, setup=lambda t: (t / "out" / ".orbatt.lock").write_text("x")),
    Case("out-period-check-keeps-earlier", ("run", "paper_coupled", "--algorithm", "fixed-step", "--set",
                                            "run.guidance_period_s=100.3", "--no-plot", "--out", "{O}"),
         ("run.guidance_period_s",), prior=True),
    S("fmu-own-parameter-keeps-earlier", TINY.replace("guidance_only", "coupled") + '[fmus]\ncontroller = "'
      + str(FMUS / "LyapunovMRPController.fmu") + '"\n[parameters.controller]\nk2 = -2.0\n',
      "'controller'", "k2 must be > 0", prior=True, file=False),
    SET("fmu-first-step-error-keeps-earlier", "target.e=0", scenario="paper_guidance_only",
        names=("'guidance'", "eccentricity")),
    # ---------------------------------------------------------------- run: command line
    Case("run-missing-scenario", ("run", "{T}/nope.toml", "--out", "{O}"), ("nope.toml",)),
    Case("run-scenario-folder", ("run", "{T}", "--out", "{O}"), ("scenario",)),
    Case("run-no-scenario", ("run",), ("SCENARIO",), USAGE),
    Case("run-bad-algorithm", ("run", "paper_coupled", "--algorithm", "magic"), ("--algorithm",), USAGE),
    Case("run-bad-backend", ("run", "paper_coupled", "--backend", "gpu"), ("--backend",), USAGE),
    Case("run-timeout-negative", ("run", "paper_coupled", "--fmi-timeout", "-1"), ("--fmi-timeout",), USAGE),
    Case("run-timeout-nan", ("run", "paper_coupled", "--fmi-timeout", "nan"), ("--fmi-timeout",), USAGE),
    Case("run-pin-exists", ("run", "paper_guidance_only", "--pin", "{T}/s.toml", "--out", "{O}"), ("--pin",),
         files=(("s.toml", TINY),)),
    Case("run-pin-core", ("run", "paper_guidance_only", "--backend", "core", "--pin", "{T}/p.toml", "--out",
                          "{O}"), ("--pin",)),
    Case("unknown-command", ("fly",), ("fly",), USAGE),
    # ---------------------------------------------------------------- formations ([[chasers]])
    FORM("chasers-number", "chasers = 5\n", "chasers"),
    FORM("chasers-empty", "chasers = []\n", "chasers"),
    FORM("chasers-duplicate-name", '[[chasers]]\nname = "a"\n[[chasers]]\nname = "a"\n', "'a'"),
    FORM("chasers-bad-name", '[[chasers]]\nname = "../evil"\n', "name"),
    FORM("chasers-unknown-key", '[[chasers]]\nname = "a"\nwings = 2\n', "wings"),
    FORM("chasers-shared-run", '[[chasers]]\nname = "a"\nrun = { orbits = 2 }\n', "run"),
    FORM("chasers-slot-unknown", '[[chasers]]\nname = "a"\nslot = { up_m = 1 }\n', "slot", "up_m"),
    FORM("chasers-slot-string", '[[chasers]]\nname = "a"\nslot = { along_m = "far" }\n', "slot.along_m"),
    FORM("chasers-slot-nan", '[[chasers]]\nname = "a"\nslot = { along_m = nan }\n', "slot.along_m"),
    FORM("chasers-slot-and-offset", '[[chasers]]\nname = "a"\nslot = { along_m = 1 }\n'
                                    'guidance = { offset_a_m = 1 }\n', "slot"),
    FORM("chasers-negative-gain", '[[chasers]]\nname = "a"\nguidance = { k_n = -1 }\n', "guidance.k_n", "a"),
    FORM("chasers-section-not-table", '[[chasers]]\nname = "a"\nguidance = 5\n', "guidance"),
    FORM("chasers-set-unknown", GOOD_FORMATION, "chasers.nobody", extra=("--set", "chasers.nobody.guidance.k_n=1"),
         file=False),
    FORM("chasers-pin", GOOD_FORMATION, "--pin", extra=("--pin", "{T}/p.toml"), file=False),
    Case("chasers-link-folder", ("run", "{T}/s.toml", "--no-plot", "--out", "{O}"), ("out/a", "leads outside"),
         files=(("s.toml", TINY.replace("guidance_only", "coupled") + GOOD_FORMATION),),
         setup=lambda t: ((t / "out").mkdir(), os.symlink(t / "outside", t / "out" / "a"))),
    FORM("chasers-too-many", _many_chasers(150), "150 [[chasers]]", "run.max_chasers"),
    FORM("chasers-too-much-work", _many_chasers(400), "400 [[chasers]]", "run.max_steps",
         extra=("--set", "run.max_chasers=1000", "--set", "run.orbits=16")),
    # ---------------------------------------------------------------- sweep: campaign files
    Case("sweep-missing", ("sweep", "{T}/nope.toml", "--out", "{O}"), ("nope.toml",)),
    CAMP("camp-syntax", "scenario = \n", "malformed TOML"),
    CAMP("camp-not-utf8", b"scenario = \"\xff\"\n", "UTF-8"),
    CAMP("camp-unknown-key", CAMPAIGN + "worker = 3\n" + GRID, "worker"),
    CAMP("camp-no-scenario", GRID, "scenario"),
    CAMP("camp-scenario-number", "scenario = 5\n" + GRID, "scenario"),
    CAMP("camp-scenario-missing", 'scenario = "nope"\n' + GRID, "nope"),
    CAMP("camp-set-not-list", 'scenario = "paper_guidance_only"\nset = "run.orbits=1"\n' + GRID, "set"),
    CAMP("camp-set-bad", 'scenario = "paper_guidance_only"\nset = ["run.orbits=-1"]\n' + GRID, "run.orbits"),
    CAMP("camp-nothing-varies", CAMPAIGN, "nothing varies"),
    CAMP("camp-deep", 'scenario = "paper_guidance_only"\nset = ' + "[" * 100_000 + "]" * 100_000 + "\n",
         "nested too deeply"),
    CAMP("camp-bad-distribution", CAMPAIGN + "samples = 2\n[dispersions]\n\"guidance.k_n\" = { gamma = [1, 2] }\n",
         "gamma"),
    CAMP("camp-negative-sd", CAMPAIGN + "samples = 2\n[dispersions]\n\"guidance.k_n\" = { normal = [0.05, -1] }\n",
         "standard deviation"),
    CAMP("camp-uniform-reversed", CAMPAIGN + "samples = 2\n[dispersions]\n\"guidance.k_n\" = { uniform = [1, 0] }\n",
         "lo <= hi"),
    CAMP("camp-normal-on-bool", CAMPAIGN + "samples = 2\n[dispersions]\n\"guidance.auto_gains\" = "
                                           "{ normal = [0, 1] }\n", "guidance.auto_gains"),
    CAMP("camp-grid-empty", CAMPAIGN + '[grid]\n"guidance.k_n" = []\n', "guidance.k_n"),
    CAMP("camp-grid-unknown-key", CAMPAIGN + '[grid]\n"guidance.k_x" = [1]\n', "guidance.k_x"),
    CAMP("camp-grid-wrong-type", CAMPAIGN + '[grid]\n"guidance.k_n" = ["big"]\n', "guidance.k_n"),
    CAMP("camp-grid-out-of-range", CAMPAIGN + '[grid]\n"guidance.k_n" = [0.05, -1.0]\n', "guidance.k_n"),
    CAMP("camp-samples-zero", CAMPAIGN + "samples = 0\n[dispersions]\n\"guidance.k_n\" = { uniform = [0, 1] }\n",
         "samples"),
    CAMP("camp-samples-huge", CAMPAIGN + "samples = 1000000000\n[dispersions]\n\"guidance.k_n\" = "
                                         "{ uniform = [0, 1] }\n", "max_samples"),
    CAMP("camp-grid-huge", CAMPAIGN + "[grid]\n" + "".join(f'"{k}" = [{", ".join(["1.0"] * 200)}]\n' for k in (
        "guidance.k_a", "guidance.k_e", "guidance.k_i", "guidance.k_raan")), "max_samples"),
    CAMP("camp-seed-negative", CAMPAIGN + "seed = -1\n" + GRID, "seed"),
    CAMP("camp-metric-unknown", CAMPAIGN + 'metrics = ["happiness"]\n' + GRID, "happiness"),
    CAMP("camp-metric-twice", CAMPAIGN + 'metrics = ["firings", "firings"]\n' + GRID, "firings"),
    CAMP("camp-backend", CAMPAIGN + 'backend = "gpu"\n' + GRID, "backend"),
    CAMP("camp-algorithm", CAMPAIGN + 'algorithm = "magic"\n' + GRID, "algorithm"),
    CAMP("camp-max-samples-string", CAMPAIGN + 'max_samples = "many"\n' + GRID, "max_samples"),
    CAMP("camp-threshold-zero", CAMPAIGN + 'converged_below_m = 0\n' + GRID, "converged_below_m"),
    CAMP("camp-values-out-of-range", CAMPAIGN + "samples = 2\n[dispersions]\n\"run.orbits\" = "
                                                "{ values = [0.02, -3.0] }\n", "run.orbits"),
    CAMP("camp-set-and-grid", 'scenario = "paper_guidance_only"\nset = ["guidance.k_n=0.1"]\n' + GRID,
         "guidance.k_n"),
    # campaigns run formations; a key of a chaser the formation does not have is refused
    CAMP("camp-formation-unknown-chaser", 'scenario = "formation_train4"\n[grid]\n'
         '"chasers.nosuch.guidance.k_n" = [0.04, 0.05]\n', "chasers.nosuch.guidance.k_n", "aft2"),
    CAMP("camp-cli-set-varied", CAMPAIGN + GRID, "guidance.k_n", extra=("--set", "guidance.k_n=0.1"), file=False),
    CAMP("camp-cli-set-bad", CAMPAIGN + GRID, "run.orbits", extra=("--set", "run.orbits=-1"), file=False),
    CAMP("camp-cli-samples-huge", CAMPAIGN + "samples = 2\n[dispersions]\n\"guidance.k_n\" = "
                                             "{ uniform = [0.01, 0.1] }\n",
         "--samples", "max_samples", extra=("--samples", "1000000000"), file=False),
    CAMP("camp-cli-samples-zero", CAMPAIGN + GRID, "--samples", extra=("--samples", "0"), file=False),
    CAMP("camp-workers-zero", CAMPAIGN + GRID, "--workers", extra=("--workers", "0"), file=False),
    CAMP("camp-workers-huge", CAMPAIGN + GRID, "--workers", "--scheduler", extra=("--workers", "100000"),
         file=False),
    CAMP("camp-time-limit-zero", CAMPAIGN + GRID, "--sample-time-limit", code=USAGE,
         extra=("--sample-time-limit", "0"), file=False),
    Case("camp-out-user-runs", ("sweep", "{T}/c.toml", "--out", "{O}", "--no-plot", "--no-progress", "--workers",
                                "1"), ("runs.csv", "not written"),
         files=(("c.toml", CAMPAIGN + GRID),), setup=_user_file("runs.csv", b"index,status\n0,mine\n")),
    Case("camp-out-non-utf8-runs", ("sweep", "{T}/c.toml", "--out", "{O}", "--no-plot", "--no-progress",
                                    "--workers", "1"), ("runs.csv", "UTF-8"),
         files=(("c.toml", CAMPAIGN + GRID),),
         setup=lambda t: (_user_file("campaign.json", b'{"campaign": {}}')(t),
                          _user_file("runs.csv", b"index,status\n\xff\xfe\x00\n")(t))[0]),
    Case("camp-out-user-campaign-json", ("sweep", "{T}/c.toml", "--out", "{O}", "--no-plot", "--no-progress",
                                         "--workers", "1"), ("campaign.json", "not a manifest orbatt wrote"),
         files=(("c.toml", CAMPAIGN + GRID),), setup=_user_file("campaign.json", b'{"mine": 1}\n')),
    Case("camp-out-is-a-file", ("sweep", "{T}/c.toml", "--out", "{T}/c.toml", "--no-plot", "--no-progress",
                                "--workers", "1"), ("c.toml",), files=(("c.toml", CAMPAIGN + GRID),)),
    Case("camp-out-locked", ("sweep", "{T}/c.toml", "--out", "{O}", "--no-plot", "--no-progress", "--workers", "1"),
         ("process 1",), files=(("c.toml", CAMPAIGN + GRID),), setup=_lock(1)),
    Case("camp-scheduler-garbage", ("sweep", "{T}/c.toml", "--out", "{O}", "--no-plot", "--no-progress",
                                    "--scheduler", "nonsense://nowhere:1"), ("nonsense",),
         files=(("c.toml", CAMPAIGN + GRID),)),
    # ---------------------------------------------------------------- export-ssp
    SSP("ssp-missing-scenario", ("{T}/nope.toml", "{T}/x.ssp"), ("nope.toml",)),
    SSP("ssp-bad-set", ("paper_coupled", "{T}/x.ssp", "--set", "guidance.k_n=-1"), ("guidance.k_n",)),
    SSP("ssp-out-folder", ("paper_coupled", "{T}/dir.ssp"), ("dir.ssp",), setup=lambda t: (t / "dir.ssp").mkdir()),
    SSP("ssp-out-user-file", ("paper_coupled", "{T}/mine.ssp"), ("mine.ssp", "--force"),
        files=(("mine.ssp", b"my archive"),)),
    SSP("ssp-out-is-input", ("paper_coupled", "{T}/my.fmu", "--fmu", "chaser={T}/my.fmu", "--force"),
        ("my.fmu", "chaser"), setup=lambda t: shutil.copyfile(FMUS / "KeplerOrbit.fmu", t / "my.fmu")),
    SSP("ssp-out-link", ("paper_coupled", "{T}/link.ssp"), ("link.ssp",),
        setup=lambda t: os.symlink(t / "outside" / "victim.txt", t / "link.ssp")),
    SSP("ssp-fmu-unknown-instance", ("paper_coupled", "{T}/x.ssp", "--fmu", "wizard={F}/KeplerOrbit.fmu"),
        ("wizard",)),
    SSP("ssp-fmu-truncated", ("paper_coupled", "{T}/x.ssp", "--fmu", "chaser={T}/truncated.fmu"),
        ("truncated.fmu",), setup=H.truncated_fmu),
    SSP("ssp-period", ("paper_coupled", "{T}/x.ssp", "--set", "run.guidance_period_s=100.3"),
        ("run.guidance_period_s",)),
    SSP("ssp-attitude-only", ("paper_attitude_only", "{T}/x.ssp"), ("attitude_only",)),
    SSP("ssp-read-only", ("paper_coupled", "{T}/ro/x.ssp"), ("x.ssp",),
        setup=lambda t: ((t / "ro").mkdir(), H.make_read_only(t / "ro"))[1]),
    # ---------------------------------------------------------------- build
    Case("build-unknown-model", ("build", "NoSuchModel"), ("NoSuchModel",)),
    Case("build-path-model", ("build", "../../etc/passwd"), ("passwd",)),
    Case("build-empty-name", ("build", ""), ("model",)),
]


# ---------------------------------------------------------------------------- the harness
def _snapshot(root, skip=("tmpdir",)):
    """{relative path: (kind, content digest or link target)} of everything under ``root``."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(root):
        rel_dir = os.path.relpath(dirpath, root)
        if rel_dir.split(os.sep)[0] in skip:
            dirnames[:] = []
            continue
        for name in dirnames + filenames:
            p = os.path.join(dirpath, name)
            rel = os.path.normpath(os.path.join(rel_dir, name))
            if os.path.islink(p):
                out[rel] = ("link", os.readlink(p))
            elif os.path.isdir(p):
                out[rel] = ("dir", None)
            else:
                with open(p, "rb") as f:
                    out[rel] = ("file", hashlib.sha256(f.read()).hexdigest())
    return out


def _fmus_state():
    return sorted((p.name, p.stat().st_mtime_ns) for p in FMUS.iterdir())


@contextlib.contextmanager
def _alarm(seconds):
    def fire(signum, frame):
        raise TimeoutError(f"no answer within {seconds} s")
    old = signal.signal(signal.SIGALRM, fire)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def _in_process(argv, capsys, monkeypatch, tmpdir):
    monkeypatch.setenv("TMPDIR", str(tmpdir))
    monkeypatch.setattr(tempfile, "tempdir", str(tmpdir))
    term = signal.getsignal(signal.SIGTERM)
    capsys.readouterr()
    try:
        with _alarm(LIMIT_S):
            try:
                code = main(argv)
            except SystemExit as exc:          # argparse: usage errors
                code = exc.code
    finally:
        signal.signal(signal.SIGTERM, term)
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def _subprocess(argv, cwd, tmpdir):
    r = orbatt(*argv, cwd=cwd, timeout=LIMIT_S, env={"TMPDIR": str(tmpdir)})
    return r.returncode, r.stdout, r.stderr


def error_line(code, err):
    """The one error line of stderr (warnings and notes aside; argparse's usage lines aside)."""
    assert "Traceback" not in err, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    if code == USAGE:
        lines = [ln for ln in lines if not ln.startswith(("usage:", " "))]
    notes = ("orbatt: warning:", "orbatt: note:", "campaign ")      # not errors: a warning, a campaign's start
    errors = [ln for ln in lines if not ln.startswith(notes)]
    assert len(errors) == 1, err
    assert ": error: " in errors[0], err
    return errors[0]


@pytest.fixture(scope="module")
def prior_run(tmp_path_factory):
    """An earlier run's folder (results, events, manifest, figures) to be kept by refused runs."""
    d = tmp_path_factory.mktemp("prior") / "out"
    (d.parent / "s.toml").write_text(TINY)
    r = orbatt("run", d.parent / "s.toml", "--out", d)
    assert r.returncode == 0, r.stderr
    return d


def run_case(case, t, capsys, monkeypatch, prior_run):
    """Set up and run ``case`` in folder ``t``; returns (code, stdout, stderr, snapshot before)."""
    (t / "outside").mkdir()
    (t / "outside" / "victim.txt").write_text("not orbatt's\n")
    tmpdir = t / "tmpdir"
    tmpdir.mkdir()
    if case.prior:
        shutil.copytree(prior_run, t / "out", symlinks=True)
    for name, data in case.files:
        (t / name).write_bytes(data if isinstance(data, bytes) else data.encode())
    undo = case.setup(t) if case.setup else None
    fmu = (t / "fmu_path").read_text() if (t / "fmu_path").exists() else ""
    ctx = dict(T=t, O=t / "out", F=FMUS, V=t / "outside" / "victim.txt")
    argv = [a.format(**ctx).replace("@fmu", fmu) for a in case.argv]
    before, fmus_before = _snapshot(t), _fmus_state()
    monkeypatch.chdir(t)       # a default out/<scenario> would land here, and be caught
    try:
        if case.proc:
            code, out, err = _subprocess(argv, t, tmpdir)
        else:
            code, out, err = _in_process(argv, capsys, monkeypatch, tmpdir)
    finally:
        if callable(undo):
            undo()
    assert _fmus_state() == fmus_before, "fmus/ was changed"
    assert not list(tmpdir.iterdir()), f"temporary litter: {list(tmpdir.iterdir())}"
    return code, out, err, before


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_hostile_input(case, tmp_path, capsys, monkeypatch, prior_run):
    code, out, err, before = run_case(case, tmp_path, capsys, monkeypatch, prior_run)
    assert code == case.code, (code, out, err)
    line = error_line(code, err)
    for name in case.names:
        assert name in line, (name, line)
    after = _snapshot(tmp_path)
    if not case.ran:           # refused: nothing at all changed (earlier results, others' files, victims)
        assert after == before, {k: (before.get(k), after.get(k)) for k in set(before) | set(after)
                                 if before.get(k) != after.get(k)}


def test_the_table_is_large_and_distinct():
    ids = [c.id for c in CASES]
    assert len(ids) == len(set(ids)) and len(ids) >= 100
    assert {c.argv[0] for c in CASES} >= {"run", "plot", "check", "export-ssp", "sweep", "build"}


# ---------------------------------------------------------------------------- faults while running
FAULTS = [  # misbehaving FMU (tests/faults/fault_fmus.py), exit code, fragments, how the manifest says it ended
    ("exit", FAULT, ("'chaser'", "exit code 7"), "exit"),
    ("segfault", FAULT, ("'chaser'", "SIGSEGV"), "signal"),
    ("nan", FAULT, ("'chaser'",), "error"),
    ("raise", None, ("'chaser'",), "error"),
]


@pytest.mark.parametrize("kind, code, names, how", FAULTS, ids=[f[0] for f in FAULTS])
def test_fmu_fault_keeps_results_and_marks_the_manifest(kind, code, names, how, faulty_fmu, tmp_path,
                                                        capsys, monkeypatch, prior_run):
    case = Case(f"fault-{kind}", ("run", "paper_guidance_only", "--set", "run.orbits=0.5", "--fmu",
                                  f"chaser={faulty_fmu(kind)}", "--no-plot", "--out", "{O}"), names, ran=True)
    got, out, err, before = run_case(case, tmp_path, capsys, monkeypatch, prior_run)
    assert got == code if code is not None else got in (BAD, FAULT), (got, err)
    line = error_line(got, err)
    for name in names:
        assert name in line, (name, line)
    after = _snapshot(tmp_path)
    assert {k: v for k, v in after.items() if not k.startswith("out")} == \
        {k: v for k, v in before.items() if not k.startswith("out")}
    left = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert not [n for n in left if n.startswith(".")], left            # no lock, temporary or staging file
    man = json.loads((tmp_path / "out" / "manifest.json").read_text())
    assert man["finished"] is False and man["error"] and man.get("ended", {}).get("how", "error") == how, man
    rows = (tmp_path / "out" / "results.csv").read_text().splitlines()
    assert len(rows) >= 3 and float(rows[-1].split(",")[0]) >= 1000.0      # rows up to the fault (t = 1500 s)


def test_an_fmu_failing_to_initialise_leaves_the_earlier_run(faulty_fmu, tmp_path, capsys, monkeypatch, prior_run):
    case = Case("fault-init-error", ("run", "paper_guidance_only", "--fmu", f"chaser={faulty_fmu('init_error')}",
                                     "--no-plot", "--out", "{O}"), ("'chaser'", "cannot initialise"), FAULT,
                prior=True)
    test_hostile_input(case, tmp_path, capsys, monkeypatch, prior_run)


def test_a_full_disk_names_the_file_and_marks_the_manifest(tmp_path):
    """RLIMIT_FSIZE stands in for a full disk: no file can grow past 400 kB (EFBIG), above the
    FMUs' binaries (unpacked into TMPDIR) and below results.csv of 3 orbits (about 570 kB)."""
    (tmp_path / "tmpdir").mkdir()

    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (400_000, 400_000))
    e = dict(os.environ, TMPDIR=str(tmp_path / "tmpdir"))
    e.pop("PYTHONWARNINGS", None)
    r = subprocess.run([sys.executable, "-m", "master.cli", "run", "paper_coupled", "--set", "run.orbits=3",
                        "--no-plot", "--out", str(tmp_path / "out")], cwd=ROOT, env=e, capture_output=True,
                       text=True, timeout=LIMIT_S, preexec_fn=limit)
    assert r.returncode == BAD, (r.returncode, r.stderr)
    line = error_line(r.returncode, r.stderr)
    assert "results.csv" in line, line
    man = json.loads((tmp_path / "out" / "manifest.json").read_text())
    assert man["finished"] is False and "results.csv" in man["error"]
    assert (tmp_path / "out" / "results.csv").stat().st_size > 300_000      # the rows written are kept
    assert not list((tmp_path / "tmpdir").iterdir())
    assert not [p for p in (tmp_path / "out").iterdir() if p.name.startswith(".")]


def test_unused_parameters_are_a_warning(tmp_path, capsys, monkeypatch):
    (tmp_path / "s.toml").write_text(TINY + "[parameters.controller]\nk2 = 2\n")
    monkeypatch.chdir(tmp_path)
    assert main(["run", str(tmp_path / "s.toml"), "--no-plot", "--out", str(tmp_path / "out")]) == 0
    err = capsys.readouterr().err
    assert "warning" in err and "[parameters.controller] is not used" in err, err


def test_a_stale_lock_is_recovered_and_a_user_file_is_kept(tmp_path, capsys, monkeypatch):
    out = tmp_path / "out"
    out.mkdir()
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (out / ".orbatt.lock").write_text(f"{dead.pid} {socket.gethostname()}\n")
    (out / "my_picture.png").write_bytes(b"\x89PNG mine")
    (tmp_path / "s.toml").write_text(TINY)
    monkeypatch.chdir(tmp_path)
    assert main(["run", str(tmp_path / "s.toml"), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert f"stale lock of orbatt process {dead.pid}" in err
    assert (out / "my_picture.png").read_bytes() == b"\x89PNG mine"
    assert not (out / ".orbatt.lock").exists() and (out / "results.csv").is_file()


def test_a_planted_link_for_a_sample_folder_is_a_failed_row_and_nothing_outside_is_written(tmp_path):
    """A symlink OUT/runs/0 -> elsewhere: that sample fails naming the link, the campaign goes on."""
    out, victim = tmp_path / "out", tmp_path / "outside"
    (out / "runs").mkdir(parents=True)
    victim.mkdir()
    os.symlink(victim, out / "runs" / "0")
    (tmp_path / "c.toml").write_text(CAMPAIGN + GRID)
    r = orbatt("sweep", tmp_path / "c.toml", "--out", out, "--no-plot", "--no-progress", "--workers", "1",
               cwd=tmp_path, timeout=LIMIT_S)
    assert r.returncode == 0 and "1 failed" in r.stdout, (r.stdout, r.stderr)
    assert not list(victim.iterdir())
    rows = (out / "runs.csv").read_text().splitlines()
    assert any(ln.startswith("0,") and "leads outside" in ln for ln in rows), rows


def test_export_ssp_force_replaces_a_planted_link_not_its_target(tmp_path, capsys, monkeypatch):
    victim = tmp_path / "victim.txt"
    victim.write_text("not orbatt's\n")
    os.symlink(victim, tmp_path / "x.ssp")
    monkeypatch.chdir(tmp_path)
    assert main(["export-ssp", "paper_coupled", str(tmp_path / "x.ssp"), "--force"]) == 0
    assert victim.read_text() == "not orbatt's\n" and not (tmp_path / "x.ssp").is_symlink()


def test_a_forged_manifest_cannot_make_the_lock_or_paths_outside_orbatts(tmp_path):
    """files: the lock, a staging folder, '..' and absolute paths are never counted as orbatt's."""
    from master.output.folder import OutputFolder
    (tmp_path / "manifest.json").write_text(json.dumps({"files": [".orbatt.lock", ".orbatt-stage-x/a", "../v",
                                                                  "/etc/passwd", "results.csv"]}))
    with OutputFolder(tmp_path) as folder:
        assert folder.owned == {"results.csv"}
