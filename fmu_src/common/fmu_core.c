/* Version-independent core of the shared FMI layer: see fmu_core.h. */
#include "fmu_core.h"

#include <stdint.h>

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Communication points are compared with this tolerance, never exactly. It is a few hundred
 * units in the last place of t: wide enough for any host arithmetic (start + k h, or t += h), so
 * that hosts which multiply and hosts which accumulate both stay in step. */
static double time_tolerance(double t) { return FMU_TIME_RTOL * (1.0 + fabs(t)); }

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

static const char *mode_name(unsigned mode) {
    switch (mode) {
        case MODE_INSTANTIATED: return "instantiated";
        case MODE_INIT: return "initialization mode";
        case MODE_STEP: return "step mode";
        case MODE_TERMINATED: return "terminated";
        case MODE_ERROR: return "error";
    }
    return NULL; /* not a mode */
}

bool fmu_allowed(const Instance *inst, const char *function, unsigned allowed) {
    if (inst->mode & allowed) return true;
    fmu_error(inst, "%s: not allowed in state '%s' (illegal call sequence)", function, mode_name(inst->mode));
    return false;
}

/* ------------------------------------------------------------------ model data (cache) */

struct FmuCache {
    size_t refs; /* the instance and the FMU states that share the block */
    size_t size; /* bytes of data */
    double data[]; /* doubles: aligned for anything a model stores */
};

static FmuCache *cache_alloc(size_t size) {
    if (size > (SIZE_MAX - sizeof(FmuCache)) / 2) return NULL;
    FmuCache *c = malloc(sizeof(FmuCache) + (size ? size : 1));
    if (!c) return NULL;
    c->refs = 1;
    c->size = size;
    return c;
}

static FmuCache *cache_share(FmuCache *c) {
    if (c) c->refs++;
    return c;
}

static void cache_release(FmuCache *c) {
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

Instance *fmu_create(const char *instance_name, const char *resource_dir, bool logging_on,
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
    fresh_snapshot(&inst->d);
    if (!inst->instance_name || (resource_dir && !inst->resource_dir)) {
        fmu_destroy(inst);
        return NULL;
    }
    return inst;
}

static void state_free(FmuState *s);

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
static const char *time_problem(double t) {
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

static FmuStatus ensure_initialized(Instance *inst) {
    if (inst->d.initialized) return FMU_OK;
    inst->d.outputs_valid = false;
    if (model_hooks.initialize && model_hooks.initialize(inst) != FMU_OK) return FMU_ERROR;
    inst->d.sample_wait = 0.0; /* the first sample instant is the start */
    inst->d.input_time = inst->d.time;
    inst->d.initialized = true;
    return FMU_OK;
}

/* Every mode change goes through here, so that it is logged once, under logEvents. */
static void set_mode(Instance *inst, FmuMode mode, const char *why) {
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
    set_mode(inst, MODE_STEP, "exit initialization mode");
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

static bool sampled(void) { return model_hooks.sample_period && model_hooks.sample; }

/* Sample instants are compared relative to the sample period: the wait until the next one is a
 * small number, so this holds at any time of the run. */
static double sample_tolerance(double period) { return FMU_SAMPLE_RTOL * period; }

bool fmu_sample_due(const Instance *inst) {
    if (!sampled()) return false;
    return fabs(inst->d.sample_wait) <= sample_tolerance(model_hooks.sample_period(inst));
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
    inst->d.outputs_valid = false;
    return model_hooks.end_step ? model_hooks.end_step(inst) : FMU_OK;
}

/* ------------------------------------------------------------------ variables */

static void values_changed(Instance *inst);
static FmuStatus prepare_get(Instance *inst, const char *function);

static const char *type_name(VarType t) {
    switch (t) {
        case VT_FLOAT64: return "Float64";
        case VT_INT32: return "Int32";
        case VT_BOOLEAN: return "Boolean";
        case VT_STRING: return "String";
        case VT_ENUMERATION: return "Enumeration";
    }
    return "?";
}

void fmu_element_name(const VariableInfo *info, size_t element, char *buffer, size_t size) {
    if (info->count == 1) {
        snprintf(buffer, size, "%s", info->name);
    } else if (info->n_columns > 1) {
        snprintf(buffer, size, "%s[%zu,%zu]", info->name, element / info->n_columns + 1,
                 element % info->n_columns + 1);
    } else {
        snprintf(buffer, size, "%s[%zu]", info->name, element + 1);
    }
}

static const VariableInfo *lookup(unsigned vr, bool whole_arrays, size_t *element) {
    size_t lo = 0, hi = N_MODEL_VARIABLES;
    while (lo < hi) { /* table is sorted by vr */
        size_t mid = (lo + hi) / 2;
        const VariableInfo *v = &model_variable_table[mid];
        if (vr < v->vr) {
            hi = mid;
        } else if (vr >= v->vr + (whole_arrays ? 1 : v->count)) {
            lo = mid + 1;
        } else {
            *element = vr - v->vr;
            return v;
        }
    }
    return NULL;
}

/* FMI 3 gives the independent variable `time` value reference 0 (modelDescription.xml). */
enum { VR_TIME = 0 };

static const VariableInfo *find_typed(const Instance *inst, const char *function, unsigned vr, unsigned types,
                                      bool whole_arrays, size_t *element) {
    const VariableInfo *info = lookup(vr, whole_arrays, element);
    if (!info) {
        if (whole_arrays && vr == VR_TIME)
            fmu_error(inst, "%s: valueReference 0 is the independent variable time (Float64, not settable)", function);
        else
            fmu_error(inst, "%s: valueReference %u is not a variable of %s", function, vr, MODEL_NAME);
        return NULL;
    }
    if (!(types & VT_SET(info->type))) {
        fmu_error(inst, "%s: variable %s (valueReference %u) is of type %s, which %s does not access", function,
                  info->name, vr, type_name(info->type), function);
        return NULL;
    }
    return info;
}

static const VariableInfo *variable_for_set(const Instance *inst, const char *function, unsigned vr, unsigned types,
                                           bool whole_arrays, size_t *element) {
    const VariableInfo *info = find_typed(inst, function, vr, types, whole_arrays, element);
    if (!info) return NULL;
    if (info->causality == CAUS_OUTPUT) {
        fmu_error(inst, "%s: variable %s is an output and cannot be set", function, info->name);
        return NULL;
    }
    const bool fixed = info->causality == CAUS_PARAMETER && info->variability == VAR_FIXED;
    const unsigned allowed = fixed ? (MODE_INSTANTIATED | MODE_INIT) : (MODE_INSTANTIATED | MODE_INIT | MODE_STEP);
    if (!(inst->mode & allowed)) {
        fmu_error(inst, "%s: %s %s cannot be set in state '%s'", function,
                  fixed ? "fixed parameter" : "variable", info->name, mode_name(inst->mode));
        return NULL;
    }
    return info;
}

static void *value_pointer(ModelVariables *v, const VariableInfo *info, size_t element) {
    char *base = (char *)v + info->offset;
    switch (info->type) {
        case VT_FLOAT64: return (double *)base + element;
        case VT_INT32:
        case VT_ENUMERATION: return (int32_t *)base + element;
        case VT_BOOLEAN: return (bool *)base + element;
        case VT_STRING: return base;
    }
    return base;
}

/* The one rule for a value of a variable (set by the host or found in a deserialized state):
 * NULL when it is valid, else the reason, formatted into `detail` where it needs numbers. */
static const char *value_problem(const VariableInfo *info, const FmuValue *value, char *detail, size_t size) {
    switch (info->type) {
        case VT_FLOAT64: {
            const double x = value->f;
            if (!isfinite(x)) return "is not a finite number";
            if ((info->flags & VF_POSITIVE) && !(x > 0.0)) return "must be > 0";
            if ((info->flags & VF_HAS_MIN) && x < info->min) {
                snprintf(detail, size, "is below its minimum %g", info->min);
                return detail;
            }
            if ((info->flags & VF_HAS_MAX) && x > info->max) {
                snprintf(detail, size, "is above its maximum %g", info->max);
                return detail;
            }
            return NULL;
        }
        case VT_INT32:
        case VT_ENUMERATION: {
            const int64_t n = value->i;
            if (((info->flags & VF_POSITIVE) && n <= 0) || ((info->flags & VF_HAS_MIN) && n < info->min) ||
                ((info->flags & VF_HAS_MAX) && n > info->max) || n < INT32_MIN || n > INT32_MAX) {
                snprintf(detail, size, "is outside its range [%g, %g]",
                         (info->flags & VF_HAS_MIN) ? info->min : ((info->flags & VF_POSITIVE) ? 1.0 : -2147483648.0),
                         (info->flags & VF_HAS_MAX) ? info->max : 2147483647.0);
                return detail;
            }
            return NULL;
        }
        case VT_BOOLEAN: return NULL;
        case VT_STRING:
            if (!value->s) return "is NULL, which is not a string";
            if (strlen(value->s) >= info->capacity) {
                snprintf(detail, size, "is %zu characters long; at most %zu are allowed", strlen(value->s),
                         info->capacity - 1);
                return detail;
            }
            return NULL;
    }
    return "has an unknown type";
}

/* "name = value" of an element, for messages. */
static void describe_value(const VariableInfo *info, size_t element, const FmuValue *value, char *out, size_t size) {
    char name[96];
    fmu_element_name(info, element, name, sizeof(name));
    switch (info->type) {
        case VT_FLOAT64: snprintf(out, size, "%s = %g", name, value->f); break;
        case VT_INT32:
        case VT_ENUMERATION: snprintf(out, size, "%s = %lld", name, (long long)value->i); break;
        default: snprintf(out, size, "%s", name); break;
    }
}

static bool check_value(const Instance *inst, const char *function, const VariableInfo *info, size_t element,
                        const FmuValue *value) {
    char detail[128];
    const char *problem = value_problem(info, value, detail, sizeof(detail));
    if (!problem) return true;
    char what[160];
    describe_value(info, element, value, what, sizeof(what));
    fmu_error(inst, "%s: %s %s", function, what, problem);
    return false;
}

/* Whether storing value would change what target holds (bitwise for reals: -0.0 and NaN count). */
static bool changes_value(const void *target, const VariableInfo *info, const FmuValue *value) {
    switch (info->type) {
        case VT_FLOAT64: return memcmp(target, &value->f, sizeof(double)) != 0;
        case VT_INT32:
        case VT_ENUMERATION: return *(const int32_t *)target != value->i;
        case VT_BOOLEAN: return *(const bool *)target != value->b;
        case VT_STRING: return strcmp((const char *)target, value->s) != 0;
    }
    return true;
}

static void store_value(void *target, const VariableInfo *info, const FmuValue *value) {
    switch (info->type) {
        case VT_FLOAT64: *(double *)target = value->f; break;
        case VT_INT32:
        case VT_ENUMERATION: *(int32_t *)target = (int32_t)value->i; break; /* in range: check_value */
        case VT_BOOLEAN: *(bool *)target = value->b; break;
        case VT_STRING: strcpy((char *)target, value->s); break;
    }
}

static void export_time(Instance *inst, void *values, size_t k, FmuExport convert) { convert(values, k, &inst->d.time); }

FmuStatus fmu_get_values(Instance *inst, const char *function, unsigned types, bool whole_arrays,
                         const unsigned vr[], size_t nvr, void *values, size_t n_values, FmuExport convert) {
    if (nvr > 0 && (!vr || !values)) {
        fmu_error(inst, "%s: NULL array for %zu value references", function, nvr);
        return FMU_ERROR;
    }
    if (prepare_get(inst, function) != FMU_OK) return FMU_ERROR;
    size_t k = 0;
    for (size_t i = 0; i < nvr; i++) {
        if (whole_arrays && vr[i] == VR_TIME && (types & VT_SET(VT_FLOAT64))) {
            if (n_values != SIZE_MAX && k + 1 > n_values) {
                fmu_error(inst, "%s: nValues = %zu is too small for the variables requested", function, n_values);
                return FMU_ERROR;
            }
            export_time(inst, values, k++, convert);
            continue;
        }
        size_t element;
        const VariableInfo *info = find_typed(inst, function, vr[i], types, whole_arrays, &element);
        if (!info) return FMU_ERROR;
        const size_t n = whole_arrays ? info->count : 1;
        if (n_values != SIZE_MAX && k + n > n_values) {
            fmu_error(inst, "%s: nValues = %zu is too small for the variables requested", function, n_values);
            return FMU_ERROR;
        }
        for (size_t e = 0; e < n; e++) {
            const void *stored = value_pointer(&inst->d.v, info, element + e);
            if (info->type == VT_FLOAT64 && !isfinite(*(const double *)stored)) {
                /* only the outputs of a model that failed (the error state) can be so */
                char name[96];
                fmu_element_name(info, element + e, name, sizeof(name));
                fmu_error(inst, "%s: %s is not finite (%g): %s failed at t = %g s; reset the instance", function, name,
                          *(const double *)stored, MODEL_NAME, inst->d.time);
                return FMU_ERROR;
            }
            convert(values, k++, stored);
        }
    }
    if (n_values != SIZE_MAX && k != n_values) {
        fmu_error(inst, "%s: nValues = %zu, but the value references address %zu values", function, n_values, k);
        return FMU_ERROR;
    }
    return FMU_OK;
}

FmuStatus fmu_set_values(Instance *inst, const char *function, unsigned types, bool whole_arrays,
                         const unsigned vr[], size_t nvr, const void *values, size_t n_values, FmuImport convert) {
    if (nvr > 0 && (!vr || !values)) {
        fmu_error(inst, "%s: NULL array for %zu value references", function, nvr);
        return FMU_ERROR;
    }
    enum { CACHED = 32 }; /* lookups of short calls are kept for the second pass */
    const VariableInfo *infos[CACHED];
    size_t elements[CACHED];
    bool input_changed = false;
    for (int pass = 0; pass < 2; pass++) { /* pass 0 validates everything, pass 1 stores */
        size_t k = 0;
        for (size_t i = 0; i < nvr; i++) {
            size_t element;
            const VariableInfo *info;
            if (pass == 1 && i < CACHED) {
                info = infos[i];
                element = elements[i];
            } else {
                info = variable_for_set(inst, function, vr[i], types, whole_arrays, &element);
                if (!info) return FMU_ERROR;
                if (i < CACHED) {
                    infos[i] = info;
                    elements[i] = element;
                }
            }
            const size_t n = whole_arrays ? info->count : 1;
            if (n_values != SIZE_MAX && k + n > n_values) {
                fmu_error(inst, "%s: nValues = %zu is too small for the variables given", function, n_values);
                return FMU_ERROR;
            }
            for (size_t e = 0; e < n; e++) {
                FmuValue value;
                convert(values, k++, &value);
                if (pass == 0 && !check_value(inst, function, info, element + e, &value)) return FMU_ERROR;
                if (pass == 1) {
                    void *target = value_pointer(&inst->d.v, info, element + e);
                    if (info->causality == CAUS_INPUT && changes_value(target, info, &value)) input_changed = true;
                    store_value(target, info, &value);
                }
            }
        }
        if (n_values != SIZE_MAX && k != n_values) {
            fmu_error(inst, "%s: nValues = %zu, but the value references address %zu values", function, n_values, k);
            return FMU_ERROR;
        }
    }
    if (nvr > 0) values_changed(inst);
    /* A changed input restarts its extrapolation (models that extrapolate inputs within a step); an
     * input set to the value it holds changes nothing, so the outputs stay as they are. */
    if (input_changed) inst->d.input_time = inst->d.time;
    return FMU_OK;
}

static void values_changed(Instance *inst) {
    inst->d.outputs_valid = false;
    if (inst->mode & (MODE_INSTANTIATED | MODE_INIT)) inst->d.initialized = false;
}

/* After the model computed its outputs: a non-finite output is an error of the model (an
 * unstable design, an overflow), never a value passed on with status OK. */
static FmuStatus check_outputs(Instance *inst, const char *function) {
    for (size_t i = 0; i < N_MODEL_VARIABLES; i++) {
        const VariableInfo *info = &model_variable_table[i];
        if (info->causality != CAUS_OUTPUT || info->type != VT_FLOAT64) continue;
        for (size_t e = 0; e < info->count; e++) {
            const double x = *(const double *)value_pointer(&inst->d.v, info, e);
            if (isfinite(x)) continue;
            char name[96];
            fmu_element_name(info, e, name, sizeof(name));
            fmu_error(inst, "%s: output %s of %s is not finite (%g) at t = %g s: the model failed", function, name, MODEL_NAME, x,
                      inst->d.time);
            set_mode(inst, MODE_ERROR, "non-finite output");
            return FMU_ERROR;
        }
    }
    return FMU_OK;
}

static FmuStatus prepare_get(Instance *inst, const char *function) {
    if (inst->mode == MODE_INIT && ensure_initialized(inst) != FMU_OK) {
        fmu_error(inst, "%s: outputs are not available until the parameters are valid", function);
        return FMU_ERROR;
    }
    if (!inst->d.outputs_valid && inst->d.initialized && inst->mode != MODE_ERROR) {
        if (model_hooks.outputs) model_hooks.outputs(inst);
        if (check_outputs(inst, function) != FMU_OK) return FMU_ERROR;
        inst->d.outputs_valid = true;
    }
    return FMU_OK;
}

/* ------------------------------------------------------------------ FMU state */

struct FmuState {
    FmuMode mode;    /* the mode it was taken in: restored with it */
    FmuSnapshot d;
    FmuCache *cache; /* shared reference to the model data, or NULL */
};

static void state_free(FmuState *s) {
    cache_release(s->cache);
    free(s);
}

/* Add a new state to the instance's live states (false when out of memory). */
static bool state_register(Instance *inst, FmuState *s) {
    if (inst->n_states == inst->states_capacity) {
        const size_t capacity = inst->states_capacity ? 2 * inst->states_capacity : 8;
        FmuState **grown = capacity < SIZE_MAX / sizeof(FmuState *) ? realloc(inst->states, capacity * sizeof(FmuState *))
                                                                    : NULL;
        if (!grown) return false;
        inst->states = grown;
        inst->states_capacity = capacity;
    }
    inst->states[inst->n_states++] = s;
    return true;
}

static void state_unregister(Instance *inst, const FmuState *s) {
    for (size_t i = 0; i < inst->n_states; i++) {
        if (inst->states[i] == s) {
            inst->states[i] = inst->states[--inst->n_states];
            return;
        }
    }
}

/* Serialized: this header, the snapshot (raw bytes of this build), the model data. The header
 * describes the layout so that a buffer from another build, or a damaged one, is refused. */
typedef struct {
    char magic[8];
    uint32_t format_version;
    uint32_t header_size;
    char token[64];
    uint32_t mode;
    uint32_t snapshot_size;
    uint32_t variables_offset, variables_size; /* within the snapshot */
    uint32_t states_offset, n_states;
    uint32_t model_state_offset, model_state_size;
    uint64_t cache_size; /* bytes of model data after the snapshot */
} SerializedHeader;

static const char SERIAL_MAGIC[8] = "SPRBOOM";
enum { SERIAL_FORMAT = 2 };

/* The live state of this instance that `state` points to; NULL (logged) for anything else,
 * found by comparing pointers, never by reading what the argument points to. */
static FmuState *state_of(const Instance *inst, const char *function, const void *state) {
    if (!state) {
        fmu_error(inst, "%s: the FMU state argument is NULL", function);
        return NULL;
    }
    for (size_t i = 0; i < inst->n_states; i++)
        if (inst->states[i] == state) return inst->states[i];
    fmu_error(inst, "%s: the FMU state argument is not a live FMU state of this instance (freed, another "
              "instance's, or no state at all; serialize a state to move it between instances)", function);
    return NULL;
}

FmuStatus fmu_get_state(Instance *inst, const char *function, void **state) {
    if (!state) {
        fmu_error(inst, "%s: the FMU state argument is NULL", function);
        return FMU_ERROR;
    }
    FmuState *s;
    if (*state) { /* overwrite a state of this instance */
        s = state_of(inst, function, *state);
        if (!s) return FMU_ERROR;
        cache_release(s->cache);
    } else {
        s = calloc(1, sizeof(FmuState));
        if (!s || !state_register(inst, s)) {
            free(s);
            fmu_error(inst, "%s: out of memory", function);
            return FMU_ERROR;
        }
    }
    s->mode = inst->mode;
    memcpy(&s->d, &inst->d, sizeof(FmuSnapshot));
    s->cache = cache_share(inst->cache);
    *state = s;
    return FMU_OK;
}

FmuStatus fmu_set_state(Instance *inst, const char *function, const void *state) {
    const FmuState *s = state_of(inst, function, state);
    if (!s) return FMU_ERROR; /* nothing has changed */
    FmuCache *cache = cache_share(s->cache);
    cache_release(inst->cache);
    inst->cache = cache;
    memcpy(&inst->d, &s->d, sizeof(FmuSnapshot));
    inst->d.outputs_valid = false;
    set_mode(inst, s->mode, "FMU state restored");
    return FMU_OK;
}

FmuStatus fmu_free_state(Instance *inst, const char *function, void **state) {
    if (!state) return FMU_OK; /* nothing to free */
    /* Hosts that pass the state itself where its address is due (the Reference-FMUs' fmusim does
     * for its state files) get it freed: told apart by pointer identity alone, nothing is read
     * through it, and no valid address of a host's variable can equal a state's own memory. */
    for (size_t i = 0; i < inst->n_states; i++)
        if ((void *)inst->states[i] == (void *)state) {
            FmuState *s = inst->states[i];
            fmu_log(inst, FMU_OK, FMU_LOG_STATUS_WARNING, "%s: given the FMU state itself instead of a pointer to "
                    "it (a host error); freed that state, whose address the host still holds", function);
            state_unregister(inst, s);
            state_free(s);
            return FMU_OK;
        }
    if (!*state) return FMU_OK;
    FmuState *s = state_of(inst, function, *state);
    if (!s) return FMU_ERROR;
    state_unregister(inst, s);
    state_free(s);
    *state = NULL;
    return FMU_OK;
}

static size_t serialized_size(const FmuState *s) {
    return sizeof(SerializedHeader) + sizeof(FmuSnapshot) + (s->cache ? s->cache->size : 0);
}

FmuStatus fmu_serialized_size(Instance *inst, const char *function, const void *state, size_t *size) {
    const FmuState *s = state_of(inst, function, state);
    if (!s) return FMU_ERROR;
    if (!size) {
        fmu_error(inst, "%s: the size argument is NULL", function);
        return FMU_ERROR;
    }
    *size = serialized_size(s);
    return FMU_OK;
}

static void this_build_header(SerializedHeader *h) {
    memset(h, 0, sizeof(*h));
    memcpy(h->magic, SERIAL_MAGIC, sizeof(h->magic));
    h->format_version = SERIAL_FORMAT;
    h->header_size = (uint32_t)sizeof(SerializedHeader);
    snprintf(h->token, sizeof(h->token), "%s", MODEL_TOKEN);
    h->snapshot_size = (uint32_t)sizeof(FmuSnapshot);
    h->variables_offset = (uint32_t)offsetof(FmuSnapshot, v);
    h->variables_size = (uint32_t)sizeof(ModelVariables);
    h->states_offset = (uint32_t)offsetof(FmuSnapshot, x);
    h->n_states = (uint32_t)MODEL_N_STATES;
    h->model_state_offset = (uint32_t)offsetof(FmuSnapshot, s);
    h->model_state_size = (uint32_t)sizeof(ModelState);
}

FmuStatus fmu_serialize(Instance *inst, const char *function, const void *state, char *buffer, size_t size) {
    const FmuState *s = state_of(inst, function, state);
    if (!s) return FMU_ERROR;
    if (!buffer) {
        fmu_error(inst, "%s: the buffer argument is NULL", function);
        return FMU_ERROR;
    }
    if (size < serialized_size(s)) {
        fmu_error(inst, "%s: buffer of %zu bytes is smaller than the %zu bytes needed", function, size,
                  serialized_size(s));
        return FMU_ERROR;
    }
    SerializedHeader header;
    this_build_header(&header);
    header.mode = (uint32_t)s->mode;
    header.cache_size = s->cache ? (uint64_t)s->cache->size : 0;
    memcpy(buffer, &header, sizeof(header));
    memcpy(buffer + sizeof(header), &s->d, sizeof(FmuSnapshot));
    if (s->cache) memcpy(buffer + sizeof(header) + sizeof(FmuSnapshot), s->cache->data, s->cache->size);
    return FMU_OK;
}

/* Why the core's part of a deserialized snapshot cannot be used, or NULL. Booleans are read as
 * bytes: a crafted byte 2 is not a bool the program may load. */
static const char *snapshot_problem(const FmuSnapshot *d, FmuMode mode, char *why, size_t size) {
    if (!fmu_valid_bool(&d->initialized) || !fmu_valid_bool(&d->outputs_valid)) return "a flag is not a Boolean";
    const bool initialized = *(const unsigned char *)&d->initialized != 0;
    if (time_problem(d->time) || time_problem(d->start_time) || !isfinite(d->input_time)) {
        snprintf(why, size, "time = %g s, startTime = %g s, input time = %g s: %s", d->time, d->start_time,
                 d->input_time, "times must be finite and within +-1e10 s");
        return why;
    }
    if ((mode == MODE_STEP || mode == MODE_TERMINATED) && !initialized) return "a state in step mode that was never initialized";
    if (mode == MODE_INSTANTIATED && initialized) return "an instantiated state that claims to be initialized";
    if (initialized) {
        const double tol = time_tolerance(d->time);
        if (d->time < d->start_time - tol || d->input_time < d->start_time - tol || d->input_time > d->time + tol) {
            snprintf(why, size, "the times are out of order: startTime = %.17g s, input time = %.17g s, time = %.17g s",
                     d->start_time, d->input_time, d->time);
            return why;
        }
    }
    for (size_t i = 0; i < N_MODEL_VARIABLES; i++) {
        const VariableInfo *info = &model_variable_table[i];
        for (size_t e = 0; e < (info->type == VT_STRING ? 1 : info->count); e++) {
            const void *stored = value_pointer((ModelVariables *)&d->v, info, e);
            FmuValue value;
            switch (info->type) {
                case VT_FLOAT64: memcpy(&value.f, stored, sizeof(double)); break;
                case VT_INT32:
                case VT_ENUMERATION: {
                    int32_t n;
                    memcpy(&n, stored, sizeof(n));
                    value.i = n;
                    break;
                }
                case VT_BOOLEAN:
                    if (!fmu_valid_bool(stored)) {
                        snprintf(why, size, "variable %s holds the byte %u, not a Boolean", info->name,
                                 *(const unsigned char *)stored);
                        return why;
                    }
                    value.b = *(const unsigned char *)stored != 0;
                    break;
                case VT_STRING:
                    if (!memchr(stored, '\0', info->capacity)) {
                        snprintf(why, size, "variable %s is not a terminated string of at most %zu bytes", info->name,
                                 info->capacity - 1);
                        return why;
                    }
                    value.s = stored;
                    break;
            }
            char detail[128];
            const char *problem = value_problem(info, &value, detail, sizeof(detail));
            if (problem) {
                char what[160];
                describe_value(info, e, &value, what, sizeof(what));
                snprintf(why, size, "%s %s", what, problem);
                return why;
            }
        }
    }
    for (int j = 0; j < MODEL_N_STATES; j++) {
        if (!isfinite(d->x[j])) {
            snprintf(why, size, "continuous state %d is %g", j, d->x[j]);
            return why;
        }
    }
    return NULL;
}

/* The wait until the next sample instant lies within one sample period (0 without sampling). */
static const char *sample_problem(const Instance *view, char *why, size_t size) {
    const FmuSnapshot *d = &view->d;
    const bool initialized = *(const unsigned char *)&d->initialized != 0;
    if (sampled() && initialized) {
        const double period = model_hooks.sample_period(view), tol = sample_tolerance(period);
        if (d->sample_wait >= -tol && d->sample_wait <= period + tol) return NULL;
    } else if (d->sample_wait == 0.0) {
        return NULL;
    }
    snprintf(why, size, "the wait %g s until the next sample instant is not within a sample period", d->sample_wait);
    return why;
}

FmuStatus fmu_deserialize(Instance *inst, const char *function, const char *buffer, size_t size, void **state) {
    if (!buffer || !state) {
        fmu_error(inst, "%s: NULL buffer or FMU state argument", function);
        return FMU_ERROR;
    }
    SerializedHeader header, expected;
    this_build_header(&expected);
    if (size < sizeof(header)) {
        fmu_error(inst, "%s: serialized state has %zu bytes, fewer than its %zu-byte header", function, size,
                  sizeof(header));
        return FMU_ERROR;
    }
    memcpy(&header, buffer, sizeof(header));
    if (memcmp(header.magic, expected.magic, sizeof(header.magic)) != 0 || header.format_version != SERIAL_FORMAT ||
        strncmp(header.token, MODEL_TOKEN, sizeof(header.token)) != 0) {
        fmu_error(inst, "%s: the serialized state was not written by this build of %s", function, MODEL_NAME);
        return FMU_ERROR;
    }
    const uint32_t saved_mode = header.mode;
    const uint64_t cache_size = header.cache_size;
    header.mode = 0; /* the rest describes the layout, which must be this build's */
    header.cache_size = 0;
    if (memcmp(&header, &expected, sizeof(header)) != 0) {
        fmu_error(inst, "%s: the serialized state's layout does not match this build of %s", function, MODEL_NAME);
        return FMU_ERROR;
    }
    const size_t fixed = sizeof(header) + sizeof(FmuSnapshot);
    if (size < fixed || cache_size != (uint64_t)(size - fixed)) {
        fmu_error(inst, "%s: serialized state has %zu bytes, %s expects %zu + %llu", function, size, MODEL_NAME,
                  fixed, (unsigned long long)cache_size);
        return FMU_ERROR;
    }
    if (!mode_name(saved_mode)) {
        fmu_error(inst, "%s: the serialized state's mode %u is not a mode", function, (unsigned)saved_mode);
        return FMU_ERROR;
    }
    /* Every field is checked on a copy before any state exists. */
    Instance *view = calloc(1, sizeof(Instance));
    if (!view) {
        fmu_error(inst, "%s: out of memory", function);
        return FMU_ERROR;
    }
    memcpy(&view->d, buffer + sizeof(header), sizeof(FmuSnapshot));
    char why[256];
    const char *problem = snapshot_problem(&view->d, (FmuMode)saved_mode, why, sizeof(why));
    if (!problem) problem = sample_problem(view, why, sizeof(why));
    if (!problem && model_hooks.check_state && !model_hooks.check_state(&view->d, why, sizeof(why))) problem = why;
    FmuCache *cache = NULL;
    if (!problem && cache_size > 0) {
        if (!model_hooks.check_cache) {
            problem = "it carries model data, but this model has none";
        } else if (!(cache = cache_alloc((size_t)cache_size))) {
            problem = "out of memory for its model data";
        } else {
            memcpy(cache->data, buffer + fixed, (size_t)cache_size);
            if (!model_hooks.check_cache(&view->d, cache->data, cache->size, why, sizeof(why))) problem = why;
        }
    }
    const bool initialized = *(const unsigned char *)&view->d.initialized != 0;
    if (!problem && cache_size == 0 && model_hooks.check_cache && initialized &&
        !model_hooks.check_cache(&view->d, NULL, 0, why, sizeof(why)))
        problem = why;
    if (problem) {
        fmu_error(inst, "%s: the serialized state of %s is refused: %s", function, MODEL_NAME, problem);
        cache_release(cache);
        free(view);
        return FMU_ERROR;
    }
    FmuState *s = NULL;
    if (*state) { /* overwrite a state of this instance */
        s = state_of(inst, function, *state);
        if (!s) {
            cache_release(cache);
            free(view);
            return FMU_ERROR;
        }
        cache_release(s->cache);
    } else if (!(s = calloc(1, sizeof(FmuState))) || !state_register(inst, s)) {
        free(s);
        fmu_error(inst, "%s: out of memory", function);
        cache_release(cache);
        free(view);
        return FMU_ERROR;
    }
    s->mode = (FmuMode)saved_mode;
    memcpy(&s->d, &view->d, sizeof(FmuSnapshot));
    s->cache = cache;
    free(view);
    *state = s;
    return FMU_OK;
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
