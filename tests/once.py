"""Expensive fixture results shared by every pytest-xdist worker of a session."""


def once_per_session(tmp_path_factory, key, compute):
    """``compute(folder)`` once per test session, also across pytest-xdist workers.

    A module- or session-scoped fixture runs once per *worker*: with ``-n auto`` the
    tests of one module are spread over the workers, and each of them would repeat an
    expensive run (a 16-orbit scenario, valgrind over every FMU). Here the first worker
    to ask computes, under a lock file in the session's shared temporary folder, and
    pickles the result next to it; the others wait for the lock and read that result.
    ``folder`` is a fresh folder of that shared tree for the computation's files. When
    ``compute`` raises, nothing is kept and the next caller tries again.

    A worker that waits here is idle: the modules that use this also mark their tests
    ``xdist_group``, so that ``--dist loadgroup`` (the README's test command) sends them to
    one worker; the lock keeps any other way of running the tests correct.
    """
    import fcntl
    import hashlib
    import os
    import pickle
    root = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        root = root.parent                       # shared by the workers of this session
    shared = root / "once"
    shared.mkdir(exist_ok=True)
    name = hashlib.sha256(repr(key).encode()).hexdigest()[:16]
    with open(shared / f"{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        done = shared / f"{name}.pickle"
        if done.exists():
            return pickle.loads(done.read_bytes())
        folder = shared / name
        folder.mkdir()
        value = compute(folder)
        done.write_bytes(pickle.dumps(value))
        return value
