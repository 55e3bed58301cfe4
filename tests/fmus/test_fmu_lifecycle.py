"""Several pythonfmu FMUs in one process: the paper FMUs of the orbit, guidance, attitude and
controller roles plus a second KeplerOrbit
instance, instantiated, stepped together, terminated and freed, twice (regression for
pythonfmu issue #228, "Generated FMU can't be loaded second time", and for the double
release of the slave's Python objects when a slave method raises)."""
import gc
import math
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from reference import MU, PAPER_INERTIA, TARGET_ELEMENTS, ref_coe2rv, ref_kepler_arc

pytestmark = pytest.mark.fmus

TESTS_DIR = Path(__file__).resolve().parent.parent
HYPERBOLIC = dict(r0=(7000e3, 0.0, 0.0), v0=(0.0, 11000.0, 0.0))     # 11 km/s > escape at 7000 km


def _coupled_run(load_fmu, cycle, n=50, h=1.0):
    """Target and chaser orbits, guidance, attitude and controller stepped in lockstep."""
    tel = TARGET_ELEMENTS
    cel = tel[:5] + (tel[5] - 2.0 / 6823.0,)
    rt0, vt0 = ref_coe2rv(*tel)
    rc0, vc0 = ref_coe2rv(*cel)
    target = load_fmu("KeplerOrbit", f"target{cycle}")
    chaser = load_fmu("KeplerOrbit", f"chaser{cycle}")
    guid = load_fmu("NaaszHallGuidance", f"guidance{cycle}")
    body = load_fmu("WheelRigidBody", f"attitude{cycle}")
    ctrl = load_fmu("LyapunovMRPController", f"controller{cycle}")
    target.init(r0=rt0, v0=vt0)
    chaser.init(r0=rc0, v0=vc0)
    guid.init(chaser_r=rc0, chaser_v=vc0, target_r=rt0, target_v=vt0)
    body.init(sigma0=(0.3, -0.4, 0.5), omega0=(0.01, -0.02, 0.03), max_substep=0.1)
    ctrl.init(inertia=PAPER_INERTIA)
    for k in range(n):
        t = k * h
        guid.set(chaser_r=chaser.get("r"), chaser_v=chaser.get("v"),
                 target_r=target.get("r"), target_v=target.get("v"))
        ctrl.set(sigma=body.get("sigma"), omega=body.get("omega"), h_body=body.get("h_body"),
                 h_wheel=body.get("h_wheel"))
        body.set(wheel_torque=ctrl.get("wheel_torque"))
        for f in (target, chaser, guid, body, ctrl):
            f.fmu.doStep(t, h)
    # the two KeplerOrbit instances are independent: each is on its own arc
    for f, (r0, v0) in ((target, (rt0, vt0)), (chaser, (rc0, vc0))):
        r_ref, _ = ref_kepler_arc(r0, v0, n * h)
        assert np.linalg.norm(f.get("r") - r_ref) < 1e-3, f.name
    # chaser leads by dν = 2/6823 rad near perigee: |Δr| ≈ r_p dν = 2 km (1 − e)
    assert np.linalg.norm(chaser.get("r") - target.get("r")) == pytest.approx(2000.0 * (1 - tel[1]), rel=1e-3)
    assert guid.get("err_theta") == pytest.approx(-2.0 / 6823.0, rel=1e-3)
    assert guid.get("accel_norm") > 0.0
    assert 4 * math.atan(np.linalg.norm(body.get("sigma"))) < 4 * math.atan(math.sqrt(0.5))
    for f in (ctrl, body, guid, chaser, target):
        f.free()
        assert not f.messages(min_status=2), f.messages(min_status=2)


def test_four_fmus_and_a_second_kepler_instance_twice(load_fmu):
    _coupled_run(load_fmu, 0)
    _coupled_run(load_fmu, 1)        # loaded a second time in the same process


def test_failed_initialisations_do_not_release_the_slave_twice(load_fmu):
    """pythonfmu 0.7 releases class and instance again in fmi2FreeInstance after any exception
    it caught: the slave class's reference count would drop by 2 per failed cycle until the
    process crashes. The slaves must not raise, so the count is unchanged."""
    def cycle(k):
        f = load_fmu("KeplerOrbit", f"bad{k}")
        with pytest.raises(FMICallException) as exc:     # the logged error, nothing else
            f.init(**HYPERBOLIC)
        assert exc.value.status == 3
        assert any(f"KeplerOrbit 'bad{k}': orbit is not elliptic" in m for m in f.messages(min_status=3))
        f.free()
        g = load_fmu("KeplerOrbit", f"good{k}")
        g.init()
        g.fmu.doStep(0.0, 10.0)
        g.free()

    cycle(0)                          # make sure the slave module is imported
    cls = sys.modules["KeplerOrbit"].KeplerOrbit
    gc.collect()                      # slave instances are in reference cycles (getter lambdas)
    before = sys.getrefcount(cls)
    for k in range(1, 6):
        cycle(k)
    gc.collect()
    assert sys.getrefcount(cls) == before


SCRIPT = textwrap.dedent(r'''
    import math, sys, tempfile
    from pathlib import Path
    sys.path[:0] = [sys.argv[1], sys.argv[1] + "/fmus"]   # tests/, tests/fmus/: no orbatt import
    from reference import MU, TARGET_ELEMENTS, ref_coe2rv, ref_kepler_arc
    from fmpy_harness import LoadedFMU
    import atexit
    import numpy as np
    from fmpy import extract, read_model_description
    from fmpy.fmi1 import FMICallException
    from master.fmi.fmu import release_pythonfmu_states   # imports fmpy only, not orbatt_core
    atexit.register(release_pythonfmu_states)
    paths = {Path(p).stem: p for p in sys.argv[2:]}
    tmp = Path(tempfile.mkdtemp())
    for cycle in range(2):
        log, fmus = [], {}
        for name, model in (("target", "KeplerOrbit"), ("chaser", "KeplerOrbit"),
                            ("guidance", "NaaszHallGuidance"), ("attitude", "WheelRigidBody"),
                            ("controller", "LyapunovMRPController")):
            d = tmp / f"{cycle}_{name}"          # every instance from its own extraction
            extract(paths[model], str(d))
            fmus[name] = LoadedFMU(model, read_model_description(paths[model]), d, name, log)
        # the FMUs run the code shipped inside them, not a source tree
        assert str(tmp) in sys.modules["orbatt_core"].__file__, sys.modules["orbatt_core"].__file__
        rt0, vt0 = ref_coe2rv(*TARGET_ELEMENTS)
        rc0, vc0 = ref_coe2rv(*(TARGET_ELEMENTS[:5] + (TARGET_ELEMENTS[5] - 2.0 / 6823.0,)))
        fmus["target"].init(r0=rt0, v0=vt0)
        fmus["chaser"].init(r0=rc0, v0=vc0)
        fmus["guidance"].init()
        fmus["attitude"].init(omega0=(0.01, -0.02, 0.03))
        fmus["controller"].init()
        bad = LoadedFMU("WheelRigidBody", read_model_description(paths["WheelRigidBody"]),
                        tmp / f"{cycle}_attitude", "bad", log)
        try:
            bad.init(inertia=np.zeros((3, 3)))
            raise AssertionError("a singular inertia was accepted")
        except FMICallException as e:
            assert e.status == 3, e
        assert any("bad" in n and st == 3 and "inertia" in m for (n, st, _, m) in log), log
        for k in range(100):
            for f in fmus.values():
                f.fmu.doStep(k * 10.0, 10.0)
        for name, (r0, v0) in (("target", (rt0, vt0)), ("chaser", (rc0, vc0))):
            assert np.linalg.norm(fmus[name].get("r") - ref_kepler_arc(r0, v0, 1000.0)[0]) < 1e-3
        bad.free()
        for f in fmus.values():
            f.free()
    assert not any("Fatal" in m for (_, _, _, m) in log), log
    print("LIFECYCLE OK")
''')


def test_fresh_process_runs_shipped_code_and_exits_cleanly(fmu_paths, tmp_path):
    """In a fresh interpreter (nothing of orbatt imported) the FMUs import the orbatt_core
    shipped inside them; two full load/step/free cycles, one failed initialisation, and a
    clean interpreter exit (no 'corrupted double-linked list' abort). The clean exit needs
    the host-side workaround master.fmi.fmu.release_pythonfmu_states (the script registers
    it with atexit): without it pythonfmu 0.7 aborts at exit at random."""
    script = tmp_path / "lifecycle.py"
    script.write_text(SCRIPT)
    models = ("KeplerOrbit", "NaaszHallGuidance", "WheelRigidBody", "LyapunovMRPController")
    proc = subprocess.run([sys.executable, str(script), str(TESTS_DIR)] + [str(fmu_paths[m]) for m in models],
                          capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "LIFECYCLE OK" in proc.stdout
    assert "corrupted" not in proc.stderr and "Fatal" not in proc.stderr


def test_importing_the_fmi_wrapper_registers_nothing_at_exit():
    """master.fmi.fmu registers no atexit handler on import; install_exit_workaround()
    registers release_pythonfmu_states once, however often it is called."""
    code = textwrap.dedent("""
        import atexit
        n0 = atexit._ncallbacks()
        import master.fmi.fmu as f
        n1 = atexit._ncallbacks()
        f.install_exit_workaround()
        f.install_exit_workaround()
        print(n0, n1, atexit._ncallbacks())
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    n0, n1, n2 = map(int, proc.stdout.split())
    assert n1 == n0 and n2 == n0 + 1

