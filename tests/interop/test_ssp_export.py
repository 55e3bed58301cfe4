"""SSP export (master.interop.ssp): the archive's structure, and that ecos and libcosim load it as written.

Expected values come from the scenario file and SPEC §3 (the connection list
of the fixed-step coupled system), not from the exporter: parameter values
are recomputed here from the scenario (role_parameters is the master's own
mapping, the one every back end uses; the gate's four from the scenario
fields directly).
"""
import math
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest

from master.engine.algorithms import end_time
from master.errors import OrbattError, ScenarioError
from master.config.scenario import load_scenario
from master.interop.ssp import INSTANCES, PARAMETER_SET, export_ssp, read_experiment
from master.config.parameters import role_parameters

# one xdist worker runs the module (--dist loadgroup): its module-scoped fixture is made once
pytestmark = [pytest.mark.interop, pytest.mark.xdist_group("ssp_export")]

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "scenarios" / "paper_coupled.toml"
NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
      "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
      "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
      "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations"}
OVERRIDES = ["run.orbits=0.02", "guidance.k_n=0.1", "controller.saturate=false",
             "spacecraft.pointing_limit_deg=7.5", "spacecraft.thruster_axis_body=[0.0, 1.0, 0.0]"]

#: SPEC §3 fixed-step system with the gate: (from, output vector, to, input vector)
EXPECTED_CONNECTIONS = [
    ("chaser", "r", "guidance", "chaser_r"), ("chaser", "v", "guidance", "chaser_v"),
    ("target", "r", "guidance", "target_r"), ("target", "v", "guidance", "target_v"),
    ("guidance", "accel_cmd", "gate", "accel_cmd"), ("attitude", "sigma", "gate", "sigma"),
    ("attitude", "sigma", "controller", "sigma"), ("attitude", "omega", "controller", "omega"),
    ("attitude", "h_body", "controller", "h_body"), ("attitude", "h_wheel", "controller", "h_wheel"),
    ("gate", "sigma_ref", "controller", "sigma_ref"), ("gate", "accel", "chaser", "accel"),
    ("controller", "wheel_torque", "attitude", "wheel_torque"),
]


@pytest.fixture(scope="module")
def exported(tmp_path_factory, fmu_paths):
    out = tmp_path_factory.mktemp("ssp") / "paper_coupled.ssp"
    info = export_ssp(SCENARIO, out, overrides=OVERRIDES)
    return out, info, load_scenario(SCENARIO, OVERRIDES)


def expected_parameters(sc, inst):
    if inst == "gate":
        return {**{f"thruster_axis[{k}]": x for k, x in zip((1, 2, 3), sc.spacecraft.thruster_axis_body)},
                "pointing_limit": math.radians(sc.spacecraft.pointing_limit_deg),
                "sample_period": sc.run.guidance_period_s, "deadband": sc.guidance.deadband_m_s2}
    return role_parameters(sc, inst)


def test_archive_structure(exported):
    path, info, sc = exported
    with zipfile.ZipFile(path) as z:
        names = set(z.namelist())
        root = ET.fromstring(z.read("SystemStructure.ssd"))
    assert root.tag == f"{{{NS['ssd']}}}SystemStructureDescription" and root.get("version") == "1.0"
    comps = root.findall("ssd:System/ssd:Elements/ssd:Component", NS)
    assert [c.get("name") for c in comps] == list(INSTANCES)
    connectors = {}
    for c in comps:
        src = c.get("source")
        assert src.startswith("resources/") and src in names
        connectors[c.get("name")] = {k.get("name"): k.get("kind") for k in c.findall("ssd:Connectors/ssd:Connector", NS)}
        psets = c.findall("ssd:ParameterBindings/ssd:ParameterBinding/ssd:ParameterValues/ssv:ParameterSet", NS)
        assert len(psets) == 1 and psets[0].get("name") == PARAMETER_SET
        got = {}
        for p in psets[0].findall("ssv:Parameters/ssv:Parameter", NS):
            (val,) = list(p)
            tag = val.tag.split("}")[1]
            got[p.get("name")] = (val.get("value") == "true") if tag == "Boolean" else float(val.get("value"))
            assert connectors[c.get("name")][p.get("name")] == "parameter"
        exp = expected_parameters(sc, c.get("name"))
        assert set(got) == set(exp), c.get("name")
        for k, v in exp.items():
            assert got[k] == (v if isinstance(v, bool) else pytest.approx(float(v), rel=1e-15, abs=0)), (c.get("name"), k)
    # target and chaser share one FMU file in the archive
    assert comps[0].get("source") == comps[1].get("source") == "resources/KeplerOrbit.fmu"
    conns = {(e.get("startElement"), e.get("startConnector"), e.get("endElement"), e.get("endConnector"))
             for e in root.findall("ssd:System/ssd:Connections/ssd:Connection", NS)}
    want = {(a, f"{x}[{k}]", b, f"{y}[{k}]") for a, x, b, y in EXPECTED_CONNECTIONS for k in (1, 2, 3)}
    assert conns == want
    for a, ac, b, bc in conns:
        assert connectors[a][ac] == "output" and connectors[b][bc] == "input"
    # every input is connected at most once
    ends = [(b, bc) for _, _, b, bc in conns]
    assert len(ends) == len(set(ends))
    start, stop, step = read_experiment(path)
    assert step == sc.run.attitude_step_s == info["step_size"]
    n = math.ceil(end_time(sc) / step - 1e-9)
    assert start == 0.0 and stop == pytest.approx(n * step) and info["n_steps"] == n
    assert stop >= end_time(sc) - 1e-9
    units = {u.get("name") for u in root.findall("ssd:Units/ssc:Unit", NS)}
    assert {"m", "m/s", "m/s2", "rad", "N.m"} <= units


def test_ecos_applies_the_parameter_set(exported):
    pytest.importorskip("ecospy")
    from ecospy import EcosSimulation
    path, info, sc = exported
    sim = EcosSimulation(ssp_path=str(path), step_size=info["step_size"])
    try:
        sim.init(parameter_set=PARAMETER_SET)
        for inst in ("chaser", "target", "guidance", "attitude", "controller", "gate"):
            for name, v in expected_parameters(sc, inst).items():
                ident = f"{inst}::{name}"
                got = sim.get_bool(ident) if isinstance(v, bool) else sim.get_real(ident)
                assert got == (v if isinstance(v, bool) else pytest.approx(float(v), rel=1e-15, abs=0)), ident
        assert sim.get_bool("controller::saturate") is False            # non-default boolean
        assert sim.get_real("gate::thruster_axis[2]") == 1.0
        sim.step(4)
        assert sim.get_time() == pytest.approx(4 * info["step_size"])
        sim.terminate()
    finally:
        sim.free()


def test_libcosim_applies_the_parameter_set_and_step(exported):
    pytest.importorskip("libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    path, info, sc = exported
    ex = CosimExecution.from_ssp_file(str(path))
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    assert ex.step(1)
    assert ex.status().current_time == round(info["step_size"] * 1e9)   # step from the OSP annotation
    idx = {s.name.decode(): s.index for s in ex.slave_infos()}
    assert set(idx) == set(INSTANCES)
    for inst, i in idx.items():
        vrs = {v.name.decode(): (v.reference, v.type) for v in ex.slave_variables(i)}
        for name, v in expected_parameters(sc, inst).items():
            ref, _ = vrs[name]
            if isinstance(v, bool):
                assert obs.last_boolean_values(i, [ref])[0] == v, (inst, name)
            else:
                assert obs.last_real_values(i, [ref])[0] == pytest.approx(float(v), rel=1e-15, abs=0), (inst, name)


def test_export_refuses_what_it_cannot_express(tmp_path, fmu_paths):
    with pytest.raises(ScenarioError, match="coupled"):
        export_ssp(ROOT / "scenarios" / "paper_attitude_only.toml", tmp_path / "a.ssp")
    with pytest.raises(ScenarioError, match="whole multiple"):
        export_ssp(SCENARIO, tmp_path / "b.ssp", overrides=["run.attitude_step_s=0.3"])
    with pytest.raises(OrbattError, match="no instance 'pilot'"):
        export_ssp(SCENARIO, tmp_path / "c.ssp", fmu_overrides={"pilot": "x.fmu"})
    assert not (tmp_path / "a.ssp").exists()


def test_cli_export_ssp(tmp_path, capsys, fmu_paths):
    from master.cli import main
    out = tmp_path / "x" / "pc.ssp"
    assert main(["export-ssp", "paper_coupled", str(out), "--set", "run.orbits=0.5"]) == 0
    assert out.is_file() and "6 components" in capsys.readouterr().out
    _, stop, step = read_experiment(out)
    sc = load_scenario(SCENARIO, ["run.orbits=0.5"])
    assert step == 0.5 and stop == pytest.approx(math.ceil(end_time(sc) / 0.5 - 1e-9) * 0.5)


@pytest.mark.parametrize("umask", [0o022, 0o077])
def test_the_archive_gets_the_mode_of_a_new_file_not_mkstemps(tmp_path, fmu_paths, umask):
    """The .ssp is written under a temporary name (mkstemp: mode 0600) and renamed: it must end
    with 0666 less the umask, as any file the user creates, so that others can read it when
    the umask says so."""
    import os
    import stat
    old = os.umask(umask)
    try:
        out = export_ssp(SCENARIO, tmp_path / "m.ssp", overrides=OVERRIDES)["path"]
    finally:
        os.umask(old)
    assert stat.S_IMODE(os.stat(out).st_mode) == 0o666 & ~umask
    assert [p.name for p in tmp_path.iterdir()] == ["m.ssp"]


#: SI exponents written out by hand for a few units (SSP 1.0 / FMI 2.0 BaseUnit attributes)
HAND_UNITS = {"m": {"m": 1}, "m/s": {"m": 1, "s": -1}, "rad/s": {"rad": 1, "s": -1},
              "kg.m2": {"kg": 1, "m": 2}, "N.m.s": {"kg": 1, "m": 2, "s": -1},
              "m/s2": {"m": 1, "s": -2}, "N.m": {"kg": 1, "m": 2, "s": -2}, "rad": {"rad": 1}, "s": {"s": 1}}
BASE_ATTRS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


def _base_unit(unit_node, tag):
    """(exponents {attribute: int} without zeros, factor, offset) of a Unit's one BaseUnit."""
    (base,) = unit_node.findall(tag, NS) if ":" in tag else unit_node.findall(tag)
    assert set(base.attrib) <= set(BASE_ATTRS) | {"factor", "offset"}, base.attrib
    exps = {k: int(v) for k, v in base.attrib.items() if k in BASE_ATTRS and int(v) != 0}
    return exps, float(base.get("factor", "1")), float(base.get("offset", "0"))


def test_ssp_units_carry_the_si_exponents_of_the_fmus_unit_definitions(exported):
    """Every ssc:Unit of the SSD has its SI exponents, the same as the FMUs'
    own UnitDefinitions (which must agree with each other), and a few are checked by hand."""
    path, _, _ = exported
    with zipfile.ZipFile(path) as z:
        root = ET.fromstring(z.read("SystemStructure.ssd"))
        fmu_units: dict[str, tuple] = {}
        for entry in (n for n in z.namelist() if n.startswith("resources/") and n.endswith(".fmu")):
            with z.open(entry) as f, zipfile.ZipFile(f) as fmu:
                md = ET.fromstring(fmu.read("modelDescription.xml"))
            for u in md.findall("UnitDefinitions/Unit"):
                got = _base_unit(u, "BaseUnit")
                assert fmu_units.setdefault(u.get("name"), got) == got, (entry, u.get("name"))
    ssp_units = {u.get("name"): _base_unit(u, "ssc:BaseUnit") for u in root.findall("ssd:Units/ssc:Unit", NS)}
    # every unit a connector names is defined, and only those
    used = {r.get("unit") for r in root.iter() if r.get("unit")}
    assert used == set(ssp_units)
    assert set(ssp_units) <= set(fmu_units)
    for name, (exps, factor, offset) in ssp_units.items():
        assert (exps, factor, offset) == fmu_units[name], name
        assert exps or name in ("", "1"), f"unit {name} has no SI exponent"
    for name, exps in HAND_UNITS.items():
        if name in ssp_units:
            assert ssp_units[name] == (exps, 1.0, 0.0), name
    assert {"m", "m/s", "rad/s", "kg.m2", "N.m.s"} <= set(ssp_units)
    # m, m/s and rad are three dimensions, not one
    assert len({tuple(sorted(ssp_units[u][0].items())) for u in ("m", "m/s", "rad")}) == 3


def test_the_system_carries_omsimulators_annotation_beside_the_osp_one(exported):
    """OMSimulator's command-line program imports an SSP only with its annotation
    on the System (its fixed-step master and step); the OSP one stays for libcosim."""
    path, info, sc = exported
    with zipfile.ZipFile(path) as z:
        root = ET.fromstring(z.read("SystemStructure.ssd"))
    oms = "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"
    system = root.find("ssd:System", NS)
    assert list(system)[-1].tag == f"{{{NS['ssd']}}}Annotations"        # last in the System (schema order)
    (ann,) = system.findall("ssd:Annotations/ssc:Annotation", NS)
    assert ann.get("type") == "org.openmodelica"
    (master,) = ann.findall(f"{{{oms}}}Annotations/{{{oms}}}SimulationInformation/{{{oms}}}FixedStepMaster")
    assert master.get("description") == "oms-ma"
    assert float(master.get("stepSize")) == sc.run.attitude_step_s == info["step_size"]
    osp = root.findall("ssd:DefaultExperiment/ssd:Annotations/ssc:Annotation/osp:Algorithm/osp:FixedStepAlgorithm", NS)
    assert [float(a.get("baseStepSize")) for a in osp] == [info["step_size"]]
