"""System tier: the attitude-only loop agrees with Basilisk, over a short run.

The same loop as ``benchmarks/bench_basilisk.py`` (its functions, loaded from the file): a
hub with three balanced wheels, mrpFeedback (controlLawType 1) → rwMotorTorque, RK4 at 0.5 s,
against ``paper_attitude_only`` through the FMUs and on the core, σ_B/N and ω_B/N every 10 s.
Basilisk is the optional extra ``pip install -e '.[peers]'``: without the package ``Basilisk``
the module is skipped, and says so (with ORBATT_REQUIRE_PEERS set, as in .ci/run's peers
stage, it fails instead); an installed Basilisk that fails to import fails.
"""
import importlib.util
import os
from pathlib import Path

import pytest

pytestmark = pytest.mark.system

if importlib.util.find_spec("Basilisk") is None:
    if os.environ.get("ORBATT_REQUIRE_PEERS"):          # .ci/run's peers stage: it must run
        pytest.fail("ORBATT_REQUIRE_PEERS is set but Basilisk (bsk) is not installed in this Python",
                    pytrace=False)
    pytest.skip("Basilisk (bsk) is not installed: pip install -e '.[peers]' -c constraints-test.txt "
                "(CI runs this module in its own venv, .ci/run)", allow_module_level=True)

ROOT = Path(__file__).resolve().parents[2]
#: [s] long enough for the saturated start, the settling and the tail (61 samples)
DURATION_S = 600.0


def _bench():
    spec = importlib.util.spec_from_file_location("bench_basilisk", ROOT / "benchmarks" / "bench_basilisk.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


bench = _bench()


@pytest.fixture(scope="module")
def basilisk():
    """Basilisk's samples of the loop with the scenario's numbers (law 1) and with law 0."""
    p = bench.loop_parameters(bench.SCENARIO, DURATION_S)
    assert p["control_law_type"] == 1
    return {law: bench.basilisk_loop(dict(p, control_law_type=law))["samples"] for law in (0, 1)}


@pytest.mark.parametrize("backend", ["fmi", "core"])
def test_trajectory_agrees_with_basilisk(basilisk, backend, tmp_path):
    orb = bench.orbatt_trajectory(tmp_path, bench.SCENARIO, DURATION_S, backend)
    assert [s[0] for s in orb] == [10.0 * k for k in range(61)]
    d, at, n = bench.max_difference(basilisk[1], orb)
    assert n == 61
    assert d <= bench.TOLERANCE, (d, at)
    # the benchmark's own check passes on the same samples
    assert bench.check_agreement(basilisk[1], orb, backend, bench.TOLERANCE) == d


def test_the_check_sees_another_control_law(basilisk, tmp_path):
    """controlLawType 0 (ω × H with the reference rate, here 0: no gyroscopic term) is another
    loop: the comparison must see it and the benchmark's check must fail."""
    orb = bench.orbatt_trajectory(tmp_path, bench.SCENARIO, DURATION_S, "core")
    d, _, _ = bench.max_difference(basilisk[0], orb)
    assert d > 1e-6
    with pytest.raises(SystemExit, match="disagree"):
        bench.check_agreement(basilisk[0], orb, "core", bench.TOLERANCE)
