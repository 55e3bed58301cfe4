"""Targets for supervised children in tests/faults/test_child_start.py: what a child sees."""
import atexit
import builtins
import os
import signal
import sys
import tempfile


def probe(marker):
    """What the child process is: its temp folder, session, signals, streams and exit functions;
    ``marker``: a module name the parent imported (a forked child has it, a spawned one not)."""
    return {"pid": os.getpid(), "tmp": tempfile.gettempdir(), "tmpdir_env": os.environ.get("TMPDIR"),
            "supervised": os.environ.get("ORBATT_SUPERVISED"), "own_session": os.getsid(0) == os.getpid(),
            "sigint": _name(signal.getsignal(signal.SIGINT)), "sigterm": _name(signal.getsignal(signal.SIGTERM)),
            "sigusr1": _name(signal.getsignal(signal.SIGUSR1)),
            "has_marker": marker in sys.modules, "stderr_fd": sys.stderr.fileno(),
            "exit_functions": atexit._ncallbacks()}


def _name(handler):
    if handler is signal.default_int_handler:
        return "default_int_handler"
    return {signal.SIG_IGN: "SIG_IGN", signal.SIG_DFL: "SIG_DFL"}.get(handler, "python")


def fail(message):
    """Raise an error whose cause is an ExceptionGroup (a member with a traceback) raised while
    handling another error, with tblib's pickling installed in the child (as a Dask-using target
    would have it): every one of them carries a traceback until the supervisor drops them."""
    from tblib import pickling_support
    pickling_support.install()
    from master.errors import OrbattError
    try:
        raise RuntimeError("a member")
    except RuntimeError as exc:
        member = exc
    try:
        raise ValueError("the context")
    except ValueError:
        try:
            raise builtins.ExceptionGroup("the cause", [member])
        except Exception as cause:
            raise OrbattError(message) from cause


def exit_by_system_exit(code):
    """Leave through SystemExit (sys.exit in the target)."""
    raise SystemExit(code)


def exit_with(code):
    """Leave the child with an exit code, writing no result."""
    os._exit(code)
