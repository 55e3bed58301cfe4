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
    return ("This FMU is a pythonfmu FMU: it runs in the host's Python and needs nothing but its "
            "standard library (no numpy, no other package).")


def role_of(model):
    return MODELS[model].role


def markdown(model):
    lines = [f"# {model}", "", DESCRIPTIONS[model], "", f"Role: `{role_of(model)}` (SPEC §2). "
             + host_note(model), "",
             "| vr | name | causality | unit | start | description |", "|---|---|---|---|---|---|"]
    for vr, p in enumerate(PORTS[model]):
        lines.append(f"| {vr} | `{p.name}` | {p.causality} | {p.unit or '-'} | {p.start:.10g} | {p.description} |")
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
            f"{rows}</table><h2>Equations</h2><ul>{eqs}</ul><h2>References</h2><ul>{refs}</ul></body></html>\n")


def write_docs(model, folder):
    """Write index.html and README.md for ``model`` into ``folder``; return the folder."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "index.html").write_text(html_page(model), encoding="utf-8")
    (folder / "README.md").write_text(markdown(model), encoding="utf-8")
    return folder
