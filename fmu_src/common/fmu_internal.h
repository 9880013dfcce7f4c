/* What the files of the shared layer share among themselves (not for models: they use
 * fmu_core.h). fmu_core.c: logging, model data, life cycle, co-simulation stepping;
 * fmu_values.c: variable access; fmu_state.c: FMU states and their serialization;
 * fmu_me.c: Model Exchange. */
#ifndef FMU_INTERNAL_H
#define FMU_INTERNAL_H

#include "fmu_core.h"

struct FmuCache {
    size_t refs; /* the instance and the FMU states that share the block */
    size_t size; /* bytes of data */
    double data[]; /* doubles: aligned for anything a model stores */
};

FmuCache *cache_alloc(size_t size);
FmuCache *cache_share(FmuCache *c);
void cache_release(FmuCache *c);

/* Communication points (and ME times) are equal within this tolerance. */
double time_tolerance(double t);
/* Why t cannot be a time of this FMU, or NULL. */
const char *time_problem(double t);
/* The name of a mode, NULL for a value that is not one. */
const char *mode_name(unsigned mode);
/* Every mode change goes through here, so that it is logged once, under logEvents. */
void set_mode(Instance *inst, FmuMode mode, const char *why);
/* Run the model's initialize once after the values changed (initialization mode). */
FmuStatus ensure_initialized(Instance *inst);

/* Sampled models: the period's tolerance, and the ME time of the next sample instant. */
bool sampled(void);
double sample_tolerance(double period);
double event_tolerance(double period, double t);
double next_sample_time(const Instance *inst);

/* Variables (fmu_values.c). */
void *value_pointer(ModelVariables *v, const VariableInfo *info, size_t element);
const char *value_problem(const VariableInfo *info, const FmuValue *value, char *detail, size_t size);
void describe_value(const VariableInfo *info, size_t element, const FmuValue *value, char *out, size_t size);
/* Outputs up to date (computed and checked) before values are read. */
FmuStatus prepare_get(Instance *inst, const char *function);

/* FMU states (fmu_state.c): free one the host did not free. */
void state_free(FmuState *s);

/* Model Exchange (fmu_me.c): the value of a continuous state, its derivative or an event
 * indicator addressed by value reference (FMI_ME_VR_*); Error (logged) when it cannot be given.
 * One getter call evaluates the derivatives and the indicators once each, on the first value
 * reference that needs them (`reading`, cleared with ME_READING_NONE). */
enum { ME_INDICATOR_ALLOC = MODEL_N_EVENT_INDICATORS > 0 ? MODEL_N_EVENT_INDICATORS : 1 };
typedef struct {
    bool have_derivatives, have_indicators;
    double derivatives[FMU_STATE_ALLOC], indicators[ME_INDICATOR_ALLOC];
} MeReading;
#define ME_READING_NONE {.have_derivatives = false, .have_indicators = false}
bool me_variable(const unsigned vr);
FmuStatus me_get_variable(Instance *inst, const char *function, unsigned vr, MeReading *reading, double *value);
const char *me_variable_name(unsigned vr, char *buffer, size_t size);

#endif
