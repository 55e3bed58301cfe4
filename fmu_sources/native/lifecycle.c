/*
 * orbatt FMU life-cycle library (Linux): the binaries/linux64/<Model>.so of every orbatt FMU.
 *
 * Why this exists
 * ---------------
 * pythonfmu 0.7.0's export library (shipped next to this file as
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
 * What this library does
 * ----------------------
 * It forwards every FMI 2.0 co-simulation function to the export library, which it loads
 * (by full path, from its own folder) on first use. Right after that load it registers an
 * exit handler. Exit handlers run last-registered-first, so this one runs before the
 * export library's static destructors: it calls finalizePythonInterpreter() while the
 * shared_ptr is alive, which empties it (and finalises the interpreter when the export
 * library started it, i.e. in a C host with no instance left). The static destructor
 * and the later _dl_fini call then find an empty pointer and do nothing.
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
 * same object run, so values and statuses are those of pythonfmu's path; when the slave
 * logged, an empty forwarded call lets pythonfmu pass the messages to the host's logger as
 * always. fmi2Reset takes the new slave object pythonfmu creates; fmi2GetRealStatus
 * (fmi2LastSuccessfulTime) answers for the fast fmi2DoStep. Every other function, and every
 * call of a slave that is not an orbatt one, is forwarded. ORBATT_FMU_FAST_PATH=0 at
 * fmi2Instantiate forwards everything. The component the host holds is ours, holding
 * pythonfmu's. Built against the stable ABI (Python 3.10 and later) when Python.h is
 * there; without it (-DORBATT_NO_FAST_PATH) every call is forwarded.
 *
 * Built by `orbatt build` (master/fmi/build.py) with the system C compiler against the
 * FMI 2.0 headers shipped with fmpy and the Python headers of the Python that builds.
 */
#define _GNU_SOURCE
#ifndef ORBATT_NO_FAST_PATH
#define PY_SSIZE_T_CLEAN
#define Py_LIMITED_API 0x030A0000      /* the stable ABI: one binary for Python 3.10 and later */
#include <Python.h>
#endif
#include <dlfcn.h>
#include <limits.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define EXPORT_LIBRARY "libpythonfmu-export.so"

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

/* Like the export library, this library takes the Python C API from the host process. The
 * address below is bound when the host loads this library (a data relocation, resolved even
 * under RTLD_LAZY): a host without Python in its process cannot load the FMU's binary and
 * says so ("undefined symbol: Py_IsInitialized"), instead of running with instances that
 * failed to instantiate (ecos, for one, would go on and write zeros). */
#ifdef ORBATT_NO_FAST_PATH
extern int Py_IsInitialized(void);
#endif
__attribute__((used)) static int (*const needs_python_in_host)(void) = Py_IsInitialized;

typedef void finalize_fn(void);
static finalize_fn *p_finalize;

static pthread_once_t load_once = PTHREAD_ONCE_INIT;
static int loaded;                    /* 1 when every pointer above is set */
static char load_error[PATH_MAX + 256];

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

static int ensure_loaded(void)
{
    pthread_once(&load_once, load_export_library);
    return loaded;
}

/* Exported for hosts that release the interpreter state themselves (master/fmi/fmu.py). */
FMI2_Export void finalizePythonInterpreter(void)
{
    if (ensure_loaded())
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
#define KEYS 8                          /* value-reference tuples cached per instance */
#define KEY_VRS 32                      /* longest vr list the fast path takes */

typedef struct {
    fmi2Component inner;                /* pythonfmu's component */
#ifndef ORBATT_NO_FAST_PATH
    PyObject *slave;                    /* the slave object, or NULL: every call is forwarded */
    PyObject *queue;                    /* its log queue (pythonfmu drains it after each call) */
    PyObject *s_get, *s_set, *s_step;   /* method names */
    PyObject *m_get, *m_set, *m_step;   /* the slave's bound methods (looked up once, not per call) */
    struct { size_t n; fmi2ValueReference vr[KEY_VRS]; PyObject *key; } keys[KEYS];
    int nkeys;
    fmi2Real last_ok;                   /* fmi2LastSuccessfulTime of the fast fmi2DoStep */
    int have_last_ok;
    fmi2CallbackFunctions cb;
    char *name;
#endif
} orbatt_component;

#define INNER(c) (((orbatt_component *)(c))->inner)

#ifndef ORBATT_NO_FAST_PATH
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
}

static void claim_slave(orbatt_component *oc)
{
    PyObject *mod = PyImport_ImportModule("orbatt_fmi.slave");
    PyObject *slave = mod ? PyObject_CallMethod(mod, "_claim", NULL) : NULL;
    Py_XDECREF(mod);
    if (!slave || slave == Py_None) {
        Py_XDECREF(slave);
        PyErr_Clear();                  /* not an orbatt slave: every call is forwarded */
        return;
    }
    PyObject *queue = PyObject_CallMethod(slave, "_get_log_queue", NULL);
    if (!queue || !PyList_Check(queue)) {
        Py_XDECREF(queue);
        Py_DECREF(slave);
        PyErr_Clear();
        return;
    }
    PyObject *m_get = PyObject_GetAttr(slave, oc->s_get), *m_set = PyObject_GetAttr(slave, oc->s_set),
             *m_step = PyObject_GetAttr(slave, oc->s_step);
    if (!m_get || !m_set || !m_step) {
        Py_XDECREF(m_get);
        Py_XDECREF(m_set);
        Py_XDECREF(m_step);
        Py_DECREF(queue);
        Py_DECREF(slave);
        PyErr_Clear();
        return;
    }
    drop_slave(oc);
    oc->slave = slave;
    oc->queue = queue;
    oc->m_get = m_get;
    oc->m_set = m_set;
    oc->m_step = m_step;
}

static void fast_setup(orbatt_component *oc, fmi2String name, const fmi2CallbackFunctions *cb)
{
    oc->cb = *cb;
    oc->name = strdup(name ? name : "");
    PyGILState_STATE g = PyGILState_Ensure();
    oc->s_get = PyUnicode_InternFromString("get_real");
    oc->s_set = PyUnicode_InternFromString("set_real");
    oc->s_step = PyUnicode_InternFromString("do_step");
    if (oc->s_get && oc->s_set && oc->s_step && oc->name)
        claim_slave(oc);
    PyErr_Clear();
    PyGILState_Release(g);
}

static void fast_release(orbatt_component *oc)
{
    if (Py_IsInitialized()) {
        PyGILState_STATE g = PyGILState_Ensure();
        drop_slave(oc);
        Py_XDECREF(oc->s_get);
        Py_XDECREF(oc->s_set);
        Py_XDECREF(oc->s_step);
        for (int k = 0; k < oc->nkeys; k++)
            Py_XDECREF(oc->keys[k].key);
        PyGILState_Release(g);
    }
    free(oc->name);
}

/* The tuple of value references vr[0..n-1] (borrowed from the cache; NULL on error). */
static PyObject *vr_key(orbatt_component *oc, const fmi2ValueReference vr[], size_t n)
{
    for (int k = 0; k < oc->nkeys; k++)
        if (oc->keys[k].n == n && memcmp(oc->keys[k].vr, vr, n * sizeof vr[0]) == 0)
            return oc->keys[k].key;
    PyObject *key = PyTuple_New((Py_ssize_t)n);
    if (!key)
        return NULL;
    for (size_t i = 0; i < n; i++) {
        PyObject *x = PyLong_FromUnsignedLong(vr[i]);
        if (!x || PyTuple_SetItem(key, (Py_ssize_t)i, x) < 0) {
            Py_DECREF(key);
            return NULL;
        }
    }
    int k = oc->nkeys < KEYS ? oc->nkeys++ : KEYS - 1;      /* full: replace the last entry */
    Py_XDECREF(oc->keys[k].key);
    oc->keys[k].n = n;
    memcpy(oc->keys[k].vr, vr, n * sizeof vr[0]);
    oc->keys[k].key = key;
    return key;
}

/* Log the pending Python exception as an error of this instance; returns fmi2Error. */
static fmi2Status fast_error(orbatt_component *oc, const char *function)
{
    PyObject *type, *value, *tb;
    PyErr_Fetch(&type, &value, &tb);
    PyObject *text = value ? PyObject_Str(value) : NULL;
    const char *msg = text ? PyUnicode_AsUTF8AndSize(text, NULL) : NULL;
    if (oc->cb.logger)
        oc->cb.logger(oc->cb.componentEnvironment, oc->name, fmi2Error, "logStatusError",
                      "%s: Python exception in the slave: %s", function, msg ? msg : "(no message)");
    Py_XDECREF(text);
    Py_XDECREF(type);
    Py_XDECREF(value);
    Py_XDECREF(tb);
    PyErr_Clear();
    return fmi2Error;
}

/* After a fast call, under the GIL: does the slave's log queue hold messages? */
static int log_pending(orbatt_component *oc)
{
    return PyList_Size(oc->queue) > 0;
}

/* Let pythonfmu drain the queue through the host's logger (its filtering and format). */
static void drain_log(orbatt_component *oc)
{
    p_fmi2GetInteger(oc->inner, NULL, 0, NULL);
}

static fmi2Status fast_get_real(orbatt_component *oc, const fmi2ValueReference vr[], size_t n,
                                fmi2Real v[])
{
    fmi2Status st = fmi2OK;
    PyGILState_STATE g = PyGILState_Ensure();
    PyObject *key = vr_key(oc, vr, n);
    PyObject *res = key ? PyObject_CallFunctionObjArgs(oc->m_get, key, NULL) : NULL;
    if (!res) {
        st = fast_error(oc, "fmi2GetReal");
    } else {
        if (!PyList_Check(res) || PyList_Size(res) != (Py_ssize_t)n) {
            PyErr_SetString(PyExc_TypeError, "get_real did not return one float per value reference");
        } else {
            for (size_t i = 0; i < n; i++)
                v[i] = PyFloat_AsDouble(PyList_GetItem(res, (Py_ssize_t)i));
        }
        Py_DECREF(res);
        if (PyErr_Occurred())
            st = fast_error(oc, "fmi2GetReal");
    }
    int pending = log_pending(oc);
    PyGILState_Release(g);
    if (pending)
        drain_log(oc);
    return st;
}

static fmi2Status fast_set_real(orbatt_component *oc, const fmi2ValueReference vr[], size_t n,
                                const fmi2Real v[])
{
    fmi2Status st = fmi2OK;
    PyGILState_STATE g = PyGILState_Ensure();
    PyObject *key = vr_key(oc, vr, n);
    PyObject *values = key ? PyList_New((Py_ssize_t)n) : NULL;
    for (size_t i = 0; values && i < n; i++) {
        PyObject *x = PyFloat_FromDouble(v[i]);
        if (!x || PyList_SetItem(values, (Py_ssize_t)i, x) < 0) {
            Py_CLEAR(values);
        }
    }
    PyObject *res = values ? PyObject_CallFunctionObjArgs(oc->m_set, key, values, NULL) : NULL;
    Py_XDECREF(values);
    if (!res)
        st = fast_error(oc, "fmi2SetReal");
    Py_XDECREF(res);
    int pending = log_pending(oc);
    PyGILState_Release(g);
    if (pending)
        drain_log(oc);
    return st;
}

static fmi2Status fast_do_step(orbatt_component *oc, fmi2Real t, fmi2Real h)
{
    fmi2Status st;
    PyGILState_STATE g = PyGILState_Ensure();
    PyObject *pt = PyFloat_FromDouble(t), *ph = PyFloat_FromDouble(h);
    PyObject *res = pt && ph ? PyObject_CallFunctionObjArgs(oc->m_step, pt, ph, NULL) : NULL;
    Py_XDECREF(pt);
    Py_XDECREF(ph);
    if (!res) {
        st = fast_error(oc, "fmi2DoStep");
    } else {
        int ok = PyObject_IsTrue(res);
        Py_DECREF(res);
        if (ok < 0) {
            st = fast_error(oc, "fmi2DoStep");
        } else {
            /* as pythonfmu (cppfmu's fmi2DoStep): False is fmi2Discard */
            st = ok ? fmi2OK : fmi2Discard;
            oc->last_ok = ok ? t + h : t;
            oc->have_last_ok = 1;
        }
    }
    int pending = log_pending(oc);
    PyGILState_Release(g);
    if (pending)
        drain_log(oc);
    return st;
}
#endif  /* ORBATT_NO_FAST_PATH */

FMI2_Export fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType,
                                          fmi2String fmuGUID, fmi2String fmuResourceLocation,
                                          const fmi2CallbackFunctions *functions,
                                          fmi2Boolean visible, fmi2Boolean loggingOn)
{
    if (!ensure_loaded()) {
        if (functions && functions->logger)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Fatal,
                              "logStatusFatal", "orbatt FMU binary: %s", load_error);
        else
            fprintf(stderr, "orbatt FMU binary: %s\n", load_error);
        return NULL;
    }
    orbatt_component *oc = calloc(1, sizeof *oc);
    if (!oc) {
        if (functions && functions->logger)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Fatal,
                              "logStatusFatal", "orbatt FMU binary: out of memory");
        return NULL;
    }
    oc->inner = p_fmi2Instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation, functions,
                                  visible, loggingOn);
    if (!oc->inner) {
        free(oc);
        return NULL;
    }
#ifndef ORBATT_NO_FAST_PATH
    const char *fast = getenv("ORBATT_FMU_FAST_PATH");     /* "0": pythonfmu's path for every call */
    if (functions && !(fast && strcmp(fast, "0") == 0))
        fast_setup(oc, instanceName, functions);
#endif
    return oc;
}

FMI2_Export void fmi2FreeInstance(fmi2Component c)
{
    if (!ensure_loaded() || !c)
        return;
    orbatt_component *oc = c;
    p_fmi2FreeInstance(oc->inner);
#ifndef ORBATT_NO_FAST_PATH
    fast_release(oc);
#endif
    free(oc);
}

/* Functions of a component: a component exists only when the library is loaded. */
#define FORWARD(name, params, args) \
    FMI2_Export fmi2Status name params { return ensure_loaded() ? p_##name args : fmi2Error; }

FORWARD(fmi2SetDebugLogging, (fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]),
        (INNER(c), on, n, cat))
FORWARD(fmi2SetupExperiment, (fmi2Component c, fmi2Boolean tol_on, fmi2Real tol, fmi2Real t0,
                              fmi2Boolean stop_on, fmi2Real t1),
        (INNER(c), tol_on, tol, t0, stop_on, t1))
FORWARD(fmi2EnterInitializationMode, (fmi2Component c), (INNER(c)))
FORWARD(fmi2ExitInitializationMode, (fmi2Component c), (INNER(c)))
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

#ifdef ORBATT_NO_FAST_PATH
FORWARD(fmi2Reset, (fmi2Component c), (INNER(c)))
FORWARD(fmi2GetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]),
        (INNER(c), vr, n, v))
FORWARD(fmi2SetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t n,
                      const fmi2Real v[]), (INNER(c), vr, n, v))
FORWARD(fmi2DoStep, (fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_prior),
        (INNER(c), t, h, no_prior))
FORWARD(fmi2GetRealStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Real *v), (INNER(c), k, v))
#else
FMI2_Export fmi2Status fmi2Reset(fmi2Component c)
{
    if (!ensure_loaded())
        return fmi2Error;
    orbatt_component *oc = c;
    fmi2Status st = p_fmi2Reset(oc->inner);
    if (oc->slave) {                    /* pythonfmu made a new slave object: take it instead */
        PyGILState_STATE g = PyGILState_Ensure();
        drop_slave(oc);
        claim_slave(oc);
        PyGILState_Release(g);
        oc->have_last_ok = 0;
    }
    return st;
}

FMI2_Export fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                   fmi2Real v[])
{
    if (!ensure_loaded())
        return fmi2Error;
    orbatt_component *oc = c;
    if (oc->slave && n <= KEY_VRS)
        return fast_get_real(oc, vr, n, v);
    return p_fmi2GetReal(oc->inner, vr, n, v);
}

FMI2_Export fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                   const fmi2Real v[])
{
    if (!ensure_loaded())
        return fmi2Error;
    orbatt_component *oc = c;
    if (oc->slave && n <= KEY_VRS)
        return fast_set_real(oc, vr, n, v);
    return p_fmi2SetReal(oc->inner, vr, n, v);
}

FMI2_Export fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_prior)
{
    if (!ensure_loaded())
        return fmi2Error;
    orbatt_component *oc = c;
    if (oc->slave)
        return fast_do_step(oc, t, h);
    return p_fmi2DoStep(oc->inner, t, h, no_prior);
}

FMI2_Export fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v)
{
    if (!ensure_loaded())
        return fmi2Error;
    orbatt_component *oc = c;
    if (oc->slave && k == fmi2LastSuccessfulTime && oc->have_last_ok) {
        *v = oc->last_ok;
        return fmi2OK;
    }
    return p_fmi2GetRealStatus(oc->inner, k, v);
}
#endif
