/* Model Exchange in the shared FMI layer (see fmu_core.h): the host's solver integrates the
 * model's continuous states; the FMU gives their derivatives from the model's equations
 * (continuous_derivatives, else the derivatives the co-simulation sub-steps integrate), event
 * indicators where those equations switch, and the time events of sampled models (their sample
 * instants, from a count). Outputs are computed as in co-simulation, at the time and states the
 * host set. */
#include "fmu_internal.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

/* Value references of the variables Model Exchange adds (modelDescription.xml): the states,
 * then their derivatives, then the event indicators. */
enum { ME_FIRST = MODEL_VR_STATES, ME_DERIVATIVES = ME_FIRST + MODEL_N_STATES,
       ME_INDICATORS = ME_DERIVATIVES + MODEL_N_STATES, ME_END = ME_INDICATORS + MODEL_N_EVENT_INDICATORS };

/* As variables, so that the comparisons below stay valid (and warning-free) for models with none. */
static const size_t N_X = MODEL_N_STATES, N_Z = MODEL_N_EVENT_INDICATORS;

bool me_variable(const unsigned vr) { return vr >= (unsigned)ME_FIRST && vr < (unsigned)ME_END; }

/* Which of the added variables vr is: 0 state, 1 derivative, 2 event indicator; *k its index. */
static int me_kind(unsigned vr, size_t *k) {
    const size_t offset = vr - (unsigned)ME_FIRST; /* vr is one of them (me_variable) */
    if (offset < N_X) {
        *k = offset;
        return 0;
    }
    if (offset < 2u * N_X) {
        *k = offset - N_X;
        return 1;
    }
    *k = offset - 2u * N_X;
    return 2;
}

const char *me_variable_name(unsigned vr, char *buffer, size_t size) {
    size_t k;
    const int kind = me_kind(vr, &k);
    if (kind == 2 && k < N_Z) snprintf(buffer, size, "%s", model_indicator_names[k]);
    else if (k < N_X) snprintf(buffer, size, kind == 0 ? "%s" : "der(%s)", model_state_names[k]);
    else snprintf(buffer, size, "?");
    return buffer;
}

/* The states are only defined once the model computed them from its parameters. */
static FmuStatus need_states(Instance *inst, const char *function) {
    if (inst->mode == MODE_INIT && ensure_initialized(inst) != FMU_OK) {
        fmu_error(inst, "%s: the continuous states are not available until the parameters are valid", function);
        return FMU_ERROR;
    }
    if (!inst->d.initialized) {
        fmu_error(inst, "%s: the continuous states are defined from initialization mode on (state '%s')", function,
                  mode_name(inst->mode));
        return FMU_ERROR;
    }
    return FMU_OK;
}

static FmuStatus check_array(const Instance *inst, const char *function, const void *array, size_t n, size_t expected,
                             const char *what) {
    if (n != expected) {
        fmu_error(inst, "%s: %s %zu, but %s has %zu", function, what, n, MODEL_NAME, expected);
        return FMU_ERROR;
    }
    if (n > 0 && !array) {
        fmu_error(inst, "%s: NULL array for %zu values", function, n);
        return FMU_ERROR;
    }
    return FMU_OK;
}

FmuStatus fmu_me_set_time(Instance *inst, const char *function, double time) {
    const char *problem = time_problem(time);
    if (problem) {
        fmu_error(inst, "%s: time = %g s %s", function, time, problem);
        return FMU_ERROR;
    }
    if (time < inst->d.start_time - time_tolerance(inst->d.start_time)) {
        fmu_error(inst, "%s: time = %.17g s is before the start time %.17g s", function, time, inst->d.start_time);
        return FMU_ERROR;
    }
    inst->d.time = time; /* input_time stays: the inputs were set then (models may extrapolate them) */
    inst->d.outputs_valid = false;
    return FMU_OK;
}

FmuStatus fmu_me_set_states(Instance *inst, const char *function, const double x[], size_t nx) {
    if (check_array(inst, function, x, nx, MODEL_N_STATES, "nx =") != FMU_OK) return FMU_ERROR;
    for (size_t j = 0; j < nx; j++) { /* all checked before any is stored */
        if (!isfinite(x[j])) {
            fmu_error(inst, "%s: continuous state %s = %g is not a finite number", function, model_state_names[j], x[j]);
            return FMU_ERROR;
        }
    }
    if (nx > 0) memcpy(inst->d.x, x, nx * sizeof(double));
    inst->d.outputs_valid = false;
    return FMU_OK;
}

FmuStatus fmu_me_get_states(Instance *inst, const char *function, double x[], size_t nx) {
    if (check_array(inst, function, x, nx, MODEL_N_STATES, "nx =") != FMU_OK) return FMU_ERROR;
    if (need_states(inst, function) != FMU_OK) return FMU_ERROR;
    if (nx > 0) memcpy(x, inst->d.x, nx * sizeof(double));
    return FMU_OK;
}

FmuStatus fmu_me_get_nominals(Instance *inst, const char *function, double nominals[], size_t nx) {
    if (check_array(inst, function, nominals, nx, MODEL_N_STATES, "nx =") != FMU_OK) return FMU_ERROR;
    if (nx > 0) memcpy(nominals, model_state_nominals, nx * sizeof(double));
    return FMU_OK;
}

/* A non-finite derivative or event indicator is the model's failure: logged naming it, and the
 * instance goes into the error state. */
static FmuStatus finite_or_failed(Instance *inst, const char *function, const double *values, size_t n,
                                  const char *const names[], bool derivative) {
    for (size_t j = 0; j < n; j++) {
        if (isfinite(values[j])) continue;
        fmu_error(inst, "%s: %s%s%s is not finite (%g) at t = %g s: %s failed", function, derivative ? "der(" : "event indicator ",
                  names[j], derivative ? ")" : "", values[j], inst->d.time, MODEL_NAME);
        set_mode(inst, MODE_ERROR, derivative ? "non-finite derivative" : "non-finite event indicator");
        return FMU_ERROR;
    }
    return FMU_OK;
}

/* The derivatives at the current time and states. */
static FmuStatus derivatives_now(Instance *inst, const char *function, double dxdt[]) {
#if MODEL_N_STATES > 0
    if (model_hooks.continuous_derivatives)
        model_hooks.continuous_derivatives(inst, inst->d.x, dxdt);
    else
        model_hooks.derivatives(inst, inst->d.time, inst->d.x, dxdt);
#endif
    return finite_or_failed(inst, function, dxdt, N_X, model_state_names, true);
}

FmuStatus fmu_me_get_derivatives(Instance *inst, const char *function, double dxdt[], size_t nx) {
    if (check_array(inst, function, dxdt, nx, MODEL_N_STATES, "nx =") != FMU_OK) return FMU_ERROR;
    if (need_states(inst, function) != FMU_OK) return FMU_ERROR;
    double all[FMU_STATE_ALLOC];
    if (derivatives_now(inst, function, all) != FMU_OK) return FMU_ERROR;
    if (nx > 0) memcpy(dxdt, all, nx * sizeof(double));
    return FMU_OK;
}


static FmuStatus indicators_now(Instance *inst, const char *function, double z[]) {
#if MODEL_N_EVENT_INDICATORS > 0
    model_hooks.event_indicators(inst, inst->d.x, z);
#endif
    return finite_or_failed(inst, function, z, N_Z, model_indicator_names, false);
}

FmuStatus fmu_me_get_event_indicators(Instance *inst, const char *function, double z[], size_t nz) {
    if (check_array(inst, function, z, nz, MODEL_N_EVENT_INDICATORS, "nEventIndicators =") != FMU_OK) return FMU_ERROR;
    if (need_states(inst, function) != FMU_OK) return FMU_ERROR;
    double all[ME_INDICATOR_ALLOC];
    if (indicators_now(inst, function, all) != FMU_OK) return FMU_ERROR;
    if (nz > 0) memcpy(z, all, nz * sizeof(double));
    return FMU_OK;
}

FmuStatus me_get_variable(Instance *inst, const char *function, unsigned vr, MeReading *reading, double *value) {
    if (need_states(inst, function) != FMU_OK) return FMU_ERROR;
    size_t k;
    const int kind = me_kind(vr, &k);
    if (kind == 0 && k < N_X) {
        *value = inst->d.x[k];
    } else if (kind == 1 && k < N_X) {
        if (!reading->have_derivatives) {
            if (derivatives_now(inst, function, reading->derivatives) != FMU_OK) return FMU_ERROR;
            reading->have_derivatives = true;
        }
        *value = reading->derivatives[k];
    } else if (kind == 2 && k < N_Z) {
        if (!reading->have_indicators) {
            if (indicators_now(inst, function, reading->indicators) != FMU_OK) return FMU_ERROR;
            reading->have_indicators = true;
        }
        *value = reading->indicators[k];
    } else {
        fmu_error(inst, "%s: valueReference %u is not a variable of %s", function, vr, MODEL_NAME);
        return FMU_ERROR;
    }
    if (!isfinite(*value)) { /* only the states of a model that failed (the error state) can be so */
        char name[96];
        fmu_error(inst, "%s: %s is not finite (%g): %s failed at t = %g s; reset the instance", function,
                  me_variable_name(vr, name, sizeof(name)), *value, MODEL_NAME, inst->d.time);
        return FMU_ERROR;
    }
    return FMU_OK;
}

FmuStatus fmu_me_enter_event_mode(Instance *inst) {
    set_mode(inst, MODE_EVENT, "enter event mode");
    return FMU_OK;
}

FmuStatus fmu_me_enter_continuous_mode(Instance *inst) {
    set_mode(inst, MODE_CONTINUOUS, "enter continuous-time mode");
    return FMU_OK;
}

/* At an event: every sample instant reached runs (with the inputs as they are), and the model
 * logs what began or ended (end_step). */
FmuStatus fmu_me_update_discrete_states(Instance *inst, const char *function, FmuEventInfo *info) {
    memset(info, 0, sizeof(*info));
    if (sampled()) {
        const double period = model_hooks.sample_period(inst), tol = event_tolerance(period, inst->d.time);
        const double behind = (inst->d.time - next_sample_time(inst)) / period;
        if (behind > FMU_MAX_SUBSTEPS) {
            fmu_error(inst, "%s: t = %g s is %.3g sample instants of Ts = %g s past the last event; at most %.0f run "
                      "at one event (the host missed the time events)", function, inst->d.time, behind, period,
                      FMU_MAX_SUBSTEPS);
            return FMU_ERROR;
        }
        while (inst->d.time >= next_sample_time(inst) - tol) {
            if (model_hooks.sample(inst) != FMU_OK) {
                set_mode(inst, MODE_ERROR, "the model failed at a sample instant");
                return FMU_ERROR;
            }
            inst->d.samples_done += 1.0;
        }
        info->next_time_defined = true;
        info->next_time = next_sample_time(inst);
    }
    inst->d.outputs_valid = false;
    if (model_hooks.end_step && model_hooks.end_step(inst) == FMU_ERROR) return FMU_ERROR;
    return FMU_OK;
}

FmuStatus fmu_me_completed_step(Instance *inst, const char *function, bool *enter_event_mode, bool *terminate) {
    if (enter_event_mode) *enter_event_mode = false;
    if (terminate) *terminate = false;
    for (int j = 0; j < MODEL_N_STATES; j++) {
        if (!isfinite(inst->d.x[j])) { /* cannot be set so; kept as the co-simulation check */
            fmu_error(inst, "%s: continuous state %s is not finite", function, model_state_names[j]);
            set_mode(inst, MODE_ERROR, "non-finite state");
            return FMU_ERROR;
        }
    }
    /* the events the model logs are those of co-simulation, at the accepted step's end */
    return model_hooks.end_step ? model_hooks.end_step(inst) : FMU_OK;
}
