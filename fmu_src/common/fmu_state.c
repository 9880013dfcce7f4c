/* FMU states of the shared FMI layer (see fmu_core.h): get, set and free, and serialization
 * with every field of a deserialized state checked before it exists. */
#include "fmu_internal.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

struct FmuState {
    FmuMode mode;    /* the mode it was taken in: restored with it */
    FmuSnapshot d;
    FmuCache *cache; /* shared reference to the model data, or NULL */
};

void state_free(FmuState *s) {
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
enum { SERIAL_FORMAT = 4 }; /* 3: Model Exchange modes and samples_done; 4: the FMU's clock (elapsed) */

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

/* The state *state names to be overwritten (one of this instance's, its model data released),
 * or a new one registered with the instance; NULL (logged) when neither can be had. */
static FmuState *reuse_or_new_state(Instance *inst, const char *function, void *const *state) {
    if (*state) {
        FmuState *s = state_of(inst, function, *state);
        if (s) {
            cache_release(s->cache);
            s->cache = NULL;
        }
        return s;
    }
    FmuState *s = calloc(1, sizeof(FmuState));
    if (!s || !state_register(inst, s)) {
        free(s);
        fmu_error(inst, "%s: out of memory", function);
        return NULL;
    }
    return s;
}

/* A state's mode belongs to one interface: co-simulation's step mode or Model Exchange's event and
 * continuous-time modes (the others belong to both). */
static const char *interface_problem(const Instance *inst, unsigned mode) {
    if (inst->model_exchange && mode == MODE_STEP) return "a co-simulation state (step mode) cannot be used by a Model Exchange instance";
    if (!inst->model_exchange && (mode & (MODE_EVENT | MODE_CONTINUOUS)))
        return "a Model Exchange state (event or continuous-time mode) cannot be used by a co-simulation instance";
    return NULL;
}

FmuStatus fmu_get_state(Instance *inst, const char *function, void **state) {
    if (!state) {
        fmu_error(inst, "%s: the FMU state argument is NULL", function);
        return FMU_ERROR;
    }
    FmuState *s = reuse_or_new_state(inst, function, state);
    if (!s) return FMU_ERROR;
    s->mode = inst->mode;
    memcpy(&s->d, &inst->d, sizeof(FmuSnapshot));
    s->cache = cache_share(inst->cache);
    *state = s;
    return FMU_OK;
}

FmuStatus fmu_set_state(Instance *inst, const char *function, const void *state) {
    const FmuState *s = state_of(inst, function, state);
    if (!s) return FMU_ERROR; /* nothing has changed */
    const char *problem = interface_problem(inst, s->mode); /* only a deserialized state can be so */
    if (problem) {
        fmu_error(inst, "%s: %s", function, problem);
        return FMU_ERROR;
    }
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
    if ((mode & (MODE_RUNNING | MODE_TERMINATED)) && !initialized) return "a state after initialization that was never initialized";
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

/* The wait until the next sample instant lies within one sample period (0 without sampling);
 * the count of samples run (Model Exchange) is a whole number that has not run ahead of time. */
static const char *sample_problem(const Instance *view, char *why, size_t size) {
    const FmuSnapshot *d = &view->d;
    const bool initialized = *(const unsigned char *)&d->initialized != 0;
    const double k = d->samples_done;
    if (!(k >= 0.0 && k <= 9007199254740992.0 && k == floor(k)) || (k > 0.0 && !(sampled() && initialized)) ||
        (k > 0.0 && next_sample_time(view) > d->time + 2.0 * model_hooks.sample_period(view))) {
        snprintf(why, size, "the count of sample instants run, %g, does not fit its time %g s", k, d->time);
        return why;
    }
    if (sampled() && initialized) {
        const double period = model_hooks.sample_period(view), tol = sample_tolerance(period);
        if (d->sample_wait >= -tol && d->sample_wait <= period + tol) return NULL;
    } else if (d->sample_wait == 0.0) {
        return NULL;
    }
    snprintf(why, size, "the wait %g s until the next sample instant is not within a sample period", d->sample_wait);
    return why;
}

/* The FMU's clock: a finite sum >= 0 with its low part below its last place, as far from the host's
 * time as a host that adds up a billion steps can drift (co-simulation); 0 in Model Exchange. */
static const char *clock_problem(const Instance *view, char *why, size_t size) {
    const FmuSnapshot *d = &view->d;
    const double e = d->elapsed, lo = d->elapsed_lo;
    bool ok = isfinite(e) && isfinite(lo) && e >= 0.0 && fabs(lo) <= e * 0x1p-52;
    if (ok && view->model_exchange) ok = e == 0.0 && lo == 0.0;
    if (ok && !view->model_exchange) ok = fabs(d->time - d->start_time - e) <= 1e-6 * e + time_tolerance(d->time);
    if (ok) return NULL;
    snprintf(why, size, "the FMU's clock, %.17g s (+ %g s) since the start, does not fit its time %.17g s (start %.17g s)",
             e, lo, d->time, d->start_time);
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
    view->model_exchange = inst->model_exchange;
    memcpy(&view->d, buffer + sizeof(header), sizeof(FmuSnapshot));
    FmuCache *cache = NULL;
    char why[256];
    const char *problem = interface_problem(inst, saved_mode);
    if (!problem) problem = snapshot_problem(&view->d, (FmuMode)saved_mode, why, sizeof(why));
    if (!problem) problem = sample_problem(view, why, sizeof(why));
    if (!problem) problem = clock_problem(view, why, sizeof(why));
    if (!problem && model_hooks.check_state && !model_hooks.check_state(&view->d, why, sizeof(why))) problem = why;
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
        goto fail;
    }
    FmuState *s = reuse_or_new_state(inst, function, state);
    if (!s) goto fail;
    s->mode = (FmuMode)saved_mode;
    memcpy(&s->d, &view->d, sizeof(FmuSnapshot));
    s->cache = cache;
    free(view);
    *state = s;
    return FMU_OK;
fail: /* nothing of the instance has changed */
    cache_release(cache);
    free(view);
    return FMU_ERROR;
}
