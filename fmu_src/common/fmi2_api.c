/* FMI 2.0 co-simulation and Model Exchange API on top of the shared core (fmu_core.c, fmu_me.c).
 * Every function of fmi2Functions.h is exported; what this FMU does not offer (asynchronous
 * steps, directional derivatives, input and output derivatives) returns fmi2Error with a logged
 * reason, and so does a function of the other interface than the instance's. */
#include <ctype.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <stdint.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmu_core.h"

#define GET_MODES (MODE_INIT | MODE_RUNNING | MODE_TERMINATED | MODE_ERROR)
#define SET_MODES (MODE_INSTANTIATED | MODE_INIT | MODE_RUNNING)
/* Where the continuous states, their derivatives and the event indicators can be read. */
#define ME_GET_MODES (MODE_INIT | MODE_EVENT | MODE_CONTINUOUS | MODE_TERMINATED)

#define BEGIN(function, allowed)                                   \
    Instance *inst = (Instance *)c;                                \
    if (!inst) return fmi2Error;                                   \
    if (!fmu_allowed(inst, function, allowed)) return fmi2Error

/* A function of one interface called on an instance of the other is refused by name. */
#define BEGIN_FOR(function, allowed, me)                                                              \
    BEGIN(function, MODE_ANY);                                                                        \
    if (!fmu_interface(inst, function, me) || !fmu_allowed(inst, function, allowed)) return fmi2Error

static fmi2Status status2(FmuStatus s) { return (fmi2Status)s; }

static void emit2(const Instance *inst, FmuStatus status, const char *category, const char *message) {
    /* The FMI 2 logger treats the message as a printf format: escape '%'. */
    char escaped[4096];
    size_t j = 0;
    for (size_t i = 0; message[i] && j + 2 < sizeof(escaped); i++) {
        if (message[i] == '%') escaped[j++] = '%';
        escaped[j++] = message[i];
    }
    escaped[j] = '\0';
    fmi2CallbackLogger logger = (fmi2CallbackLogger)inst->host_logger;
    logger((fmi2ComponentEnvironment)inst->host_environment, inst->instance_name, (fmi2Status)status, category,
           escaped);
}

static int hex_value(char ch) {
    if (ch >= '0' && ch <= '9') return ch - '0';
    ch = (char)tolower((unsigned char)ch);
    if (ch >= 'a' && ch <= 'f') return ch - 'a' + 10;
    return -1;
}

/* "file:///dir/resources/" (or file:/dir, file://localhost/dir) to "/dir/resources". */
static char *uri_to_path(const char *uri) {
    if (!uri || strncmp(uri, "file:", 5) != 0) return NULL;
    const char *p = uri + 5;
    if (strncmp(p, "//", 2) == 0) {
        p += 2;
        if (strncmp(p, "localhost", 9) == 0) p += 9;
    }
#if defined(_WIN32) /* "file:///C:/dir" names C:/dir, not /C:/dir */
    if (p[0] == '/' && isalpha((unsigned char)p[1]) && p[2] == ':') p++;
#endif
    char *path = malloc(strlen(p) + 1);
    if (!path) return NULL;
    size_t j = 0;
    for (size_t i = 0; p[i]; i++) {
        if (p[i] == '%' && hex_value(p[i + 1]) >= 0 && hex_value(p[i + 2]) >= 0) {
            path[j++] = (char)(hex_value(p[i + 1]) * 16 + hex_value(p[i + 2]));
            i += 2;
        } else {
            path[j++] = p[i];
        }
    }
    while (j > 1 && path[j - 1] == '/') j--;
    path[j] = '\0';
    return path;
}

/* ------------------------------------------------------------------ common functions */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    BEGIN("fmi2SetDebugLogging", MODE_ANY);
    return status2(fmu_set_debug_logging(inst, "fmi2SetDebugLogging", loggingOn ? true : false, nCategories,
                                         (const char *const *)categories));
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    (void)visible;
    fmi2CallbackLogger logger = functions ? functions->logger : NULL;
    void *env = functions ? functions->componentEnvironment : NULL;
    const char *name = instanceName ? instanceName : "";
    const bool known_type = fmuType == fmi2CoSimulation || fmuType == fmi2ModelExchange;
    if (!known_type || !fmuGUID || strcmp(fmuGUID, MODEL_TOKEN) != 0) {
        if (logger) {
            logger(env, name, fmi2Error, fmu_log_category_names[FMU_LOG_STATUS_ERROR],
                   !known_type ? "fmi2Instantiate: fmuType is neither fmi2ModelExchange nor fmi2CoSimulation"
                               : "fmi2Instantiate: the GUID does not match this build of " MODEL_NAME);
        }
        return NULL;
    }
    char *resources = uri_to_path(fmuResourceLocation);
    Instance *inst = fmu_create(name, resources, loggingOn ? true : false, fmuType == fmi2ModelExchange, emit2,
                                (void (*)(void))logger, env);
    free(resources);
    if (!inst && logger) logger(env, name, fmi2Error, fmu_log_category_names[FMU_LOG_STATUS_ERROR], "fmi2Instantiate: out of memory");
    return inst;
}

void fmi2FreeInstance(fmi2Component c) { fmu_destroy((Instance *)c); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    BEGIN("fmi2SetupExperiment", MODE_INSTANTIATED);
    return status2(fmu_setup_experiment(inst, startTime));
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    BEGIN("fmi2EnterInitializationMode", MODE_INSTANTIATED);
    return status2(fmu_enter_initialization(inst));
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    BEGIN("fmi2ExitInitializationMode", MODE_INIT);
    return status2(fmu_exit_initialization(inst));
}

fmi2Status fmi2Terminate(fmi2Component c) {
    BEGIN("fmi2Terminate", MODE_RUNNING);
    return status2(fmu_terminate(inst));
}

fmi2Status fmi2Reset(fmi2Component c) {
    BEGIN("fmi2Reset", MODE_ANY);
    return status2(fmu_reset(inst));
}

/* ------------------------------------------------------------------ values */

static void export_real(void *values, size_t k, const void *stored) { ((fmi2Real *)values)[k] = *(const double *)stored; }
static void export_integer(void *values, size_t k, const void *stored) {
    ((fmi2Integer *)values)[k] = *(const int32_t *)stored;
}
static void export_boolean(void *values, size_t k, const void *stored) {
    ((fmi2Boolean *)values)[k] = *(const bool *)stored ? fmi2True : fmi2False;
}
static void export_string(void *values, size_t k, const void *stored) { ((fmi2String *)values)[k] = stored; }
static void import_real(const void *values, size_t k, FmuValue *v) { v->f = ((const fmi2Real *)values)[k]; }
static void import_integer(const void *values, size_t k, FmuValue *v) { v->i = ((const fmi2Integer *)values)[k]; }
static void import_boolean(const void *values, size_t k, FmuValue *v) { v->b = ((const fmi2Boolean *)values)[k] != 0; }
static void import_string(const void *values, size_t k, FmuValue *v) { v->s = ((const fmi2String *)values)[k]; }

#define GETTER(name, fmi_type, var_types, convert)                                                         \
    fmi2Status name(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi_type value[]) {      \
        BEGIN(#name, GET_MODES);                                                                           \
        return status2(fmu_get_values(inst, #name, var_types, false, vr, nvr, value, SIZE_MAX, convert));  \
    }
#define SETTER(name, fmi_type, var_types, convert)                                                         \
    fmi2Status name(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi_type value[]) { \
        BEGIN(#name, SET_MODES);                                                                           \
        return status2(fmu_set_values(inst, #name, var_types, false, vr, nvr, value, SIZE_MAX, convert));  \
    }

/* FMI 2 accesses an Enumeration with the Integer functions. */
#define INTEGER_TYPES (VT_SET(VT_INT32) | VT_SET(VT_ENUMERATION))
GETTER(fmi2GetReal, fmi2Real, VT_SET(VT_FLOAT64), export_real)
GETTER(fmi2GetInteger, fmi2Integer, INTEGER_TYPES, export_integer)
GETTER(fmi2GetBoolean, fmi2Boolean, VT_SET(VT_BOOLEAN), export_boolean)
GETTER(fmi2GetString, fmi2String, VT_SET(VT_STRING), export_string)
SETTER(fmi2SetReal, fmi2Real, VT_SET(VT_FLOAT64), import_real)
SETTER(fmi2SetInteger, fmi2Integer, INTEGER_TYPES, import_integer)
SETTER(fmi2SetBoolean, fmi2Boolean, VT_SET(VT_BOOLEAN), import_boolean)
SETTER(fmi2SetString, fmi2String, VT_SET(VT_STRING), import_string)

/* ------------------------------------------------------------------ FMU state */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    BEGIN("fmi2GetFMUstate", MODE_ANY);
    return status2(fmu_get_state(inst, "fmi2GetFMUstate", FMUstate));
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    BEGIN("fmi2SetFMUstate", MODE_ANY);
    return status2(fmu_set_state(inst, "fmi2SetFMUstate", FMUstate));
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    BEGIN("fmi2FreeFMUstate", MODE_ANY);
    return status2(fmu_free_state(inst, "fmi2FreeFMUstate", FMUstate));
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    BEGIN("fmi2SerializedFMUstateSize", MODE_ANY);
    return status2(fmu_serialized_size(inst, "fmi2SerializedFMUstateSize", FMUstate, size));
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    BEGIN("fmi2SerializeFMUstate", MODE_ANY);
    return status2(fmu_serialize(inst, "fmi2SerializeFMUstate", FMUstate, serializedState, size));
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    BEGIN("fmi2DeSerializeFMUstate", MODE_ANY);
    return status2(fmu_deserialize(inst, "fmi2DeSerializeFMUstate", serializedState, size, FMUstate));
}

/* ------------------------------------------------------------------ not offered */

static fmi2Status unsupported(fmi2Component c, const char *function, const char *what) {
    Instance *inst = (Instance *)c;
    if (inst) fmu_error(inst, "%s: %s is not supported by %s", function, what, MODEL_NAME);
    return fmi2Error;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    return unsupported(c, "fmi2GetDirectionalDerivative", "providing directional derivatives");
}

/* ------------------------------------------------------------------ model exchange */

fmi2Status fmi2EnterEventMode(fmi2Component c) {
    BEGIN_FOR("fmi2EnterEventMode", MODE_CONTINUOUS, true);
    return status2(fmu_me_enter_event_mode(inst));
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *fmi2eventInfo) {
    BEGIN_FOR("fmi2NewDiscreteStates", MODE_EVENT, true);
    if (!fmi2eventInfo) {
        fmu_error(inst, "fmi2NewDiscreteStates: the eventInfo argument is NULL");
        return fmi2Error;
    }
    FmuEventInfo info;
    const FmuStatus status = fmu_me_update_discrete_states(inst, "fmi2NewDiscreteStates", &info);
    fmi2eventInfo->newDiscreteStatesNeeded = info.needs_update;
    fmi2eventInfo->terminateSimulation = info.terminate;
    fmi2eventInfo->nominalsOfContinuousStatesChanged = info.nominals_changed;
    fmi2eventInfo->valuesOfContinuousStatesChanged = info.values_changed;
    fmi2eventInfo->nextEventTimeDefined = info.next_time_defined;
    fmi2eventInfo->nextEventTime = info.next_time;
    return status2(status);
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    BEGIN_FOR("fmi2EnterContinuousTimeMode", MODE_EVENT, true);
    return status2(fmu_me_enter_continuous_mode(inst));
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    BEGIN_FOR("fmi2CompletedIntegratorStep", MODE_CONTINUOUS, true);
    if (!enterEventMode || !terminateSimulation) {
        fmu_error(inst, "fmi2CompletedIntegratorStep: the enterEventMode or terminateSimulation argument is NULL");
        return fmi2Error;
    }
    bool event, terminate;
    const FmuStatus status = fmu_me_completed_step(inst, "fmi2CompletedIntegratorStep", &event, &terminate);
    *enterEventMode = event ? fmi2True : fmi2False;
    *terminateSimulation = terminate ? fmi2True : fmi2False;
    return status2(status);
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    BEGIN_FOR("fmi2SetTime", MODE_EVENT | MODE_CONTINUOUS, true);
    return status2(fmu_me_set_time(inst, "fmi2SetTime", time));
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    BEGIN_FOR("fmi2SetContinuousStates", MODE_EVENT | MODE_CONTINUOUS, true);
    return status2(fmu_me_set_states(inst, "fmi2SetContinuousStates", x, nx));
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    BEGIN_FOR("fmi2GetDerivatives", ME_GET_MODES, true);
    return status2(fmu_me_get_derivatives(inst, "fmi2GetDerivatives", derivatives, nx));
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    BEGIN_FOR("fmi2GetEventIndicators", ME_GET_MODES, true);
    return status2(fmu_me_get_event_indicators(inst, "fmi2GetEventIndicators", eventIndicators, ni));
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    BEGIN_FOR("fmi2GetContinuousStates", ME_GET_MODES, true);
    return status2(fmu_me_get_states(inst, "fmi2GetContinuousStates", x, nx));
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    BEGIN_FOR("fmi2GetNominalsOfContinuousStates", MODE_ANY, true);
    return status2(fmu_me_get_nominals(inst, "fmi2GetNominalsOfContinuousStates", x_nominal, nx));
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives", "input interpolation (canInterpolateInputs=false)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives", "output derivatives (maxOutputDerivativeOrder=0)");
}

/* ------------------------------------------------------------------ co-simulation */

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    BEGIN_FOR("fmi2DoStep", MODE_STEP, false);
    return status2(fmu_do_step(inst, "fmi2DoStep", currentCommunicationPoint, communicationStepSize));
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    return unsupported(c, "fmi2CancelStep", "cancelling a step (doStep never returns fmi2Pending)");
}

/* The status functions: what is not provided is fmi2Discard, with the reason logged. */
static fmi2Status no_status(Instance *inst, const char *function, fmi2StatusKind s, const void *value) {
    if (!value) {
        fmu_error(inst, "%s: the value argument is NULL", function);
        return fmi2Error;
    }
    fmu_log(inst, FMU_DISCARD, FMU_LOG_STATUS_WARNING, "%s: status kind %d is not provided (doStep is synchronous)",
            function, (int)s);
    return fmi2Discard;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    BEGIN("fmi2GetStatus", GET_MODES);
    if (s == fmi2DoStepStatus && value) {
        *value = fmi2OK; /* doStep is synchronous */
        return fmi2OK;
    }
    return no_status(inst, "fmi2GetStatus", s, value);
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    BEGIN("fmi2GetRealStatus", GET_MODES);
    if (s == fmi2LastSuccessfulTime && value) {
        *value = inst->d.time;
        return fmi2OK;
    }
    return no_status(inst, "fmi2GetRealStatus", s, value);
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    BEGIN("fmi2GetIntegerStatus", GET_MODES);
    return no_status(inst, "fmi2GetIntegerStatus", s, value);
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    BEGIN("fmi2GetBooleanStatus", GET_MODES);
    if (s == fmi2Terminated && value) {
        *value = fmi2False;
        return fmi2OK;
    }
    return no_status(inst, "fmi2GetBooleanStatus", s, value);
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    BEGIN("fmi2GetStringStatus", GET_MODES);
    return no_status(inst, "fmi2GetStringStatus", s, value);
}
