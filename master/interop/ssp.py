"""Export a coupled scenario as an SSP 1.0 archive, for other FMI masters.

``export_ssp(scenario, "paper_coupled.ssp")`` writes a zip with

* ``SystemStructure.ssd`` — one ``ssd:System`` with an ``ssd:Component`` per
  instance (target, chaser, guidance, attitude, controller, gate), each with
  ``ssd:Connectors`` for all its variables (from the FMU's modelDescription),
  ``ssd:ParameterBindings`` holding an inline ``ssv:ParameterSet`` named
  :data:`PARAMETER_SET` with a value for every parameter the scenario gives
  the instance, the ``ssd:Connections`` of the fixed-step coupled system
  (SPEC §3, thrust gated by the ``ThrustGate`` FMU), ``ssd:Units`` and a
  ``ssd:DefaultExperiment`` with the span and, as an OSP annotation, the
  communication step;
* ``resources/<Model>.fmu`` — each FMU once (target and chaser share one).

A formation (a file with ``[[chasers]]``, :mod:`master.config.mission`) exports
one coupled system per chaser, its instances named ``<chaser>.<instance>``, each
with the parameters of that chaser's scenario; no connection joins two chasers.

What the masters we checked read (see docs/other_tools.md):

* libcosim (libcosimpy ``CosimExecution.from_ssp_file``): the elements,
  connectors, connections, the *first* parameter set of each component, the
  start time, and the step from ``osp:FixedStepAlgorithm baseStepSize`` in a
  ``com.opensimulationplatform`` annotation of the DefaultExperiment;
* OMSimulator (3.0, its Python API ``SSP(path).instantiate()`` and its command-line
  program): elements, connectors, connections, parameter sets and the declared output
  dependencies of the FMUs; its command-line program needs OMSimulator's own annotation of the
  System (``org.openmodelica``, ``oms:FixedStepMaster stepSize``), which the export writes; its
  Python API steps at 1e-3 s unless told (``setFixedStepSize``);
* ecos (ecospy ``EcosSimulation(ssp_path=..., step_size=h)``): elements,
  connectors, connections and named parameter sets — a set is applied only
  when named at initialisation (``sim.init(parameter_set="initialValues")``,
  CLI ``--parameterSet initialValues``); the step is an argument, not read from
  the file (:func:`read_experiment` gives it).

ecos and libcosim use the literal prefixes ``ssd:``, ``ssc:``, ``ssv:`` (no
namespace resolution), so the exporter writes exactly those.
"""
from __future__ import annotations

import contextlib
import math
import os
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Optional, Sequence, Union

from orbatt_core.units import unit_exponents

from ..config.checks import check_fixed_step
from ..config.mission import Mission, load_mission, single_mission
from ..config.parameters import fmu_parameters
from ..config.sections import NAVIGATION_INSTANCES, Scenario, end_time
from ..engine.topology import coupled_connections
from ..errors import OrbattError, ScenarioError
from ..fmi.fmu import read_description
from ..fmi.resolve import resolve_instance_fmus
from .hosts import SSP_NS as NS
from .hosts import read_experiment  # noqa: F401  (re-exported: (start, stop, step) of an archive)

if TYPE_CHECKING:
    from fmpy.model_description import ModelDescription, ScalarVariable

#: Name of the one parameter set of every component.
PARAMETER_SET = "initialValues"
#: Instances of the exported coupled system, in this order.
INSTANCES = ("target", "chaser", "guidance", "attitude", "controller", "gate")



def exported_instances(sc: Scenario) -> tuple[str, ...]:
    """The instances of a scenario's exported system: :data:`INSTANCES` and the navigation
    instances the scenario names (``[navigation]`` orbit / attitude)."""
    return INSTANCES + tuple(n for n in NAVIGATION_INSTANCES if sc.navigates(n))


def connections(prefix: str = "", navigation: Sequence[str] = ()) -> list[tuple[str, str, str, str]]:
    """The fixed-step coupled system as (start element, connector, end element, connector).

    The scalar links of :func:`master.engine.topology.coupled_connections`, in its order,
    between the instances ``<prefix><instance>`` (``prefix`` = ``"<chaser>."`` in a formation),
    with the navigation instances ``navigation`` (``nav_orbit``, ``nav_attitude``) wired in.
    """
    names = {inst: f"{prefix}{inst}" for inst in INSTANCES + tuple(navigation)}
    return [(c.src, a, c.dst, b) for c in coupled_connections(**names) for a, b in c.scalar_pairs()]


def _mission(scenario: Union[str, Path, Scenario, Mission], overrides: Sequence[str]) -> Mission:
    """The mission of a scenario file (read and checked once), a loaded Mission or one Scenario."""
    if isinstance(scenario, (Scenario, Mission)):
        if overrides:
            raise ScenarioError("export_ssp: overrides need a scenario file, not a loaded Scenario")
        return scenario if isinstance(scenario, Mission) else single_mission(scenario)
    return load_mission(scenario, overrides)


def _num(x: float) -> str:
    """A number as the archive writes it (shortest text that reads back exactly)."""
    return repr(float(x))


def _unit_of(v: ScalarVariable) -> Optional[str]:
    """The unit of a variable, its own or its declared type's (None: dimensionless)."""
    unit = v.unit or (v.declaredType.unit if v.declaredType is not None else None)
    return unit or None


def _check_target(out: Path, inputs: dict[str, Path], force: bool) -> None:
    """Refuse an OUT.ssp that is one of the export's input FMUs (always) or an existing file that
    ``orbatt export-ssp`` did not write (unless ``force``)."""
    if not os.path.lexists(out):
        return
    for inst, path in inputs.items():
        with contextlib.suppress(OSError):
            if os.path.samefile(out, path):
                raise OrbattError(f"{out}: is the FMU of instance '{inst}', an input of the export; "
                                  f"choose another OUT.ssp")
    if force:
        return
    try:
        with zipfile.ZipFile(out) as z:
            ours = b'generationTool="orbatt export-ssp"' in z.read("SystemStructure.ssd")
    except (OSError, KeyError, zipfile.BadZipFile):
        ours = False
    if not ours:
        raise OrbattError(f"{out}: exists and was not written by orbatt export-ssp; "
                          f"move it away or give --force to replace it")


def export_ssp(scenario: Union[str, Path, Scenario, Mission], out_path: Union[str, Path], overrides: Sequence[str] = (),
               fmu_overrides: Optional[dict[str, str]] = None, report: Optional[Callable[[str], None]] = None,
               force: bool = False) -> dict[str, Any]:
    """Write the scenario's coupled fixed-step system as an SSP 1.0 archive.

    Parameters
    ----------
    scenario : path-like, Mission or Scenario
        A scenario TOML file (``run.mode = "coupled"``; with ``[[chasers]]``, one coupled
        system per chaser) or a loaded mission or scenario.
    out_path : path-like
        The ``.ssp`` file to write (parent folders are created).
    overrides : sequence of str
        ``section.key=value`` overrides applied to the scenario file.
    fmu_overrides : dict, optional
        instance → FMU path, like ``orbatt run --fmu``.
    report : callable, optional
        Receives one-line notes (an FMU built on first use).
    force : bool
        Replace an existing OUT.ssp that orbatt did not write.

    Returns
    -------
    dict
        ``path`` (Path of the archive), ``start_time`` [s], ``stop_time`` [s],
        ``step_size`` [s], ``n_steps``, ``parameter_set``, ``fmus``
        (instance → FMU file), ``skipped_parameters`` (instance → names the
        FMU does not have).
    """
    sc = _mission(scenario, overrides)
    h, n_steps, stop = _span(sc.base)
    per = sc.fmu_overrides(fmu_overrides)
    # [(instance prefix, Scenario, its --fmu overrides)]: "" for one spacecraft, "<name>." for each chaser
    crafts = [(sc.prefix(name), csc, per[name]) for name, csc in sc.spacecraft]
    fmus: dict[str, Path] = {}
    mds: dict[str, ModelDescription] = {}
    entry_of: dict[Path, str] = {}
    for prefix, csc, fo in crafts:
        try:
            _collect_fmus(csc, fo, report, prefix, fmus, mds, entry_of)
        except OrbattError as exc:
            raise type(exc)(f"chaser '{prefix[:-1]}': {exc}" if prefix else str(exc)) from None
    _check_target(Path(out_path), fmus, force)
    # literal prefixes in the tags (ecos and libcosim match them textually), declared by xmlns attributes
    root = ET.Element("ssd:SystemStructureDescription", {
        "xmlns:ssd": NS["ssd"], "xmlns:ssc": NS["ssc"], "xmlns:ssv": NS["ssv"], "xmlns:osp": NS["osp"],
        "xmlns:oms": NS["oms"],
        "name": sc.name, "version": "1.0", "generationTool": "orbatt export-ssp",
        "description": sc.description or sc.name})
    system = ET.SubElement(root, "ssd:System", {"name": sc.name})
    elements = ET.SubElement(system, "ssd:Elements")
    units_used, skipped = set(), {}
    for prefix, csc, _ in crafts:
        for base in exported_instances(csc):
            inst = prefix + base
            comp = ET.SubElement(elements, "ssd:Component", {
                "name": inst, "type": "application/x-fmu-sharedlibrary",
                "source": f"resources/{entry_of[fmus[inst]]}"})
            units_used |= _connectors(comp, mds[inst])
            names = _parameter_set(comp, csc, base, mds[inst], fmus[inst])
            if names:
                skipped[inst] = names
    _connections(system, mds, fmus, [(p, exported_instances(csc)[len(INSTANCES):]) for p, csc, _ in crafts])
    _openmodelica_annotation(system, h)
    _units(root, units_used)
    exp = ET.SubElement(root, "ssd:DefaultExperiment", {"startTime": "0.0", "stopTime": _num(stop)})
    ann = ET.SubElement(ET.SubElement(exp, "ssd:Annotations"), "ssc:Annotation",
                        {"type": "com.opensimulationplatform"})
    ET.SubElement(ET.SubElement(ann, "osp:Algorithm"), "osp:FixedStepAlgorithm", {"baseStepSize": _num(h)})
    ET.indent(root)
    xml = ET.tostring(root, encoding="unicode", xml_declaration=False)
    out = _write_archive(Path(out_path), xml, entry_of)
    return {"path": out, "start_time": 0.0, "stop_time": stop, "step_size": h, "n_steps": n_steps,
            "parameter_set": PARAMETER_SET, "fmus": {k: str(v) for k, v in fmus.items()},
            "skipped_parameters": skipped}


def _span(sc: Scenario) -> tuple[float, int, float]:
    """(communication step h [s], number of steps, stop time [s]) of an exportable scenario."""
    if sc.run.mode != "coupled":
        raise ScenarioError(f"{sc.source}: run.mode = {sc.run.mode!r}: the SSP export is for the coupled "
                            f"system (guidance, attitude loop and thrust gate); set run.mode = \"coupled\"")
    check_fixed_step(sc)                   # the export is the fixed-step system
    key = sc.spacecraft.thruster_error_key     # thruster errors: the paper algorithm's, not the ThrustGate's
    if key is not None:
        raise ScenarioError(f"{sc.source}: spacecraft.{key} = {getattr(sc.spacecraft, key):g}: the SSP export is "
                            f"the fixed-step system, whose ThrustGate has no thruster errors; set it to 0")
    h = sc.run.attitude_step_s
    n_steps = math.ceil(end_time(sc) / h - 1e-9)
    return h, n_steps, n_steps * h          # the fixed-step algorithm's span: whole steps


def _collect_fmus(sc: Scenario, fmu_overrides: Optional[dict[str, str]], report: Optional[Callable[[str], None]],
                  prefix: str, fmus: dict[str, Path], mds: dict[str, ModelDescription],
                  entry_of: dict[Path, str]) -> None:
    """Fill instance → FMU path, instance → model description (instances ``<prefix><name>``)
    and FMU path → archive entry name (unique; a file used by several instances once)."""
    names = exported_instances(sc)
    resolved = resolve_instance_fmus(sc, names, fmu_overrides, "the exported system", report=report)
    for base in names:
        inst, path = prefix + base, resolved[base]
        fmus[inst] = path
        mds[inst] = read_description(path)
        if path not in entry_of:
            name = f"{mds[inst].coSimulation.modelIdentifier}.fmu"
            taken = set(entry_of.values())
            stem, i = name[:-4], 2
            while name in taken:
                name, i = f"{stem}_{i}.fmu", i + 1
            entry_of[path] = name


def _connectors(comp: ET.Element, md: ModelDescription) -> set[str]:
    """A component's connectors (inputs, outputs, parameters); returns the units used."""
    conns = ET.SubElement(comp, "ssd:Connectors")
    units: set[str] = set()
    for v in md.modelVariables:
        if v.causality not in ("input", "output", "parameter", "calculatedParameter"):
            continue
        if v.type not in ("Real", "Integer", "Boolean", "String"):
            continue
        c = ET.SubElement(conns, "ssd:Connector", {"name": v.name, "kind": v.causality})
        attrs: dict[str, str] = {}
        unit = _unit_of(v) if v.type == "Real" else None
        if unit:
            attrs["unit"] = unit
            units.add(unit)
        ET.SubElement(c, f"ssc:{v.type}", attrs)
    return units


def _parameter_set(comp: ET.Element, sc: Scenario, inst: str, md: ModelDescription, path: Path) -> list[str]:
    """The component's one parameter set; returns the role parameters its FMU does not have."""
    variables = {v.name: v for v in md.modelVariables}
    extra = set(sc.parameters.get(inst, {}))
    binds = ET.SubElement(comp, "ssd:ParameterBindings")
    bind = ET.SubElement(binds, "ssd:ParameterBinding")
    values = ET.SubElement(bind, "ssd:ParameterValues")
    pset = ET.SubElement(values, "ssv:ParameterSet", {"version": "1.0", "name": PARAMETER_SET})
    plist = ET.SubElement(pset, "ssv:Parameters")
    settable = {n: v for n, v in variables.items() if v.causality in ("parameter", "input")}
    for name in extra:
        if name not in settable:
            raise OrbattError(f"parameters.{inst}.{name}: FMU '{inst}' ({path.name}) has no parameter {name}")
    chosen = fmu_parameters(sc, inst, {n: _unit_of(v) or "" for n, v in settable.items()}, path.name)
    skipped = list(chosen.unused_defaults)
    for name, value in chosen.values.items():
        v = settable[name]
        par = ET.SubElement(plist, "ssv:Parameter", {"name": name})
        if v.type == "Boolean":
            ET.SubElement(par, "ssv:Boolean", {"value": "true" if value else "false"})
        elif v.type == "Integer":
            ET.SubElement(par, "ssv:Integer", {"value": str(int(value))})
        else:
            attrs = {"value": _num(value)}
            unit = _unit_of(v)
            if unit:
                attrs["unit"] = unit
            ET.SubElement(par, "ssv:Real", attrs)
    return skipped


def _connections(system: ET.Element, mds: dict[str, ModelDescription], fmus: dict[str, Path],
                 prefixes: Sequence[tuple[str, Sequence[str]]] = (("", ()),)) -> None:
    """The system's connections (one coupled system per instance prefix, with its navigation
    instances), each end checked against its FMU's variables."""
    ssd_conns = ET.SubElement(system, "ssd:Connections")
    for a, ac, b, bc in (c for p, nav in prefixes for c in connections(p, nav)):
        for inst, var, kind in ((a, ac, "output"), (b, bc, "input")):
            v = next((x for x in mds[inst].modelVariables if x.name == var), None)
            if v is None or v.causality != kind:
                raise OrbattError(f"FMU '{inst}' ({fmus[inst].name}): needs an {kind} {var} for the "
                                  f"connection {a}.{ac} -> {b}.{bc}")
        ET.SubElement(ssd_conns, "ssd:Connection", {"startElement": a, "startConnector": ac,
                                                    "endElement": b, "endConnector": bc})


def _openmodelica_annotation(system: ET.Element, h: float) -> None:
    """OMSimulator's annotation of the System (last in it, SSP 1.0 schema order): its fixed-step
    master and the communication step. OMSimulator's command-line program imports an SSP only with
    it (3.0.0: else "[NewSystem] internal error" and an abort); neither it nor its Python API reads
    the OSP annotation's step."""
    ann = ET.SubElement(ET.SubElement(system, "ssd:Annotations"), "ssc:Annotation", {"type": "org.openmodelica"})
    info = ET.SubElement(ET.SubElement(ann, "oms:Annotations"), "oms:SimulationInformation")
    ET.SubElement(info, "oms:FixedStepMaster", {"description": "oms-ma", "stepSize": _num(h)})


def _units(root: ET.Element, units_used: set[str]) -> None:
    """The archive's unit definitions (SI base-unit exponents)."""
    if units_used:
        units = ET.SubElement(root, "ssd:Units")
        for u in sorted(units_used):
            un = ET.SubElement(units, "ssc:Unit", {"name": u})
            ET.SubElement(un, "ssc:BaseUnit", {k: str(e) for k, e in unit_exponents(u).items()})


def _umask() -> int:
    """This process's umask (os.umask sets it to read it: set back at once)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _write_archive(out: Path, xml: str, entry_of: dict[Path, str]) -> Path:
    """Write the .ssp (the SystemStructure.ssd and the FMUs in resources/); return its path.

    A fresh temporary name next to OUT (mkstemp: O_EXCL, no symlink followed) is renamed over it,
    with the mode any new file of the user gets (0666 less the umask), not mkstemp's 0600.
    """
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, 0o666 & ~_umask())      # mkstemp makes it 0600; a new file is 0666 − umask
        with os.fdopen(fd, "wb") as f, zipfile.ZipFile(f, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("SystemStructure.ssd", '<?xml version="1.0" encoding="UTF-8"?>\n' + xml + "\n")
            for path, name in entry_of.items():
                z.write(path, f"resources/{name}")
        os.replace(tmp, out)
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
    return out
