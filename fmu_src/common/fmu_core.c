/* Version-independent core of the shared FMI layer (see fmu_core.h): logging, model data,
 * life cycle and co-simulation stepping. Variable access is in fmu_values.c, FMU states in
 * fmu_state.c, Model Exchange in fmu_me.c. */
#include "fmu_internal.h"

#include <stdint.h>

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Communication points are compared with this tolerance, never exactly. It is a few hundred
 * units in the last place of t: wide enough for any host arithmetic (start + k h, or t += h), so
 * that hosts which multiply and hosts which accumulate both stay in step. */
double time_tolerance(double t) { return FMU_TIME_RTOL * (1.0 + fabs(t)); }

static char *copy_string(const char *s) {
    if (!s) return NULL;
    size_t n = strlen(s) + 1;
    char *c = malloc(n);
    if (c) memcpy(c, s, n);
    return c;
}

/* memset first: padding bytes are defined too (a serialized state is written out whole). */
static void fresh_snapshot(FmuSnapshot *d) {
    memset(d, 0, sizeof(*d));
    memcpy(&d->v, &model_defaults, sizeof(d->v));
}

/* ------------------------------------------------------------------ logging */

bool fmu_logging(const Instance *inst, int category) {
    return inst && inst->emit && inst->host_logger && category >= 0 && category < FMU_N_LOG_CATEGORIES &&
           inst->log_on[category];
}

void fmu_log(const Instance *inst, FmuStatus status, int category, const char *format, ...) {
    if (!fmu_logging(inst, category)) return;
    char message[2048];
    va_list args;
    va_start(args, format);
    vsnprintf(message, sizeof(message), format, args);
    va_end(args);
    inst->emit(inst, status, fmu_log_category_names[category], message);
}

/* Debug categories carry status OK messages; the status categories are on unless switched off. */
static bool debug_category(int category) { return category == FMU_LOG_EVENTS; }

FmuStatus fmu_set_debug_logging(Instance *inst, const char *function, bool logging_on, size_t n,
                                const char *const categories[]) {
    if (n > 0 && !categories) {
        fmu_error(inst, "%s: nCategories = %zu but categories is NULL", function, n);
        return FMU_ERROR;
    }
    int chosen[FMU_N_LOG_CATEGORIES];
    for (int c = 0; c < FMU_N_LOG_CATEGORIES; c++) chosen[c] = 0;
    for (size_t i = 0; i < n; i++) { /* check every name before changing anything */
        int found = -1;
        for (int c = 0; c < FMU_N_LOG_CATEGORIES && categories[i]; c++)
            if (strcmp(categories[i], fmu_log_category_names[c]) == 0) found = c;
        if (found < 0) {
            char list[256] = "";
            for (int c = 0; c < FMU_N_LOG_CATEGORIES; c++) {
                strncat(list, fmu_log_category_names[c], sizeof(list) - strlen(list) - 1);
                if (c + 1 < FMU_N_LOG_CATEGORIES) strncat(list, ", ", sizeof(list) - strlen(list) - 1);
            }
            fmu_error(inst, "%s: unknown log category '%.64s' (known: %s)", function,
                      categories[i] ? categories[i] : "(null)", list);
            return FMU_ERROR;
        }
        chosen[found] = 1;
    }
    for (int c = 0; c < FMU_N_LOG_CATEGORIES; c++) {
        if (n == 0) {
            if (debug_category(c)) inst->log_on[c] = logging_on;
        } else if (chosen[c]) {
            inst->log_on[c] = logging_on;
        } else if (logging_on && debug_category(c)) {
            inst->log_on[c] = false; /* only the named debug categories */
        }
    }
    return FMU_OK;
}

const char *mode_name(unsigned mode) {
    switch (mode) {
        case MODE_INSTANTIATED: return "instantiated";
        case MODE_INIT: return "initialization mode";
        case MODE_STEP: return "step mode";
        case MODE_TERMINATED: return "terminated";
        case MODE_ERROR: return "error";
        case MODE_EVENT: return "event mode";
        case MODE_CONTINUOUS: return "continuous-time mode";
    }
    return NULL; /* not a mode */
}

bool fmu_allowed(const Instance *inst, const char *function, unsigned allowed) {
    if (inst->mode & allowed) return true;
    fmu_error(inst, "%s: not allowed in state '%s' (illegal call sequence)", function, mode_name(inst->mode));
    return false;
}

bool fmu_interface(const Instance *inst, const char *function, bool me) {
    if (inst->model_exchange == me) return true;
    fmu_error(inst, "%s is a %s function; this instance was instantiated for %s", function,
              me ? "Model Exchange" : "co-simulation", me ? "co-simulation" : "Model Exchange");
    return false;
}

/* ------------------------------------------------------------------ model data (cache) */

FmuCache *cache_alloc(size_t size) {
    if (size > (SIZE_MAX - sizeof(FmuCache)) / 2) return NULL;
    FmuCache *c = malloc(sizeof(FmuCache) + (size ? size : 1));
    if (!c) return NULL;
    c->refs = 1;
    c->size = size;
    return c;
}

FmuCache *cache_share(FmuCache *c) {
    if (c) c->refs++;
    return c;
}

void cache_release(FmuCache *c) {
    if (c && --c->refs == 0) free(c);
}

void *fmu_cache_new(Instance *inst, size_t size) {
    FmuCache *c = cache_alloc(size);
    if (!c) {
        fmu_error(inst, "out of memory: %zu bytes of model data", size);
        return NULL;
    }
    cache_release(inst->cache);
    inst->cache = c;
    return c->data;
}

const void *fmu_cache_data(const Instance *inst, size_t *size) {
    if (size) *size = inst->cache ? inst->cache->size : 0;
    return inst->cache ? inst->cache->data : NULL;
}

bool fmu_valid_bool(const bool *b) {
    unsigned char byte;
    memcpy(&byte, b, 1);
    return byte <= 1;
}

/* ------------------------------------------------------------------ life cycle */

Instance *fmu_create(const char *instance_name, const char *resource_dir, bool logging_on, bool model_exchange,
                     FmuEmitFunction emit, void (*host_logger)(void), void *host_environment) {
    Instance *inst = calloc(1, sizeof(Instance));
    if (!inst) return NULL;
    inst->instance_name = copy_string(instance_name ? instance_name : "");
    inst->resource_dir = copy_string(resource_dir);
    inst->emit = emit;
    inst->host_logger = host_logger;
    inst->host_environment = host_environment;
    for (int c = 0; c < FMU_N_LOG_CATEGORIES; c++) inst->log_on[c] = debug_category(c) ? logging_on : true;
    inst->mode = MODE_INSTANTIATED;
    inst->model_exchange = model_exchange;
    fresh_snapshot(&inst->d);
    if (!inst->instance_name || (resource_dir && !inst->resource_dir)) {
        fmu_destroy(inst);
        return NULL;
    }
    return inst;
}

void fmu_destroy(Instance *inst) {
    if (!inst) return;
    for (size_t i = 0; i < inst->n_states; i++) state_free(inst->states[i]); /* the host did not free them */
    free(inst->states);
    cache_release(inst->cache);
    free(inst->instance_name);
    free(inst->resource_dir);
    free(inst);
}

/* Why time t cannot be a communication point, or NULL. */
const char *time_problem(double t) {
    if (!isfinite(t)) return "is not a finite number";
    if (fabs(t) > FMU_MAX_TIME) return "is beyond the +-1e10 s this FMU's clock supports (at such times a step "
                                       "would not advance time)";
    return NULL;
}

FmuStatus fmu_setup_experiment(Instance *inst, double start_time) {
    const char *problem = time_problem(start_time);
    if (problem) {
        fmu_error(inst, "startTime = %g s %s", start_time, problem);
        return FMU_ERROR;
    }
    inst->d.start_time = start_time;
    inst->d.time = start_time;
    return FMU_OK;
}

FmuStatus ensure_initialized(Instance *inst) {
    if (inst->d.initialized) return FMU_OK;
    inst->d.outputs_valid = false;
    if (model_hooks.initialize && model_hooks.initialize(inst) != FMU_OK) return FMU_ERROR;
    inst->d.sample_wait = 0.0; /* the first sample instant is the start */
    inst->d.samples_done = 0.0;
    inst->d.input_time = inst->d.time;
    inst->d.elapsed = inst->d.elapsed_lo = 0.0;
    inst->d.initialized = true;
    return FMU_OK;
}

void set_mode(Instance *inst, FmuMode mode, const char *why) {
    if (inst->mode != mode) fmu_event(inst, "mode: %s -> %s (%s)", mode_name(inst->mode), mode_name(mode), why);
    inst->mode = mode;
}

FmuStatus fmu_enter_initialization(Instance *inst) {
    set_mode(inst, MODE_INIT, "enter initialization mode");
    inst->d.initialized = false;
    return FMU_OK;
}

FmuStatus fmu_exit_initialization(Instance *inst) {
    if (ensure_initialized(inst) != FMU_OK) return FMU_ERROR; /* stays in initialization mode */
    /* Model Exchange starts with the event at the start time (FMI 2 and 3 alike). */
    set_mode(inst, inst->model_exchange ? MODE_EVENT : MODE_STEP, "exit initialization mode");
    return FMU_OK;
}

FmuStatus fmu_terminate(Instance *inst) {
    set_mode(inst, MODE_TERMINATED, "terminate");
    return FMU_OK;
}

FmuStatus fmu_reset(Instance *inst) {
    cache_release(inst->cache);
    inst->cache = NULL;
    fresh_snapshot(&inst->d);
    set_mode(inst, MODE_INSTANTIATED, "reset");
    return FMU_OK;
}

/* ------------------------------------------------------------------ stepping */

static void rk4_substeps(Instance *inst, double t0, double h, long n) {
#if MODEL_N_STATES > 0
    enum { N = MODEL_N_STATES };
    double k1[N], k2[N], k3[N], k4[N], xt[N], x0[N];
    double *x = inst->d.x;
    const double dt = h / (double)n;
    for (long i = 0; i < n; i++) {
        const double t = t0 + (double)i * dt; /* from the sub-step count, not a running sum */
        if (model_hooks.begin_substep) model_hooks.begin_substep(inst, t, dt, x);
        if (model_hooks.end_substep) memcpy(x0, x, sizeof(x0));
        model_hooks.derivatives(inst, t, x, k1);
        for (int j = 0; j < N; j++) xt[j] = x[j] + 0.5 * dt * k1[j];
        model_hooks.derivatives(inst, t + 0.5 * dt, xt, k2);
        for (int j = 0; j < N; j++) xt[j] = x[j] + 0.5 * dt * k2[j];
        model_hooks.derivatives(inst, t + 0.5 * dt, xt, k3);
        for (int j = 0; j < N; j++) xt[j] = x[j] + dt * k3[j];
        model_hooks.derivatives(inst, t + dt, xt, k4);
        for (int j = 0; j < N; j++) x[j] += dt / 6.0 * (k1[j] + 2.0 * (k2[j] + k3[j]) + k4[j]);
        if (model_hooks.end_substep) model_hooks.end_substep(inst, dt, x0, x);
    }
#else
    (void)inst; (void)t0; (void)h; (void)n;
#endif
}

bool sampled(void) { return model_hooks.sample_period && model_hooks.sample; }

/* Sample instants are compared relative to the sample period: the wait until the next one is a
 * small number, so this holds at any time of the run. */
double sample_tolerance(double period) { return FMU_SAMPLE_RTOL * period; }

/* Model Exchange: a time the FMU takes as a communication point (time_tolerance) is also at the
 * sample instant it is that close to, whatever the host's clock. */
double event_tolerance(double period, double t) {
    const double a = sample_tolerance(period), b = time_tolerance(t);
    return a > b ? a : b;
}

double next_sample_time(const Instance *inst) {
    return inst->d.start_time + inst->d.samples_done * model_hooks.sample_period(inst);
}

bool fmu_sample_due(const Instance *inst) {
    if (!sampled()) return false;
    if (inst->model_exchange) /* the update runs at the event; between events the outputs hold */
        return (inst->mode & (MODE_INIT | MODE_EVENT)) &&
               inst->d.time >= next_sample_time(inst) - event_tolerance(model_hooks.sample_period(inst), inst->d.time);
    return fabs(inst->d.sample_wait) <= sample_tolerance(model_hooks.sample_period(inst));
}

/* elapsed + h, exactly: Knuth's two-sum gives the rounding error of the sum, which the low part
 * keeps, so that elapsed is the exact sum rounded once (k steps of h give the double nearest k h,
 * which is what a multiplying host computes) however many steps were made. */
static void add_elapsed(FmuSnapshot *d, double h) {
    const double s = d->elapsed + h, b = s - d->elapsed;
    const double error = (d->elapsed - (s - b)) + (h - b);
    const double lo = d->elapsed_lo + error, hi = s + lo;
    d->elapsed_lo = lo - (hi - s);
    d->elapsed = hi;
}

double fmu_model_time(const Instance *inst) {
    return inst->model_exchange ? inst->d.time - inst->d.start_time : inst->d.elapsed;
}

uint64_t fmu_period_index(const Instance *inst, double period) {
    double k = floor(fmu_model_time(inst) / period + FMU_SAMPLE_RTOL);
    if (!(k >= 0.0)) return 0;
    return (uint64_t)fmod(k, 9007199254740992.0);
}

/* Number of RK4 sub-steps for a step h, as a double so that it cannot overflow. */
static double substep_count(double h, double max_step) {
    const double n = ceil(h / max_step - 1e-9);
    return n < 1.0 ? 1.0 : n;
}

FmuStatus fmu_do_step(Instance *inst, const char *function, double current_time, double step_size) {
    const double h = step_size;
    if (!(h > 0.0) || !isfinite(h)) {
        fmu_error(inst, "%s: communicationStepSize = %g s must be a finite number > 0", function, h);
        return FMU_ERROR;
    }
    if (!isfinite(current_time) || fabs(current_time - inst->d.time) > time_tolerance(inst->d.time)) {
        fmu_error(inst, "%s: currentCommunicationPoint = %.17g s does not match the FMU time %.17g s (the end of "
                  "the previous step)", function, current_time, inst->d.time);
        return FMU_ERROR;
    }
    /* The step starts at the host's value of the time, so that the FMU's clock never drifts
     * from the host's however the host computes its communication points. */
    const double t0 = current_time, t_end = t0 + h;
    if (!(h > time_tolerance(t0))) {
        fmu_error(inst, "%s: communicationStepSize = %g s is below the time resolution %g s at t = %.17g s",
                  function, h, time_tolerance(t0), t0);
        return FMU_ERROR;
    }
    if (time_problem(t_end)) {
        fmu_error(inst, "%s: the step would end at t = %g s, %s", function, t_end, time_problem(t_end));
        return FMU_ERROR;
    }
    /* Everything the step needs is checked before anything changes. */
    const bool integrates = model_hooks.max_step && model_hooks.derivatives;
    double n_substeps = 0.0;
    if (integrates) {
        const double max_step = model_hooks.max_step(inst);
        if (!(max_step > 0.0) || !isfinite(max_step)) {
            fmu_error(inst, "%s: the model's largest internal step %g s is not a number > 0", function, max_step);
            return FMU_ERROR;
        }
        n_substeps = substep_count(h, max_step);
        if (n_substeps > FMU_MAX_SUBSTEPS) {
            fmu_error(inst, "%s: communicationStepSize = %g s needs %.3g RK4 sub-steps of at most %g s; one doStep "
                      "takes at most %.0f: use shorter communication steps", function, h, n_substeps, max_step,
                      FMU_MAX_SUBSTEPS);
            return FMU_ERROR;
        }
    }
    double period = 0.0;
    if (sampled()) {
        period = model_hooks.sample_period(inst);
        const double n_samples = (h - inst->d.sample_wait) / period + 1.0;
        if (!(n_samples <= FMU_MAX_SUBSTEPS)) {
            fmu_error(inst, "%s: communicationStepSize = %g s spans %.3g sample instants of Ts = %g s; one doStep "
                      "takes at most %.0f: use shorter communication steps", function, h, n_samples, period,
                      FMU_MAX_SUBSTEPS);
            return FMU_ERROR;
        }
    }
    if (model_hooks.begin_step) model_hooks.begin_step(inst, t0, h);
    if (period > 0.0) {
        /* every sample instant before the end of the step, each with the inputs held; one at the
         * end belongs to the next step (and the outputs at the end already see its input) */
        const double tol = sample_tolerance(period);
        double wait = inst->d.sample_wait;
        while (wait < h - tol) {
            if (model_hooks.sample(inst) != FMU_OK) {
                set_mode(inst, MODE_ERROR, "the model failed at a sample instant");
                return FMU_ERROR;
            }
            wait += period;
        }
        wait -= h;
        inst->d.sample_wait = fabs(wait) <= tol ? 0.0 : wait; /* on the grid: no residue to accumulate */
    }
    if (integrates) {
        rk4_substeps(inst, t0, h, (long)n_substeps);
        for (int j = 0; j < MODEL_N_STATES; j++) {
            if (!isfinite(inst->d.x[j])) {
                fmu_error(inst, "%s: the model state became non-finite between t = %g s and %g s", function, t0,
                          t_end);
                set_mode(inst, MODE_ERROR, "non-finite state");
                return FMU_ERROR;
            }
        }
    }
    inst->d.time = t_end;
    add_elapsed(&inst->d, h);
    inst->d.outputs_valid = false;
    return model_hooks.end_step ? model_hooks.end_step(inst) : FMU_OK;
}

/* ------------------------------------------------------------------ helpers */

char *fmu_resource_path(const Instance *inst, const char *file_name) {
    if (!inst->resource_dir) {
        fmu_error(inst, "the host gave no resource location, so %s cannot be found", file_name);
        return NULL;
    }
    size_t n = strlen(inst->resource_dir) + 1 + strlen(file_name) + 1;
    char *path = malloc(n);
    if (!path) {
        fmu_error(inst, "out of memory");
        return NULL;
    }
    snprintf(path, n, "%s/%s", inst->resource_dir, file_name);
    return path;
}
