"""modelDescription.xml of every FMU in the registry (orbatt_core.interfaces.MODELS): fmpy
validation, units, descriptions, metadata."""
import pytest

from orbatt_core import __version__
from orbatt_core.interfaces import DESCRIPTIONS, MODELS, PORTS

pytestmark = pytest.mark.fmus

#: SI base-unit exponents of the unit symbols, written out independently of orbatt_fmi
EXPECTED_BASE = {
    "m": dict(m=1), "m/s": dict(m=1, s=-1), "m/s2": dict(m=1, s=-2), "m3/s2": dict(m=3, s=-2),
    "m2/s3": dict(m=2, s=-3), "1/s3": dict(s=-3), "s": dict(s=1), "rad": dict(rad=1),
    "rad/s": dict(rad=1, s=-1), "kg": dict(kg=1), "kg.m2": dict(kg=1, m=2),
    "N.m": dict(kg=1, m=2, s=-2), "N.m.s": dict(kg=1, m=2, s=-1), "N": dict(kg=1, m=1, s=-2),
    "m2": dict(m=2), "kg/m3": dict(kg=1, m=-3), "N/m2": dict(kg=1, m=-1, s=-2),
}


@pytest.mark.parametrize("model", MODELS)
def test_fmpy_validation_finds_no_problems(fmu_paths, model):
    from fmpy.validation import validate_fmu
    assert validate_fmu(str(fmu_paths[model])) == []


@pytest.mark.parametrize("model", MODELS)
def test_variables_follow_the_port_table(fmu_extracted, model):
    """Every port, in table order (value reference = row), with its causality, type, unit,
    description and start value; no other variables."""
    md, _ = fmu_extracted[model]
    variables = md.modelVariables
    ports = PORTS[model]
    assert [v.name for v in variables] == [p.name for p in ports]
    for v, p in zip(variables, ports):
        assert v.valueReference == ports.index(p)
        assert v.causality == p.causality, p.name
        assert v.variability == p.effective_variability, p.name
        assert v.type == p.type, p.name
        assert v.description and v.description == p.description, p.name
        if p.type == "Real":
            assert (v.unit or "") == p.unit, f"{p.name}: unit {v.unit!r}, port table {p.unit!r}"
            assert float(v.start) == p.start, p.name
        if p.unit:
            assert v.description.startswith(f"[{p.unit}]"), p.name


@pytest.mark.parametrize("model", MODELS)
def test_unit_definitions_are_si(fmu_extracted, model):
    md, _ = fmu_extracted[model]
    defined = {u.name: u for u in md.unitDefinitions}
    used = {p.unit for p in PORTS[model] if p.unit}
    assert set(defined) == used
    for name, u in defined.items():
        b = u.baseUnit
        got = {k: getattr(b, k) for k in ("kg", "m", "s", "A", "K", "mol", "cd", "rad") if getattr(b, k)}
        assert got == EXPECTED_BASE[name], name
        assert b.factor == 1.0 and b.offset == 0.0


@pytest.mark.parametrize("model", MODELS)
def test_model_metadata(fmu_extracted, model):
    md, _ = fmu_extracted[model]
    assert md.fmiVersion == "2.0"
    assert md.modelName == model
    assert md.coSimulation is not None and md.coSimulation.modelIdentifier == model
    assert md.description == DESCRIPTIONS[model] and len(md.description) > 40
    assert md.author == "orbatt developers"
    assert md.version == __version__
    assert md.variableNamingConvention == "structured"
    assert md.coSimulation.canHandleVariableCommunicationStepSize
    assert not md.coSimulation.canBeInstantiatedOnlyOncePerProcess
