/* The master's fixed-step loop in C: the calls of one communication step, prepared in Python
 * (cosim/kernel.py), made step after step without returning to Python.
 *
 * One step is a list of operations (sb_op), each one raw FMI call through the function pointer
 * of the library fmpy has loaded, or a gather of converted values; Python lays out the signal
 * vector, the value references, the conversion table and the recording buffer (numpy arrays)
 * and its own loop makes the same operations in the same order, so the two give the same bits.
 * The arithmetic is exactly that of the Python loop (the library is compiled with
 * -ffp-contract=off, so nothing becomes an FMA): t_k = start + h * k and
 * value = source * factor + offset.
 *
 * A run covers the steps k_first .. k_end - 1 (a chunk: Python keeps the progress bar and
 * Ctrl-C between chunks). No state outside the arguments, so runs in several threads are safe. */
#define _POSIX_C_SOURCE 199309L
#include <stddef.h>
#include <stdint.h>
#include <time.h>

#include "fmi2FunctionTypes.h"
#include "fmi3FunctionTypes.h"

#define SB_EXPORT __attribute__((visibility("default")))

enum { SB_SET = 0, SB_GATHER = 1, SB_STEP = 2, SB_GET = 3 };

/* One operation; the layout is mirrored by sprayboom.cosim.kernel.Operation (ctypes). */
typedef struct {
    int32_t kind;          /* SB_SET, SB_GATHER, SB_STEP or SB_GET */
    int32_t fmi_version;   /* 2 or 3 */
    void *function;        /* fmi2SetReal / fmi3SetFloat64, fmi2DoStep / fmi3DoStep, fmi2GetReal / fmi3GetFloat64 */
    void *instance;        /* the fmi2Component or fmi3Instance */
    const uint32_t *vrs;   /* SET, GET: value references */
    uint64_t n;            /* SET, GET, GATHER: number of values */
    double *values;        /* SET: the values sent; GET: where they are written; GATHER: the values made */
    const int64_t *index;  /* GATHER: signal slot of each value */
    const double *factor;  /* GATHER: values[i] = signals[index[i]] * factor[i] + offset[i] */
    const double *offset;
} sb_op;

/* Where a run stopped early: the operation, its FMI status and the step. */
typedef struct {
    int64_t op;
    int32_t status;
    int64_t step;
} sb_failure;

static int64_t now_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000000 + (int64_t)ts.tv_nsec;
}

/* One operation at time t; returns the FMI status (0 for a gather). */
static int apply(const sb_op *op, const double *signals, double t, double h) {
    switch (op->kind) {
        case SB_GATHER:
            for (uint64_t i = 0; i < op->n; i++) op->values[i] = signals[op->index[i]] * op->factor[i] + op->offset[i];
            return 0;
        case SB_SET:
            if (op->fmi_version == 2)
                return ((fmi2SetRealTYPE *)op->function)((fmi2Component)op->instance, op->vrs, (size_t)op->n,
                                                         op->values);
            return ((fmi3SetFloat64TYPE *)op->function)((fmi3Instance)op->instance, op->vrs, (size_t)op->n,
                                                        op->values, (size_t)op->n);
        case SB_GET:
            if (op->fmi_version == 2)
                return ((fmi2GetRealTYPE *)op->function)((fmi2Component)op->instance, op->vrs, (size_t)op->n,
                                                         op->values);
            return ((fmi3GetFloat64TYPE *)op->function)((fmi3Instance)op->instance, op->vrs, (size_t)op->n,
                                                        op->values, (size_t)op->n);
        case SB_STEP:
            if (op->fmi_version == 2)
                return ((fmi2DoStepTYPE *)op->function)((fmi2Component)op->instance, t, h, fmi2True);
            else {
                fmi3Boolean event = fmi3False, terminate = fmi3False, early = fmi3False;
                fmi3Float64 last = t;
                return ((fmi3DoStepTYPE *)op->function)((fmi3Instance)op->instance, t, h, fmi3True, &event,
                                                        &terminate, &early, &last);
            }
    }
    return 5; /* an unknown kind cannot come from sprayboom.cosim.kernel; refuse rather than guess */
}

/* Steps k_first .. k_end - 1 from t_k = start + h * k.
 *
 * signals    the signal vector (connected and recorded outputs, then the external inputs)
 * external   n_external values per step (row k - k_first), copied to signals[external_offset..]
 *            before the step's operations; NULL if n_external is 0
 * record     a row of n_record values signals[record_index[j]] after every step k with
 *            (k + 1) % every == 0, rows in order
 * profile_ns NULL, or one counter per operation: the nanoseconds spent in it are added
 * failure    filled when an operation returns Discard, Error or Fatal (status > 1)
 * clock      NULL, or a host clock that adds up its time: each step is made at *clock, which
 *            then grows by h (t += h, as other masters do; the FMUs must not mind)
 * Returns 0 when all steps were made, 1 on a failure (the step's later operations not made). */
SB_EXPORT int sb_run(const sb_op *ops, int64_t n_ops, double *signals, double start, double h, int64_t k_first,
                     int64_t k_end, const double *external, int64_t external_offset, int64_t n_external,
                     int64_t every, const int64_t *record_index, int64_t n_record, double *record,
                     int64_t *profile_ns, sb_failure *failure, double *clock) {
    double *row = record;
    for (int64_t k = k_first; k < k_end; k++) {
        const double t = clock ? *clock : start + h * (double)k;
        if (clock) *clock += h;
        if (n_external > 0) {
            const double *source = external + (k - k_first) * n_external;
            for (int64_t j = 0; j < n_external; j++) signals[external_offset + j] = source[j];
        }
        for (int64_t i = 0; i < n_ops; i++) {
            int status;
            if (profile_ns) {
                const int64_t begin = now_ns();
                status = apply(&ops[i], signals, t, h);
                profile_ns[i] += now_ns() - begin;
            } else {
                status = apply(&ops[i], signals, t, h);
            }
            if (status > 1) {
                failure->op = i;
                failure->status = status;
                failure->step = k;
                return 1;
            }
        }
        if ((k + 1) % every == 0) {
            for (int64_t j = 0; j < n_record; j++) row[j] = signals[record_index[j]];
            row += n_record;
        }
    }
    return 0;
}

/* Nanoseconds that `repeats` empty timed intervals of the profile add up to: the timer's own
 * share of each profiled operation, which the profile's user takes off. */
SB_EXPORT int64_t sb_timer_cost_ns(int64_t repeats) {
    int64_t total = 0;
    for (int64_t i = 0; i < repeats; i++) {
        const int64_t begin = now_ns();
        total += now_ns() - begin;
    }
    return total;
}
