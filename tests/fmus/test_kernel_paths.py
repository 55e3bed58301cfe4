"""The kernel paths of the FMUs' life-cycle library (fmu_sources/native/lifecycle.c) on a probe FMU.

A slave with a :attr:`orbatt_fmi.PortSlave.KERNEL` is stepped (a stateful model) or evaluated (a
feedthrough model) by the library calling the kernel itself. Every way a kernel can answer must
give what pythonfmu's path (the slave's ``do_step`` and ``get_real``) gives: the same values,
statuses and log lines. The probe's input ``mode`` picks the answer: 0 the output vector as a
tuple (the normal case), 1 as a list (stored by ``put_kernel_outputs``), 2 with a value that is
not finite, 3 an exception, 4 a vector of two values, 5 one entry too many, 6 a vector of three
strings, 7 a BaseException that is not an Exception, 8 a tuple subclass, 9 a tuple of ints.
"""
import math
import textwrap

import numpy as np
import pytest

from master.fmi.build import NATIVE_SOURCE, SOURCES, _compile_lifecycle, _ship_lifecycle, python_record, PYTHON_RECORD

pytestmark = pytest.mark.fmus

PROBE = ('''
    """Probe FMUs of the life-cycle library's kernel paths (tests/fmus/test_kernel_paths.py)."""
    from orbatt_core.interfaces import Port
    from orbatt_fmi import PortSlave

    PORTS = (Port("gain", "parameter", "", "[-] gain", 2.0),
             Port("u", "input", "", "[-] input", 0.0),
             Port("mode", "input", "", "[-] what the kernel answers", 0.0),
             Port("y[1]", "output", "", "[-] output 1", 0.0),
             Port("y[2]", "output", "", "[-] output 2", 0.0),
             Port("y[3]", "output", "", "[-] output 3", 0.0))


    def answer(mode, y):
        if mode == 1:
            return (list(y),)
        if mode == 2:
            return ((y[0], float("inf"), y[2]),)
        if mode == 3:
            raise ValueError("probe: deliberate failure")
        if mode == 4:
            return (y[:2],)
        if mode == 5:
            return (y, 1.0)
        if mode == 6:
            return (("a", "b", "c"),)
        if mode == 7:
            raise Stop("probe: not an Exception")
        if mode == 8:
            return (Vector(y),)
        if mode == 9:
            return ((1, 2, 3),)
        return (y,)


    class Stop(BaseException):
        """What a host's signal handler may raise inside the model (KeyboardInterrupt is one)."""


    class Vector(tuple):
        """A tuple subclass: put stores it as floats, not as it is."""


    class ProbeKernel:
        __slots__ = ("gain", "s")

        def step(self, t, h, x):
            u, mode = x
            self.s += self.gain * u * h
            return answer(mode, (self.s, t + h, u))

        def outputs(self, x):
            u, mode = x
            return answer(mode, (self.gain * u, u * u, -u))


    class {cls}(PortSlave):
        PORTS = PORTS
        MODEL_DESCRIPTION = "kernel probe"
        FEEDTHROUGH = {feedthrough}
        KERNEL = ProbeKernel
        KERNEL_INPUTS = ("u", "mode")
        KERNEL_OUTPUTS = ("y",)

        def setup(self):
            self.kernel.gain = self.v[self.index["gain"]]
            self.kernel.s = 0.0
{method}''')


ADVANCE = """
        def advance(self, t, h):
            self.put_kernel_outputs(self.kernel.step(t, h, self.kernel_inputs()))
"""
COMPUTE = """
        def compute(self):
            self.put_kernel_outputs(self.kernel.outputs(self.kernel_inputs()))
"""


@pytest.fixture(scope="module")
def probes(tmp_path_factory):
    """{model: (model description, unzipped folder)} of the stateful and the feedthrough probe,
    built as ``orbatt build`` builds the project's FMUs (with the life-cycle library)."""
    import zipfile
    from fmpy import read_model_description
    from pythonfmu.builder import FmuBuilder
    base = tmp_path_factory.mktemp("probes")
    library = _compile_lifecycle(SOURCES / NATIVE_SOURCE)
    out = {}
    for cls, feedthrough in (("ProbeStep", False), ("ProbeOutputs", True)):
        src = base / cls
        src.mkdir()
        script = src / f"{cls}.py"
        method = COMPUTE if feedthrough else ADVANCE
        script.write_text(textwrap.dedent(PROBE.format(cls=cls, feedthrough=feedthrough, method=method)))
        fmu = FmuBuilder.build_FMU(script, dest=base, project_files=[SOURCES / "orbatt_core", SOURCES / "orbatt_fmi"])
        _ship_lifecycle(fmu, cls, library, {PYTHON_RECORD: python_record()})
        d = base / f"{cls}_x"
        with zipfile.ZipFile(fmu) as z:
            z.extractall(d)
        out[cls] = (read_model_description(str(fmu)), d)
    return out


@pytest.fixture
def load_probe(probes):
    from fmpy_harness import LoadedFMU
    loaded, log = [], []

    def factory(model, name):
        md, d = probes[model]
        f = LoadedFMU(model, md, d, name, log)
        loaded.append(f)
        return f
    yield factory
    for f in reversed(loaded):
        f.free()


def _drive(f, model, modes):
    """Per step: set u and mode, read y, step, read y; the values (or the failed read's status),
    the step's status and this instance's log lines."""
    from fmpy.fmi1 import FMICallException

    def read():
        try:
            return list(f.get("y"))
        except FMICallException as exc:
            return ("read failed", exc.status)
    f.init()
    rows, n0 = [], len(f.log)
    for k, mode in enumerate(modes):
        f.set(u=0.5 + k, mode=float(mode))
        y = read()
        try:
            f.fmu.doStep(0.5 * k, 0.5)
            status = 0
        except FMICallException as exc:
            status = exc.status
        rows.append((mode, y, status, read()))
    lines = [(s, m.replace(f.name, "X")) for name, s, _, m in f.log[n0:] if name == f.name]
    return rows, lines


# (ProbeStep, 6) is not compared: strings stored in a stateful model's outputs stay there, and
# pythonfmu's own fmi2GetReal then returns with a Python error set (a SystemError in the host)
@pytest.mark.parametrize("model, mode", [(m, k) for m in ("ProbeStep", "ProbeOutputs") for k in (1, 2, 3, 4, 5, 6, 8, 9)
                                         if (m, k) != ("ProbeStep", 6)])
def test_every_kernel_answer_is_handled_as_pythonfmu_does(load_probe, monkeypatch, model, mode):
    modes = [0, 0, mode, 0, 0]
    runs = []
    for fast in (True, False):
        monkeypatch.setenv("ORBATT_FMU_FAST_PATH", "1" if fast else "0")
        f = load_probe(model, f"{model}{mode}{int(fast)}")
        monkeypatch.delenv("ORBATT_FMU_FAST_PATH")
        runs.append(_drive(f, model, modes))
    (fast_rows, fast_lines), (slow_rows, slow_lines) = runs
    assert fast_rows == slow_rows and fast_lines == slow_lines, (fast_rows, slow_rows, fast_lines, slow_lines)
    statuses = [r[2] for r in fast_rows]
    if mode in (1, 8, 9):                           # stored as put stores them (as floats)
        assert statuses == [0] * 5
    elif model == "ProbeStep":                      # the step discarded with one error line; the next steps go on
        assert statuses[:2] == [0, 0] and statuses[2] == 2
        assert any(s == 3 for s, _ in fast_lines), fast_lines
    else:                                           # the read keeps the last outputs, the step fails
        assert statuses == [0, 0, 2, 0, 0], statuses
        assert any(s == 3 for s, _ in fast_lines), fast_lines
    assert all(math.isfinite(v) or mode == 2 for r in fast_rows for v in r[3])


def _slave(model, name):
    import gc
    return next(o for o in gc.get_objects() if type(o).__name__ == model and getattr(o, "instance_name", "") == name)


def test_the_probes_take_the_kernel_path(load_probe, monkeypatch):
    """The probes are served by their kernels: with their own advance and compute broken, they step and
    compute all the same (the library calls the kernels), and the values are the kernels'."""
    for model in ("ProbeStep", "ProbeOutputs"):
        f = load_probe(model, f"{model}claim")
        f.init()
        slave = _slave(model, f.name)
        assert slave._kernel()[0] == (2 if model == "ProbeOutputs" else 1)

        def broken(*args):
            raise RuntimeError("the slave's own method was called")
        slave.advance = slave.compute = broken
        f.set(u=2.0)
        assert np.allclose(f.get("y"), [4.0, 4.0, -2.0] if model == "ProbeOutputs" else [0.0, 0.0, 0.0])
        f.fmu.doStep(0.0, 0.5)
        assert np.allclose(f.get("y"), [4.0, 4.0, -2.0] if model == "ProbeOutputs" else [2.0, 0.5, 2.0])
        assert not any("own method was called" in m for _, _, _, m in f.log)


@pytest.mark.parametrize("model", ("ProbeStep", "ProbeOutputs"))
def test_a_base_exception_in_a_kernel_is_an_error_not_swallowed(load_probe, model):
    """A kernel that raises what is not an Exception (KeyboardInterrupt, the master's Terminated) makes
    the call fail with fmi2Error and its text in the log, as the slave's own methods let it out (they
    catch Exception only), and leaves no Python error set; the next call works. Through pythonfmu's
    path the same exception would tear down pythonfmu's slave (orbatt_fmi.slave's _fail), so only the
    life-cycle library's path is run."""
    from fmpy.fmi1 import FMICallException
    f = load_probe(model, f"{model}stop")
    f.init()
    f.set(u=1.0, mode=7.0)
    n0 = len(f.log)
    with pytest.raises(FMICallException) as exc:
        if model == "ProbeOutputs":
            f.get("y")
        else:
            f.fmu.doStep(0.0, 0.5)
    assert exc.value.status == 3
    assert any(s == 3 and "not an Exception" in m for _, s, _, m in f.log[n0:]), f.log[n0:]
    f.set(u=1.0, mode=0.0)
    f.fmu.doStep(0.5, 0.5)
    assert np.all(np.isfinite(f.get("y")))
