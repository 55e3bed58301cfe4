"""Build the project's FMUs from ``fmu_sources/`` with pythonfmu.

Each FMU ships its slave script plus the ``orbatt_core`` and ``orbatt_fmi``
packages as pythonfmu project files, ``orbatt_core`` without the modules of
``orbatt_core.MASTER_ONLY`` (the master's NumPy code): what an FMU ships uses
only the standard library. A build is skipped when the stamp next to the FMU
(``<Model>.fmu.sha256``) records the SHA-256 of all its inputs and the SHA-256 the FMU
file still has; an FMU changed after it was built is built again, with a warning.

Where: a checkout builds into its ``fmus/``; an installed orbatt into the user's cache
(:mod:`master.fmi.cache`); ``ORBATT_FMU_DIR`` overrides both; ``orbatt build --out DIR``
writes the FMUs into a folder of the user's, replacing only FMUs it wrote there itself.

On Linux the FMU's ``binaries/linux64/<Model>.so`` is then our life-cycle library
(``fmu_sources/native/lifecycle.c``, compiled here with the system C compiler), which
forwards the FMI calls to pythonfmu's export library, shipped unchanged next to it as
``libpythonfmu-export.so``, and releases the interpreter state at process exit before
that library's static destructors run (pythonfmu 0.7's exit-time use-after-free;
see the C file). In a host with no Python in its process it finds a CPython >= 3.10 itself;
its second choice is the Python that built the FMU, recorded here in
``resources/orbatt-python.txt`` (:func:`python_record`).
"""
import compileall
import contextlib
import functools
import hashlib
import logging
import os
import shutil
import sys
import sysconfig
import tempfile
import zipfile
from pathlib import Path

from orbatt_core import MASTER_ONLY
from orbatt_core.interfaces import MODELS as REGISTRY

from ..config.locate import checkout, package_folder, shipped
from ..config.pinning import HEX64
from ..errors import BuildError
from .cache import file_sha256, fmu_cache_dir
from .ccompiler import compile_shared
from .fmu_docs import markdown, write_docs

#: the source checkout this master runs from, or None for an installed orbatt
ROOT = checkout()
#: the slave scripts and native/ (the checkout's fmu_sources/, or the installed package data)
SOURCES = shipped("fmu_sources")
#: the checkout's FMU folder (None for an installed orbatt, whose FMUs are in the user's cache)
FMU_DIR = ROOT / "fmus" if ROOT is not None else None
#: overrides where project models' FMUs are built and read
FMU_DIR_ENV = "ORBATT_FMU_DIR"


def fmu_dir():
    """Where project models' FMUs are: ``ORBATT_FMU_DIR`` if set; else the checkout's ``fmus/``;
    else, for an installed orbatt, the user's cache (:func:`master.fmi.cache.fmu_cache_dir`,
    created private; BuildError when it is not this user's alone)."""
    if os.environ.get(FMU_DIR_ENV):
        return Path(os.environ[FMU_DIR_ENV]).expanduser()
    if FMU_DIR is not None:
        return FMU_DIR
    return fmu_cache_dir(sources_digest())


def user_fmu_dir():
    """True when :func:`fmu_dir` is a folder the user named (``ORBATT_FMU_DIR``): an FMU there that
    orbatt did not write, or that changed since, is the user's and is not rebuilt over."""
    return bool(os.environ.get(FMU_DIR_ENV))


@functools.lru_cache(maxsize=None)
def sources_digest():
    """16 hex digits of a SHA-256 over everything every model's FMU is built from (the slave
    scripts, the shipped packages, the native source, pythonfmu's version and this Python's
    record): the cache's FMU folder is per content, so two installations (another commit, another
    pythonfmu, another base Python) never rebuild each other's FMUs. Per process."""
    from importlib import metadata
    h = hashlib.sha256(f"pythonfmu {metadata.version('pythonfmu')}\n".encode())
    if _wraps_linux_binary():
        h.update(python_record())
    files = {}
    for model in MODELS:
        for f in _inputs(model, SOURCES):
            files[str(f)] = f
    for key in sorted(files):
        h.update(files[key].name.encode())
        h.update(files[key].read_bytes())
    return h.hexdigest()[:16]


PROJECT_PACKAGES = ("orbatt_core", "orbatt_fmi")
NATIVE_SOURCE = Path("native") / "lifecycle.c"      # under fmu_sources/
EXPORT_LIBRARY = "libpythonfmu-export.so"          # name lifecycle.c loads from its own folder
#: the build interpreter's record lifecycle.c reads (BUILD_RECORD there), inside the FMU
PYTHON_RECORD = "resources/orbatt-python.txt"
_compiled: dict[str, bytes] = {}                   # {source SHA-256: library bytes}, per process

#: Models built by `orbatt build`, in build order (the registry, orbatt_core.interfaces.MODELS).
MODELS = tuple(REGISTRY)


def _shipped(pkg, path):
    """True for a file of project package ``pkg`` that the FMUs ship (not a MASTER_ONLY module)."""
    return not (pkg == "orbatt_core" and path.suffix == ".py" and path.stem in MASTER_ONLY
                and path.parent.name == "orbatt_core")


def _package_source(pkg, sources):
    """The folder of project package ``pkg`` for a build from ``sources``: ``sources/pkg`` when it
    has one (a checkout's fmu_sources/, a copy of it), else the installed package's."""
    inside = Path(sources) / pkg
    return inside if inside.is_dir() else package_folder(pkg)


def _stage_packages(sources, tmp):
    """The project packages as pythonfmu project folders: ``orbatt_core`` copied into ``tmp``
    without its MASTER_ONLY modules (and without caches), ``orbatt_fmi`` as it is."""
    out = []
    for pkg in PROJECT_PACKAGES:
        src = _package_source(pkg, sources)
        if pkg == "orbatt_core":
            dst = Path(tmp) / pkg
            shutil.copytree(src, dst, ignore=lambda folder, names: [
                n for n in names if n == "__pycache__" or not _shipped(pkg, Path(folder) / n)])
            src = dst
        out.append(src)
    return out


def _inputs(model, sources):
    files = [sources / f"{model}.py", Path(__file__).parent / "fmu_docs.py"]
    for pkg in PROJECT_PACKAGES:
        files += sorted(p for p in _package_source(pkg, sources).rglob("*.py") if _shipped(pkg, p))
    if _wraps_linux_binary():
        files.append(sources / NATIVE_SOURCE)
    return files


def _wraps_linux_binary():
    """True where the build compiles and ships the native life-cycle library (Linux)."""
    return sys.platform.startswith("linux")


def python_record():
    """Bytes of ``resources/orbatt-python.txt``: this Python's shared library and installation.

    The FMU's binary (lifecycle.c) tries this library second when the host process has no
    Python (after ``ORBATT_FMU_PYTHON``). Without a shared libpython (a build without
    ``--enable-shared``) there is no ``library=`` line and the binary goes on to the system's.
    """
    v = sysconfig.get_config_var
    soname = v("INSTSONAME") or v("LDLIBRARY") or ""
    library = Path(v("LIBDIR") or "", soname)
    lines = ["# The CPython that built this FMU (orbatt build). The FMU's binary tries it second when",
             "# the host process has no Python (docs/other_tools.md: ORBATT_FMU_PYTHON, this, the",
             "# system's libpython3.X.so.1.0, the python3 on PATH).",
             f"version={sys.version_info[0]}.{sys.version_info[1]}",
             f"home={sys.base_prefix}"]
    if v("Py_ENABLE_SHARED") and ".so" in soname and library.is_file():
        lines.append(f"library={library}")
    return ("\n".join(lines) + "\n").encode()


def _compile_lifecycle(source):
    """Bytes of the life-cycle library compiled from ``source`` (cached per process).

    Raises BuildError (one line) when no C compiler is found or compilation fails.
    """
    import fmpy                     # fmpy (heavy): loaded when a life-cycle library is compiled only
    code = Path(source).read_bytes()
    key = hashlib.sha256(code).hexdigest()
    if key in _compiled:
        return _compiled[key]
    headers = Path(fmpy.__file__).parent / "c-code"         # FMI 2.0 headers shipped with fmpy
    # no Python header: the binary takes the Python C API by dlsym (no link-time Python symbol)
    flags = [f"-I{headers}", "-Wl,-z,nodelete"]
    with tempfile.TemporaryDirectory(prefix="orbatt_native_") as tmp:
        out = Path(tmp) / "lifecycle.so"
        compile_shared(Path(source), out, "the FMUs' native life-cycle library, built by orbatt build",
                       flags=flags, libs=["-ldl", "-pthread"])
        _compiled[key] = out.read_bytes()
    return _compiled[key]


def _ship_lifecycle(fmu, model, library, extra=None):
    """Rewrite ``fmu``: pythonfmu's ``binaries/linux64/<model>.so`` becomes
    ``binaries/linux64/libpythonfmu-export.so`` and ``library`` takes its name; ``extra``
    ({member name: bytes}) is added."""
    binary = f"binaries/linux64/{model}.so"
    tmp = fmu.with_name(fmu.name + ".tmp")
    with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zout:
        names = zin.namelist()
        if binary not in names:
            raise BuildError(f"{fmu}: pythonfmu wrote no {binary}; cannot add the life-cycle library")
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == binary:
                zout.writestr(f"binaries/linux64/{EXPORT_LIBRARY}", data)
                data = library
            zout.writestr(info, data, compress_type=zipfile.ZIP_DEFLATED)
        for name, data in (extra or {}).items():
            zout.writestr(name, data, compress_type=zipfile.ZIP_DEFLATED)
    os.replace(tmp, fmu)


def source_hash(model, sources=None):
    """SHA-256 over the slave script and every project file shipped with it."""
    import pythonfmu                # pythonfmu: loaded by the build and its hash only, not by a run
    h = hashlib.sha256(f"pythonfmu {pythonfmu.__version__}\n".encode())
    if _wraps_linux_binary():            # the build interpreter it records (resources/)
        h.update(python_record())
    for f in _inputs(model, Path(sources) if sources is not None else SOURCES):
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()


#: the one-line stamp of orbatt 0.1.0: the sources' SHA-256 only
_OLD_STAMP = "a stamp of an older orbatt (without the FMU's SHA-256)"


def read_stamp(stamp):
    """(source SHA-256, FMU SHA-256) that ``<Model>.fmu.sha256`` records; the string
    :data:`_OLD_STAMP` for the one-line stamp of orbatt 0.1.0; None when the file is missing,
    a link, or not one that orbatt build wrote."""
    try:
        if Path(stamp).is_symlink():
            return None
        lines = Path(stamp).read_text(encoding="utf-8").split()
    except (OSError, UnicodeDecodeError):
        return None
    if len(lines) == 3 and lines[1] == "fmu-sha256" and all(_is_hex64(x) for x in lines[::2]):
        return lines[0], lines[2]
    if len(lines) == 1 and _is_hex64(lines[0]):
        return _OLD_STAMP
    return None


def write_stamp(stamp, source_digest, fmu_digest):
    """Record, beside an FMU, the SHA-256 of its sources and of the FMU file itself."""
    Path(stamp).write_text(f"{source_digest}\nfmu-sha256 {fmu_digest}\n", encoding="utf-8")


def _is_hex64(x):
    return HEX64.fullmatch(x) is not None


def built_state(model, dest, sources=None):
    """Why ``dest/<model>.fmu`` cannot be used as built (None when it can): 'missing', 'out of date
    with its sources', 'not written by orbatt build' (no stamp, or a link), 'built by an older
    orbatt' or 'changed since orbatt built it' (its SHA-256 is not the one recorded when it was built)."""
    fmu, stamp = Path(dest) / f"{model}.fmu", Path(dest) / f"{model}.fmu.sha256"
    if fmu.is_symlink():
        return "not written by orbatt build"
    if not fmu.is_file():
        return "missing"
    rec = read_stamp(stamp)
    if rec is None:
        return "not written by orbatt build"
    if rec == _OLD_STAMP:
        return "built by an older orbatt"
    if rec[1] != file_sha256(fmu):
        return "changed since orbatt built it"
    if rec[0] != source_hash(model, Path(sources) if sources is not None else SOURCES):
        return "out of date with its sources"
    return None


@contextlib.contextmanager
def _folder_lock(folder):
    """An exclusive lock on ``folder`` itself (flock on its descriptor: no lock file left in a
    folder of the user's), held while one process checks and builds an FMU there."""
    try:
        import fcntl
    except ImportError:             # not POSIX: no lock (concurrent first builds may race)
        yield
        return
    fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0) | getattr(os, "O_CLOEXEC", 0))
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)


def _refusal(fmu, stamp, rec, actual, replace_changed, force_hint):
    """Why the existing ``fmu`` (or its stamp) may not simply be rebuilt over (None when it is
    orbatt's, unchanged or merely stale); BuildError where it is a user's (``replace_changed``
    False), else the reason for a warning."""
    if fmu.is_symlink() or stamp.is_symlink():
        why = "is a symbolic link"
    elif not fmu.exists():
        if not stamp.exists() or rec is not None:
            return None
        why = f"does not exist, but {stamp.name} does and orbatt did not write it"
    elif rec is None:
        why = "has no stamp of orbatt build"
    elif rec == _OLD_STAMP:
        return None if replace_changed else "built by an older orbatt; building it again"
    elif rec[1] != actual:
        why = f"changed since orbatt built it (SHA-256 {actual[:16]}..., recorded {rec[1][:16]}...)"
    else:
        return None
    if not replace_changed:
        raise BuildError(f"{fmu}: {why}; not replaced (remove it, or {force_hint} to replace it)")
    return f"{why}; building it again"


def build_fmu(model, dest=None, sources=None, force=False, replace_changed=True, warn=None,
              force_hint="pass --force"):
    """Build ``dest/<model>.fmu`` (default :func:`fmu_dir`); return (path, built), built False when up to date.

    Up to date means that the stamp beside it records the SHA-256 of the current sources and
    the SHA-256 the FMU file has now. An FMU whose file changed after it was built, that has no
    stamp of orbatt's or that is a link is rebuilt with a warning (``warn``, default: a line on
    stderr) when ``replace_changed`` (orbatt's own folders: a checkout's fmus/, the cache), and
    refused with BuildError naming the file otherwise (a user's folder: ``orbatt build --out``,
    ``ORBATT_FMU_DIR``; ``force`` replaces it, ``force_hint`` says how). An FMU built by an older
    orbatt is rebuilt (with a note in a user's folder).

    Concurrent builds into one folder are serialised by a lock on the folder; the FMU and its
    stamp are written under fresh names in the folder and renamed into place (a link under the
    name is replaced, never written through; a reader never sees half a file).
    """
    dest = Path(dest) if dest is not None else fmu_dir()
    sources = Path(sources) if sources is not None else SOURCES
    dest.mkdir(parents=True, exist_ok=True)
    script = sources / f"{model}.py"
    if not script.is_file():
        raise BuildError(f"no slave script {script} for model {model}")
    fmu = dest / f"{model}.fmu"
    stamp = dest / f"{model}.fmu.sha256"
    digest = source_hash(model, sources)
    with _folder_lock(dest):
        if not force:
            rec = read_stamp(stamp)
            actual = file_sha256(fmu) if fmu.is_file() and not fmu.is_symlink() else None
            if rec is not None and rec == (digest, actual):
                return fmu, False
            note = _refusal(fmu, stamp, rec, actual, replace_changed, force_hint)
            if note:
                (warn or _warn)(f"{fmu}: {note}")
        _build_into(model, script, sources, dest, fmu, stamp, digest)
    return fmu, True


def _build_into(model, script, sources, dest, fmu, stamp, digest):
    """Build ``model`` in a fresh folder inside ``dest``, then rename the FMU and then its stamp
    into place (each rename atomic)."""
    from pythonfmu.builder import FmuBuilder     # pythonfmu: loaded when an FMU is built only
    logging.getLogger("pythonfmu").setLevel(logging.WARNING)
    # compiled first: a missing compiler leaves no half-built FMU behind
    lifecycle = _compile_lifecycle(sources / NATIVE_SOURCE) if _wraps_linux_binary() else None
    try:
        with tempfile.TemporaryDirectory(prefix=".orbatt-build-", dir=dest) as tmp, \
                tempfile.TemporaryDirectory(prefix="orbatt_doc_") as doc, \
                tempfile.TemporaryDirectory(prefix="orbatt_pkg_") as pkgs:
            write_docs(model, doc)
            out = Path(FmuBuilder.build_FMU(script, dest=Path(tmp) / fmu.name, documentation_folder=doc,
                                            project_files=_stage_packages(sources, pkgs)))
            if lifecycle is not None:
                _ship_lifecycle(out, model, lifecycle, {PYTHON_RECORD: python_record()})
            new_stamp = Path(tmp) / stamp.name
            write_stamp(new_stamp, digest, file_sha256(out))
            os.replace(out, fmu)
            os.replace(new_stamp, stamp)
        if ROOT is not None and sources == SOURCES and (ROOT / "docs").is_dir():
            docs_dir = ROOT / "docs" / "fmus"        # a checkout's docs/fmus/ follows its FMUs
            docs_dir.mkdir(exist_ok=True)
            (docs_dir / f"{model}.md").write_text(markdown(model), encoding="utf-8")
    except BuildError:
        raise
    except Exception as exc:  # pythonfmu raises many types; report them as one line
        raise BuildError(f"building {model} from {script} failed: {type(exc).__name__}: {exc}") from exc


def _warn(msg):
    print(f"orbatt: warning: {msg}", file=sys.stderr)


def compile_bytecode():
    """Compile a checkout's master and core sources to bytecode once (True when all compiled).

    A regular ``pip install`` does this; an editable install (a checkout's) leaves it to
    the first import of each module, and where ``PYTHONDONTWRITEBYTECODE`` is set (some CI
    sandboxes) every process (each run's supervised child, each test subprocess) compiles
    them again: about 30 s of the test suite here. Not writable, or not a checkout: nothing
    is compiled.
    """
    ok = True
    for folder in ((ROOT / "master", SOURCES) if ROOT is not None else ()):
        if folder.is_dir() and os.access(folder, os.W_OK):
            ok = bool(compileall.compile_dir(str(folder), quiet=2)) and ok
    return ok


def build_all(dest=None, models=MODELS, force=False, report=print, replace_changed=True):
    """Build every model into ``dest`` (default :func:`fmu_dir`); return the list of FMU paths."""
    dest = Path(dest) if dest is not None else fmu_dir()
    paths = []
    for m in models:
        path, built = build_fmu(m, dest=dest, force=force, replace_changed=replace_changed)
        report(f"{'built' if built else 'up to date'}: {path}")
        paths.append(path)
    return paths
