"""The slew margin's parameters in the built controller FMUs: declared in
modelDescription.xml after the paper's variables, and used by the FMU's slew_time output."""
import math

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from orbatt_core.interfaces import PAPER_INERTIA

pytestmark = pytest.mark.fmus

CONTROLLERS = ("LyapunovMRPController", "MRPFeedbackController")


@pytest.mark.parametrize("model", CONTROLLERS)
def test_the_fmu_declares_the_margin_parameters(fmu_extracted, model):
    md, _ = fmu_extracted[model]
    var = {v.name: v for v in md.modelVariables}
    for name, unit, start in (("slew_margin", "s", 0.0), ("slew_margin_factor", None, 1.0)):
        v = var[name]
        assert (v.causality, v.variability, v.type, v.unit, float(v.start)) == \
            ("parameter", "fixed", "Real", unit, start), name
    # after the model's own variables: the paper's value references did not move
    assert var["slew_margin"].valueReference > var["slew_time"].valueReference


@pytest.mark.parametrize("model", CONTROLLERS)
def test_the_fmus_slew_time_carries_the_margin(load_fmu, model):
    phi = math.radians(60.0)
    ref = (0.0, 0.0, math.tan(phi / 4))
    i_max = max(np.linalg.eigvalsh(np.array(PAPER_INERTIA)))
    paper = 2.0 * math.sqrt(i_max * phi / 0.1)          # eq. (34), torque_max = 0.1 N m
    plain, wide = load_fmu(model), load_fmu(model)
    plain.init()
    wide.init(slew_margin=15.0, slew_margin_factor=1.2)
    for f in (plain, wide):
        f.set(sigma_ref=ref)
    assert plain.get("slew_time") == pytest.approx(paper, rel=1e-12)
    assert wide.get("slew_time") == pytest.approx(1.2 * paper + 15.0, rel=1e-12)


@pytest.mark.parametrize("values, fragment", [({"slew_margin": -5.0}, "slew_margin must be >= 0 s"),
                                              ({"slew_margin_factor": 0.5}, "slew_margin_factor must be >= 1")])
def test_the_fmu_refuses_a_margin_out_of_range(load_fmu, values, fragment):
    f = load_fmu("LyapunovMRPController")
    with pytest.raises(FMICallException):
        f.init(**values)
    assert any(fragment in m for m in f.messages(min_status=3)), f.messages()
