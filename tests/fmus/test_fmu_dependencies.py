"""Declared output dependencies against behaviour, FMU by FMU.

Each FMU's ``ModelStructure/Outputs`` gives every output a ``dependencies`` attribute, written by
the build from the registry (``ModelSpec.feeds``, :func:`orbatt_core.interfaces.output_dependencies`):
``""`` for an output from the state and the parameters only, else exactly the inputs it reads.
Here each input is set, in turn, to another value after initialisation, and every output read
again *without* an fmi2DoStep:

* an output declared independent of that input must keep its value bit for bit;
* one declared dependent must change. The inputs are set at a generic point (no zero vector, no
  saturated torque, skewed wheel axes, an attitude bias, the gate firing with a
  pointing limit of pi) where the model makes every such change visible; the gate's ``firing`` (0 or 1) does not move by a small change, and is checked
  by turning the command off.
"""
import math

import pytest

from orbatt_core.interfaces import MODELS, output_dependencies

pytestmark = pytest.mark.fmus

#: size of a generic offset of an input, by unit, and the change it is given
SCALE = {"m": 1000.0, "m/s": 1.0, "m/s2": 1e-4, "": 0.02, "rad/s": 1e-3, "N.m": 1e-4, "N.m.s": 0.05}


def _skewed_axes():
    """3×3 wheel axis matrix (rows) whose columns are unit vectors, neither along the body axes nor
    orthogonal: with A = I, or A orthogonal, wheel torque k reads no component k of h_B × ω, nor
    of ω × A h_a (a_k · (ω × a_k) = 0), and the test would not see those dependencies."""
    m = [[1.0, 0.2, 0.1], [0.1, 1.0, 0.3], [0.2, 0.1, 1.0]]
    norms = [math.sqrt(sum(m[i][j] ** 2 for i in range(3))) for j in range(3)]
    return [[m[i][j] / norms[j] for j in range(3)] for i in range(3)]


#: parameters set at initialisation so that every dependence shows: skewed wheel axes
#: (:func:`_skewed_axes`), an attitude bias (with no error, σ̂ = σ component by component), the
#: gate firing at any pointing error
_AXES = _skewed_axes()
PARAMETERS = {"ThrustGate": {"pointing_limit": math.pi},
              "LyapunovMRPController": {"wheel_axis": _AXES}, "MRPFeedbackController": {"wheel_axis": _AXES},
              "AttitudeNavigation": {"attitude_bias": (0.01, -0.02, 0.015)}}
#: discrete outputs (0.0 or 1.0), not moved by a small change of an input
DISCRETE = {("ThrustGate", "firing")}


def _inputs(model):
    return [p for p in MODELS[model].ports if p.causality == "input"]


def _outputs(model):
    return [p.name for p in MODELS[model].ports if p.causality == "output"]


def _base(model):
    """{input: value}: its start value plus an offset of its unit's size, different for each input."""
    return {p.name: p.start + SCALE[p.unit] * (0.3 + 0.17 * i) * (-1) ** i for i, p in enumerate(_inputs(model))}


def declared_dependencies(unzipdir):
    """{output: set of inputs} as the FMU's modelDescription.xml declares them (FMI 2.0 §2.2.8:
    an output without ``dependencies`` depends on every input)."""
    import xml.etree.ElementTree as ET
    root = ET.parse(unzipdir / "modelDescription.xml").getroot()
    svs = list(root.find("ModelVariables"))
    inputs = {sv.get("name") for sv in svs if sv.get("causality") == "input"}
    out = {}
    for u in root.findall("ModelStructure/Outputs/Unknown"):
        text = u.get("dependencies")
        out[svs[int(u.get("index")) - 1].get("name")] = (
            set(inputs) if text is None else {svs[int(i) - 1].get("name") for i in text.split()})
    return out


def _read(f, model):
    return dict(zip(_outputs(model), f.fmu.getReal([f.vr[n] for n in _outputs(model)])))


def test_declared_dependencies_are_written_from_the_registry(fmu_extracted):
    """modelDescription.xml: every output has ``dependencies`` (the registry's, by index), no
    ``dependenciesKind`` beyond what FMI 2.0 allows, and no InitialUnknowns (outputs are exact)."""
    import xml.etree.ElementTree as ET
    for model, (md, d) in fmu_extracted.items():
        root = ET.parse(d / "modelDescription.xml").getroot()
        names = [sv.get("name") for sv in root.find("ModelVariables")]
        deps = output_dependencies(model)
        outputs = root.findall("ModelStructure/Outputs/Unknown")
        assert [names[int(u.get("index")) - 1] for u in outputs] == list(deps), model
        for u in outputs:
            out = names[int(u.get("index")) - 1]
            assert u.get("dependencies") is not None, (model, out)
            got = [names[int(i) - 1] for i in u.get("dependencies").split()]
            assert got == list(deps[out]), (model, out)
            assert all(md.modelVariables[int(i) - 1].causality == "input" for i in u.get("dependencies").split())
        assert root.find("ModelStructure/InitialUnknowns") is None, model
        assert all(v.initial == "exact" for v in md.modelVariables if v.causality == "output"), model


@pytest.mark.parametrize("model", list(MODELS))
def test_outputs_change_exactly_with_the_inputs_they_declare(model, load_fmu, fmu_extracted):
    deps = declared_dependencies(fmu_extracted[model][1])
    assert set(deps) == set(_outputs(model))
    f = load_fmu(model)
    base = _base(model)
    f.init(**PARAMETERS.get(model, {}), **base)
    before = _read(f, model)
    assert all(math.isfinite(x) for x in before.values()), before
    checked = 0
    for p in _inputs(model):
        f.set(**{p.name: base[p.name] + 0.01 * SCALE[p.unit]})
        after = _read(f, model)
        for out in _outputs(model):
            declared = p.name in deps[out]
            if declared and (model, out.split("[")[0]) in DISCRETE:
                continue
            changed = after[out] != before[out]
            assert changed == declared, (f"{model}: {out} {'changed' if changed else 'did not change'} "
                                         f"when {p.name} was set; declared {'dependent' if declared else 'independent'}")
            checked += 1
        f.set(**{p.name: base[p.name]})
        assert _read(f, model) == before, (model, p.name)          # set back: the same outputs again
    assert checked == len(_inputs(model)) * len(_outputs(model)) - sum(
        len(deps[o]) for o in _outputs(model) if (model, o.split("[")[0]) in DISCRETE)
    print(f"{model}: {len(_inputs(model))} inputs x {len(_outputs(model))} outputs, {checked} pairs checked")


def test_the_gates_firing_follows_its_command_without_a_step(load_fmu):
    """The one discrete output: the gate stops firing when its command is set to zero (below the
    deadband) and fires again when it is set back, with no fmi2DoStep."""
    f = load_fmu("ThrustGate")
    base = _base("ThrustGate")
    f.init(**PARAMETERS["ThrustGate"], **base)
    assert f.get("firing") == 1.0
    f.set(accel_cmd=(0.0, 0.0, 0.0))
    assert f.get("firing") == 0.0
    f.set(**{k: v for k, v in base.items() if k.startswith("accel_cmd")})
    assert f.get("firing") == 1.0
