"""Targets for supervised children in tests/faults/test_child_start.py: what a child sees."""
import atexit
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
            "has_marker": marker in sys.modules, "stderr_fd": sys.stderr.fileno(),
            "exit_functions": atexit._ncallbacks()}


def _name(handler):
    if handler is signal.default_int_handler:
        return "default_int_handler"
    return {signal.SIG_IGN: "SIG_IGN", signal.SIG_DFL: "SIG_DFL"}.get(handler, "python")


def fail(message):
    """Raise an error whose traceback the child would pickle with tblib installed."""
    try:
        raise ValueError("inner")
    except ValueError:
        from master.errors import OrbattError
        raise OrbattError(message)


def exit_with(code):
    """Leave the child with an exit code, writing no result."""
    os._exit(code)
