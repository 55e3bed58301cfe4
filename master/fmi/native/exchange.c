/*
 * orbatt master: a fixed sequence of FMI 2.0 calls (fmi2GetReal, fmi2SetReal, fmi2DoStep)
 * run by one call from Python.
 *
 * Why this exists
 * ---------------
 * The paper's algorithm makes 180,000 attitude steps in 16 orbits, each of them six FMI
 * calls on two FMUs: controller torque -> attitude (get, set), fmi2DoStep(attitude),
 * attitude state -> controller (get, set), fmi2DoStep(controller). Made one by one from
 * Python, every call pays a ctypes call, a Python frame for the link and one for the
 * supervisor's call monitor (master/fmi/monitor.py): about 6 us per step of the master's
 * own time (benchmarks/bench_attitude_step.py). Here the same calls, in the same order, on
 * the same preallocated arrays, with the same checks, are one ctypes call per step.
 *
 * What each operation does (master/fmi/exchange.py builds them and explains errors)
 * ----------------------------------------------------------------------------------
 * OP_GET_REAL  fmi2GetReal(component, vr, n, values). Stops when the status is above
 *              fmi2Warning, when the instance's logger counted an error during the call,
 *              or when the sum of the values is not finite (the caller finds the culprit,
 *              or resumes after this operation when the sum only overflowed).
 * OP_SET_REAL  fmi2SetReal(component, vr, n, values). Stops on a status above fmi2Warning.
 * OP_DO_STEP   fmi2DoStep(component, t, h, fmi2True). Stops on a status above fmi2Warning.
 *
 * With a monitor record (the supervisor's status file, mapped by master/fmi/monitor.py)
 * every call of an operation with `marked` set (its instance is registered in the record)
 * is marked exactly as monitor.wrap marks it: before the call `what` (the FMI
 * function's code | the instance's index << 32) and, for fmi2DoStep, `t_step`, then
 * `seq` += 1 (odd: inside a call); after it `seq` += 1 and, for fmi2DoStep, `t` = t + h.
 * The supervisor reads the record from another process at any time (its watchdog) and
 * after this one died, so every store goes through volatile.
 *
 * orbatt_exchange_steps runs the sequence for steps k .. k_end-1 of a segment of n steps from
 * t0 to t1 (step k from t0 + k*h, of h, the last of t1 - (t0 + k*h)), the times computed as the
 * master's Python computes them: the algorithms' loop of steps between two recorded rows is
 * one call from Python (the master's own time per step, a ctypes call and its Python frames,
 * was then as large as the six FMI calls).
 *
 * Built on first use by master/fmi/exchange.py with the system C compiler (the compiler
 * `orbatt build` needs anyway); without one the master makes the same calls from Python.
 */
#include <math.h>
#include <stddef.h>
#include <stdint.h>

typedef unsigned int fmi2ValueReference;    /* FMI 2.0 fmi2TypesPlatform.h */
typedef int (*get_set_real_fn)(void *c, const fmi2ValueReference vr[], size_t n, double v[]);
typedef int (*do_step_fn)(void *c, double t, double h, int no_set_prior_state);

enum { OP_GET_REAL = 0, OP_SET_REAL = 1, OP_DO_STEP = 2 };
enum { STOP_STATUS = 1, STOP_LOGGED_ERROR = 2, STOP_NONFINITE = 3 };
#define FMI2_WARNING 1

typedef struct {
    int32_t kind;                   /* OP_* */
    int32_t marked;                 /* 1: mark the call in the monitor record (its instance is registered) */
    void *function;                 /* the FMU's fmi2GetReal / fmi2SetReal / fmi2DoStep */
    void *component;                /* its fmi2Component */
    const fmi2ValueReference *vr;   /* get / set: n value references */
    size_t n;
    double *values;                 /* get / set: n values */
    const volatile int64_t *errors; /* get: the instance's count of logged errors */
    int64_t what;                   /* monitor: FMI function code | instance index << 32 */
} orbatt_op;

typedef struct {                    /* the first 32 bytes of master.fmi.monitor.Status */
    volatile uint64_t seq;
    volatile int64_t what;
    volatile double t;
    volatile double t_step;
} orbatt_monitor;

/*
 * Run ops[start .. count-1] for the communication step t -> t + h.
 * Returns -1 when all ran, else the index of the operation that stopped the run, with
 * stop[0] = STOP_* and stop[1] = the FMI status it returned.
 */
__attribute__((visibility("default")))
int orbatt_exchange_run(const orbatt_op *ops, int start, int count, double t, double h,
                        orbatt_monitor *mon, int *stop)
{
    for (int i = start; i < count; i++) {
        const orbatt_op *op = &ops[i];
        int status;
        int64_t errors_before = op->errors ? *op->errors : 0;
        orbatt_monitor *m = op->marked ? mon : NULL;
        if (m) {
            m->what = op->what;
            if (op->kind == OP_DO_STEP)
                m->t_step = t;
            m->seq = m->seq + 1;
        }
        if (op->kind == OP_DO_STEP)
            status = ((do_step_fn)op->function)(op->component, t, h, 1);
        else
            status = ((get_set_real_fn)op->function)(op->component, op->vr, op->n, op->values);
        if (m) {
            m->seq = m->seq + 1;
            if (op->kind == OP_DO_STEP)
                m->t = t + h;
        }
        if (status > FMI2_WARNING) {
            stop[0] = STOP_STATUS;
            stop[1] = status;
            return i;
        }
        if (op->kind == OP_GET_REAL) {
            if (op->errors && *op->errors != errors_before) {
                stop[0] = STOP_LOGGED_ERROR;
                stop[1] = status;
                return i;
            }
            double sum = 0.0;
            for (size_t k = 0; k < op->n; k++)
                sum += op->values[k];
            if (!isfinite(sum)) {
                stop[0] = STOP_NONFINITE;
                stop[1] = status;
                return i;
            }
        }
    }
    return -1;
}

typedef struct {                    /* what orbatt_exchange_steps needs besides the times */
    const orbatt_op *ops;
    int32_t count;                  /* operations of one step: ops[0 .. count-1] */
    int32_t tail;                   /* then, once after the last step: ops[count .. count+tail-1] */
    orbatt_monitor *mon;
    int *stop;
    int64_t *at;                    /* the step whose operation stopped the run (k_end: the tail) */
} orbatt_steps;

/*
 * Run ops[start .. count-1] and then the whole sequence for each later step, for steps k ..
 * k_end-1 of a segment of n steps from t0 to t1: step j from tj = t0 + j*h, of h, or of t1 - tj
 * for the last (j = n - 1); then the tail once (from `start` when the steps are done and
 * start > count: resuming in it). Returns -1 when all ran, else as orbatt_exchange_run, with at[0]
 * the step whose operation stopped (k_end: a tail operation); the caller resumes with start = the
 * next operation and k = at[0].
 */
__attribute__((visibility("default")))
int orbatt_exchange_steps(const orbatt_steps *c, int start, double t0, double h,
                          int64_t k, int64_t k_end, int64_t n, double t1)
{
    double tk = t0, hk = h;
    for (; k < k_end; k++) {
        tk = t0 + (double)k * h;
        hk = k < n - 1 ? h : t1 - tk;
        int i = orbatt_exchange_run(c->ops, start, c->count, tk, hk, c->mon, c->stop);
        if (i >= 0) {
            c->at[0] = k;
            return i;
        }
        start = 0;
    }
    int i = orbatt_exchange_run(c->ops, start > c->count ? start : c->count, c->count + c->tail, tk, hk,
                                c->mon, c->stop);
    if (i >= 0) {
        c->at[0] = k_end;
        return i;
    }
    return -1;
}
