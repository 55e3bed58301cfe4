"""``orbatt`` — the project's one command line tool.

    orbatt scenarios                  list the shipped scenarios (and campaigns)
    orbatt init NAME [PATH]           copy a shipped scenario or campaign to edit
    orbatt build [--out DIR]          build the FMUs (a checkout's fmus/, else the user's cache, or DIR)
    orbatt run SCENARIO [options]     run a scenario, write CSV, manifest, figures
    orbatt plot OUT_DIR               (re)draw the figures of a finished run
    orbatt compare RUN_A RUN_B [...]  two or more run folders side by side (table, CSV, figures)
    orbatt check FMU [--role ROLE] [--static]  check an FMU (role contract, fmpy validation; --static: never run it)
    orbatt sweep CAMPAIGN [options]   run a Monte Carlo or grid campaign on Dask
    orbatt export-ssp SCENARIO OUT.ssp  the coupled fixed-step system as an SSP 1.0 archive

Exit codes (docs/output_folder.md): 0 ok, 1 bad input, 2 usage, 3 FMU fault (an FMU
crashed, hung past --fmi-timeout, returned fmi2Fatal or a non-finite value),
130 interrupted (SIGINT, Ctrl-C), 143 terminated (SIGTERM).
"""
import argparse
import contextlib
import json
import os
import signal
import sys
import textwrap
from pathlib import Path
from types import FrameType
from typing import Any, NoReturn, Optional, Sequence

from orbatt_core import CoreError
from orbatt_core.interfaces import ROLES

from .api import execute, load, parse_fmu_overrides, resolve_scenario
from .config.formation import check_chaser_name
from .config.locate import campaign_dir, find_campaign, known_campaigns, known_scenarios, scenario_dir
from .config.mission import Mission, write_pinned_scenario
from .config.sections import ALGORITHMS
from .errors import EXIT_BAD_INPUT, EXIT_INTERRUPTED, EXIT_TERMINATED, EXIT_USAGE, OrbattError, Terminated
from .version import __version__
from .fmi.build import MODELS, build_all, compile_bytecode, fmu_dir, user_fmu_dir
from .fmi.exchange import library
from .output.campaign_plots import MACHINE_METRICS
from .output.compare import default_out, read_runs, write_compare
from .output.folder import OutputFolder, write_figures
from .output.formation_plots import draw_formation_folder, formation_chasers
from .output.plots import check_run_folder, plot_run
from .output.run_folder import MANIFEST_JSON


def _cmd_build(args: argparse.Namespace) -> int:
    """``orbatt build``: the FMUs into --out DIR (replacing only FMUs orbatt wrote there), else into
    the checkout's fmus/ or the user's cache; then the master's exchange library and bytecode."""
    unknown = [m for m in args.models if m not in MODELS]
    if unknown:
        raise OrbattError(f"no model {', '.join(unknown)} (models: {', '.join(MODELS)})")
    dest = Path(args.out) if args.out else fmu_dir()
    if args.out and dest.exists() and not dest.is_dir():
        raise OrbattError(f"--out {args.out}: exists and is not a folder")
    mine = bool(args.out) or user_fmu_dir()      # --out DIR, ORBATT_FMU_DIR: the user's folder
    build_all(dest=dest, models=args.models or MODELS, force=args.force, replace_changed=not mine)
    if args.out:
        return 0
    print(f"master's FMI exchange: {library()[1]}")
    compile_bytecode()
    return 0


def _description(path: Path) -> str:
    """The ``description`` of a scenario or campaign file (empty when it has none or cannot be read)."""
    from .config.scenario import tomllib
    try:
        value = tomllib.loads(path.read_text(encoding="utf-8")).get("description", "")
    except Exception:     # a shipped file is valid; a damaged installation only loses its description
        return ""
    return str(value)


def _cmd_scenarios(args: argparse.Namespace) -> int:
    """``orbatt scenarios``: each shipped scenario (with --campaigns: each campaign), one line each."""
    folder, names = (campaign_dir(), known_campaigns()) if args.campaigns else (scenario_dir(), known_scenarios())
    width = max((len(n) for n in names), default=0)
    for n in names:
        print(f"{n:{width}s}  {_description(folder / f'{n}.toml')}".rstrip())
    return 0


def _cmd_init(args: argparse.Namespace) -> int:
    """``orbatt init NAME [PATH]``: a copy of a shipped scenario (or campaign) to edit; never overwrites."""
    if args.name in known_scenarios():
        src = scenario_dir() / f"{args.name}.toml"
    elif args.name in known_campaigns():
        src = campaign_dir() / f"{args.name}.toml"
    else:
        raise OrbattError(f"init {args.name}: not a shipped scenario or campaign (scenarios: "
                          f"{', '.join(known_scenarios())}; campaigns: {', '.join(known_campaigns())})")
    dest = Path(args.path) if args.path else Path(f"{args.name}.toml")
    if dest.is_dir():
        dest = dest / f"{args.name}.toml"
    if dest.exists() or dest.is_symlink():
        raise OrbattError(f"init: {dest} exists; it is never overwritten (give another PATH)")
    if dest.suffix != ".toml":
        raise OrbattError(f"init: {dest}: a scenario file ends in .toml")
    data = src.read_bytes()
    with open(dest, "xb") as f:       # x: never replaces a file made in between
        f.write(data)
    print(f"wrote {dest} (a copy of {args.name}); run it with: orbatt run {dest}")
    return 0


def _fmi_timeout(value: str) -> float:
    """argparse type of --fmi-timeout: seconds > 0."""
    try:
        x = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seconds, got {value!r}") from None
    if not x > 0:
        raise argparse.ArgumentTypeError(f"must be > 0 s, got {value}")
    return x


def _say(msg: str) -> None:
    """A one-line note on stderr (e.g. an FMU built on first use)."""
    print(f"orbatt: {msg}", file=sys.stderr)


def _cmd_run(args: argparse.Namespace) -> int:
    """``orbatt run``: load the mission once, check the options, run it supervised, pin, print."""
    scen = resolve_scenario(args.scenario)
    mission = load(scen, args.set, args.algorithm)
    for w in mission.warnings:
        _say(f"warning: {w}")
    fmus = parse_fmu_overrides(args.fmu)
    out = Path(args.out) if args.out else Path("out") / scen.stem
    if args.pin:
        _check_pin(args.pin, args.backend, mission)
    # the simulation runs in a supervised child process (master.engine.supervise), as master.run's
    m = execute(mission, out, fmus, args.backend, args.fmi_timeout, _say,
                progress=not args.no_progress and sys.stderr.isatty() or args.progress, plot=not args.no_plot)
    if args.pin:
        pinned = {inst: (f["path"], f["sha256"]) for inst, f in m.get("fmus", {}).items()}
        print(f"pinned scenario: {write_pinned_scenario(mission, pinned, args.pin)}")
    _print_run(out, m)
    return 0


def _check_pin(pin: str, backend: str, mission: Mission) -> None:
    """Refuse ``--pin FILE`` before the run: with the core back end, an existing FILE, a formation."""
    if backend != "fmi":
        raise OrbattError(f"--pin {pin}: needs --backend fmi (the core back end runs no FMUs)")
    if Path(pin).exists() or Path(pin).is_symlink():
        raise OrbattError(f"--pin {pin}: exists; give a new file name (it is never overwritten)")
    if mission.formation:
        raise OrbattError(f"--pin {pin}: pinning a formation ([[chasers]]) is not implemented")


def _print_run(out: Path, m: dict[str, Any]) -> None:
    """The lines ``orbatt run`` prints about a finished run (its manifest ``m``)."""
    s = m.get("summary", {})
    if m.get("chasers"):        # a formation: each chaser's files are in its own folder
        names = list(m["chasers"])
        print(f"results in {out}/: the formation's manifest.json" + (" and figures" if m.get("figures") else "")
              + f"; each chaser's results.csv, events.csv, manifest.json"
              + (" and figures" if m.get("figures") else "") + f" in {out}/<chaser>/ ({', '.join(names)})")
    else:
        print(f"results in {out}/ (results.csv, events.csv, manifest.json"
              + (", figures" if m.get("figures") else "") + ")")
    print(f"simulated {s.get('simulated_time_s', 0):.0f} s in {m['wall_time_s']:.1f} s wall "
          f"({s.get('sim_seconds_per_wall_second') or 0:.0f}x real time); "
          f"firings {s.get('firings')}, "
          + (f"failed checks {s.get('failed_checks')}, " if m.get("algorithm") == "paper" else "")
          + f"ΔV {s.get('delta_v_m_s', 0):.4f} m/s")
    if "delta_v_commanded_m_s" in s:     # thruster errors (docs/thruster_errors.md)
        print(f"thruster errors: ΔV commanded {s['delta_v_commanded_m_s']:.4f} m/s, "
              f"{s['firings_below_min_impulse']} firings below the minimum impulse bit not fired, "
              f"actual ΔV up to {s['max_thrust_error_deg']:.2f}° from the command")
    if "final_rel_pos_m" in s:
        conv = s.get("convergence_orbit")
        slot = "" if abs(s["final_slot_error_m"] - s["final_rel_pos_m"]) < 1e-6 else \
            f", {s['final_slot_error_m']:.3f} m from the formation slot"
        print(f"final |relative position| {s['final_rel_pos_m']:.3f} m{slot}; "
              + (f"within {s['converged_below_m']:g} m of the slot from orbit {conv:.2f} on" if conv is not None
                 else f"not within {s['converged_below_m']:g} m of the slot"))
    for name, c in (s.get("chasers") or {}).items():   # a formation: results in out/<chaser>/
        conv = c.get("convergence_orbit")
        print(f"  {out / name}: {c['final_slot_error_m']:.3f} m from its slot, "
              + (f"within {c['converged_below_m']:g} m from orbit {conv:.2f} on" if conv is not None
                 else f"not within {c['converged_below_m']:g} m")
              + f"; firings {c['firings']}, ΔV {c['delta_v_m_s']:.4f} m/s")


def _cmd_plot(args: argparse.Namespace) -> int:
    d = Path(args.out_dir)
    chasers = formation_chasers(d)
    if chasers is not None:
        return _plot_formation(d, chasers)
    check_run_folder(d)
    with OutputFolder(d, option="OUT_DIR", report=lambda line: print(line, file=sys.stderr)) as folder:
        names = write_figures(folder, lambda stage: plot_run(d, dest=stage, progress=sys.stderr.isatty()))
        man = json.loads(folder.read_bytes(MANIFEST_JSON)) if folder.exists(MANIFEST_JSON) else {}
        man["figures"] = [str(d / n) for n in names]
        folder.owned.add(MANIFEST_JSON)
        folder.write_manifest(man)
    for n in names:
        print(d / n)
    return 0


def _plot_formation(d: Path, chasers: Sequence[str]) -> int:
    """``orbatt plot`` of a formation's folder: each chaser's figures, then the formation's."""
    for name in chasers:
        try:
            check_chaser_name(name)
        except ValueError as exc:
            raise OrbattError(f"{d / 'manifest.json'}: chasers: {exc}") from None
        check_run_folder(d / name)
    say = lambda line: print(line, file=sys.stderr)   # noqa: E731
    with contextlib.ExitStack() as stack:
        top = stack.enter_context(OutputFolder(d, option="OUT_DIR", report=say))
        folders = {n: stack.enter_context(OutputFolder(d / n, option=f"OUT_DIR (chaser {n})", report=say))
                   for n in chasers}
        paths = draw_formation_folder(top, folders, progress=sys.stderr.isatty())
        man = json.loads(top.read_bytes(MANIFEST_JSON))
        man["figures"] = paths
        top.owned.add(MANIFEST_JSON)
        top.write_manifest(man)
    for p in paths:
        print(p)
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    """``orbatt compare``: the runs' summaries side by side (printed, compare.csv) and overlaid figures."""
    labels = [x.strip() for x in args.labels.split(",")] if args.labels is not None else None
    runs = read_runs(args.runs, labels)
    out = Path(args.out) if args.out else default_out(runs)
    text, files = write_compare(runs, out, plot=not args.no_plot, option="--out" if args.out else "--out (default)",
                                report=_say)
    print(text)
    print(f"differences: each run minus the first ({runs[0].label}); written to {out}/: "
          + ", ".join(p.name for p in files))
    return 0


def _cmd_check(args: argparse.Namespace) -> int:
    # fmpy (and the FMI wrapper on it) is loaded by the commands that open FMUs only
    from fmpy.validation import validate_fmu
    from .fmi.contracts import check_fmu_file
    from .fmi.fmu import read_description
    from .fmi.pitfalls import pythonfmu_warnings, smoke_instantiate
    path = Path(args.fmu)
    read_description(path)       # check_archive first: bounded, confined, refused before anything is read
    if not args.static:
        print(f"{path}: note: this check loads and runs the FMU's code (instantiates it in a fresh Python "
              f"process); `orbatt check --static` never executes it (docs/security.md)")
    problems = [f"fmpy validation: {p}" for p in validate_fmu(str(path))]
    role, role_problems = check_fmu_file(path, args.role)
    if args.role is None:
        print(f"{path}: best-matching role: {role}")
    problems += [f"role '{role}': {p}" for p in role_problems]
    for w in pythonfmu_warnings(path, python_check=False):
        print(f"{path}: warning: {w}")
    if not args.static:      # runs the FMU's code: does its binary load and initialise?
        ok, detail = smoke_instantiate(path, timeout=args.fmi_timeout)
        if not ok:
            hint = " (numpy is not importable by the embedded interpreter)" if "numpy" in detail else ""
            problems.append(f"instantiating and initialising it in a fresh Python process failed{hint}: {detail}")
    if problems:
        for p in problems:
            print(f"{path}: {p}")
        more = f" (and {len(problems) - 1} more problem(s), listed above)" if len(problems) > 1 else ""
        print(f"orbatt: error: {path}: {problems[0]}{more}", file=sys.stderr)
        return 1
    how = "read statically (nothing executed)" if args.static else "instantiated in a fresh process"
    print(f"{path}: OK: passes fmpy validation and the '{role}' role contract, {how}")
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    cap = 4 * (os.cpu_count() or 1)      # local worker processes: more than this only compete for the CPUs
    if args.workers is not None and not 1 <= args.workers <= cap:
        raise OrbattError(f"--workers {args.workers}: must be between 1 and {cap} (4 x the {os.cpu_count()} "
                          f"CPUs of this machine); use --scheduler for a larger cluster")
    from .campaign.cluster import apply_tls_options
    from .campaign.sweep import run_sweep
    camp = find_campaign(args.campaign) or Path(args.campaign)
    out = Path(args.out) if args.out else Path("out") / camp.stem
    apply_tls_options(args.scheduler, args.tls_ca_file, args.tls_cert, args.tls_key)
    res = run_sweep(camp, out, workers=args.workers, scheduler=args.scheduler,
                    sample_time_limit_s=args.sample_time_limit,
                    progress=not args.no_progress and sys.stderr.isatty() or args.progress,
                    plot=not args.no_plot, retry_failed=args.retry_failed,
                    report=lambda msg: print(msg, file=sys.stderr), samples=args.samples, overrides=args.set)
    print(f"{res['finished']} of {res['total']} samples finished ({res['ran']} run now, {res['skipped']} "
          f"skipped as already finished), {res['failed']} failed; {res['wall_time_s']:.1f} s wall")
    print(f"results in {out}/ (runs.csv, summary.csv, campaign.json, runs/<index>/"
          + (", plots/" if res.get("figures") else "") + ")")
    for m, st in res["summary"].items():
        print(f"  {m:34s} {_metric_line(m, st)}")
    return 0


def _metric_line(metric: str, st: dict[str, Any]) -> str:
    """A campaign metric's statistics on the console: a convergence metric starts with the share
    of the runs that converged (the statistics are those of the converged ones, with their n);
    the machine's (wall and CPU time) say they get no figure."""
    n, missing = st["n"], st["missing"]
    base = metric.rsplit(".", 1)[-1]
    stats = (f"mean {st['mean']:.6g}  p5 {st['p5']:.6g}  p50 {st['p50']:.6g}  p95 {st['p95']:.6g}  (n={n})"
             if n else "no value")
    if base.startswith("convergence_"):
        total = n + missing
        share = f"{n / total:.0%}" if total else "-"
        return f"converged in {n} of {total} runs ({share}); of those: {stats}"
    note = "  [of the machine: in runs.csv, not plotted]" if base in MACHINE_METRICS else ""
    return stats + (f", {missing} without a value" if missing else "") + note


def _cmd_export_ssp(args: argparse.Namespace) -> int:
    from .interop.ssp import export_ssp    # reads modelDescription.xml with fmpy, loaded for this command only
    info = export_ssp(resolve_scenario(args.scenario), Path(args.out), overrides=args.set,
                      fmu_overrides=parse_fmu_overrides(args.fmu), report=_say, force=args.force)
    print(f"wrote {info['path']}: {len(info['fmus'])} components, {info['n_steps']} steps of "
          f"{info['step_size']:g} s (0 to {info['stop_time']:g} s), parameter set '{info['parameter_set']}'")
    for inst, names in info["skipped_parameters"].items():
        print(f"  {inst}: FMU has no parameter(s) {', '.join(names)} (not exported)")
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse with usage errors as one line naming the sub-command (exit code 2)."""

    def error(self, message: str) -> "NoReturn":
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def make_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="orbatt",
        description="Coupled orbit and attitude control of spacecraft as a co-simulation of "
                    "FMI 2.0 FMUs (Lennox 2003). Start with: orbatt run paper_coupled",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="Scenarios are TOML files: `orbatt scenarios` lists the shipped ones, `orbatt init NAME` "
               "copies one to edit. Docs: docs/README.md of the source, or the README.")
    p.add_argument("--version", action="version", version=f"orbatt {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    add = sub.add_parser

    def add_parser(name: str, **kw: Any) -> _Parser:     # each sub-command's parser is its args' _parser
        sp = add(name, **kw)
        sp.set_defaults(_parser=sp)
        return sp
    sub.add_parser = add_parser      # type: ignore[method-assign]
    _add_scenarios(sub)
    _add_init(sub)
    _add_build(sub)
    _add_run(sub)
    _add_plot(sub)
    _add_compare(sub)
    _add_check(sub)
    _add_sweep(sub)
    _add_export_ssp(sub)
    return p


def _add_scenarios(sub: "argparse._SubParsersAction[_Parser]") -> None:
    """The ``orbatt scenarios`` sub-command."""
    sc = sub.add_parser("scenarios", help="list the shipped scenarios, one line each (--campaigns: the campaigns)",
                        description="List the scenarios shipped with orbatt, one line each: the name to give "
                                    "`orbatt run` and `orbatt init`, and what it simulates.")
    sc.add_argument("--campaigns", action="store_true", help="list the shipped campaigns (orbatt sweep) instead")
    sc.set_defaults(func=_cmd_scenarios)


def _add_init(sub: "argparse._SubParsersAction[_Parser]") -> None:
    """The ``orbatt init`` sub-command."""
    i = sub.add_parser("init", help="copy a shipped scenario (or campaign) as a starting point to edit",
                       description="Copy the shipped scenario or campaign NAME to PATH (default: ./NAME.toml; "
                                   "a folder: PATH/NAME.toml) to edit. An existing file is never overwritten. "
                                   "A scenario's [fmus] paths are relative to its own file.")
    i.add_argument("name", metavar="NAME", help="a shipped scenario or campaign (see `orbatt scenarios`)")
    i.add_argument("path", metavar="PATH", nargs="?", help="the new file (default: ./NAME.toml)")
    i.set_defaults(func=_cmd_init)


def _add_build(sub: "argparse._SubParsersAction[_Parser]") -> None:
    """The ``orbatt build`` sub-command."""
    b = sub.add_parser("build", help="build the FMUs (only what changed); --out DIR: into a folder for other tools",
                       description="Build the project's FMUs from their sources with pythonfmu; an FMU whose "
                                   "sources did not change is left as it is. Without --out they go where "
                                   "`orbatt run` takes them: a source checkout's fmus/, else the user's cache "
                                   "($ORBATT_CACHE, else ~/.cache/orbatt; $ORBATT_FMU_DIR overrides both); this "
                                   "also compiles the master's exchange library. --out DIR writes <Model>.fmu "
                                   "(and its <Model>.fmu.sha256 stamp) into DIR, to take into other FMI tools.")
    b.add_argument("models", nargs="*", help="models to build (default: all)")
    b.add_argument("--out", metavar="DIR", help="write the FMUs into DIR (created if missing); an FMU there "
                   "that orbatt did not write, or that was changed since, is not replaced without --force")
    b.add_argument("--force", action="store_true", help="rebuild even when up to date")
    b.set_defaults(func=_cmd_build)


def _add_run(sub: "argparse._SubParsersAction[_Parser]") -> None:
    """The ``orbatt run`` sub-command."""
    r = sub.add_parser("run", help="run a scenario and write results.csv, events.csv, manifest.json and figures",
                       description="Run a scenario. SCENARIO is a TOML file or the name of a shipped one "
                                   "(e.g. paper_coupled; `orbatt scenarios` lists them).")
    r.add_argument("scenario", metavar="SCENARIO")
    r.add_argument("--out", metavar="DIR", help="output folder (default: out/<scenario>)")
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario value, e.g. --set run.orbits=2 --set guidance.k_n=0.1")
    r.add_argument("--algorithm", choices=list(ALGORITHMS), help="master algorithm (default: the scenario's)")
    r.add_argument("--fmu", action="append", default=[], metavar="INSTANCE=PATH",
                   help="use another FMU for one instance, e.g. --fmu chaser=my_orbit.fmu; "
                        "PATH@sha256:HEX refuses a file with another SHA-256")
    r.add_argument("--pin", metavar="FILE", help="after the run, write a copy of the scenario (with --set "
                   "applied) that pins every FMU it ran to its SHA-256, to repeat the run with the same binaries")
    r.add_argument("--backend", choices=["fmi", "core"], default="fmi",
                   help="fmi: run the FMUs (default); core: call the physics core directly (reference)")
    r.add_argument("--fmi-timeout", type=_fmi_timeout, metavar="SECONDS",
                   help="stop the run when one FMI call lasts longer (default: the scenario's "
                        "run.fmi_call_timeout_s, 60 s)")
    r.add_argument("--no-plot", action="store_true", help="do not draw figures")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    r.add_argument("--progress", action="store_true", help="show the progress bar even when not on a terminal")
    r.set_defaults(func=_cmd_run)


def _add_plot(sub: "argparse._SubParsersAction[_Parser]") -> None:
    """The ``orbatt plot`` sub-command."""
    pl = sub.add_parser("plot", help="draw the figures of a run folder",
                        description="(Re)draw the PNG figures of a run from its results.csv, events.csv and "
                                    "manifest.json (OUT_DIR: the --out folder of an `orbatt run`; for a "
                                    "formation, its top folder: every chaser's figures and the formation's).")
    pl.add_argument("out_dir", metavar="OUT_DIR")
    pl.set_defaults(func=_cmd_plot)


def _add_compare(sub: "argparse._SubParsersAction[_Parser]") -> None:
    """The ``orbatt compare`` sub-command."""
    c = sub.add_parser(
        "compare", help="compare two or more run folders: summaries side by side, overlaid figures",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description=textwrap.fill(
            "Compare finished runs: print their summaries side by side (final distance, convergence orbit, "
            "ΔV, firings, failed checks, ...) with each run's difference to the first, and the scenario "
            "values that differ between them; write that table as compare.csv and overlay the key figures "
            "(distance to the target, ΔV so far, pointing error at the checks, wheel momentum, the "
            "R-bar/V-bar view) as compare_*.png.", width=88),
        epilog="example:\n"
               "  orbatt run paper_coupled\n"
               "  orbatt run paper_coupled_pd\n"
               "  orbatt compare out/paper_coupled out/paper_coupled_pd --labels Lyapunov,PD\n\n"
               "RUN is the --out folder of an `orbatt run`. For a formation, give the chaser folders\n"
               "(OUT/<chaser>). The first RUN is the reference of the differences.")
    c.add_argument("runs", nargs="+", metavar="RUN", help="run folders (at least two)")
    c.add_argument("--out", metavar="DIR", help="where to write compare.csv, compare.json and the figures "
                   "(default: out/compare/<label>_vs_<label>; never inside a run's folder)")
    c.add_argument("--labels", metavar="A,B,...", help="names of the runs in the table and legends, "
                   "comma-separated, one per RUN (default: the folder names)")
    c.add_argument("--no-plot", action="store_true", help="write the table only, no figures")
    c.set_defaults(func=_cmd_compare)


def _add_check(sub: "argparse._SubParsersAction[_Parser]") -> None:
    """The ``orbatt check`` sub-command."""
    c = sub.add_parser("check", help="check an FMU: fmpy validation and a role contract",
                       description="Check an FMU: its archive (size, member paths), fmpy's validation of "
                                   "modelDescription.xml, a role contract and the pythonfmu pitfalls. By "
                                   "default it also instantiates the FMU in a fresh Python process, which "
                                   "runs the FMU's code; --static never executes it (docs/security.md).")
    c.add_argument("fmu", metavar="FMU")
    c.add_argument("--static", action="store_true",
                   help="never execute the FMU: read and validate modelDescription.xml and the archive only")
    c.add_argument("--role", choices=list(ROLES),
                   help="role to check against (default: infer the best match)")
    c.add_argument("--fmi-timeout", type=_fmi_timeout, default=60.0, metavar="SECONDS",
                   help="limit on instantiating and initialising the FMU (default 60 s)")
    c.set_defaults(func=_cmd_check)


def _add_sweep(sub: "argparse._SubParsersAction[_Parser]") -> None:
    """The ``orbatt sweep`` sub-command."""
    sw = sub.add_parser("sweep", help="run a Monte Carlo or grid campaign of a scenario on Dask",
                        description="Run a campaign file (TOML, see docs/sweep.md): samples of one scenario "
                                    "with dispersed or gridded parameters, in parallel on dask.distributed. "
                                    "Writes OUT/runs.csv (one row per sample, as each finishes), "
                                    "OUT/summary.csv, OUT/plots/ and OUT/runs/<index>/. Rerunning into the "
                                    "same OUT skips the samples already finished.")
    sw.add_argument("campaign", metavar="CAMPAIGN", help="campaign TOML file, or the name of a shipped one "
                    "(`orbatt scenarios --campaigns`)")
    sw.add_argument("--out", metavar="DIR", help="output folder (default: out/<campaign>)")
    sw.add_argument("--workers", type=int, metavar="N",
                    help="worker processes of the local cluster (default: the number of CPUs)")
    sw.add_argument("--scheduler", metavar="ADDRESS",
                    help="use a running dask scheduler (e.g. tls://host:8786) instead of a local cluster")
    sw.add_argument("--tls-ca-file", metavar="PEM", help="CA certificate(s) of a tls:// scheduler "
                    "(default: distributed.comm.tls.ca-file of the Dask configuration; docs/security.md)")
    sw.add_argument("--tls-cert", metavar="PEM", help="this client's certificate (default: distributed.comm.tls.client.cert)")
    sw.add_argument("--tls-key", metavar="PEM", help="this client's private key (default: distributed.comm.tls.client.key)")
    sw.add_argument("--samples", type=int, metavar="N",
                    help="random draws (per grid point) instead of the campaign file's samples")
    sw.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="override a scenario value in every sample, e.g. --set run.orbits=2")
    sw.add_argument("--retry-failed", action="store_true", help="run again the samples that failed before")
    sw.add_argument("--sample-time-limit", type=_fmi_timeout, metavar="SECONDS",
                    help="stop a sample that runs longer (it is recorded as failed, the campaign goes on)")
    sw.add_argument("--no-plot", action="store_true", help="do not draw the campaign figures")
    sw.add_argument("--no-progress", action="store_true", help="no progress bar")
    sw.add_argument("--progress", action="store_true", help="show the progress bar even when not on a terminal")
    sw.set_defaults(func=_cmd_sweep)


def _add_export_ssp(sub: "argparse._SubParsersAction[_Parser]") -> None:
    """The ``orbatt export-ssp`` sub-command."""
    e = sub.add_parser("export-ssp", help="export a coupled scenario as an SSP 1.0 archive for other FMI masters",
                       description="Write SCENARIO's coupled fixed-step system (orbits, guidance, attitude, "
                                   "controller, thrust gate) as an SSP 1.0 archive: SystemStructure.ssd with "
                                   "connections, parameter values and the default experiment, and the FMUs in "
                                   "resources/. Runs in ecos (ecospy) and libcosim (libcosimpy); see "
                                   "docs/other_tools.md.")
    e.add_argument("scenario", metavar="SCENARIO")
    e.add_argument("out", metavar="OUT.ssp")
    e.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario value, e.g. --set run.orbits=2")
    e.add_argument("--fmu", action="append", default=[], metavar="INSTANCE=PATH",
                   help="use another FMU for one instance (target, chaser, guidance, attitude, controller, gate)")
    e.add_argument("--force", action="store_true",
                   help="replace OUT.ssp even when it is not an archive orbatt export-ssp wrote")
    e.set_defaults(func=_cmd_export_ssp)


def _terminate(signum: int, frame: Optional[FrameType]) -> NoReturn:
    raise Terminated()


def main(argv: Optional[Sequence[str]] = None) -> int:
    """The ``orbatt`` console script; returns the exit code."""
    parser = make_parser()
    args, extra = parser.parse_known_args(argv)
    if extra:      # an unknown option of a sub-command: its own parser names its --help
        sub = getattr(args, "_parser", None) or parser
        sub.error(f"unrecognized arguments: {' '.join(extra)}")
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_USAGE
    from .fmi.fmu import install_exit_workaround   # fmpy, loaded once a command line has parsed
    install_exit_workaround()   # pythonfmu 0.7 exit-time fault (see release_pythonfmu_states)
    try:
        signal.signal(signal.SIGTERM, _terminate)   # finally blocks run: files closed, lock released
    except ValueError:                              # not the main thread
        pass
    try:
        return args.func(args)
    except (OrbattError, CoreError) as exc:     # CoreError: bad input met by the core back end
        print(f"orbatt: error: {exc}", file=sys.stderr)
        return exc.exit_code if isinstance(exc, OrbattError) else EXIT_BAD_INPUT
    except Terminated:
        print("orbatt: terminated (SIGTERM); results written so far are kept", file=sys.stderr)
        return EXIT_TERMINATED
    except BrokenPipeError:      # stdout closed early (orbatt scenarios | head): nothing more to say
        with contextlib.suppress(OSError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except OSError as exc:       # a file or folder the user named cannot be read or written
        name = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        print(f"orbatt: error: {name}{exc.strerror or exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("orbatt: interrupted; results written so far are kept", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
