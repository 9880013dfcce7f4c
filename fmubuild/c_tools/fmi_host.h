/* A minimal FMI 2.0 / 3.0 co-simulation host in C, shared by the test harness (fmu_harness.c)
 * and the call-sequence fuzzer (fmu_fuzz.c): loads an FMU binary with dlopen, calls it through
 * one version-independent interface, and counts the messages the FMU logs (so that a caller can
 * check that every refusal came with one). Written for checking our FMUs, not as a general
 * importer: Float64/Int32/Boolean/String and Enumeration only (an Enumeration goes through the
 * Integer functions in FMI 2 and the Int64 ones in FMI 3). */
#ifndef FMI_HOST_H
#define FMI_HOST_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "fmi2FunctionTypes.h"
#include "fmi3FunctionTypes.h"

enum { H_OK = 0, H_WARNING = 1, H_DISCARD = 2, H_ERROR = 3, H_FATAL = 4 };

typedef struct {
    int version; /* 2 or 3 */
    void *dll;
    /* FMI 2 */
    fmi2InstantiateTYPE *instantiate2;
    fmi2FreeInstanceTYPE *free2;
    fmi2SetupExperimentTYPE *setup2;
    fmi2EnterInitializationModeTYPE *enter2;
    fmi2ExitInitializationModeTYPE *exit2;
    fmi2TerminateTYPE *terminate2;
    fmi2ResetTYPE *reset2;
    fmi2DoStepTYPE *step2;
    fmi2GetRealTYPE *get_real2;
    fmi2SetRealTYPE *set_real2;
    fmi2GetIntegerTYPE *get_int2;
    fmi2SetIntegerTYPE *set_int2;
    fmi2GetBooleanTYPE *get_bool2;
    fmi2SetBooleanTYPE *set_bool2;
    fmi2GetStringTYPE *get_string2;
    fmi2SetStringTYPE *set_string2;
    fmi2GetFMUstateTYPE *get_state2;
    fmi2SetFMUstateTYPE *set_state2;
    fmi2FreeFMUstateTYPE *free_state2;
    fmi2SerializedFMUstateSizeTYPE *state_size2;
    fmi2SerializeFMUstateTYPE *serialize2;
    fmi2DeSerializeFMUstateTYPE *deserialize2;
    fmi2GetRealStatusTYPE *real_status2;
    fmi2SetDebugLoggingTYPE *debug2;
    fmi2GetDirectionalDerivativeTYPE *derivative2;
    fmi2CancelStepTYPE *cancel2;
    fmi2GetIntegerStatusTYPE *int_status2;
    fmi2SetTimeTYPE *set_time2;
    /* FMI 3 */
    fmi3InstantiateCoSimulationTYPE *instantiate3;
    fmi3FreeInstanceTYPE *free3;
    fmi3EnterInitializationModeTYPE *enter3;
    fmi3ExitInitializationModeTYPE *exit3;
    fmi3TerminateTYPE *terminate3;
    fmi3ResetTYPE *reset3;
    fmi3DoStepTYPE *step3;
    fmi3GetFloat64TYPE *get_real3;
    fmi3SetFloat64TYPE *set_real3;
    fmi3GetInt32TYPE *get_int3;
    fmi3SetInt32TYPE *set_int3;
    fmi3GetInt64TYPE *get_int64_3;
    fmi3SetInt64TYPE *set_int64_3;
    fmi3GetBooleanTYPE *get_bool3;
    fmi3SetBooleanTYPE *set_bool3;
    fmi3GetStringTYPE *get_string3;
    fmi3SetStringTYPE *set_string3;
    fmi3GetFMUStateTYPE *get_state3;
    fmi3SetFMUStateTYPE *set_state3;
    fmi3FreeFMUStateTYPE *free_state3;
    fmi3SerializedFMUStateSizeTYPE *state_size3;
    fmi3SerializeFMUStateTYPE *serialize3;
    fmi3DeserializeFMUStateTYPE *deserialize3;
    fmi3SetDebugLoggingTYPE *debug3;
    fmi3GetDirectionalDerivativeTYPE *derivative3;
    fmi3EnterEventModeTYPE *event_mode3;
    fmi3GetUInt8TYPE *get_uint8_3;
    fmi3SetTimeTYPE *set_time3;
} FmuLib;

typedef struct {
    const FmuLib *lib;
    void *c;                  /* the FMU instance, NULL if instantiation failed */
    fmi2CallbackFunctions cb2;
    double start_time;        /* FMI 3: given at enter_init */
    long messages;            /* messages the FMU logged so far */
    bool quiet;               /* do not print messages */
    char last_message[512];
} Inst;

/* dlopen the binary and look up every function used; 0, or -1 with the reason in err. */
int lib_load(FmuLib *lib, const char *path, int version, char *err, size_t err_size);
void lib_close(FmuLib *lib);

/* resource: FMI 2 a file URI, FMI 3 a path ending in '/'; either may be NULL. */
int inst_new(Inst *inst, const FmuLib *lib, const char *name, const char *token, const char *resource,
             bool logging_on, bool quiet);
void h_free(Inst *inst);

int h_setup(Inst *inst, double start_time); /* FMI 2 fmi2SetupExperiment; FMI 3: kept for h_enter_init */
int h_enter_init(Inst *inst);
int h_exit_init(Inst *inst);
int h_do_step(Inst *inst, double t, double h);
int h_terminate(Inst *inst);
int h_reset(Inst *inst);
/* n_values: FMI 3 nValues (elements addressed); FMI 2 ignores it */
int h_get_real(Inst *inst, const unsigned *vr, size_t nvr, double *values, size_t n_values);
int h_set_real(Inst *inst, const unsigned *vr, size_t nvr, const double *values, size_t n_values);
int h_get_int(Inst *inst, const unsigned *vr, size_t nvr, int32_t *values, size_t n_values);
int h_set_int(Inst *inst, const unsigned *vr, size_t nvr, const int32_t *values, size_t n_values);
/* An Enumeration: FMI 2 fmi2Get/SetInteger, FMI 3 fmi3Get/SetInt64. FMI 2 has no values beyond
 * int32: h_set_enum refuses them itself (-1, nothing called) rather than truncate them. */
int h_get_enum(Inst *inst, const unsigned *vr, size_t nvr, int64_t *values, size_t n_values);
int h_set_enum(Inst *inst, const unsigned *vr, size_t nvr, const int64_t *values, size_t n_values);
int h_get_bool(Inst *inst, const unsigned *vr, size_t nvr, bool *values, size_t n_values);
int h_set_bool(Inst *inst, const unsigned *vr, size_t nvr, const bool *values, size_t n_values);
int h_get_string(Inst *inst, const unsigned *vr, size_t nvr, const char **values, size_t n_values);
int h_set_string(Inst *inst, const unsigned *vr, size_t nvr, const char *const *values, size_t n_values);
int h_get_state(Inst *inst, void **state);
int h_set_state(Inst *inst, void *state);
int h_free_state(Inst *inst, void **state);
int h_state_size(Inst *inst, void *state, size_t *size);
int h_serialize(Inst *inst, void *state, char *buffer, size_t size);
int h_deserialize(Inst *inst, const char *buffer, size_t size, void **state);
/* The FMU's time: FMI 2 fmi2GetRealStatus(fmi2LastSuccessfulTime), FMI 3 fmi3GetFloat64(vr 0). */
int h_time(Inst *inst, double *t);
int h_debug_logging(Inst *inst, bool on, size_t n, const char *const *categories);
/* A function the FMU does not offer (which: 0..3): must be an error with a message. */
int h_unsupported(Inst *inst, int which);

/* An Inst before its instantiation: cleared, with the FMI 2 callbacks; FMI 3 instances take
 * host_logger3 with the Inst as their environment (both count its messages). */
void inst_prepare(Inst *inst, const FmuLib *lib, bool quiet);
void host_logger3(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message);

/* Copy src into dst[size], cut to fit. */
void copy_text(char *dst, size_t size, const char *src);

/* Peak resident set size of this process [kB]. */
long peak_rss_kb(void);
/* CPU time of this process [s]. */
double cpu_seconds(void);

#endif
