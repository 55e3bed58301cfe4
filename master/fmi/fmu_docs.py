"""Per-FMU documentation generated from the port tables (one source of truth).

``orbatt build`` writes it into every FMU (``documentation/index.html`` and
``documentation/README.md``) and into ``docs/fmus/<Model>.md``: summary, the
I/O table with units and value references, the equations and references.
"""
import html
from pathlib import Path

from orbatt_core.interfaces import DESCRIPTIONS, MODELS, PORTS

REFERENCES = [
    "S. E. Lennox, Coupled Orbital and Attitude Control Simulation, Virginia Tech, 2003.",
    "D. A. Vallado, Fundamentals of Astrodynamics and Applications (f and g, RV2COE).",
    "H. Schaub, J. L. Junkins, Analytical Mechanics of Space Systems (MRPs, MRP feedback).",
    "C. D. Hall, P. Tsiotras, H. Shen, Tracking rigid body motion using thrusters and momentum wheels.",
]


def host_note(model):
    return ("This FMU is a pythonfmu FMU: its model runs in a CPython 3.10 or later (a Python host's "
            "own, or one the FMU's binary finds, below) and needs nothing but its standard library "
            "(no numpy, no other package).")


#: "Which Python it runs in": the search of the Linux binary (fmu_sources/native/lifecycle.c)
#: and what a Windows host needs; a (heading, paragraphs, numbered list, paragraphs after) tuple
PYTHON_SEARCH = (
    "Which Python it runs in",
    ["In a Python host (fmpy, ecospy, libcosimpy) the model runs in the host's own interpreter. "
     "Any other host on Linux needs no set-up: the FMU's binary (binaries/linux64/<Model>.so) "
     "finds a CPython 3.10 or later itself, and needs nothing of it but its standard library. It "
     "tries, in this order:"],
    ["ORBATT_FMU_PYTHON: a python executable or a libpython3.X.so path. When set, it is the only "
     "candidate (a wrong one is reported, never replaced).",
     "the Python that built this FMU, recorded in resources/orbatt-python.txt;",
     "the system's libpython3.X.so.1.0 (Debian/Ubuntu: apt-get install libpython3.11), the build's "
     "3.X first, then the newest: by the dynamic loader's search, then in /usr/local/lib, "
     "/usr/local/lib64, /usr/lib/<multiarch>, /usr/lib64 and /usr/lib;",
     "the python3 on PATH (its sysconfig LIBDIR and INSTSONAME)."],
    ["The standard library is taken from the installation the library belongs to: PYTHONHOME is "
     "never needed (one you set is kept; python -m master.interop env of the orbatt project prints "
     "an LD_PRELOAD/PYTHONHOME override for unusual installations). When no candidate works, or "
     "resources/ is damaged, fmi2Instantiate returns NULL and the host's log has one message naming "
     "each candidate and why it failed; the host does not crash.",
     "Windows (not tried): binaries/win64 is pythonfmu's own binary. It imports python3.dll (the "
     "stable-ABI forwarder of a 64-bit CPython 3.10 or later) and the Visual C++ 2015-2022 runtime, "
     "so the host needs such a Python's folder in the DLL search path (the host's folder, or PATH: "
     "the python.org installer's \"Add python.exe to PATH\"); no package needs installing in it. "
     "It does not search as the Linux binary does."],
)


def python_search_markdown():
    """The PYTHON_SEARCH section as Markdown lines."""
    head, before, steps, after = PYTHON_SEARCH
    return (["", f"## {head}", ""] + [p for b in before for p in (b, "")]
            + [f"{k}. {s}" for k, s in enumerate(steps, 1)] + [""]
            + [p for a in after for p in (a, "")][:-1])


def python_search_html():
    """The PYTHON_SEARCH section as HTML."""
    head, before, steps, after = PYTHON_SEARCH
    para = lambda ps: "".join(f"<p>{html.escape(p)}</p>" for p in ps)      # noqa: E731
    items = "".join(f"<li>{html.escape(s)}</li>" for s in steps)
    return f"<h2>{html.escape(head)}</h2>{para(before)}<ol>{items}</ol>{para(after)}"


def role_of(model):
    return MODELS[model].role


def markdown(model):
    lines = [f"# {model}", "", DESCRIPTIONS[model], "", f"Role: `{role_of(model)}` (SPEC §2). "
             + host_note(model), "",
             "| vr | name | causality | unit | start | description |", "|---|---|---|---|---|---|"]
    for vr, p in enumerate(PORTS[model]):
        lines.append(f"| {vr} | `{p.name}` | {p.causality} | {p.unit or '-'} | {p.start:.10g} | {p.description} |")
    lines += python_search_markdown()
    lines += ["", "## Equations", ""] + [f"- {e}" for e in MODELS[model].equations]
    lines += ["", "## References", ""] + [f"- {r}" for r in REFERENCES]
    return "\n".join(lines) + "\n"


def html_page(model):
    rows = "".join(
        f"<tr><td>{vr}</td><td><code>{html.escape(p.name)}</code></td><td>{p.causality}</td>"
        f"<td>{html.escape(p.unit or '-')}</td><td>{p.start:.10g}</td><td>{html.escape(p.description)}</td></tr>"
        for vr, p in enumerate(PORTS[model]))
    eqs = "".join(f"<li>{html.escape(e)}</li>" for e in MODELS[model].equations)
    refs = "".join(f"<li>{html.escape(r)}</li>" for r in REFERENCES)
    return (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{model}</title></head><body>"
            f"<h1>{model}</h1><p>{html.escape(DESCRIPTIONS[model])}</p>"
            f"<p>Role: <code>{role_of(model)}</code>. {html.escape(host_note(model))}</p>"
            f"<table border='1' cellspacing='0' cellpadding='3'>"
            f"<tr><th>vr</th><th>name</th><th>causality</th><th>unit</th><th>start</th><th>description</th></tr>"
            f"{rows}</table>{python_search_html()}<h2>Equations</h2><ul>{eqs}</ul><h2>References</h2><ul>{refs}</ul></body></html>\n")


def write_docs(model, folder):
    """Write index.html and README.md for ``model`` into ``folder``; return the folder."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "index.html").write_text(html_page(model), encoding="utf-8")
    (folder / "README.md").write_text(markdown(model), encoding="utf-8")
    return folder
