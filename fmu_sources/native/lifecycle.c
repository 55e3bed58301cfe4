/*
 * orbatt FMU life-cycle library (Linux): the binaries/linux64/<Model>.so of every orbatt FMU.
 *
 * Why this exists
 * ---------------
 * 1. The exit-time fault. pythonfmu 0.7.0's export library (shipped next to this file as
 * binaries/linux64/libpythonfmu-export.so, unchanged) keeps the embedded interpreter's
 * state in a namespace-scope std::shared_ptr<PyState> and resets it from an
 * __attribute__((destructor)) function, finalizePythonInterpreter (upstream PR
 * NTNU-IHB/PythonFMU#213, "keep the PyState alive until the library is unloaded").
 * That library has STB_GNU_UNIQUE symbols, so dlclose never unmaps it: it stays until exit.
 * At exit glibc first runs the atexit/__cxa_atexit handlers (which destroy the
 * shared_ptr) and then, from _dl_fini, the destructor, which resets the destroyed
 * shared_ptr again: a use-after-free (valgrind: "Invalid read ... finalizePythonInterpreter
 * ... by _dl_fini") that aborts some hosts with "free(): corrupted unsorted chunks"
 * (upstream issue NTNU-IHB/PythonFMU#228, second symptom, open).
 *
 * 2. A host without Python. pythonfmu's export library has the Python C API as undefined
 * symbols: it loads only into a process that already has libpython in its global scope
 * (upstream NTNU-IHB/PythonFMU#192, #202, #184, #110). This library has no
 * Python symbol at link time at all, so it always loads, and finds a Python itself.
 *
 * What this library does
 * ----------------------
 * At the first fmi2Instantiate it makes sure the process has a CPython >= 3.10 (the stable
 * ABI floor of the fast path below), in this order (docs/other_tools.md says the same):
 *
 *   0. the host's own Python: Py_IsInitialized reachable in the process's global scope
 *      (fmpy, ecospy, libcosimpy, our master; or a libpython the user preloaded). Used as is.
 *   1. ORBATT_FMU_PYTHON: a python executable (asked as in 4) or a libpython path. When set
 *      it is the only candidate: a wrong override is reported, never silently replaced.
 *   2. the Python that built the FMU, recorded by `orbatt build` in resources/orbatt-python.txt
 *      (library=, home=, version= lines).
 *   3. the system's libpython3.X.so.1.0: X of the build first, then 3.20 down to 3.10, by
 *      soname (the dynamic loader's search: LD_LIBRARY_PATH, ld.so.cache, /lib, /usr/lib)
 *      and then in the usual folders the cache may lack (SYSTEM_LIBRARY_DIRS).
 *   4. the python3 on PATH, asked (python3 -I -S) for sysconfig's LIBDIR, INSTSONAME and
 *      LDLIBRARY and for sys.base_prefix.
 *
 * A candidate is opened RTLD_LOCAL first and checked (Py_GetVersion, callable before
 * initialisation: >= 3.10; its standard library present: <home>/lib/python3.X/encodings),
 * and only then made global (RTLD_NOLOAD | RTLD_GLOBAL), so that a rejected library never
 * lends its symbols to anything. The interpreter is then initialised here (see
 * start_interpreter for why with Py_SetPythonHome), its GIL released, and only after that
 * is pythonfmu's export library loaded (by full path, from this library's folder): its
 * PyState sees Py_IsInitialized() true and neither initialises nor finalises Python.
 *
 * When no candidate works, or the slave cannot be created, fmi2Instantiate returns NULL and
 * the host's logger gets one message: every candidate tried and why it failed, and the
 * override variable. Nothing here aborts: the one fatal path of CPython's initialisation
 * (no standard library: "No module named 'encodings'") is checked for before it is taken.
 *
 * The interpreter this library starts is never finalised: at exit the host's own exit
 * handlers and other libraries' destructors run in an order nobody controls, and Py_Finalize
 * there would run Python code (atexit, the collection of every object, numpy's teardown)
 * amid them: the class of exit-time fault this file exists to avoid. The OS takes the memory.
 *
 * Right after loading the export library this library registers an exit handler. Exit
 * handlers run last-registered-first, so this one runs before the export library's static
 * destructors: it calls finalizePythonInterpreter() while the shared_ptr is alive, which
 * empties it (pythonfmu's PyState finalises Python only when it started it, i.e. never
 * once this library has). The static destructor and the later _dl_fini call then find an
 * empty pointer and do nothing.
 *
 * This library is linked with -z nodelete: like the export library it is never unmapped,
 * so its exit handler runs once, at process exit, never at dlclose (finalising the
 * interpreter at dlclose would make a later load initialise Python a second time in
 * the same process, which numpy does not survive). Calling finalizePythonInterpreter
 * earlier (the fmpy master does it from a Python atexit handler) is harmless: a second
 * reset of an empty pointer does nothing.
 *
 * The fast path
 * -------------
 * fmi2GetReal, fmi2SetReal and fmi2DoStep of an orbatt slave (a PortSlave, which registers
 * itself in orbatt_fmi.slave as pythonfmu creates it) call the slave object's get_real,
 * set_real and do_step from here with a cached tuple of value references and interned
 * method names, instead of pythonfmu's per-call lists, name lookup and log-queue strings
 * (about 1 us per call less; benchmarks/bench_attitude_step.py). The same methods of the
 * same object run, so values and statuses are those of pythonfmu's path. Where a PortSlave
 * says so (its _direct, asked once per tuple of value references, and _direct_step, once per
 * object), the call is served here on the slave's own list of values `v`, doing what the
 * method would do: a write stores the floats and sets _dirty and _failed as set_real does;
 * a read takes the values while get_real would compute nothing first; a stateless
 * (feedthrough) slave's fmi2DoStep sets _lazy_stale and _dirty when no error is pending (and a
 * ClockedSlave's, its kernel's time t to t + h). Where a PortSlave has a kernel (its KERNEL, a
 * small object with __slots__; _kernel, asked once per object, says how), the library calls the
 * model's function itself: a stateful model's kernel.step(t, h, x) serves fmi2DoStep, a
 * feedthrough model's kernel.outputs(x) computes the outputs read after new inputs; x holds the
 * slave's input values by name (a 3-tuple per vector), the result is stored into `v` as the
 * slave's put_kernel_outputs would, and every output is checked finite as its _check_outputs
 * does. The slave's flags _in_init, _ready and _init_failed are read after fmi2Instantiate,
 * fmi2Reset, fmi2EnterInitializationMode and fmi2ExitInitializationMode, the only calls that
 * change them (where its _init_flags says so). Anything else (an error to report, a kernel's
 * answer of another shape) calls the method, which does the same again and reports it. When the slave
 * logged, an empty forwarded call lets pythonfmu pass the messages to the host's logger as
 * always. fmi2Reset takes the new slave object pythonfmu creates; fmi2GetRealStatus
 * (fmi2LastSuccessfulTime) answers for the fast fmi2DoStep. Every other function, and every
 * call of a slave that is not an orbatt one, is forwarded. ORBATT_FMU_FAST_PATH=0 at
 * fmi2Instantiate forwards everything. The component the host holds is ours, holding
 * pythonfmu's. The Python C API functions it calls are the stable ABI's (3.10 and later),
 * taken by dlsym from the Python in use into the table `py` below, so no Python header is
 * needed to build this file and no Python symbol is needed to load it.
 *
 * Built by `orbatt build` (master/fmi/build.py) with the system C compiler against the
 * FMI 2.0 headers shipped with fmpy.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <math.h>
#include <pthread.h>
#include <spawn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>
#include <wchar.h>

#include "fmi2Functions.h"

/* Every text here is built by snprintf into a fixed buffer: a path longer than PATH_MAX cannot
 * be opened anyway, and a message cut at 8 KB still names the first candidates. */
#pragma GCC diagnostic ignored "-Wformat-truncation"

#define EXPORT_LIBRARY "libpythonfmu-export.so"
#define OVERRIDE_VARIABLE "ORBATT_FMU_PYTHON"
#define BUILD_RECORD "orbatt-python.txt"        /* in resources/, written by orbatt build */
#define MIN_MINOR 10                            /* CPython 3.10: the stable ABI used below */
#define MAX_MINOR 20                            /* highest libpython3.X.so.1.0 soname tried */

/* Folders a libpython may be in without being in ld.so.cache (ldconfig not run after a
 * `make install` into /usr/local, or a distribution's multiarch folder on another layout). */
#if defined(__x86_64__)
#define MULTIARCH "x86_64-linux-gnu"
#elif defined(__aarch64__)
#define MULTIARCH "aarch64-linux-gnu"
#else
#define MULTIARCH ""
#endif
static const char *const SYSTEM_LIBRARY_DIRS[] = {
    "/usr/local/lib", "/usr/local/lib64", "/usr/lib/" MULTIARCH, "/usr/lib64", "/usr/lib", NULL};

/* The forwarded functions: X(name) for every FMI 2.0 co-simulation function. */
#define FMI2_CS_FUNCTIONS(X) \
    X(fmi2GetTypesPlatform) X(fmi2GetVersion) X(fmi2SetDebugLogging) X(fmi2Instantiate) \
    X(fmi2FreeInstance) X(fmi2SetupExperiment) X(fmi2EnterInitializationMode) \
    X(fmi2ExitInitializationMode) X(fmi2Terminate) X(fmi2Reset) X(fmi2GetReal) \
    X(fmi2GetInteger) X(fmi2GetBoolean) X(fmi2GetString) X(fmi2SetReal) X(fmi2SetInteger) \
    X(fmi2SetBoolean) X(fmi2SetString) X(fmi2GetFMUstate) X(fmi2SetFMUstate) \
    X(fmi2FreeFMUstate) X(fmi2SerializedFMUstateSize) X(fmi2SerializeFMUstate) \
    X(fmi2DeSerializeFMUstate) X(fmi2GetDirectionalDerivative) \
    X(fmi2SetRealInputDerivatives) X(fmi2GetRealOutputDerivatives) X(fmi2DoStep) \
    X(fmi2CancelStep) X(fmi2GetStatus) X(fmi2GetRealStatus) X(fmi2GetIntegerStatus) \
    X(fmi2GetBooleanStatus) X(fmi2GetStringStatus)

#define DECLARE_POINTER(name) static name##TYPE *p_##name;
FMI2_CS_FUNCTIONS(DECLARE_POINTER)

/* ------------------------------------------------------------------------------------------
 * The Python C API, by dlsym. Only pointers to Python objects cross this file (PyObject is
 * opaque here), and every function is of the stable ABI, whose signatures are fixed since
 * 3.2 (Py_IncRef/Py_DecRef instead of the header's inline reference counting, which would
 * tie this file to one version's object layout).
 * ------------------------------------------------------------------------------------------ */
typedef struct _object PyObject;
typedef struct _ts PyThreadState;
typedef ssize_t Py_ssize_t;
typedef int PyGILState_STATE;           /* an enum in Python.h: int-sized */

#define PY_API(X) \
    X(int, Py_IsInitialized, (void)) \
    X(const char *, Py_GetVersion, (void)) \
    X(PyGILState_STATE, PyGILState_Ensure, (void)) \
    X(void, PyGILState_Release, (PyGILState_STATE)) \
    X(PyObject *, PyImport_ImportModule, (const char *)) \
    X(PyObject *, PyObject_CallMethod, (PyObject *, const char *, const char *, ...)) \
    X(PyObject *, PyObject_CallFunctionObjArgs, (PyObject *, ...)) \
    X(PyObject *, PyObject_GetAttr, (PyObject *, PyObject *)) \
    X(PyObject *, PyObject_GetAttrString, (PyObject *, const char *)) \
    X(int, PyObject_SetAttr, (PyObject *, PyObject *, PyObject *)) \
    X(PyObject *, PyObject_Str, (PyObject *)) \
    X(int, PyObject_IsTrue, (PyObject *)) \
    X(void, Py_DecRef, (PyObject *)) \
    X(void, Py_IncRef, (PyObject *)) \
    X(void, PyErr_Clear, (void)) \
    X(PyObject *, PyErr_Occurred, (void)) \
    X(int, PyErr_ExceptionMatches, (PyObject *)) \
    X(PyObject *, PyObject_Type, (PyObject *)) \
    X(void, PyErr_Fetch, (PyObject **, PyObject **, PyObject **)) \
    X(void, PyErr_NormalizeException, (PyObject **, PyObject **, PyObject **)) \
    X(PyObject *, PyUnicode_InternFromString, (const char *)) \
    X(const char *, PyUnicode_AsUTF8AndSize, (PyObject *, Py_ssize_t *)) \
    X(PyObject *, PyTuple_New, (Py_ssize_t)) \
    X(int, PyTuple_SetItem, (PyObject *, Py_ssize_t, PyObject *)) \
    X(PyObject *, PyTuple_GetItem, (PyObject *, Py_ssize_t)) \
    X(Py_ssize_t, PyTuple_Size, (PyObject *)) \
    X(PyObject *, PyList_New, (Py_ssize_t)) \
    X(Py_ssize_t, PyList_Size, (PyObject *)) \
    X(PyObject *, PyList_GetItem, (PyObject *, Py_ssize_t)) \
    X(int, PyList_SetItem, (PyObject *, Py_ssize_t, PyObject *)) \
    X(PyObject *, PyLong_FromUnsignedLong, (unsigned long)) \
    X(long, PyLong_AsLong, (PyObject *)) \
    X(PyObject *, PyFloat_FromDouble, (double)) \
    X(double, PyFloat_AsDouble, (PyObject *)) \
    X(PyObject *, Py_CompileString, (const char *, const char *, int)) \
    X(void, Py_InitializeEx, (int)) \
    X(PyThreadState *, PyEval_SaveThread, (void))

#define PY_DECLARE(ret, name, args) ret (*name) args;
static struct {
    PY_API(PY_DECLARE)
    PyObject *none;                      /* Py_None (the data symbol _Py_NoneStruct) */
    PyObject *true_;                     /* Py_True (the data symbol _Py_TrueStruct) */
    PyObject *false_;                    /* Py_False (the data symbol _Py_FalseStruct) */
    PyObject **exception;                /* &PyExc_Exception (set when Python is initialised) */
    PyObject *tuple_type, *float_type;   /* tuple and float (taken at the first fast_setup) */
    void (*set_home)(const wchar_t *);   /* Py_SetPythonHome: 3.10 to 3.15, NULL after */
} py;
static int have_fast_api;                /* every function of PY_API resolved */

#define Py_XDECREF(o) py.Py_DecRef(o)    /* Py_DecRef accepts NULL */
#define Py_DECREF(o) py.Py_DecRef(o)
#define Py_CLEAR(o) do { PyObject *tmp_ = (o); (o) = NULL; py.Py_DecRef(tmp_); } while (0)

#define PY_RESOLVE(ret, name, args) \
    if (!(*(void **)&py.name = dlsym(scope, #name)) && !missing) missing = #name;

/* Take the API from `scope` (RTLD_DEFAULT or a libpython handle); the first missing name or NULL. */
static const char *resolve_python_api(void *scope)
{
    const char *missing = NULL;
    PY_API(PY_RESOLVE)
    py.none = dlsym(scope, "_Py_NoneStruct");
    if (!py.none && !missing)
        missing = "_Py_NoneStruct";
    py.true_ = dlsym(scope, "_Py_TrueStruct");
    if (!py.true_ && !missing)
        missing = "_Py_TrueStruct";
    py.false_ = dlsym(scope, "_Py_FalseStruct");
    if (!py.false_ && !missing)
        missing = "_Py_FalseStruct";
    py.exception = dlsym(scope, "PyExc_Exception");
    if (!py.exception && !missing)
        missing = "PyExc_Exception";
    *(void **)&py.set_home = dlsym(scope, "Py_SetPythonHome");
    have_fast_api = missing == NULL;
    return missing;
}

typedef void finalize_fn(void);
static finalize_fn *p_finalize;

static pthread_mutex_t load_lock = PTHREAD_MUTEX_INITIALIZER;
static int load_tried;                /* the search below ran (once per process) */
static int loaded;                    /* 1 when every pointer above is set */
static char load_error[8192];         /* why not, naming every candidate tried */
static char python_used[2 * PATH_MAX + 200];   /* which Python runs the slaves, for messages */

/* ------------------------------------------------------------------------------------------
 * Finding a Python
 * ------------------------------------------------------------------------------------------ */
/* What was tried: the one message the host's logger gets when nothing works. */
static char tried[6144];

static void note(const char *fmt, ...) __attribute__((format(printf, 1, 2)));
static void note(const char *fmt, ...)
{
    size_t used = strlen(tried);
    if (used + 8 >= sizeof tried)
        return;
    if (used)
        used += (size_t)snprintf(tried + used, sizeof tried - used, "; ");
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(tried + used, sizeof tried - used, fmt, ap);
    va_end(ap);
}

static int is_file(const char *path)
{
    struct stat st;
    return path && *path && stat(path, &st) == 0 && S_ISREG(st.st_mode);
}

static int is_dir(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0 && S_ISDIR(st.st_mode);
}

/* Does `home` hold the standard library of Python 3.`minor` (what Py_Initialize imports
 * first, "encodings", and aborts the process without)? As a folder, bytecode only, or zip. */
static int has_stdlib(const char *home, int minor)
{
    char p[PATH_MAX];
    snprintf(p, sizeof p, "%s/lib/python3.%d/encodings/__init__.py", home, minor);
    if (is_file(p))
        return 1;
    snprintf(p, sizeof p, "%s/lib/python3.%d/encodings/__init__.pyc", home, minor);
    if (is_file(p))
        return 1;
    snprintf(p, sizeof p, "%s/lib/python3%d.zip", home, minor);
    return is_file(p);
}

/* The installation a libpython belongs to: the first of its folder and the two above it
 * that has the standard library (pyenv: <prefix>/lib/libpython3.X.so; Debian:
 * /usr/lib/x86_64-linux-gnu/libpython3.X.so.1.0 with the library in /usr/lib/python3.X). */
static int home_of_library(const char *library, int minor, char *home, size_t size)
{
    char real[PATH_MAX];
    if (!realpath(library, real))
        snprintf(real, sizeof real, "%s", library);
    for (int up = 0; up < 3; up++) {
        char *slash = strrchr(real, '/');
        if (!slash || slash == real)
            return 0;
        *slash = '\0';
        if (has_stdlib(real, minor)) {
            snprintf(home, size, "%s", real);
            return 1;
        }
    }
    return 0;
}

/* UTF-8 to wchar_t (UTF-32 on Linux) for Py_SetPythonHome; 0 on invalid input. Written out
 * rather than Py_DecodeLocale, which the documentation allows only after pre-initialisation. */
static int utf8_to_wide(const char *s, wchar_t *out, size_t size)
{
    size_t n = 0;
    const unsigned char *u = (const unsigned char *)s;
    while (*u) {
        unsigned int c = *u++, extra = c < 0x80 ? 0 : c >= 0xF0 ? 3 : c >= 0xE0 ? 2 : c >= 0xC0 ? 1 : 9;
        if (extra == 9)
            return 0;
        c &= extra ? (0x3Fu >> extra) : 0x7Fu;
        for (unsigned int k = 0; k < extra; k++, u++) {
            if ((*u & 0xC0) != 0x80)
                return 0;
            c = (c << 6) | (*u & 0x3Fu);
        }
        if (n + 1 >= size)
            return 0;
        out[n++] = (wchar_t)c;
    }
    out[n] = L'\0';
    return 1;
}

/* The home Python gets: kept for the life of the process, as Py_SetPythonHome requires. */
static wchar_t python_home_w[PATH_MAX];

/*
 * Initialise the interpreter of the library whose API is in `py`, with its home.
 *
 * Why Py_SetPythonHome and not PyConfig: PyConfig is a struct whose layout changes with every
 * minor version, and this one binary serves 3.10 and later; Py_SetPythonHome is a function of
 * the stable ABI in 3.10 to 3.15 (deprecated in 3.11, restored in 3.13 by CPython gh-117987,
 * pending removal in 3.16), and it takes precedence over a PYTHONHOME in the environment. For
 * a later library without it, PYTHONHOME is set around the initialisation and put back (the
 * only moment this library touches the environment). When the user set PYTHONHOME
 * themselves (`python -m master.interop env`), theirs is kept: that is the override for
 * unusual installations. Py_InitializeEx(0): a C host's signal handlers stay the host's.
 */
static int start_interpreter(const char *home, const char *user_home)
{
    if (!user_home) {
        if (!utf8_to_wide(home, python_home_w, sizeof python_home_w / sizeof python_home_w[0])) {
            note("its home %s is not a UTF-8 path", home);
            return 0;
        }
        if (py.set_home)
            py.set_home(python_home_w);
    }
    int set_env = !user_home && !py.set_home;
    if (set_env)
        setenv("PYTHONHOME", home, 1);
    py.Py_InitializeEx(0);
    if (set_env)
        unsetenv("PYTHONHOME");
    if (!py.Py_IsInitialized()) {
        note("Py_InitializeEx did not initialise it");
        return 0;
    }
    py.PyEval_SaveThread();     /* the GIL is free: pythonfmu and the fast path take it by PyGILState */
    return 1;
}

/* Minor version of a "3.X..." version string, or -1. */
static int minor_of(const char *version)
{
    int major, minor;
    return version && sscanf(version, "%d.%d", &major, &minor) == 2 && major == 3 ? minor : -1;
}

/*
 * Try the libpython `library` (a path or a soname), found as `how`; `home_hint` is the
 * installation it is said to belong to (or NULL). 1: it is in the global scope, initialised,
 * and `py` is its API. 0: not usable, the reason noted, nothing of it left loaded.
 */
static int try_library(const char *library, const char *how, const char *home_hint)
{
    void *h = dlopen(library, RTLD_NOW | RTLD_LOCAL);
    if (!h) {
        const char *e = dlerror();
        note("%s (%s): cannot load: %s", library, how, e ? e : "?");
        return 0;
    }
    const char *(*get_version)(void) = (const char *(*)(void))dlsym(h, "Py_GetVersion");
    const char *version = get_version ? get_version() : NULL;
    int minor = minor_of(version);
    char vnum[32];              /* "3.11.2" of "3.11.2 (main, Apr 28 2023, ...)" */
    snprintf(vnum, sizeof vnum, "%.*s", version ? (int)strcspn(version, " ") : 1, version ? version : "?");
    char home[PATH_MAX] = "";
    const char *user_home = getenv("PYTHONHOME");
    if (user_home && !*user_home)
        user_home = NULL;
    const char *missing;
    if (!get_version) {
        note("%s (%s): not a CPython library (no Py_GetVersion)", library, how);
    } else if (minor < MIN_MINOR) {
        note("%s (%s): Python %s is older than 3.%d", library, how, vnum, MIN_MINOR);
    } else if ((missing = resolve_python_api(h)) != NULL) {
        note("%s (%s): Python %s lacks %s", library, how, vnum, missing);
    } else {
        Dl_info info;
        char path[PATH_MAX];
        snprintf(path, sizeof path, "%s", dladdr((void *)get_version, &info) && info.dli_fname ?
                 info.dli_fname : library);
        if (user_home) {        /* PYTHONHOME=prefix[:exec_prefix] as Python reads it */
            snprintf(home, sizeof home, "%.*s", (int)strcspn(user_home, ":"), user_home);
        } else if (!(home_hint && has_stdlib(home_hint, minor) &&
                     snprintf(home, sizeof home, "%s", home_hint) > 0)) {
            home_of_library(path, minor, home, sizeof home);
        }
        if (!*home || !has_stdlib(home, minor)) {
            if (user_home)
                note("%s (%s): Python %s, but PYTHONHOME=%s has no lib/python3.%d/encodings",
                     path, how, vnum, user_home, minor);
            else
                note("%s (%s): Python %s, but its standard library (lib/python3.%d/encodings) "
                     "is in none of the 3 folders above it%s%s", path, how, vnum, minor,
                     home_hint ? " nor in " : "", home_hint ? home_hint : "");
        } else if (!dlopen(library, RTLD_NOW | RTLD_GLOBAL | RTLD_NOLOAD)) {
            const char *e = dlerror();
            note("%s (%s): cannot make its symbols global: %s", path, how, e ? e : "?");
        } else {
            if (py.Py_IsInitialized() || start_interpreter(home, user_home)) {
                snprintf(python_used, sizeof python_used, "Python %s from %s (%s), home %s", vnum,
                         path, how, home);
                return 1;       /* both handles are kept: the library stays for the process */
            }
            note("%s (%s): Python %s, home %s: initialisation failed", path, how, vnum, home);
            return 0;           /* a failed initialisation is not undone: stop here */
        }
    }
    dlclose(h);
    return 0;
}

/* Ask the python executable `exe` for its shared library and installation. Output lines:
 * minor, base_prefix, LIBDIR, INSTSONAME, LDLIBRARY. 1 when read. */
static int ask_python(const char *exe, char lines[5][PATH_MAX], const char *how)
{
    static const char code[] =
        "import sys, sysconfig\n"
        "v = sysconfig.get_config_var\n"
        "print(sys.version_info[1], sys.base_prefix, v('LIBDIR') or '', v('INSTSONAME') or '',"
        " v('LDLIBRARY') or '', sep='\\n')\n";
    char *argv[] = {(char *)exe, "-I", "-S", "-c", (char *)code, NULL};
    int fd[2];
    if (pipe2(fd, O_CLOEXEC) != 0) {
        note("%s (%s): pipe failed", exe, how);
        return 0;
    }
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
    posix_spawn_file_actions_adddup2(&fa, fd[1], 1);
    posix_spawn_file_actions_addopen(&fa, 2, "/dev/null", O_WRONLY, 0);
    extern char **environ;
    pid_t pid;
    int rc = posix_spawn(&pid, exe, &fa, NULL, argv, environ);
    posix_spawn_file_actions_destroy(&fa);
    close(fd[1]);
    if (rc != 0) {
        close(fd[0]);
        note("%s (%s): cannot run it: %s", exe, how, strerror(rc));
        return 0;
    }
    char out[5 * PATH_MAX];
    size_t n = 0;
    ssize_t k;
    while (n < sizeof out - 1 && ((k = read(fd[0], out + n, sizeof out - 1 - n)) > 0 ||
                                  (k < 0 && errno == EINTR)))
        n += k > 0 ? (size_t)k : 0;
    out[n] = '\0';
    close(fd[0]);
    int status = 0;
    while (waitpid(pid, &status, 0) < 0 && errno == EINTR)
        ;
    char *line = out;
    for (int i = 0; i < 5; i++) {
        char *end = line ? strchr(line, '\n') : NULL;
        if (!end) {
            note("%s (%s): did not answer what its shared library is (is it CPython 3?)", exe, how);
            return 0;
        }
        *end = '\0';
        snprintf(lines[i], PATH_MAX, "%s", line);
        line = end + 1;
    }
    return 1;
}

/* A python executable: its shared library, with its base_prefix as the home. */
static int try_executable(const char *exe, const char *how)
{
    char a[5][PATH_MAX];
    if (!ask_python(exe, a, how))
        return 0;
    int minor = atoi(a[0]);
    if (minor < MIN_MINOR) {
        note("%s (%s): Python 3.%d is older than 3.%d", exe, how, minor, MIN_MINOR);
        return 0;
    }
    char label[PATH_MAX + 64];
    snprintf(label, sizeof label, "%s: %s", how, exe);
    int any = 0;
    for (int i = 3; i < 5; i++) {       /* INSTSONAME (libpython3.X.so.1.0), then LDLIBRARY */
        char lib[2 * PATH_MAX + 2];
        if (!*a[i] || strstr(a[i], ".so") == NULL || (i == 4 && strcmp(a[3], a[4]) == 0))
            continue;
        snprintf(lib, sizeof lib, "%s/%s", a[2], a[i]);
        if (!is_file(lib))
            continue;
        any = 1;
        if (try_library(lib, label, a[1]))
            return 1;
    }
    if (!any)
        note("%s (%s): Python 3.%d has no shared library (%s/%s: LIBDIR/INSTSONAME of sysconfig)",
             exe, how, minor, a[2], *a[3] ? a[3] : a[4]);
    return 0;
}

/* ORBATT_FMU_PYTHON: a libpython (its name has ".so") or a python executable. */
static int try_override(const char *value)
{
    char how[64];
    snprintf(how, sizeof how, "%s", OVERRIDE_VARIABLE);
    const char *base = strrchr(value, '/');
    base = base ? base + 1 : value;
    if (strstr(base, ".so"))
        return try_library(value, how, NULL);
    if (access(value, X_OK) != 0 || !is_file(value)) {
        note("%s=%s: neither a libpython (*.so*) nor an executable file", OVERRIDE_VARIABLE, value);
        return 0;
    }
    return try_executable(value, how);
}

/* resources/orbatt-python.txt: "key=value" lines (library, home, version) of the build's Python. */
static int read_build_record(const char *resources, char *library, char *home, int *minor)
{
    char path[PATH_MAX];
    snprintf(path, sizeof path, "%s/%s", resources, BUILD_RECORD);
    FILE *f = fopen(path, "r");
    if (!f) {
        note("build record %s: cannot read: %s", path, strerror(errno));
        return 0;
    }
    char line[PATH_MAX + 32];
    *library = *home = '\0';
    *minor = -1;
    while (fgets(line, sizeof line, f)) {
        line[strcspn(line, "\r\n")] = '\0';
        if (strncmp(line, "library=", 8) == 0)
            snprintf(library, PATH_MAX, "%s", line + 8);
        else if (strncmp(line, "home=", 5) == 0)
            snprintf(home, PATH_MAX, "%s", line + 5);
        else if (strncmp(line, "version=", 8) == 0)
            *minor = minor_of(line + 8);
    }
    fclose(f);
    if (!*library || library[0] != '/') {
        note("build record %s: no library=/path line (damaged?)", path);
        return 0;
    }
    return 1;
}

/* The python3 on PATH, by name (as a shell finds it). */
static int try_path_python(void)
{
    const char *path = getenv("PATH");
    if (!path || !*path) {
        note("python3 on PATH: PATH is not set");
        return 0;
    }
    for (const char *p = path; *p;) {
        size_t len = strcspn(p, ":");
        char exe[PATH_MAX];
        snprintf(exe, sizeof exe, "%.*s/python3", (int)(len ? len : 1), len ? p : ".");
        if (is_file(exe) && access(exe, X_OK) == 0)
            return try_executable(exe, "python3 on PATH");
        p += len + (p[len] == ':');
    }
    note("python3 on PATH: none in %s", path);
    return 0;
}

/* 3. libpython3.X.so.1.0 by soname, then in SYSTEM_LIBRARY_DIRS: 3.`first` (the build's
 * minor version) first, then the newest first. */
static int try_system_libraries(int first)
{
    int minors[MAX_MINOR - MIN_MINOR + 2], count = 0, not_found = 0;
    if (first >= MIN_MINOR && first <= MAX_MINOR)
        minors[count++] = first;
    for (int x = MAX_MINOR; x >= MIN_MINOR; x--)
        if (x != first)
            minors[count++] = x;
    for (int i = 0; i < count; i++) {       /* by soname: the dynamic loader's own search */
        char soname[64];
        snprintf(soname, sizeof soname, "libpython3.%d.so.1.0", minors[i]);
        void *probe = dlopen(soname, RTLD_LAZY | RTLD_LOCAL);
        if (!probe) {
            not_found++;
            continue;
        }
        dlclose(probe);
        if (try_library(soname, "the system's, by soname", NULL))
            return 1;
    }
    for (int i = 0; i < count; i++) {       /* folders the loader's cache may lack */
        for (const char *const *dir = SYSTEM_LIBRARY_DIRS; *dir; dir++) {
            char lib[PATH_MAX];
            snprintf(lib, sizeof lib, "%s/libpython3.%d.so.1.0", *dir, minors[i]);
            if (is_file(lib) && try_library(lib, "the system's, in a usual folder", NULL))
                return 1;
        }
    }
    if (not_found)
        note("system libpython3.X.so.1.0 (X = %d to %d): %d of them not found by the dynamic "
             "loader; none usable in /usr/local/lib, /usr/local/lib64, /usr/lib/%s, /usr/lib64, "
             "/usr/lib", MIN_MINOR, MAX_MINOR, not_found, MULTIARCH);
    return 0;
}

/* The FMU's resources folder from fmuResourceLocation (a file: URI), else next to this
 * binary (<fmu>/binaries/linux64/<Model>.so → <fmu>/resources). */
static void resources_folder(const char *location, char *out, size_t size)
{
    if (location && strncmp(location, "file:", 5) == 0) {
        const char *p = location + 5;
        if (strncmp(p, "//", 2) == 0) {
            p += 2;
            p += strcspn(p, "/");           /* an authority ("localhost" or empty) */
        }
        size_t n = 0;
        for (; *p && n + 1 < size; p++) {   /* %XX escapes */
            unsigned int c;
            if (*p == '%' && sscanf(p + 1, "%2x", &c) == 1) {
                out[n++] = (char)c;
                p += 2;
            } else {
                out[n++] = *p;
            }
        }
        out[n] = '\0';
        while (n > 1 && out[n - 1] == '/')
            out[--n] = '\0';
        if (is_dir(out))
            return;
    }
    Dl_info info;
    if (dladdr((void *)&resources_folder, &info) && info.dli_fname) {
        const char *slash = strrchr(info.dli_fname, '/');
        snprintf(out, size, "%.*s/../../resources", slash ? (int)(slash - info.dli_fname) : 1,
                 slash ? info.dli_fname : ".");
    } else {
        snprintf(out, size, "resources");
    }
}

/* Make sure the process has an initialised CPython >= 3.10 in its global scope. */
static int ensure_python(const char *resource_location)
{
    *tried = '\0';
    int (*host_has)(void) = (int (*)(void))dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    if (host_has) {             /* 0. the host's own Python (or a preloaded libpython) */
        Dl_info info;
        const char *where = dladdr((void *)host_has, &info) && info.dli_fname ? info.dli_fname : "?";
        const char *(*get_version)(void) = (const char *(*)(void))dlsym(RTLD_DEFAULT, "Py_GetVersion");
        const char *version = get_version ? get_version() : "?";
        if (minor_of(version) < MIN_MINOR) {
            note("the host process's Python (%s): Python %.*s is older than 3.%d", where,
                 (int)strcspn(version, " "), version, MIN_MINOR);
            return 0;
        }
        if (host_has()) {
            resolve_python_api(RTLD_DEFAULT);   /* a missing function: no fast path */
            snprintf(python_used, sizeof python_used, "the host process's Python %.*s (%s)",
                     (int)strcspn(version, " "), version, where);
            return 1;
        }
        /* loaded but not initialised (a preloaded libpython): start it, as a found library */
        return try_library(where, "already in the host process", NULL);
    }
    const char *override = getenv(OVERRIDE_VARIABLE);
    if (override && *override)  /* 1. the only candidate when set */
        return try_override(override);
    note("%s: not set", OVERRIDE_VARIABLE);
    char resources[PATH_MAX], library[PATH_MAX], home[PATH_MAX];
    int minor = -1;
    resources_folder(resource_location, resources, sizeof resources);
    if (read_build_record(resources, library, home, &minor) &&      /* 2. the build's Python */
        try_library(library, "the Python that built the FMU", *home ? home : NULL))
        return 1;
    if (try_system_libraries(minor))                                /* 3. the system's */
        return 1;
    return try_path_python();                                       /* 4. python3 on PATH */
}

/* ------------------------------------------------------------------------------------------
 * The export library
 * ------------------------------------------------------------------------------------------ */
static void release_interpreter_state(void)
{
    if (p_finalize)
        p_finalize();
}

/* Full path of the export library: this library's folder + EXPORT_LIBRARY. */
static int export_library_path(char *out, size_t size)
{
    Dl_info info;
    if (!dladdr((void *)&export_library_path, &info) || !info.dli_fname) {
        snprintf(load_error, sizeof load_error, "dladdr cannot locate the FMU's binary");
        return 0;
    }
    const char *slash = strrchr(info.dli_fname, '/');
    int dir_len = slash ? (int)(slash - info.dli_fname) : 1;
    const char *dir = slash ? info.dli_fname : ".";
    if (snprintf(out, size, "%.*s/%s", dir_len, dir, EXPORT_LIBRARY) >= (int)size) {
        snprintf(load_error, sizeof load_error, "path of %s too long", EXPORT_LIBRARY);
        return 0;
    }
    return 1;
}

#define RESOLVE(name) \
    if (!(p_##name = (name##TYPE *)dlsym(handle, #name))) missing = #name;

static void load_export_library(void)
{
    char path[PATH_MAX];
    if (!export_library_path(path, sizeof path))
        return;
    void *handle = dlopen(path, RTLD_NOW | RTLD_LOCAL | RTLD_NODELETE);
    if (!handle) {
        snprintf(load_error, sizeof load_error, "cannot load %s: %s", path, dlerror());
        return;
    }
    const char *missing = NULL;
    FMI2_CS_FUNCTIONS(RESOLVE)
    p_finalize = (finalize_fn *)dlsym(handle, "finalizePythonInterpreter");
    if (missing || !p_finalize) {
        snprintf(load_error, sizeof load_error, "%s does not export %s", path,
                 missing ? missing : "finalizePythonInterpreter");
        return;
    }
    /* registered after the export library's static constructors: runs before its destructors */
    if (atexit(release_interpreter_state) != 0) {
        snprintf(load_error, sizeof load_error, "atexit failed");
        return;
    }
    loaded = 1;
}

/* Find a Python, then load the export library: once per process (a failure is remembered). */
static int ensure_loaded(const char *resource_location)
{
    pthread_mutex_lock(&load_lock);
    if (!load_tried) {
        load_tried = 1;
        if (ensure_python(resource_location))
            load_export_library();
        else
            snprintf(load_error, sizeof load_error,
                     "no usable CPython >= 3.%d for this FMU, which runs its model in an embedded "
                     "CPython 3 (standard library only). Tried, in order: %s. Set %s to a python3 "
                     "executable or a libpython3.X.so.1.0 of CPython >= 3.%d (the FMU's "
                     "documentation/index.html)", MIN_MINOR, tried, OVERRIDE_VARIABLE, MIN_MINOR);
    }
    pthread_mutex_unlock(&load_lock);
    return loaded;
}

/* Every function but fmi2Instantiate: a component exists only when the library is loaded. */
static inline int is_loaded(void)
{
    return loaded;
}

/* Exported for hosts that release the interpreter state themselves (master/fmi/fmu.py). */
FMI2_Export void finalizePythonInterpreter(void)
{
    if (is_loaded())
        p_finalize();
}

FMI2_Export const char *fmi2GetTypesPlatform(void)
{
    return fmi2TypesPlatform;
}

FMI2_Export const char *fmi2GetVersion(void)
{
    return fmi2Version;
}

/*
 * The component a host holds is ours: pythonfmu's component plus, for a slave of orbatt's
 * (a PortSlave, which registers itself as it is created), the Python objects of the fast
 * path below. Every function unwraps it.
 */
#define KEYS 16                         /* value-reference tuples cached per instance */
#define KEY_VRS 32                      /* longest vr list the fast path takes */
#define KERNEL_VRS 64                   /* most inputs or outputs of a kernel the fast path takes */

typedef struct {
    fmi2Component inner;                /* pythonfmu's component */
    PyObject *slave;                    /* the slave object, or NULL: every call is forwarded */
    PyObject *queue;                    /* its log queue (pythonfmu drains it after each call) */
    PyObject *s_get, *s_set, *s_step;   /* method names */
    PyObject *s_dirty, *s_failed, *s_direct, *s_values, *s_in_init, *s_init_failed, *s_lazy_stale;    /* attribute names of the direct path */
    PyObject *m_get, *m_set, *m_step;   /* the slave's bound methods (looked up once, not per call) */
    PyObject *m_direct;                 /* the slave's _direct (asked once per tuple of vrs) */
    PyObject *values;                   /* the slave's list `v` of variable values (direct path) */
    int direct_step;                    /* the slave's _direct_step(): fmi2DoStep served here (2: and
                                         * the time of its kernel, `clock`, set to t + h) */
    PyObject *clock, *s_t;              /* a ClockedSlave's kernel, and "t" */
    /* the slave's _in_init, _ready and _init_failed, read after fmi2Instantiate, fmi2Reset and the
     * two calls that change them, fmi2EnterInitializationMode and fmi2ExitInitializationMode, when
     * its _init_flags() says those are the only ones (mirrored); else read when needed */
    int mirrored, in_init, ready, init_failed;
    /* the slave's kernel (its _kernel(), asked once per object): 0 none; 1 its step_kernel serves
     * fmi2DoStep; 2 its output_kernel computes outputs read after new inputs */
    int kernel_kind;
    PyObject *kernel, *m_kernel_error, *m_kernel_rejected, *m_kernel_store;
    PyObject *s_ready;
    /* its inputs and outputs by name (groups): group g has k_*_size[g] (1 or 3) refs, the next ones
     * of k_in / k_out; k_all: every output's ref */
    Py_ssize_t k_nin, k_nout, k_nall;
    int k_in_size[KERNEL_VRS], k_out_size[KERNEL_VRS];
    Py_ssize_t k_in[KERNEL_VRS], k_out[KERNEL_VRS], k_all[KERNEL_VRS];
    /* direct (the slave's _direct): -1 not asked yet, 0 call get_real / set_real; 1 or 2: write
     * `values` here, and read them here while the slave's _dirty (1) or _in_init (2) is false */
    struct { size_t n; fmi2ValueReference vr[KEY_VRS]; PyObject *key; int direct; } keys[KEYS];
    int nkeys;
    unsigned next_evict;                /* the entry a new tuple replaces once all are taken */
    fmi2Real last_ok;                   /* fmi2LastSuccessfulTime of the fast fmi2DoStep */
    int have_last_ok;
    fmi2CallbackFunctions cb;
    char *name;
} orbatt_component;

#define INNER(c) (((orbatt_component *)(c))->inner)

/*
 * The fast path of fmi2GetReal, fmi2SetReal and fmi2DoStep.
 *
 * pythonfmu's C++ layer makes, per call, a new Python list of the value references (and
 * of the values), looks the method up by its name, and builds four strings to look at the
 * log queue: about 1 us per call. Here the same methods of the same slave object are
 * called through bound methods looked up once, with a cached tuple of value references. When the slave
 * logged something, one empty forwarded call (fmi2GetInteger of no variable) makes
 * pythonfmu drain the queue through the host's logger exactly as it always does. A Python
 * exception (an orbatt slave never lets one out) is logged as an error with its text.
 */
/* Forget the slave object and its bound methods (under the GIL). */
static void drop_slave(orbatt_component *oc)
{
    Py_CLEAR(oc->slave);
    Py_CLEAR(oc->queue);
    Py_CLEAR(oc->m_get);
    Py_CLEAR(oc->m_set);
    Py_CLEAR(oc->m_step);
    Py_CLEAR(oc->m_direct);
    Py_CLEAR(oc->values);
    Py_CLEAR(oc->clock);
    Py_CLEAR(oc->kernel);
    Py_CLEAR(oc->m_kernel_error);
    Py_CLEAR(oc->m_kernel_rejected);
    Py_CLEAR(oc->m_kernel_store);
    oc->direct_step = 0;
    oc->kernel_kind = 0;
    oc->mirrored = 0;
    for (int k = 0; k < oc->nkeys; k++)
        oc->keys[k].direct = -1;        /* asked again of the next slave object */
}

/* Read a tuple of ints (value references within the slave's `n` values) into out[]; its length,
 * or -1 when it is not such a tuple (or longer than `room`). */
static Py_ssize_t read_refs(PyObject *refs, Py_ssize_t n, Py_ssize_t out[], Py_ssize_t room)
{
    Py_ssize_t len = refs ? py.PyTuple_Size(refs) : -1;
    if (len < 0 || len > room)
        return -1;
    for (Py_ssize_t i = 0; i < len; i++) {
        long r = py.PyLong_AsLong(py.PyTuple_GetItem(refs, i));
        if (r < 0 || r >= n)
            return -1;
        out[i] = (Py_ssize_t)r;
    }
    return len;
}

/* Read a tuple of groups (tuples of 1 or 3 refs) into sizes[] and, one after the other, refs[];
 * the number of groups, or -1 when it is not such a tuple (or too long). */
static Py_ssize_t read_groups(PyObject *groups, Py_ssize_t n, int sizes[], Py_ssize_t refs[])
{
    Py_ssize_t len = groups ? py.PyTuple_Size(groups) : -1, used = 0;
    if (len < 0 || len > KERNEL_VRS)
        return -1;
    for (Py_ssize_t g = 0; g < len; g++) {
        Py_ssize_t m = read_refs(py.PyTuple_GetItem(groups, g), n, refs + used, KERNEL_VRS - used);
        if (m != 1 && m != 3)
            return -1;
        sizes[g] = (int)m;
        used += m;
    }
    return len;
}

/* The slave's kernel, from its _kernel(): (kind, kernel, input refs, output refs, all output refs).
 * Anything unexpected: no kernel (every call as before). Under the GIL, with `values` set. */
static void claim_kernel(orbatt_component *oc)
{
    PyObject *spec = py.PyObject_CallMethod(oc->slave, "_kernel", NULL);
    Py_ssize_t n = py.PyList_Size(oc->values);
    if (spec && spec != py.none && py.PyTuple_Size(spec) == 5 && n >= 0) {
        long kind = py.PyLong_AsLong(py.PyTuple_GetItem(spec, 0));
        PyObject *kernel = py.PyTuple_GetItem(spec, 1);
        oc->k_nin = read_groups(py.PyTuple_GetItem(spec, 2), n, oc->k_in_size, oc->k_in);
        oc->k_nout = read_groups(py.PyTuple_GetItem(spec, 3), n, oc->k_out_size, oc->k_out);
        oc->k_nall = read_refs(py.PyTuple_GetItem(spec, 4), n, oc->k_all, KERNEL_VRS);
        PyObject *m_error = py.PyObject_GetAttrString(oc->slave, "_kernel_error");
        PyObject *m_rejected = py.PyObject_GetAttrString(oc->slave, "_kernel_rejected");
        PyObject *m_store = py.PyObject_GetAttrString(oc->slave, "_kernel_store");
        if ((kind == 1 || kind == 2) && kernel && oc->k_nin >= 0 && oc->k_nout > 0 && oc->k_nall >= 0
            && m_error && m_rejected && m_store && !py.PyErr_Occurred()) {
            py.Py_IncRef(kernel);
            oc->kernel = kernel;
            oc->m_kernel_error = m_error;
            oc->m_kernel_rejected = m_rejected;
            oc->m_kernel_store = m_store;
            oc->kernel_kind = (int)kind;
        } else {
            Py_XDECREF(m_error);
            Py_XDECREF(m_rejected);
            Py_XDECREF(m_store);
        }
    }
    Py_XDECREF(spec);
    py.PyErr_Clear();
}

/* Read the slave's init flags into the mirror (under the GIL); unreadable: not mirrored. */
static void read_init_flags(orbatt_component *oc)
{
    PyObject *a = py.PyObject_GetAttr(oc->slave, oc->s_in_init);
    PyObject *b = a ? py.PyObject_GetAttr(oc->slave, oc->s_ready) : NULL;
    PyObject *c = b ? py.PyObject_GetAttr(oc->slave, oc->s_init_failed) : NULL;
    int x = a ? py.PyObject_IsTrue(a) : -1, y = b ? py.PyObject_IsTrue(b) : -1, z = c ? py.PyObject_IsTrue(c) : -1;
    Py_XDECREF(a);
    Py_XDECREF(b);
    Py_XDECREF(c);
    if (x < 0 || y < 0 || z < 0) {
        py.PyErr_Clear();
        oc->mirrored = 0;
        return;
    }
    oc->in_init = x;
    oc->ready = y;
    oc->init_failed = z;
}

static void claim_slave(orbatt_component *oc)
{
    PyObject *mod = py.PyImport_ImportModule("orbatt_fmi.slave");
    PyObject *slave = mod ? py.PyObject_CallMethod(mod, "_claim", NULL) : NULL;
    Py_XDECREF(mod);
    if (!slave || slave == py.none) {
        Py_XDECREF(slave);
        py.PyErr_Clear();               /* not an orbatt slave: every call is forwarded */
        return;
    }
    PyObject *queue = py.PyObject_CallMethod(slave, "_get_log_queue", NULL);
    if (!queue || py.PyList_Size(queue) < 0) {      /* -1 (SystemError): not a list */
        Py_XDECREF(queue);
        Py_DECREF(slave);
        py.PyErr_Clear();
        return;
    }
    PyObject *m_get = py.PyObject_GetAttr(slave, oc->s_get), *m_set = py.PyObject_GetAttr(slave, oc->s_set),
             *m_step = py.PyObject_GetAttr(slave, oc->s_step);
    if (!m_get || !m_set || !m_step) {
        Py_XDECREF(m_get);
        Py_XDECREF(m_set);
        Py_XDECREF(m_step);
        Py_DECREF(queue);
        Py_DECREF(slave);
        py.PyErr_Clear();
        return;
    }
    drop_slave(oc);
    oc->slave = slave;
    oc->queue = queue;
    oc->m_get = m_get;
    oc->m_set = m_set;
    oc->m_step = m_step;
    /* the direct path: a PortSlave's value list and its _direct (absent: always call) */
    PyObject *values = py.PyObject_GetAttr(slave, oc->s_values);
    PyObject *m_direct = values ? py.PyObject_GetAttr(slave, oc->s_direct) : NULL;
    if (values && m_direct && py.PyList_Size(values) >= 0) {
        oc->values = values;
        oc->m_direct = m_direct;
        PyObject *res = py.PyObject_CallMethod(slave, "_direct_step", NULL);
        long mode = res ? py.PyLong_AsLong(res) : 0;
        Py_XDECREF(res);
        py.PyErr_Clear();
        oc->direct_step = mode == 1 || mode == 2 ? (int)mode : 0;
        if (oc->direct_step == 2) {     /* the clock: the slave's kernel, whose `t` is set here */
            oc->clock = py.PyObject_GetAttrString(slave, "kernel");
            if (!oc->clock)
                oc->direct_step = 0;
        }
        py.PyErr_Clear();
        claim_kernel(oc);
        PyObject *flags = py.PyObject_CallMethod(slave, "_init_flags", NULL);
        oc->mirrored = flags ? py.PyObject_IsTrue(flags) == 1 : 0;
        Py_XDECREF(flags);
        py.PyErr_Clear();
        if (oc->mirrored)
            read_init_flags(oc);
    } else {
        Py_XDECREF(values);
        Py_XDECREF(m_direct);
    }
    py.PyErr_Clear();
}

static void fast_setup(orbatt_component *oc, fmi2String name, const fmi2CallbackFunctions *cb)
{
    oc->cb = *cb;
    oc->name = strdup(name ? name : "");
    PyGILState_STATE g = py.PyGILState_Ensure();
    oc->s_get = py.PyUnicode_InternFromString("get_real");
    oc->s_set = py.PyUnicode_InternFromString("set_real");
    oc->s_step = py.PyUnicode_InternFromString("do_step");
    oc->s_dirty = py.PyUnicode_InternFromString("_dirty");
    oc->s_failed = py.PyUnicode_InternFromString("_failed");
    oc->s_direct = py.PyUnicode_InternFromString("_direct");
    oc->s_values = py.PyUnicode_InternFromString("v");
    oc->s_in_init = py.PyUnicode_InternFromString("_in_init");
    oc->s_init_failed = py.PyUnicode_InternFromString("_init_failed");
    oc->s_lazy_stale = py.PyUnicode_InternFromString("_lazy_stale");
    oc->s_ready = py.PyUnicode_InternFromString("_ready");
    oc->s_t = py.PyUnicode_InternFromString("t");
    if (!py.tuple_type) {               /* the exact types a kernel's result is stored as is */
        PyObject *e = py.PyTuple_New(0), *f = py.PyFloat_FromDouble(0.0);
        py.tuple_type = e ? py.PyObject_Type(e) : NULL;
        py.float_type = f ? py.PyObject_Type(f) : NULL;
        Py_XDECREF(e);
        Py_XDECREF(f);
    }
    if (oc->s_t && oc->s_get && oc->s_set && oc->s_step && oc->s_dirty && oc->s_failed && oc->s_direct
        && oc->s_values && oc->s_in_init && oc->s_init_failed && oc->s_lazy_stale && oc->s_ready && oc->name)
        claim_slave(oc);
    py.PyErr_Clear();
    py.PyGILState_Release(g);
}

static void fast_release(orbatt_component *oc)
{
    if (oc->s_get && py.Py_IsInitialized()) {
        PyGILState_STATE g = py.PyGILState_Ensure();
        drop_slave(oc);
        Py_XDECREF(oc->s_get);
        Py_XDECREF(oc->s_set);
        Py_XDECREF(oc->s_step);
        Py_XDECREF(oc->s_dirty);
        Py_XDECREF(oc->s_failed);
        Py_XDECREF(oc->s_direct);
        Py_XDECREF(oc->s_values);
        Py_XDECREF(oc->s_in_init);
        Py_XDECREF(oc->s_init_failed);
        Py_XDECREF(oc->s_lazy_stale);
        Py_XDECREF(oc->s_ready);
        Py_XDECREF(oc->s_t);
        for (int k = 0; k < oc->nkeys; k++)
            Py_XDECREF(oc->keys[k].key);
        py.PyGILState_Release(g);
    }
    free(oc->name);
}

/* The cache entry of the value references vr[0..n-1]: its tuple (borrowed) and whether the
 * direct path may take them (asked of the slave's _direct once); NULL on error. */
static PyObject *vr_key(orbatt_component *oc, const fmi2ValueReference vr[], size_t n);

static PyObject *vr_key_direct(orbatt_component *oc, const fmi2ValueReference vr[], size_t n, int *direct)
{
    *direct = 0;
    int k = 0;
    while (k < oc->nkeys && !(oc->keys[k].n == n && memcmp(oc->keys[k].vr, vr, n * sizeof vr[0]) == 0))
        k++;
    if (k == oc->nkeys) {
        if (!vr_key(oc, vr, n))
            return NULL;
        for (k = 0; k < oc->nkeys; k++)
            if (oc->keys[k].n == n && memcmp(oc->keys[k].vr, vr, n * sizeof vr[0]) == 0)
                break;
    }
    if (oc->keys[k].direct < 0) {
        int ok = 0;
        if (oc->m_direct) {
            PyObject *res = py.PyObject_CallFunctionObjArgs(oc->m_direct, oc->keys[k].key, NULL);
            long mode = res ? py.PyLong_AsLong(res) : 0;
            Py_XDECREF(res);
            ok = mode == 1 || mode == 2 ? (int)mode : 0;
            py.PyErr_Clear();
        }
        oc->keys[k].direct = ok;
    }
    *direct = oc->keys[k].direct;
    return oc->keys[k].key;
}

/* The tuple of value references vr[0..n-1] (borrowed from the cache; NULL on error). */
static PyObject *vr_key(orbatt_component *oc, const fmi2ValueReference vr[], size_t n)
{
    for (int k = 0; k < oc->nkeys; k++)
        if (oc->keys[k].n == n && memcmp(oc->keys[k].vr, vr, n * sizeof vr[0]) == 0)
            return oc->keys[k].key;
    PyObject *key = py.PyTuple_New((Py_ssize_t)n);
    if (!key)
        return NULL;
    for (size_t i = 0; i < n; i++) {
        PyObject *x = py.PyLong_FromUnsignedLong(vr[i]);
        if (!x || py.PyTuple_SetItem(key, (Py_ssize_t)i, x) < 0) {
            Py_DECREF(key);
            return NULL;
        }
    }
    /* full: replace the entries in turn (replacing always the same one made the step's two or
     * three tuples evict each other at every call once initialisation had filled the cache
     * with parameters set one by one: a new tuple and new ints per call) */
    int k = oc->nkeys < KEYS ? oc->nkeys++ : (int)(oc->next_evict++ % KEYS);
    Py_XDECREF(oc->keys[k].key);
    oc->keys[k].n = n;
    memcpy(oc->keys[k].vr, vr, n * sizeof vr[0]);
    oc->keys[k].key = key;
    oc->keys[k].direct = -1;
    return key;
}

/* Log `text` as an error of this instance; returns fmi2Error. */
static fmi2Status fast_log_error(orbatt_component *oc, const char *function, const char *text)
{
    /* the message formatted here, every % doubled: a host that prints the format string as it is
     * (fmpy's logger gets no arguments) shows the same text as one that formats it */
    char line[2048], msg[4096];
    snprintf(line, sizeof line, "%s: Python exception in the slave: %s", function, text);
    size_t j = 0;
    for (const char *c = line; *c && j + 2 < sizeof msg; c++) {
        if (*c == '%')
            msg[j++] = '%';
        msg[j++] = *c;
    }
    msg[j] = '\0';
    if (oc->cb.logger)
        oc->cb.logger(oc->cb.componentEnvironment, oc->name, fmi2Error, "logStatusError", msg);
    return fmi2Error;
}

/* Log the pending Python exception as an error of this instance; returns fmi2Error. */
static fmi2Status fast_error(orbatt_component *oc, const char *function)
{
    PyObject *type, *value, *tb;
    py.PyErr_Fetch(&type, &value, &tb);
    py.PyErr_NormalizeException(&type, &value, &tb);
    PyObject *text = value ? py.PyObject_Str(value) : NULL;
    const char *msg = text ? py.PyUnicode_AsUTF8AndSize(text, NULL) : NULL;
    fast_log_error(oc, function, msg ? msg : "(no message)");
    Py_XDECREF(text);
    Py_XDECREF(type);
    Py_XDECREF(value);
    Py_XDECREF(tb);
    py.PyErr_Clear();
    return fmi2Error;
}

/* After a fast call, under the GIL: does the slave's log queue hold messages? */
static int log_pending(orbatt_component *oc)
{
    return py.PyList_Size(oc->queue) > 0;
}

/* Let pythonfmu drain the queue through the host's logger (its filtering and format). */
static void drain_log(orbatt_component *oc)
{
    p_fmi2GetInteger(oc->inner, NULL, 0, NULL);
}

/*
 * The kernel (a PortSlave's _kernel): the model's step or output function called from here with
 * its inputs as one tuple of the slave's own value objects, its result stored into `values` as
 * the slave's put_block would, and every output checked as its _check_outputs does.
 */
/* A new tuple of the kernel's inputs, one entry per group: a tuple of the objects of `values` at
 * its 3 refs, or the object at its one ref (NULL on error). */
static PyObject *kernel_inputs(orbatt_component *oc)
{
    PyObject *x = py.PyTuple_New(oc->k_nin);
    const Py_ssize_t *ref = oc->k_in;
    for (Py_ssize_t g = 0; x && g < oc->k_nin; g++) {
        int m = oc->k_in_size[g];
        PyObject *entry = m == 3 ? py.PyTuple_New(3) : NULL;
        if (m == 3 && !entry) {
            Py_CLEAR(x);
            break;
        }
        for (int i = 0; i < m; i++) {
            PyObject *item = py.PyList_GetItem(oc->values, ref[i]);
            if (!item) {
                Py_CLEAR(entry);
                Py_CLEAR(x);
                break;
            }
            py.Py_IncRef(item);
            if (m == 3)
                py.PyTuple_SetItem(entry, i, item);     /* steals the reference */
            else
                entry = item;
        }
        if (!x)
            break;
        if (!entry) {
            Py_CLEAR(x);
            break;
        }
        py.PyTuple_SetItem(x, g, entry);
        ref += m;
    }
    return x;
}

/* 1 when the type of `o` is `type` (not a subclass). */
static int is_exactly(PyObject *o, PyObject *type)
{
    PyObject *t = o && type ? py.PyObject_Type(o) : NULL;
    int same = t && t == type;
    Py_XDECREF(t);
    return same;
}

/* 1 when the kernel's result `res` has the shape of its outputs: a tuple of one entry per group, a
 * tuple of 3 floats for a vector, an object with a float value (stored into `d`) for a scalar; 0 when not
 * (no Python error left). With `finite`, also 0 when a value is not finite. */
static int result_fits(orbatt_component *oc, PyObject *res, double d[], int finite)
{
    if (py.PyTuple_Size(res) != oc->k_nout) {
        py.PyErr_Clear();
        return 0;
    }
    Py_ssize_t j = 0;
    for (Py_ssize_t g = 0; g < oc->k_nout; g++) {
        PyObject *entry = py.PyTuple_GetItem(res, g);
        if (oc->k_out_size[g] == 3) {
            /* stored as is, as put stores an exact tuple (of exact floats: what its check sums) */
            if (!is_exactly(entry, py.tuple_type) || py.PyTuple_Size(entry) != 3) {
                py.PyErr_Clear();
                return 0;
            }
            for (Py_ssize_t i = 0; i < 3; i++) {
                PyObject *item = py.PyTuple_GetItem(entry, i);
                if (!is_exactly(item, py.float_type))
                    return 0;
                d[j++] = py.PyFloat_AsDouble(item);
            }
        } else {
            d[j++] = py.PyFloat_AsDouble(entry);
        }
        if (py.PyErr_Occurred()) {
            py.PyErr_Clear();
            return 0;
        }
    }
    for (Py_ssize_t i = 0; finite && i < j; i++)
        if (!isfinite(d[i]))
            return 0;
    return 1;
}

/* Store a result that fits (result_fits) at the output refs as put_kernel_outputs does: a vector's
 * items as they are (a slice assignment), a scalar as float(x), i.e. the float of value d. 0 on
 * error (a float not made). */
static int store_result(orbatt_component *oc, PyObject *res, const double d[])
{
    Py_ssize_t j = 0;
    for (Py_ssize_t g = 0; g < oc->k_nout; g++) {
        PyObject *entry = py.PyTuple_GetItem(res, g);
        if (oc->k_out_size[g] == 3) {
            for (Py_ssize_t i = 0; i < 3; i++, j++) {
                PyObject *item = py.PyTuple_GetItem(entry, i);
                py.Py_IncRef(item);
                py.PyList_SetItem(oc->values, oc->k_out[j], item);    /* steals the reference */
            }
        } else {
            PyObject *x = py.PyFloat_FromDouble(d[j]);
            if (!x)
                return 0;
            py.PyList_SetItem(oc->values, oc->k_out[j++], x);
        }
    }
    return 1;
}

/* 1 when every value of `values` at refs[0..n-1] is a finite number, 0 when one is not, -1 with a
 * Python error when one is no number. */
static int all_finite(orbatt_component *oc, const Py_ssize_t refs[], Py_ssize_t n)
{
    int finite = 1;
    for (Py_ssize_t i = 0; i < n; i++) {
        double d = py.PyFloat_AsDouble(py.PyList_GetItem(oc->values, refs[i]));
        if (d == -1.0 && py.PyErr_Occurred())
            return -1;
        if (!isfinite(d))
            finite = 0;
    }
    return finite;
}

/* A status from a call of the slave's _kernel_error/_kernel_rejected (a new reference or NULL):
 * True fmi2OK, False fmi2Discard (do_step's False), an exception logged as an error. */
static fmi2Status kernel_verdict(orbatt_component *oc, PyObject *res)
{
    if (!res)
        return fast_error(oc, "fmi2DoStep");
    int ok = py.PyObject_IsTrue(res);
    Py_DECREF(res);
    if (ok < 0)
        return fast_error(oc, "fmi2DoStep");
    return ok ? fmi2OK : fmi2Discard;
}

/* 1 when the slave's _init_failed or _failed is set (do_step would fail), 0 when not, 1 when unreadable. */
static int error_pending(orbatt_component *oc)
{
    PyObject *f1 = oc->mirrored ? NULL : py.PyObject_GetAttr(oc->slave, oc->s_init_failed);
    if (!oc->mirrored && !f1)
        return 1;
    int failed = oc->mirrored ? oc->init_failed : py.PyObject_IsTrue(f1);
    Py_XDECREF(f1);
    if (failed)
        return 1;
    PyObject *f2 = py.PyObject_GetAttr(oc->slave, oc->s_failed);
    failed = f2 ? py.PyObject_IsTrue(f2) : 1;
    Py_XDECREF(f2);
    return failed != 0;
}

/* The pending Python exception of a step kernel (or of storing its result) to the slave's
 * _kernel_error, as do_step's except clause: its status. */
static fmi2Status kernel_raised(orbatt_component *oc)
{
    PyObject *type, *value, *tb;
    py.PyErr_Fetch(&type, &value, &tb);
    py.PyErr_NormalizeException(&type, &value, &tb);
    PyObject *verdict = value ? py.PyObject_CallFunctionObjArgs(oc->m_kernel_error, value, NULL) : NULL;
    Py_XDECREF(type);
    Py_XDECREF(value);
    Py_XDECREF(tb);
    return kernel_verdict(oc, verdict);
}

/* fmi2DoStep by the step kernel (kind 1), no error pending: what the slave's do_step does. */
static fmi2Status kernel_step(orbatt_component *oc, fmi2Real t, fmi2Real h)
{
    PyObject *x = kernel_inputs(oc);
    PyObject *pt = py.PyFloat_FromDouble(t), *ph = py.PyFloat_FromDouble(h);
    PyObject *res = x && pt && ph ? py.PyObject_CallFunctionObjArgs(oc->kernel, pt, ph, x, NULL) : NULL;
    Py_XDECREF(x);
    Py_XDECREF(pt);
    Py_XDECREF(ph);
    if (!res)                           /* the kernel raised: do_step's except clause */
        return kernel_raised(oc);
    double d[KERNEL_VRS];
    if (!(result_fits(oc, res, d, 0) && store_result(oc, res, d))) {
        /* not one tuple of 3 per vector and one number per scalar: put_kernel_outputs decides */
        py.PyErr_Clear();
        PyObject *stored = py.PyObject_CallFunctionObjArgs(oc->m_kernel_store, res, NULL);
        if (!stored) {
            Py_DECREF(res);
            return kernel_raised(oc);
        }
        Py_DECREF(stored);
    }
    Py_DECREF(res);
    if (py.PyObject_SetAttr(oc->slave, oc->s_lazy_stale, py.true_) < 0)
        return fast_error(oc, "fmi2DoStep");
    int finite = all_finite(oc, oc->k_all, oc->k_nall);
    if (finite == 1)
        return fmi2OK;
    py.PyErr_Clear();                   /* not finite (or no number): _check_outputs reports it */
    return kernel_verdict(oc, py.PyObject_CallFunctionObjArgs(oc->m_kernel_rejected, NULL));
}

/* Outputs by the output kernel (kind 2) after new inputs: 1 computed, stored and _dirty cleared
 * (what _refresh does when all are finite); 0 not (nothing changed: get_real decides); -1 the kernel
 * raised what is not an Exception, left pending (get_real would not catch it either). */
static int kernel_outputs(orbatt_component *oc)
{
    int go;
    if (oc->mirrored) {
        go = oc->ready && !oc->in_init;
    } else {
        PyObject *ready = py.PyObject_GetAttr(oc->slave, oc->s_ready);
        PyObject *in_init = ready ? py.PyObject_GetAttr(oc->slave, oc->s_in_init) : NULL;
        go = ready && in_init && py.PyObject_IsTrue(ready) == 1 && py.PyObject_IsTrue(in_init) == 0;
        Py_XDECREF(ready);
        Py_XDECREF(in_init);
    }
    PyObject *x = go ? kernel_inputs(oc) : NULL;
    PyObject *res = x ? py.PyObject_CallFunctionObjArgs(oc->kernel, x, NULL) : NULL;
    Py_XDECREF(x);
    if (!res && py.PyErr_Occurred() && !py.PyErr_ExceptionMatches(*py.exception))
        return -1;                      /* not an Exception (KeyboardInterrupt...): as get_real, it goes on */
    int done = 0;
    double d[KERNEL_VRS];
    /* stored, _dirty is cleared; were that to fail, get_real would compute the outputs again */
    if (res && result_fits(oc, res, d, 1) && store_result(oc, res, d))
        done = py.PyObject_SetAttr(oc->slave, oc->s_dirty, py.false_) == 0;
    Py_XDECREF(res);
    py.PyErr_Clear();
    return done;
}

static fmi2Status fast_get_real(orbatt_component *oc, const fmi2ValueReference vr[], size_t n,
                                fmi2Real v[])
{
    fmi2Status st = fmi2OK;
    PyGILState_STATE g = py.PyGILState_Ensure();
    int direct;
    PyObject *key = vr_key_direct(oc, vr, n, &direct);
    if (key && direct) {
        /* outputs up to date (get_real would compute nothing first): what it returns, read here */
        int is_dirty;
        if (direct == 2 && oc->mirrored) {
            is_dirty = oc->in_init;
        } else {
            PyObject *dirty = py.PyObject_GetAttr(oc->slave, direct == 1 ? oc->s_dirty : oc->s_in_init);
            is_dirty = dirty ? py.PyObject_IsTrue(dirty) : -1;
            Py_XDECREF(dirty);
        }
        if (is_dirty == 1 && direct == 1 && oc->kernel_kind == 2) {
            int done = kernel_outputs(oc);
            if (done < 0) {
                st = fast_error(oc, "fmi2GetReal");
                py.PyGILState_Release(g);
                return st;
            }
            if (done)
                is_dirty = 0;           /* computed here: read as below */
        }
        if (is_dirty == 0) {
            for (size_t i = 0; i < n; i++)
                v[i] = py.PyFloat_AsDouble(py.PyList_GetItem(oc->values, (Py_ssize_t)vr[i]));
            if (py.PyErr_Occurred())
                st = fast_error(oc, "fmi2GetReal");
            py.PyGILState_Release(g);
            return st;
        }
        py.PyErr_Clear();               /* dirty (or unreadable): get_real decides */
    }
    PyObject *res = key ? py.PyObject_CallFunctionObjArgs(oc->m_get, key, NULL) : NULL;
    if (!res) {
        st = fast_error(oc, "fmi2GetReal");
    } else {
        if (py.PyList_Size(res) != (Py_ssize_t)n) {     /* -1 with SystemError: not a list */
            py.PyErr_Clear();
            st = fast_log_error(oc, "fmi2GetReal", "get_real did not return a list of one float "
                                "per value reference");
        } else {
            for (size_t i = 0; i < n; i++)
                v[i] = py.PyFloat_AsDouble(py.PyList_GetItem(res, (Py_ssize_t)i));
        }
        Py_DECREF(res);
        if (py.PyErr_Occurred())
            st = fast_error(oc, "fmi2GetReal");
    }
    int pending = log_pending(oc);
    py.PyGILState_Release(g);
    if (pending)
        drain_log(oc);
    return st;
}

static fmi2Status fast_set_real(orbatt_component *oc, const fmi2ValueReference vr[], size_t n,
                                const fmi2Real v[])
{
    fmi2Status st = fmi2OK;
    PyGILState_STATE g = py.PyGILState_Ensure();
    int direct;
    PyObject *key = vr_key_direct(oc, vr, n, &direct);
    if (key && direct) {
        /* what set_real does: the values into `v`, then _dirty = True, _failed = None */
        for (size_t i = 0; i < n && st == fmi2OK; i++) {
            PyObject *x = py.PyFloat_FromDouble(v[i]);
            if (!x || py.PyList_SetItem(oc->values, (Py_ssize_t)vr[i], x) < 0)
                st = fast_error(oc, "fmi2SetReal");
        }
        if (st == fmi2OK && (py.PyObject_SetAttr(oc->slave, oc->s_dirty, py.true_) < 0
                             || py.PyObject_SetAttr(oc->slave, oc->s_failed, py.none) < 0))
            st = fast_error(oc, "fmi2SetReal");
        py.PyGILState_Release(g);
        return st;
    }
    PyObject *values = key ? py.PyList_New((Py_ssize_t)n) : NULL;
    for (size_t i = 0; values && i < n; i++) {
        PyObject *x = py.PyFloat_FromDouble(v[i]);
        if (!x || py.PyList_SetItem(values, (Py_ssize_t)i, x) < 0) {
            Py_CLEAR(values);
        }
    }
    PyObject *res = values ? py.PyObject_CallFunctionObjArgs(oc->m_set, key, values, NULL) : NULL;
    Py_XDECREF(values);
    if (!res)
        st = fast_error(oc, "fmi2SetReal");
    Py_XDECREF(res);
    int pending = log_pending(oc);
    py.PyGILState_Release(g);
    if (pending)
        drain_log(oc);
    return st;
}

/* The end of a fmi2DoStep that ran the slave's Python (under the GIL `g`, released here): its
 * fmi2LastSuccessfulTime (t + h when fmi2OK, t when discarded; an exception logged leaves it),
 * then the slave's log passed to the host. Returns st. */
static fmi2Status step_done(orbatt_component *oc, PyGILState_STATE g, fmi2Status st, fmi2Real t, fmi2Real h)
{
    if (st != fmi2Error) {
        oc->last_ok = st == fmi2OK ? t + h : t;
        oc->have_last_ok = 1;
    }
    int pending = log_pending(oc);
    py.PyGILState_Release(g);
    if (pending)
        drain_log(oc);
    return st;
}

static fmi2Status fast_do_step(orbatt_component *oc, fmi2Real t, fmi2Real h)
{
    fmi2Status st;
    PyGILState_STATE g = py.PyGILState_Ensure();
    if (oc->kernel_kind == 1) {
        /* what do_step does for a stateful slave with a step kernel */
        int pending = error_pending(oc);
        if (!pending && !py.PyErr_Occurred())
            return step_done(oc, g, kernel_step(oc, t, h), t, h);
        py.PyErr_Clear();               /* an error to report: do_step logs it */
    }
    if (oc->direct_step) {
        /* what do_step does for a stateless slave when no error is pending */
        int pending = error_pending(oc);
        if (!pending && !py.PyErr_Occurred()) {
            st = fmi2OK;
            PyObject *t1 = oc->direct_step == 2 ? py.PyFloat_FromDouble(t + h) : NULL;
            int clock_set = oc->direct_step != 2 || (t1 && py.PyObject_SetAttr(oc->clock, oc->s_t, t1) == 0);
            Py_XDECREF(t1);
            if (!clock_set || py.PyObject_SetAttr(oc->slave, oc->s_lazy_stale, py.true_) < 0
                || py.PyObject_SetAttr(oc->slave, oc->s_dirty, py.true_) < 0)
                st = fast_error(oc, "fmi2DoStep");
            else {
                oc->last_ok = t + h;
                oc->have_last_ok = 1;
            }
            py.PyGILState_Release(g);
            return st;
        }
        py.PyErr_Clear();               /* an error to report: do_step logs it */
    }
    PyObject *pt = py.PyFloat_FromDouble(t), *ph = py.PyFloat_FromDouble(h);
    PyObject *res = pt && ph ? py.PyObject_CallFunctionObjArgs(oc->m_step, pt, ph, NULL) : NULL;
    Py_XDECREF(pt);
    Py_XDECREF(ph);
    if (!res)
        return step_done(oc, g, fast_error(oc, "fmi2DoStep"), t, h);
    int ok = py.PyObject_IsTrue(res);
    Py_DECREF(res);
    /* as pythonfmu (cppfmu's fmi2DoStep): False is fmi2Discard */
    return step_done(oc, g, ok < 0 ? fast_error(oc, "fmi2DoStep") : ok ? fmi2OK : fmi2Discard, t, h);
}

/*
 * The slave script pythonfmu will run: resources/slavemodule.txt names the module, and
 * resources/<module>.py must exist and compile. pythonfmu 0.7 checks neither: a missing script
 * makes its findClass return NULL with no Python error set, which it then calls (a segfault
 * in PyObject_Call); a syntax error makes it call Py_Finalize in the middle of the host's
 * run. Compiling it here once per instantiation (under the GIL, a few kB) turns both into
 * one message. 1: fine; 0: `why` says what is wrong.
 */
static int check_slave_script(const char *location, char *why, size_t size)
{
    char resources[PATH_MAX], path[PATH_MAX + 32], module[256];
    resources_folder(location, resources, sizeof resources);
    snprintf(path, sizeof path, "%s/slavemodule.txt", resources);
    FILE *f = fopen(path, "r");
    if (!f || !fgets(module, sizeof module, f)) {
        snprintf(why, size, "%s: cannot read: %s", path, f ? "empty" : strerror(errno));
        if (f)
            fclose(f);
        return 0;
    }
    fclose(f);
    module[strcspn(module, "\r\n")] = '\0';
    snprintf(path, sizeof path, "%s/%s.py", resources, module);
    f = fopen(path, "rb");
    char *text = NULL;
    long n = -1;
    if (f && fseek(f, 0, SEEK_END) == 0 && (n = ftell(f)) >= 0 && fseek(f, 0, SEEK_SET) == 0 &&
        (text = malloc((size_t)n + 1)) != NULL && fread(text, 1, (size_t)n, f) == (size_t)n) {
        text[n] = '\0';
    } else {
        snprintf(why, size, "the slave script %s (named by slavemodule.txt): cannot read: %s", path,
                 f ? "read error" : strerror(errno));
        free(text);
        text = NULL;
    }
    if (f)
        fclose(f);
    if (!text)
        return 0;
    int ok = 1;
    PyGILState_STATE g = py.PyGILState_Ensure();
    PyObject *code = py.Py_CompileString(text, path, 257 /* Py_file_input */);
    if (!code) {
        PyObject *type, *value, *tb;
        py.PyErr_Fetch(&type, &value, &tb);
        py.PyErr_NormalizeException(&type, &value, &tb);  /* a SyntaxError, not its args tuple */
        PyObject *str = value ? py.PyObject_Str(value) : NULL;
        const char *msg = str ? py.PyUnicode_AsUTF8AndSize(str, NULL) : NULL;
        snprintf(why, size, "the slave script %s does not compile: %s", path, msg ? msg : "?");
        Py_XDECREF(str);
        Py_XDECREF(type);
        Py_XDECREF(value);
        Py_XDECREF(tb);
        py.PyErr_Clear();
        ok = 0;
    }
    Py_XDECREF(code);
    py.PyGILState_Release(g);
    free(text);
    return ok;
}

static void log_to_host(const fmi2CallbackFunctions *functions, fmi2String instanceName,
                        fmi2Status status, const char *category, const char *message)
{
    if (functions && functions->logger)
        functions->logger(functions->componentEnvironment, instanceName, status, category, "%s",
                          message);
    else
        fprintf(stderr, "%s\n", message);
}

FMI2_Export fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType,
                                          fmi2String fmuGUID, fmi2String fmuResourceLocation,
                                          const fmi2CallbackFunctions *functions,
                                          fmi2Boolean visible, fmi2Boolean loggingOn)
{
    char message[sizeof load_error + 64];
    if (!ensure_loaded(fmuResourceLocation)) {
        snprintf(message, sizeof message, "orbatt FMU binary: %s", load_error);
        log_to_host(functions, instanceName, fmi2Fatal, "logStatusFatal", message);
        return NULL;
    }
    char why[2 * PATH_MAX];
    if (have_fast_api && !check_slave_script(fmuResourceLocation, why, sizeof why)) {
        snprintf(message, sizeof message, "orbatt FMU binary: %s: the FMU's resources/ folder is "
                 "damaged (rebuild or re-extract it); %s", why, python_used);
        log_to_host(functions, instanceName, fmi2Fatal, "logStatusFatal", message);
        return NULL;
    }
    orbatt_component *oc = calloc(1, sizeof *oc);
    if (!oc) {
        log_to_host(functions, instanceName, fmi2Fatal, "logStatusFatal", "orbatt FMU binary: out of memory");
        return NULL;
    }
    oc->inner = p_fmi2Instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation, functions,
                                  visible, loggingOn);
    if (!oc->inner) {
        snprintf(message, sizeof message, "orbatt FMU binary: pythonfmu could not create the slave "
                 "in %s (its message, if any, is above); "
                 "%s chooses another Python", python_used, OVERRIDE_VARIABLE);
        log_to_host(functions, instanceName, fmi2Fatal, "logStatusFatal", message);
        free(oc);
        return NULL;
    }
    if (loggingOn) {    /* which Python runs the slave: what a user of a C host asks first */
        snprintf(message, sizeof message, "orbatt FMU binary: the slave runs in %s", python_used);
        log_to_host(functions, instanceName, fmi2OK, "logAll", message);
    }
    const char *fast = getenv("ORBATT_FMU_FAST_PATH");     /* "0": pythonfmu's path for every call */
    if (functions && have_fast_api && !(fast && strcmp(fast, "0") == 0))
        fast_setup(oc, instanceName, functions);
    return oc;
}

FMI2_Export void fmi2FreeInstance(fmi2Component c)
{
    if (!is_loaded() || !c)
        return;
    orbatt_component *oc = c;
    p_fmi2FreeInstance(oc->inner);
    fast_release(oc);
    free(oc);
}

/* Functions of a component: a component exists only when the library is loaded. */
#define FORWARD(name, params, args) \
    FMI2_Export fmi2Status name params { return is_loaded() ? p_##name args : fmi2Error; }

FORWARD(fmi2SetDebugLogging, (fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]),
        (INNER(c), on, n, cat))
FORWARD(fmi2SetupExperiment, (fmi2Component c, fmi2Boolean tol_on, fmi2Real tol, fmi2Real t0,
                              fmi2Boolean stop_on, fmi2Real t1),
        (INNER(c), tol_on, tol, t0, stop_on, t1))
FORWARD(fmi2Terminate, (fmi2Component c), (INNER(c)))
FORWARD(fmi2GetInteger, (fmi2Component c, const fmi2ValueReference vr[], size_t n,
                         fmi2Integer v[]), (INNER(c), vr, n, v))
FORWARD(fmi2GetBoolean, (fmi2Component c, const fmi2ValueReference vr[], size_t n,
                         fmi2Boolean v[]), (INNER(c), vr, n, v))
FORWARD(fmi2GetString, (fmi2Component c, const fmi2ValueReference vr[], size_t n,
                        fmi2String v[]), (INNER(c), vr, n, v))
FORWARD(fmi2SetInteger, (fmi2Component c, const fmi2ValueReference vr[], size_t n,
                         const fmi2Integer v[]), (INNER(c), vr, n, v))
FORWARD(fmi2SetBoolean, (fmi2Component c, const fmi2ValueReference vr[], size_t n,
                         const fmi2Boolean v[]), (INNER(c), vr, n, v))
FORWARD(fmi2SetString, (fmi2Component c, const fmi2ValueReference vr[], size_t n,
                        const fmi2String v[]), (INNER(c), vr, n, v))
FORWARD(fmi2GetFMUstate, (fmi2Component c, fmi2FMUstate *s), (INNER(c), s))
FORWARD(fmi2SetFMUstate, (fmi2Component c, fmi2FMUstate s), (INNER(c), s))
FORWARD(fmi2FreeFMUstate, (fmi2Component c, fmi2FMUstate *s), (INNER(c), s))
FORWARD(fmi2SerializedFMUstateSize, (fmi2Component c, fmi2FMUstate s, size_t *size), (INNER(c), s, size))
FORWARD(fmi2SerializeFMUstate, (fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t size),
        (INNER(c), s, b, size))
FORWARD(fmi2DeSerializeFMUstate, (fmi2Component c, const fmi2Byte b[], size_t size,
                                  fmi2FMUstate *s), (INNER(c), b, size, s))
FORWARD(fmi2GetDirectionalDerivative, (fmi2Component c, const fmi2ValueReference unknown[],
                                       size_t n_unknown, const fmi2ValueReference known[],
                                       size_t n_known, const fmi2Real dv_known[],
                                       fmi2Real dv_unknown[]),
        (INNER(c), unknown, n_unknown, known, n_known, dv_known, dv_unknown))
FORWARD(fmi2SetRealInputDerivatives, (fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                      const fmi2Integer order[], const fmi2Real v[]),
        (INNER(c), vr, n, order, v))
FORWARD(fmi2GetRealOutputDerivatives, (fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], fmi2Real v[]),
        (INNER(c), vr, n, order, v))
FORWARD(fmi2CancelStep, (fmi2Component c), (INNER(c)))
FORWARD(fmi2GetStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Status *v), (INNER(c), k, v))
FORWARD(fmi2GetIntegerStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Integer *v),
        (INNER(c), k, v))
FORWARD(fmi2GetBooleanStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v),
        (INNER(c), k, v))
FORWARD(fmi2GetStringStatus, (fmi2Component c, const fmi2StatusKind k, fmi2String *v),
        (INNER(c), k, v))

/* The two calls that change the slave's init flags: forwarded, then the flags read again. */
static fmi2Status after_init_call(orbatt_component *oc, fmi2Status st)
{
    if (oc->slave && oc->mirrored) {
        PyGILState_STATE g = py.PyGILState_Ensure();
        read_init_flags(oc);
        py.PyGILState_Release(g);
    }
    return st;
}

FMI2_Export fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    return is_loaded() ? after_init_call(c, p_fmi2EnterInitializationMode(INNER(c))) : fmi2Error;
}

FMI2_Export fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    return is_loaded() ? after_init_call(c, p_fmi2ExitInitializationMode(INNER(c))) : fmi2Error;
}

FMI2_Export fmi2Status fmi2Reset(fmi2Component c)
{
    if (!is_loaded())
        return fmi2Error;
    orbatt_component *oc = c;
    fmi2Status st = p_fmi2Reset(oc->inner);
    if (oc->slave) {                    /* pythonfmu made a new slave object: take it instead */
        PyGILState_STATE g = py.PyGILState_Ensure();
        drop_slave(oc);
        claim_slave(oc);
        py.PyGILState_Release(g);
        oc->have_last_ok = 0;
    }
    return st;
}

FMI2_Export fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                   fmi2Real v[])
{
    if (!is_loaded())
        return fmi2Error;
    orbatt_component *oc = c;
    if (oc->slave && n <= KEY_VRS)
        return fast_get_real(oc, vr, n, v);
    return p_fmi2GetReal(oc->inner, vr, n, v);
}

FMI2_Export fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                   const fmi2Real v[])
{
    if (!is_loaded())
        return fmi2Error;
    orbatt_component *oc = c;
    if (oc->slave && n <= KEY_VRS)
        return fast_set_real(oc, vr, n, v);
    return p_fmi2SetReal(oc->inner, vr, n, v);
}

FMI2_Export fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_prior)
{
    if (!is_loaded())
        return fmi2Error;
    orbatt_component *oc = c;
    if (oc->slave)
        return fast_do_step(oc, t, h);
    return p_fmi2DoStep(oc->inner, t, h, no_prior);
}

FMI2_Export fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v)
{
    if (!is_loaded())
        return fmi2Error;
    orbatt_component *oc = c;
    if (oc->slave && k == fmi2LastSuccessfulTime && oc->have_last_ok) {
        *v = oc->last_ok;
        return fmi2OK;
    }
    return p_fmi2GetRealStatus(oc->inner, k, v);
}
