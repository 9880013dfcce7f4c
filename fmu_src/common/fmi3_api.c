/* FMI 3.0 co-simulation and Model Exchange API on top of the shared core (fmu_core.c, fmu_me.c).
 * Every function of fmi3Functions.h is exported; what this FMU does not offer (scheduled
 * execution, event mode in co-simulation, clocks, variable types it has none of, directional and
 * adjoint derivatives) returns fmi3Error with a logged reason, and so does a function of the
 * other interface than the instance's. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "fmu_core.h"

#define GET_MODES (MODE_INIT | MODE_RUNNING | MODE_TERMINATED | MODE_ERROR)
#define SET_MODES (MODE_INSTANTIATED | MODE_INIT | MODE_RUNNING)
/* Where the continuous states, their derivatives and the event indicators can be read. */
#define ME_GET_MODES (MODE_INIT | MODE_EVENT | MODE_CONTINUOUS | MODE_TERMINATED)

#define BEGIN(function, allowed)                                   \
    Instance *inst = (Instance *)instance;                         \
    if (!inst) return fmi3Error;                                   \
    if (!fmu_allowed(inst, function, allowed)) return fmi3Error

/* A function of one interface called on an instance of the other is refused by name. */
#define BEGIN_FOR(function, allowed, me)                                                              \
    BEGIN(function, MODE_ANY);                                                                        \
    if (!fmu_interface(inst, function, me) || !fmu_allowed(inst, function, allowed)) return fmi3Error

static fmi3Status status3(FmuStatus s) { return (fmi3Status)s; }

static void emit3(const Instance *inst, FmuStatus status, const char *category, const char *message) {
    fmi3LogMessageCallback logger = (fmi3LogMessageCallback)inst->host_logger;
    logger((fmi3InstanceEnvironment)inst->host_environment, (fmi3Status)status, category, message);
}

/* resourcePath is a native path that ends with a separator; store it without. */
static char *strip_separator(const char *path) {
    if (!path) return NULL;
    size_t n = strlen(path);
    char *p = malloc(n + 1);
    if (!p) return NULL;
    memcpy(p, path, n + 1);
    while (n > 1 && (p[n - 1] == '/' || p[n - 1] == '\\')) p[--n] = '\0';
    return p;
}

/* ------------------------------------------------------------------ common functions */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    BEGIN("fmi3SetDebugLogging", MODE_ANY);
    return status3(fmu_set_debug_logging(inst, "fmi3SetDebugLogging", loggingOn ? true : false, nCategories,
                                         (const char *const *)categories));
}

/* The instance of either interface, after the checks of its arguments (problem: why not). */
static fmi3Instance instantiate(const char *function, fmi3String instanceName, fmi3String instantiationToken,
                                fmi3String resourcePath, fmi3Boolean loggingOn, bool model_exchange,
                                const char *problem, fmi3InstanceEnvironment instanceEnvironment,
                                fmi3LogMessageCallback logMessage) {
    char message[256];
    if (!problem && (!instantiationToken || strcmp(instantiationToken, MODEL_TOKEN) != 0))
        problem = "the instantiationToken does not match this build of " MODEL_NAME;
    if (problem) {
        snprintf(message, sizeof(message), "%s: %s", function, problem);
        if (logMessage) logMessage(instanceEnvironment, fmi3Error, fmu_log_category_names[FMU_LOG_STATUS_ERROR], message);
        return NULL;
    }
    char *resources = strip_separator(resourcePath);
    Instance *inst = fmu_create(instanceName ? instanceName : "", resources, loggingOn, model_exchange, emit3,
                                (void (*)(void))logMessage, instanceEnvironment);
    free(resources);
    if (!inst && logMessage) {
        snprintf(message, sizeof(message), "%s: out of memory", function);
        logMessage(instanceEnvironment, fmi3Error, fmu_log_category_names[FMU_LOG_STATUS_ERROR], message);
    }
    return inst;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)visible;
    return instantiate("fmi3InstantiateModelExchange", instanceName, instantiationToken, resourcePath, loggingOn, true,
                       NULL, instanceEnvironment, logMessage);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)visible; (void)earlyReturnAllowed; (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables; (void)intermediateUpdate;
    return instantiate("fmi3InstantiateCoSimulation", instanceName, instantiationToken, resourcePath, loggingOn, false,
                       eventModeUsed ? MODEL_NAME " has no event mode in co-simulation (hasEventMode=false)" : NULL,
                       instanceEnvironment, logMessage);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage) {
        logMessage(instanceEnvironment, fmi3Error, fmu_log_category_names[FMU_LOG_STATUS_ERROR],
                   "fmi3InstantiateScheduledExecution: " MODEL_NAME " supports co-simulation and Model Exchange only");
    }
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) { fmu_destroy((Instance *)instance); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    BEGIN("fmi3EnterInitializationMode", MODE_INSTANTIATED);
    if (fmu_setup_experiment(inst, startTime) != FMU_OK) return fmi3Error;
    return status3(fmu_enter_initialization(inst));
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    BEGIN("fmi3ExitInitializationMode", MODE_INIT);
    return status3(fmu_exit_initialization(inst));
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    BEGIN("fmi3Terminate", MODE_RUNNING);
    return status3(fmu_terminate(inst));
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    BEGIN("fmi3Reset", MODE_ANY);
    return status3(fmu_reset(inst));
}

/* ------------------------------------------------------------------ values */

static void export_float64(void *values, size_t k, const void *stored) {
    ((fmi3Float64 *)values)[k] = *(const double *)stored;
}
static void export_int32(void *values, size_t k, const void *stored) { ((fmi3Int32 *)values)[k] = *(const int32_t *)stored; }
static void export_boolean(void *values, size_t k, const void *stored) { ((fmi3Boolean *)values)[k] = *(const bool *)stored; }
static void export_string(void *values, size_t k, const void *stored) { ((fmi3String *)values)[k] = stored; }
static void import_float64(const void *values, size_t k, FmuValue *v) { v->f = ((const fmi3Float64 *)values)[k]; }
static void import_int32(const void *values, size_t k, FmuValue *v) { v->i = ((const fmi3Int32 *)values)[k]; }
static void export_int64(void *values, size_t k, const void *stored) { ((fmi3Int64 *)values)[k] = *(const int32_t *)stored; }
static void import_int64(const void *values, size_t k, FmuValue *v) { v->i = ((const fmi3Int64 *)values)[k]; }
static void import_boolean(const void *values, size_t k, FmuValue *v) { v->b = ((const fmi3Boolean *)values)[k]; }
static void import_string(const void *values, size_t k, FmuValue *v) { v->s = ((const fmi3String *)values)[k]; }

#define GETTER(name, fmi_type, var_types, convert)                                                             \
    fmi3Status name(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, \
                    fmi_type values[], size_t nValues) {                                                       \
        BEGIN(#name, GET_MODES);                                                                               \
        return status3(fmu_get_values(inst, #name, var_types, true, valueReferences, nValueReferences, values,  \
                                      nValues, convert));                                                      \
    }
#define SETTER(name, fmi_type, var_types, convert)                                                             \
    fmi3Status name(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, \
                    const fmi_type values[], size_t nValues) {                                                 \
        BEGIN(#name, SET_MODES);                                                                               \
        return status3(fmu_set_values(inst, #name, var_types, true, valueReferences, nValueReferences, values,  \
                                      nValues, convert));                                                      \
    }

GETTER(fmi3GetFloat64, fmi3Float64, VT_SET(VT_FLOAT64), export_float64)
GETTER(fmi3GetInt32, fmi3Int32, VT_SET(VT_INT32), export_int32)
GETTER(fmi3GetBoolean, fmi3Boolean, VT_SET(VT_BOOLEAN), export_boolean)
GETTER(fmi3GetString, fmi3String, VT_SET(VT_STRING), export_string)
SETTER(fmi3SetFloat64, fmi3Float64, VT_SET(VT_FLOAT64), import_float64)
SETTER(fmi3SetInt32, fmi3Int32, VT_SET(VT_INT32), import_int32)
SETTER(fmi3SetBoolean, fmi3Boolean, VT_SET(VT_BOOLEAN), import_boolean)
SETTER(fmi3SetString, fmi3String, VT_SET(VT_STRING), import_string)
/* FMI 3 accesses an Enumeration with the Int64 functions (this layer has no Int64 variables). */
GETTER(fmi3GetInt64, fmi3Int64, VT_SET(VT_ENUMERATION), export_int64)
SETTER(fmi3SetInt64, fmi3Int64, VT_SET(VT_ENUMERATION), import_int64)

/* Types of which this FMU has no variables: an empty request is fine, anything else is an error. */
static fmi3Status no_variables_of_type(fmi3Instance instance, const char *function, const char *type_name,
                                       const fmi3ValueReference valueReferences[], size_t nValueReferences) {
    Instance *inst = (Instance *)instance;
    if (!inst) return fmi3Error;
    if (nValueReferences == 0) return fmi3OK;
    fmu_error(inst, "%s: valueReference %u: %s has no variables of type %s", function,
              valueReferences ? (unsigned)valueReferences[0] : 0u, MODEL_NAME, type_name);
    return fmi3Error;
}

#define NO_TYPE_GETTER(name, fmi_type, type_name)                                                              \
    fmi3Status name(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, \
                    fmi_type values[], size_t nValues) {                                                       \
        (void)values; (void)nValues;                                                                           \
        return no_variables_of_type(instance, #name, type_name, valueReferences, nValueReferences);           \
    }
#define NO_TYPE_SETTER(name, fmi_type, type_name)                                                              \
    fmi3Status name(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, \
                    const fmi_type values[], size_t nValues) {                                                 \
        (void)values; (void)nValues;                                                                           \
        return no_variables_of_type(instance, #name, type_name, valueReferences, nValueReferences);           \
    }

NO_TYPE_GETTER(fmi3GetFloat32, fmi3Float32, "Float32")
NO_TYPE_GETTER(fmi3GetInt8, fmi3Int8, "Int8")
NO_TYPE_GETTER(fmi3GetUInt8, fmi3UInt8, "UInt8")
NO_TYPE_GETTER(fmi3GetInt16, fmi3Int16, "Int16")
NO_TYPE_GETTER(fmi3GetUInt16, fmi3UInt16, "UInt16")
NO_TYPE_GETTER(fmi3GetUInt32, fmi3UInt32, "UInt32")
NO_TYPE_GETTER(fmi3GetUInt64, fmi3UInt64, "UInt64")
NO_TYPE_SETTER(fmi3SetFloat32, fmi3Float32, "Float32")
NO_TYPE_SETTER(fmi3SetInt8, fmi3Int8, "Int8")
NO_TYPE_SETTER(fmi3SetUInt8, fmi3UInt8, "UInt8")
NO_TYPE_SETTER(fmi3SetInt16, fmi3Int16, "Int16")
NO_TYPE_SETTER(fmi3SetUInt16, fmi3UInt16, "UInt16")
NO_TYPE_SETTER(fmi3SetUInt32, fmi3UInt32, "UInt32")
NO_TYPE_SETTER(fmi3SetUInt64, fmi3UInt64, "UInt64")

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    (void)valueSizes; (void)values; (void)nValues;
    return no_variables_of_type(instance, "fmi3GetBinary", "Binary", valueReferences, nValueReferences);
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    (void)valueSizes; (void)values; (void)nValues;
    return no_variables_of_type(instance, "fmi3SetBinary", "Binary", valueReferences, nValueReferences);
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Clock values[]) {
    (void)values;
    return no_variables_of_type(instance, "fmi3GetClock", "Clock", valueReferences, nValueReferences);
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Clock values[]) {
    (void)values;
    return no_variables_of_type(instance, "fmi3SetClock", "Clock", valueReferences, nValueReferences);
}

/* ------------------------------------------------------------------ FMU state */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    BEGIN("fmi3GetFMUState", MODE_ANY);
    return status3(fmu_get_state(inst, "fmi3GetFMUState", FMUState));
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    BEGIN("fmi3SetFMUState", MODE_ANY);
    return status3(fmu_set_state(inst, "fmi3SetFMUState", FMUState));
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    BEGIN("fmi3FreeFMUState", MODE_ANY);
    return status3(fmu_free_state(inst, "fmi3FreeFMUState", FMUState));
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    BEGIN("fmi3SerializedFMUStateSize", MODE_ANY);
    return status3(fmu_serialized_size(inst, "fmi3SerializedFMUStateSize", FMUState, size));
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size) {
    BEGIN("fmi3SerializeFMUState", MODE_ANY);
    return status3(fmu_serialize(inst, "fmi3SerializeFMUState", FMUState, (char *)serializedState, size));
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState) {
    BEGIN("fmi3DeserializeFMUState", MODE_ANY);
    return status3(
        fmu_deserialize(inst, "fmi3DeserializeFMUState", (const char *)serializedState, size, FMUState));
}

/* ------------------------------------------------------------------ not offered */

static fmi3Status unsupported(fmi3Instance instance, const char *function, const char *what) {
    Instance *inst = (Instance *)instance;
    if (inst) fmu_error(inst, "%s: %s is not supported by %s", function, what, MODEL_NAME);
    return fmi3Error;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    BEGIN_FOR("fmi3EnterEventMode", MODE_CONTINUOUS, true); /* co-simulation: hasEventMode=false */
    return status3(fmu_me_enter_event_mode(inst));
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    (void)valueReference; (void)nDependencies;
    return unsupported(instance, "fmi3GetNumberOfVariableDependencies",
                       "run-time dependency information (see ModelStructure)");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    (void)dependent; (void)elementIndicesOfDependent; (void)independents; (void)elementIndicesOfIndependents;
    (void)dependencyKinds; (void)nDependencies;
    return unsupported(instance, "fmi3GetVariableDependencies", "run-time dependency information (see ModelStructure)");
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
    (void)nSensitivity;
    return unsupported(instance, "fmi3GetDirectionalDerivative", "providing directional derivatives");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
    (void)nSensitivity;
    return unsupported(instance, "fmi3GetAdjointDerivative", "providing adjoint derivatives");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    return unsupported(instance, "fmi3EnterConfigurationMode", "configuration mode (no structural parameters)");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    return unsupported(instance, "fmi3ExitConfigurationMode", "configuration mode (no structural parameters)");
}

#define NO_CLOCKS(function) return unsupported(instance, function, "clocks")

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[]) {
    (void)valueReferences; (void)nValueReferences; (void)intervals; (void)qualifiers;
    NO_CLOCKS("fmi3GetIntervalDecimal");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions; (void)qualifiers;
    NO_CLOCKS("fmi3GetIntervalFraction");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Float64 shifts[]) {
    (void)valueReferences; (void)nValueReferences; (void)shifts;
    NO_CLOCKS("fmi3GetShiftDecimal");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    NO_CLOCKS("fmi3GetShiftFraction");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3Float64 intervals[]) {
    (void)valueReferences; (void)nValueReferences; (void)intervals;
    NO_CLOCKS("fmi3SetIntervalDecimal");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    NO_CLOCKS("fmi3SetIntervalFraction");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Float64 shifts[]) {
    (void)valueReferences; (void)nValueReferences; (void)shifts;
    NO_CLOCKS("fmi3SetShiftDecimal");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const fmi3UInt64 counters[],
                                const fmi3UInt64 resolutions[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    NO_CLOCKS("fmi3SetShiftFraction");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    return unsupported(instance, "fmi3EvaluateDiscreteStates", "event mode");
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    BEGIN_FOR("fmi3UpdateDiscreteStates", MODE_EVENT, true);
    if (!discreteStatesNeedUpdate || !terminateSimulation || !nominalsOfContinuousStatesChanged ||
        !valuesOfContinuousStatesChanged || !nextEventTimeDefined || !nextEventTime) {
        fmu_error(inst, "fmi3UpdateDiscreteStates: an output argument is NULL");
        return fmi3Error;
    }
    FmuEventInfo info;
    const FmuStatus status = fmu_me_update_discrete_states(inst, "fmi3UpdateDiscreteStates", &info);
    *discreteStatesNeedUpdate = info.needs_update;
    *terminateSimulation = info.terminate;
    *nominalsOfContinuousStatesChanged = info.nominals_changed;
    *valuesOfContinuousStatesChanged = info.values_changed;
    *nextEventTimeDefined = info.next_time_defined;
    *nextEventTime = info.next_time;
    return status3(status);
}

/* ------------------------------------------------------------------ model exchange */

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    BEGIN_FOR("fmi3EnterContinuousTimeMode", MODE_EVENT, true);
    return status3(fmu_me_enter_continuous_mode(inst));
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    BEGIN_FOR("fmi3CompletedIntegratorStep", MODE_CONTINUOUS, true);
    if (!enterEventMode || !terminateSimulation) {
        fmu_error(inst, "fmi3CompletedIntegratorStep: the enterEventMode or terminateSimulation argument is NULL");
        return fmi3Error;
    }
    bool event, terminate;
    const FmuStatus status = fmu_me_completed_step(inst, "fmi3CompletedIntegratorStep", &event, &terminate);
    *enterEventMode = event;
    *terminateSimulation = terminate;
    return status3(status);
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    BEGIN_FOR("fmi3SetTime", MODE_EVENT | MODE_CONTINUOUS, true);
    return status3(fmu_me_set_time(inst, "fmi3SetTime", time));
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    BEGIN_FOR("fmi3SetContinuousStates", MODE_EVENT | MODE_CONTINUOUS, true);
    return status3(fmu_me_set_states(inst, "fmi3SetContinuousStates", continuousStates, nContinuousStates));
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates) {
    BEGIN_FOR("fmi3GetContinuousStateDerivatives", ME_GET_MODES, true);
    return status3(fmu_me_get_derivatives(inst, "fmi3GetContinuousStateDerivatives", derivatives, nContinuousStates));
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators) {
    BEGIN_FOR("fmi3GetEventIndicators", ME_GET_MODES, true);
    return status3(fmu_me_get_event_indicators(inst, "fmi3GetEventIndicators", eventIndicators, nEventIndicators));
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates) {
    BEGIN_FOR("fmi3GetContinuousStates", ME_GET_MODES, true);
    return status3(fmu_me_get_states(inst, "fmi3GetContinuousStates", continuousStates, nContinuousStates));
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[], size_t nContinuousStates) {
    BEGIN_FOR("fmi3GetNominalsOfContinuousStates", MODE_ANY, true);
    return status3(fmu_me_get_nominals(inst, "fmi3GetNominalsOfContinuousStates", nominals, nContinuousStates));
}

/* The sizes are the model's, whichever interface the instance has. */
static fmi3Status report_count(fmi3Instance instance, const char *function, size_t *n, size_t value) {
    BEGIN(function, MODE_ANY);
    if (!n) {
        fmu_error(inst, "%s: the count argument is NULL", function);
        return fmi3Error;
    }
    *n = value;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    return report_count(instance, "fmi3GetNumberOfEventIndicators", nEventIndicators, MODEL_N_EVENT_INDICATORS);
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
    return report_count(instance, "fmi3GetNumberOfContinuousStates", nContinuousStates, MODEL_N_STATES);
}

/* ------------------------------------------------------------------ co-simulation */

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    return unsupported(instance, "fmi3EnterStepMode", "event mode (step mode starts at fmi3ExitInitializationMode)");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues) {
    (void)valueReferences; (void)nValueReferences; (void)orders; (void)values; (void)nValues;
    return unsupported(instance, "fmi3GetOutputDerivatives", "output derivatives (maxOutputDerivativeOrder=0)");
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime) {
    (void)noSetFMUStatePriorToCurrentPoint;
    BEGIN_FOR("fmi3DoStep", MODE_STEP, false);
    const FmuStatus status = fmu_do_step(inst, "fmi3DoStep", currentCommunicationPoint, communicationStepSize);
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = inst->d.time;
    return status3(status);
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference; (void)activationTime;
    return unsupported(instance, "fmi3ActivateModelPartition", "scheduled execution");
}
