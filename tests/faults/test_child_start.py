"""The supervised child's start (master.engine.supervise.run_in_child): forked from a one-thread
process, spawned (``python -m master.engine.supervise``) otherwise, and the same child either way."""
import atexit
import builtins
import io
import json
import os
import signal
import sys
import tempfile
import threading
import types
from pathlib import Path

import pytest

from master.engine import supervise
from master.errors import OrbattError

pytestmark = pytest.mark.faults

HERE = Path(__file__).resolve().parent
#: a module only this (parent) process has: a forked child has it too, a spawned one not
MARKER = "orbatt_test_parent_marker"


@pytest.fixture(autouse=True)
def _probe_importable(monkeypatch):
    monkeypatch.setitem(sys.modules, MARKER, types.ModuleType(MARKER))
    # a spawned child finds tests/faults/child_probe.py through PYTHONPATH, a forked one has it
    monkeypatch.syspath_prepend(str(HERE))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(HERE), os.environ.get("PYTHONPATH", "")]))


def _probe(start):
    end = supervise.run_in_child("child_probe:probe", (MARKER,), start=start)
    assert end.how == "ok", (end.how, end.info)
    return end.value


@pytest.mark.parametrize("start", ["fork", "spawn"])
def test_the_child_is_a_new_supervised_process_in_its_own_folder_and_session(start, monkeypatch, tmp_path):
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))    # the parent's cached choice
    monkeypatch.setattr(sys, "stderr", io.StringIO())          # the parent's stderr in memory
    old = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGUSR1)}
    try:
        for s in old:                                          # the parent's own handlers
            signal.signal(s, lambda *a: None)
        seen = _probe(start)
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    assert seen["pid"] != os.getpid() and seen["own_session"] and seen["supervised"] == "1"
    tmp = Path(seen["tmp"])
    assert seen["tmpdir_env"] == seen["tmp"] and tmp.parent == tmp_path and tmp.name.startswith("orbatt_fmu_")
    assert not tmp.exists()                      # the parent removed the child's folder
    assert seen["sigint"] == "default_int_handler" and seen["sigterm"] == "SIG_DFL" and seen["sigusr1"] == "SIG_DFL"
    assert seen["stderr_fd"] == 2
    assert seen["has_marker"] is (start == "fork")
    # the child's exit functions are its own: the extraction clean-up, and (spawned) pythonfmu's workaround
    assert seen["exit_functions"] <= (1 if start == "fork" else 2)


def test_auto_forks_in_a_one_thread_process_and_spawns_from_a_process_with_threads(monkeypatch):
    with monkeypatch.context() as m:              # a one-thread process (orbatt; a test worker may have more)
        m.setattr(supervise.threading, "active_count", lambda: 1)
        assert _probe("auto")["has_marker"]
    out = {}
    t = threading.Thread(target=lambda: out.update(_probe("auto")))
    t.start()
    t.join(60)
    assert out and not out["has_marker"]


@pytest.mark.parametrize("start", ["fork", "spawn"])
def test_an_ignored_sigint_stays_ignored_in_the_child_and_handlers_are_reset(start):
    old = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)         # e.g. started in the background by a shell
        signal.signal(signal.SIGTERM, lambda *a: None)        # the parent's own handler
        seen = _probe(start)
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    assert seen["sigint"] == "SIG_IGN" and seen["sigterm"] == "SIG_DFL"


def test_the_parents_exit_functions_do_not_run_in_a_forked_child(tmp_path):
    mark = tmp_path / "parent_exit_function_ran"
    def parent_exit():
        mark.write_text(str(os.getpid()))
    atexit.register(parent_exit)
    try:
        assert _probe("fork")["has_marker"]
        assert not mark.exists()
    finally:
        atexit.unregister(parent_exit)


def _carried(exc):
    """The error and every error it carries (cause, context, an ExceptionGroup's members)."""
    out, todo = [], [exc]
    while todo:
        e = todo.pop()
        if e is not None and all(e is not x for x in out):
            out.append(e)
            todo += [e.__cause__, e.__context__, *getattr(e, "exceptions", ())]
    return out


@pytest.mark.parametrize("start", ["fork", "spawn"])
def test_an_error_in_the_child_arrives_as_its_messages_without_any_traceback(start):
    pytest.importorskip("tblib.pickling_support")
    if not hasattr(builtins, "ExceptionGroup"):
        pytest.skip("ExceptionGroup: Python >= 3.11")
    end = supervise.run_in_child("child_probe:fail", ("deliberate",), start=start)
    assert end.how == "error" and isinstance(end.error, OrbattError) and str(end.error) == "deliberate"
    carried = _carried(end.error)
    assert sorted(type(e).__name__ for e in carried) == ["ExceptionGroup", "OrbattError", "RuntimeError", "ValueError"]
    assert all(e.__traceback__ is None for e in carried)


@pytest.mark.parametrize("start", ["fork", "spawn"])
@pytest.mark.parametrize("code, status", [(5, 5), (None, 0), ("a message", 1)])
def test_system_exit_in_the_child_gives_the_exit_status_a_new_python_gives(start, code, status):
    end = supervise.run_in_child("child_probe:exit_by_system_exit", (code,), start=start)
    assert end.returncode == status


@pytest.mark.parametrize("start", ["fork", "spawn"])
def test_an_exit_without_a_result_is_reported_with_its_code(start):
    end = supervise.run_in_child("child_probe:exit_with", (7,), start=start)
    assert end.how == "exit" and end.returncode == 7 and "exit code 7" in end.info["message"]
