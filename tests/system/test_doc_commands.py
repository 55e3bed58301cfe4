"""Every ``orbatt`` command shown in the README and the docs is checked, so none of them rots
and every relative link of the Markdown pages resolves.

Commands are taken from the fenced code blocks marked ``sh``, ``bash``, ``shell`` or
``console`` (there only the ``$ `` lines) and from indented code blocks of README.md,
docs/*.md and benchmarks/README.md; a line continued by ``\\`` is one command, ``&&``, ``;``
and ``|`` separate commands, and ``#`` starts a comment. ``text`` blocks are synopses and
output, not commands. The other programs of a block (``python3 -m venv``, ``pip``, ``apt-get``,
``dask``, ``ecos``) are not run here: the set-up lines are what ``.ci/run`` runs, and the
other tools' lines have their own tests (tests/interop/test_non_python_host.py).

Each command

(a) parses with the real parser, ``master.cli.make_parser()`` (no unknown option, valid
    choices), and every scenario, campaign, FMU and run folder it names exists: a shipped
    scenario, a file of the repository, or a file an earlier command of the same block
    creates (``init``, ``build --out``, ``run``, ``export-ssp``);
(b) is run, block by block in the block's order, in a temporary folder in a subprocess
    (``sys.executable -m master.cli ...``), and must exit 0 — except the sub-commands in
    ``PARSE_ONLY`` and those naming ``EXTERNAL_FILES``, for the reason given there. A ``run`` gets ``--set run.orbits=0.3
    --no-plot`` appended (the results are not the point here, that the command works is),
    except the README's quick start, ``orbatt run paper_coupled``, which runs as written,
    figures included (about 10 s).

(b) is ``long`` (the README's test line leaves it out; ``.ci/run`` runs it after).
"""
from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOC_FILES = sorted([ROOT / "README.md", ROOT / "benchmarks" / "README.md", *(ROOT / "docs").glob("*.md")])
LINKED_FILES = sorted({*DOC_FILES, ROOT / "CHANGELOG.md", *(ROOT / "docs").rglob("*.md")})
SHELL_LANGS = {"sh", "bash", "shell", "console"}

#: Sub-commands checked by (a) only, with the reason they are not run here.
PARSE_ONLY = {
    "sweep": "starts a Dask cluster (local or remote) and runs a campaign of many samples; "
             "tests/sweep runs campaigns",
}
#: Files a block names that no orbatt command of it creates, with where they come from.
EXTERNAL_FILES = {
    ("docs/write_an_fmu.md", "MyOrbit.fmu"):
        "built by the block's `python -m pythonfmu build` from the page's my_orbit.py; "
        "tests/fmus/test_write_an_fmu_docs.py builds and checks it",
}
#: The README's quick start: run as written.
AS_WRITTEN = {("README.md", ("run", "paper_coupled"))}
SHORTEN = ["--set", "run.orbits=0.3", "--no-plot"]

pytestmark = pytest.mark.system


@dataclass
class Command:
    doc: str            # path relative to ROOT
    line: int           # 1-based line of the command in the page
    block: int          # 1-based line of the block's opening
    argv: list[str]     # after "orbatt"

    def __str__(self) -> str:
        return f"{self.doc}:{self.line}: orbatt {shlex.join(self.argv)}"


@dataclass
class Block:
    doc: str
    line: int
    commands: list[Command] = field(default_factory=list)

    @property
    def id(self) -> str:
        return f"{self.doc}:{self.line}"


_FENCE = re.compile(r"^(\s*)(`{3,}|~{3,})\s*([\w+-]*)")


def _code_blocks(text: str):
    """(first line, language, [(line number, line)]) of every fenced and indented code block."""
    lines = text.splitlines()
    i, prev_blank = 0, True
    while i < len(lines):
        m = _FENCE.match(lines[i])
        if m:
            start, lang, body, j = i + 1, m.group(3).lower(), [], i + 1
            while j < len(lines) and not lines[j].strip().startswith(m.group(2)):
                body.append((j + 1, lines[j]))
                j += 1
            yield start, lang, body
            i, prev_blank = j + 1, False
            continue
        if prev_blank and lines[i].startswith("    ") and lines[i].strip():
            start, body = i + 1, []
            while i < len(lines) and (lines[i].startswith("    ") or not lines[i].strip()):
                body.append((i + 1, lines[i]))
                i += 1
            yield start, "indented", body
            prev_blank = False
            continue
        prev_blank = not lines[i].strip()
        i += 1


def _commands_of(doc: str, lang: str, body) -> list[tuple[int, list[str]]]:
    out = []
    logical: list[tuple[int, str]] = []
    pending, first = "", 0
    for n, raw in body:
        s = raw.strip()
        if lang == "console":
            if not pending and not s.startswith("$ "):
                continue
            s = s[2:] if not pending else s
        if not pending:
            first = n
        if s.endswith("\\"):
            pending += s[:-1] + " "
            continue
        logical.append((first, pending + s))
        pending = ""
    for n, s in logical:
        if lang == "indented" and not re.match(r"(\S*/)?orbatt\s", s):
            continue      # an indented block of other text (a diagram, an error message)
        try:
            words = shlex.split(s, comments=True)
        except ValueError:
            continue
        seg: list[str] = []
        for w in words + ["&&"]:
            if w in ("&&", ";", "|", "||"):
                if seg and (seg[0] == "orbatt" or seg[0].endswith("/orbatt")):
                    out.append((n, seg[1:]))
                seg = []
            else:
                seg.append(w)
    return out


def doc_blocks() -> list[Block]:
    blocks = []
    for path in DOC_FILES:
        doc = path.relative_to(ROOT).as_posix()
        for start, lang, body in _code_blocks(path.read_text(encoding="utf-8")):
            if lang not in SHELL_LANGS and lang != "indented":
                continue
            cmds = [Command(doc, n, start, argv) for n, argv in _commands_of(doc, lang, body)]
            if cmds:
                blocks.append(Block(doc, start, cmds))
    return blocks


BLOCKS = doc_blocks()
COMMANDS = [c for b in BLOCKS for c in b.commands]


def test_the_docs_show_commands_and_the_readme_fits_one_screen():
    """The extraction finds the README's commands (a guard against a parser that finds none)."""
    readme = [c for c in COMMANDS if c.doc == "README.md"]
    assert ["run", "paper_coupled"] in [c.argv for c in readme], readme
    assert ["build"] in [c.argv for c in readme], readme
    assert len(COMMANDS) >= 20, COMMANDS
    assert len((ROOT / "README.md").read_text(encoding="utf-8").splitlines()) <= 200


# ---------------------------------------------------------------- (a) parse and names

def _parse(argv):
    from master.cli import make_parser
    parser = make_parser()
    try:
        args, extra = parser.parse_known_args(argv)
    except SystemExit as exc:
        if exc.code == 0 and argv and argv[0] in ("--version", "-V", "--help", "-h"):
            return None
        raise AssertionError(f"does not parse (exit {exc.code})") from None
    assert not extra, f"unknown arguments {extra}"
    assert getattr(args, "func", None), "no sub-command"
    return args


def _models():
    sys.path.insert(0, str(ROOT / "fmu_sources"))
    from orbatt_core.interfaces import MODELS
    return set(MODELS)


def _shipped():
    from master.config.locate import known_scenarios
    return set(known_scenarios())


def _exists(name: str, created: set[str], doc: str) -> bool:
    p = os.path.normpath(name)
    return (p in created or (ROOT / p).exists() or Path(name).is_absolute() and Path(name).exists()
            or (doc, name) in EXTERNAL_FILES)


def _scenario_ok(name: str, created: set[str], doc: str) -> bool:
    return name in _shipped() or _exists(name, created, doc)


def _fmu_ok(value: str, created: set[str], doc: str) -> bool:
    path = value.split("@sha256:")[0]
    return path in _models() or _exists(path, created, doc)


def check_names(cmd: Command, args, created: set[str]) -> list[str]:
    """What ``cmd`` names that does not exist; adds what it creates to ``created``."""
    bad: list[str] = []
    name = args.command
    doc = cmd.doc

    def need(ok, what):
        if not ok:
            bad.append(what)
    if name == "run":
        need(_scenario_ok(args.scenario, created, doc), f"scenario {args.scenario}")
        for f in args.fmu:
            need(_fmu_ok(f.split("=", 1)[-1], created, doc), f"--fmu {f}")
        created.add(os.path.normpath(args.out or f"out/{Path(args.scenario).stem}"))
    elif name == "export-ssp":
        need(_scenario_ok(args.scenario, created, doc), f"scenario {args.scenario}")
        for f in args.fmu:
            need(_fmu_ok(f.split("=", 1)[-1], created, doc), f"--fmu {f}")
        created.add(os.path.normpath(args.out))
    elif name == "plot":
        need(_exists(args.out_dir, created, doc), f"run folder {args.out_dir}")
    elif name == "compare":
        for r in args.runs:
            need(_exists(r, created, doc), f"run folder {r}")
    elif name == "check":
        need(_exists(args.fmu, created, doc), f"FMU {args.fmu}")
    elif name == "sweep":
        need(_exists(args.campaign, created, doc), f"campaign {args.campaign}")
    elif name == "build":
        for m in args.models:
            need(m in _models(), f"model {m}")
        out = getattr(args, "out", None)
        if out:
            created.add(os.path.normpath(out))
            created.update(os.path.normpath(f"{out}/{m}.fmu") for m in (args.models or _models()))
    elif name == "init":
        need(args.name in _shipped(), f"shipped scenario {args.name}")
        created.add(os.path.normpath(getattr(args, "path", None) or f"{args.name}.toml"))
    return bad


@pytest.mark.parametrize("block", BLOCKS, ids=lambda b: b.id)
def test_every_command_parses_and_names_what_exists(block):
    created: set[str] = set()
    problems = []
    for cmd in block.commands:
        try:
            args = _parse(cmd.argv)
        except AssertionError as exc:
            problems.append(f"{cmd}: {exc}")
            continue
        if args is not None:
            problems += [f"{cmd}: {b} does not exist" for b in check_names(cmd, args, created)]
    assert not problems, "\n".join(problems)


# ---------------------------------------------------------------- (b) run them

def _argv_to_run(cmd: Command) -> list[str]:
    argv = list(cmd.argv)
    if argv and argv[0] == "run" and (cmd.doc, tuple(argv)) not in AS_WRITTEN:
        argv += SHORTEN
    return argv


def _runs_here(cmd: Command) -> bool:
    """Not a PARSE_ONLY sub-command, and names no EXTERNAL_FILES (made by another program)."""
    return bool(cmd.argv) and cmd.argv[0] not in PARSE_ONLY and not any(
        (cmd.doc, w.split("=", 1)[-1]) in EXTERNAL_FILES for w in cmd.argv)


RUN_BLOCKS = [b for b in BLOCKS if any(_runs_here(c) for c in b.commands)]


@pytest.mark.long
@pytest.mark.parametrize("block", RUN_BLOCKS, ids=lambda b: b.id)
def test_every_quick_command_runs(block, tmp_path):
    """The block's commands in order in one temporary folder; each exits 0 (all are run, and
    every failure is reported)."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    failures = []
    for cmd in block.commands:
        if not _runs_here(cmd):
            continue
        argv = _argv_to_run(cmd)
        res = subprocess.run([sys.executable, "-m", "master.cli", *argv], cwd=tmp_path, env=env,
                             capture_output=True, text=True, timeout=900, stdin=subprocess.DEVNULL)
        if res.returncode != 0:
            failures.append(f"{cmd} (ran as: orbatt {shlex.join(argv)}) exit {res.returncode}\n"
                            f"{res.stdout[-1500:]}\n{res.stderr[-1500:]}")
    assert not failures, "\n\n".join(failures)


def _python_blocks(path: Path):
    for start, lang, body in _code_blocks(path.read_text(encoding="utf-8")):
        if lang == "python":
            yield start, "\n".join(line for _, line in body)


@pytest.mark.long
def test_the_readmes_python_api_lines_run(tmp_path):
    """The README's five lines of the Python API (docs/python_api.md has its own test)."""
    blocks = list(_python_blocks(ROOT / "README.md"))
    assert blocks
    for start, code in blocks:
        res = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True,
                             timeout=600, stdin=subprocess.DEVNULL)
        assert res.returncode == 0, f"README.md:{start}\n{res.stdout[-2000:]}\n{res.stderr[-2000:]}"
        assert not any(tmp_path.iterdir()), "out=None must write nothing into the working folder"


# ---------------------------------------------------------------- links

_LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")


def _strip_code(text: str) -> str:
    lines, out, fence = text.splitlines(), [], None
    for line in lines:
        m = _FENCE.match(line)
        if fence:
            if line.strip().startswith(fence):
                fence = None
            out.append("")
            continue
        if m:
            fence = m.group(2)
            out.append("")
            continue
        out.append(re.sub(r"`[^`]*`", "", line))
    return "\n".join(out)


def _anchors(path: Path) -> set[str]:
    seen: dict[str, int] = {}
    anchors = set()
    for line in _strip_code_keep_headings(path.read_text(encoding="utf-8")):
        slug = re.sub(r"[^\w\- ]", "", line.strip("# ").lower()).replace(" ", "-")
        k = seen.get(slug, 0)
        anchors.add(slug if k == 0 else f"{slug}-{k}")
        seen[slug] = k + 1
    return anchors


def _strip_code_keep_headings(text: str):
    fence = None
    for line in text.splitlines():
        m = _FENCE.match(line)
        if fence:
            if line.strip().startswith(fence):
                fence = None
            continue
        if m:
            fence = m.group(2)
            continue
        if re.match(r"#{1,6} ", line):
            yield line


@pytest.mark.parametrize("page", LINKED_FILES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_relative_links_resolve(page):
    """Every relative link (and image) of a page points at a file or folder of the repository,
    and an #anchor into a Markdown page at one of its headings (GitHub's slugs)."""
    bad = []
    for target in _LINK.findall(_strip_code(page.read_text(encoding="utf-8"))):
        if re.match(r"[a-z][a-z0-9+.-]*:", target):
            continue
        path, _, anchor = target.partition("#")
        dest = (page.parent / path).resolve() if path else page
        if not dest.exists():
            bad.append(f"{target}: no such file")
        elif anchor and dest.suffix == ".md" and anchor not in _anchors(dest):
            bad.append(f"{target}: no heading #{anchor} in {dest.relative_to(ROOT)}")
    assert not bad, "\n".join(bad)
