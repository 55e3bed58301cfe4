"""Every model of the registry ``orbatt_core.interfaces.MODELS`` has a slave that matches its
entry: the slave module ``fmu_sources/<name>.py`` defines class ``<name>`` with the registry's
port table and description, initialises and steps with its default start values, and needs
nothing but the standard library (checked in a subprocess in which ``import numpy`` fails)."""
import importlib
import math
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from slave_helpers import log_lines, make_slave
from orbatt_core.interfaces import MODELS

pytestmark = pytest.mark.slaves

FMU_SOURCES = Path(__file__).resolve().parents[2] / "fmu_sources"


def _slave_class(model):
    return getattr(importlib.import_module(model), model)


@pytest.mark.parametrize("model", MODELS)
def test_slave_carries_the_registry_entry(model):
    cls = _slave_class(model)
    assert cls.PORTS == MODELS[model].ports
    assert cls.MODEL_DESCRIPTION == MODELS[model].description


@pytest.mark.parametrize("model", MODELS)
def test_slave_steps_with_its_default_start_values(model):
    """Initialised with the port table's start values, ten 1 s steps succeed, every Real
    output is finite and nothing is logged at warning level or above."""
    s = make_slave(_slave_class(model), name=model)
    for k in range(10):
        assert s.do_step(float(k), 1.0) is True, log_lines(s, 1)
    outputs = [i for i, p in enumerate(s.PORTS) if p.causality == "output" and p.type == "Real"]
    assert outputs
    assert all(math.isfinite(x) for x in s.get_real(outputs))
    assert log_lines(s, 1) == []


#: In a fresh interpreter with numpy made unimportable, import the slave module, instantiate the
#: slave, initialise it and take one step. Prints "ran" and then every module it loaded (after
#: the interpreter's start-up) from a file that is neither the standard library, nor pythonfmu,
#: nor ours (fmu_sources/), one a line; or the exception (type, missing module).
NO_NUMPY = textwrap.dedent(r'''
    import sys
    sys.modules["numpy"] = None            # import numpy now raises ModuleNotFoundError
    model, ours = sys.argv[1], sys.argv[2]
    before = set(sys.modules)              # the interpreter's start-up (site, .pth finders)
    try:
        import importlib
        cls = getattr(importlib.import_module(model), model)
        s = cls(instance_name="x")
        s.setup_experiment(0.0, None, None)
        s.enter_initialization_mode()
        s.exit_initialization_mode()
        assert s.do_step(0.0, 1.0), [m.msg for m in s.log_queue]
        print("ran")
    except ImportError as e:
        print(type(e).__name__, e.name)
        raise SystemExit(0)
    import os, sysconfig
    import pythonfmu
    base = {k: sys.base_prefix for k in ("base", "platbase", "installed_base", "installed_platbase")}
    stdlib = [os.path.realpath(sysconfig.get_paths(vars=base)[k]) + os.sep for k in ("stdlib", "platstdlib")]
    ours = [os.path.realpath(p) + os.sep for p in (ours, os.path.dirname(pythonfmu.__file__))]
    for name, mod in sorted(sys.modules.items()):
        f = getattr(mod, "__file__", None)
        if name in before or not f:
            continue
        f = os.path.realpath(f)
        in_stdlib = any(f.startswith(p) for p in stdlib) and not any(
            d in f.split(os.sep) for d in ("site-packages", "dist-packages"))
        if not (in_stdlib or any(f.startswith(p) for p in ours)):
            print(name, f)
''')


@pytest.mark.parametrize("model", MODELS)
def test_runs_on_the_standard_library_alone(model):
    """The model's slave imports, initialises and steps with numpy made unimportable, and loads
    no module but the standard library's, pythonfmu's and ours (fmu_sources/): an FMU needs
    nothing installed in the host's Python. (With numpy importable the four models that
    imported it before did load it: ``test_the_no_numpy_check_sees_an_import``.)"""
    proc = subprocess.run([sys.executable, "-c", NO_NUMPY, model, str(FMU_SOURCES)], capture_output=True,
                          text=True, timeout=60, env={"PYTHONPATH": str(FMU_SOURCES), "PATH": "/usr/bin:/bin"})
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "ran", (proc.stdout, proc.stderr)


def test_the_no_numpy_check_sees_an_import(tmp_path):
    """The check above reports a slave that imports numpy (directly or through the core), and
    one that loads another package from outside the standard library, so its "ran" means
    something."""
    for name, line in (("NumpySlave", "import numpy"), ("OtherSlave", "import pytest")):
        # a class outside the registry sets its own ports (PortSlave.__init_subclass__)
        src = (FMU_SOURCES / "ThrustGate.py").read_text().replace(
            "class ThrustGate(ClockedSlave):\n", f"{line}\nfrom orbatt_core.interfaces import MODELS\n\n\n"
            f"class {name}(ClockedSlave):\n    PORTS = MODELS['ThrustGate'].ports\n")
        assert f"class {name}(ClockedSlave)" in src
        (tmp_path / f"{name}.py").write_text(src)
        proc = subprocess.run([sys.executable, "-c", NO_NUMPY, name, str(FMU_SOURCES)], capture_output=True,
                              text=True, timeout=60, env={"PYTHONPATH": f"{tmp_path}:{FMU_SOURCES}",
                                                          "PATH": "/usr/bin:/bin"})
        assert proc.returncode == 0, proc.stderr
        out = proc.stdout.strip()
        if name == "NumpySlave":
            assert out == "ModuleNotFoundError numpy", out
        else:
            assert out.startswith("ran") and "\npytest " in out, out


@pytest.mark.parametrize("model", sorted(MODELS))
def test_a_slave_names_its_model_once_as_its_class(model):
    """The class name is the FMU's model name (pythonfmu) and the registry key of its ports,
    description and parameter ranges (PortSlave.__init_subclass__): no string repeats it."""
    src = (FMU_SOURCES / f"{model}.py").read_text()
    assert src.count(f"class {model}(PortSlave)") + src.count(f"class {model}(ClockedSlave)") == 1
    assert f'"{model}"' not in src and f"'{model}'" not in src


@pytest.mark.parametrize("name", list(MODELS))
def test_feedthrough_slaves_are_the_models_with_feeds(name):
    """A slave computes its outputs from its inputs when read (``FEEDTHROUGH``) exactly when its
    registry entry declares direct feedthrough (``feeds``, written as the outputs' dependencies);
    every Feed names the model's own outputs and inputs (output_dependencies raises otherwise)."""
    from orbatt_core.interfaces import output_dependencies
    slave = getattr(importlib.import_module(name), name)
    deps = output_dependencies(name)
    assert slave.FEEDTHROUGH == bool(MODELS[name].feeds) == any(deps.values())
