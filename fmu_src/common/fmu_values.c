/* Variable access of the shared FMI layer (see fmu_core.h): lookup by value reference, the
 * one rule for valid values, get and set with all values checked before any is stored. */
#include "fmu_internal.h"

#include <math.h>
#include <stdio.h>
#include <string.h>
static void values_changed(Instance *inst);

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
    if (!info && me_variable(vr)) {
        char name[96];
        me_variable_name(vr, name, sizeof(name));
        if (!(types & VT_SET(VT_FLOAT64)))
            fmu_error(inst, "%s: variable %s (valueReference %u) is of type Float64, which %s does not access", function,
                      name, vr, function);
        else
            fmu_error(inst, "%s: variable %s (valueReference %u) is computed by the model and cannot be set (continuous "
                      "states are set with SetContinuousStates)", function, name, vr);
        return NULL;
    }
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
    /* tunable parameters change at events only (Model Exchange: not while the host integrates) */
    const unsigned allowed = fixed ? (MODE_INSTANTIATED | MODE_INIT)
                                   : (MODE_INSTANTIATED | MODE_INIT | MODE_STEP | MODE_EVENT |
                                      (info->causality == CAUS_INPUT ? MODE_CONTINUOUS : 0u));
    if (!(inst->mode & allowed)) {
        fmu_error(inst, "%s: %s %s cannot be set in state '%s'", function,
                  fixed ? "fixed parameter" : "variable", info->name, mode_name(inst->mode));
        return NULL;
    }
    return info;
}

void *value_pointer(ModelVariables *v, const VariableInfo *info, size_t element) {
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
const char *value_problem(const VariableInfo *info, const FmuValue *value, char *detail, size_t size) {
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
void describe_value(const VariableInfo *info, size_t element, const FmuValue *value, char *out, size_t size) {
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

/* Whether n more values fit after the k written (n_values SIZE_MAX: the host gave no count); logged if not. */
static bool room_for(Instance *inst, const char *function, size_t n_values, size_t k, size_t n) {
    if (n_values == SIZE_MAX || k + n <= n_values) return true;
    fmu_error(inst, "%s: nValues = %zu is too small for the variables requested", function, n_values);
    return false;
}

FmuStatus fmu_get_values(Instance *inst, const char *function, unsigned types, bool whole_arrays,
                         const unsigned vr[], size_t nvr, void *values, size_t n_values, FmuExport convert) {
    if (nvr > 0 && (!vr || !values)) {
        fmu_error(inst, "%s: NULL array for %zu value references", function, nvr);
        return FMU_ERROR;
    }
    if (prepare_get(inst, function) != FMU_OK) return FMU_ERROR;
    MeReading reading = ME_READING_NONE;
    size_t k = 0;
    for (size_t i = 0; i < nvr; i++) {
        if (whole_arrays && vr[i] == VR_TIME && (types & VT_SET(VT_FLOAT64))) {
            if (!room_for(inst, function, n_values, k, 1)) return FMU_ERROR;
            export_time(inst, values, k++, convert);
            continue;
        }
        if (me_variable(vr[i]) && (types & VT_SET(VT_FLOAT64))) { /* a state, derivative or event indicator */
            if (!room_for(inst, function, n_values, k, 1)) return FMU_ERROR;
            double value;
            if (me_get_variable(inst, function, vr[i], &reading, &value) != FMU_OK) return FMU_ERROR;
            convert(values, k++, &value);
            continue;
        }
        size_t element;
        const VariableInfo *info = find_typed(inst, function, vr[i], types, whole_arrays, &element);
        if (!info) return FMU_ERROR;
        const size_t n = whole_arrays ? info->count : 1;
        if (!room_for(inst, function, n_values, k, n)) return FMU_ERROR;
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

FmuStatus prepare_get(Instance *inst, const char *function) {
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
