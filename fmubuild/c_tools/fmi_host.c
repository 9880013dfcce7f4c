/* See fmi_host.h. */
#define _POSIX_C_SOURCE 200809L
#include "fmi_host.h"

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

/* The same host runs natively, as a Windows program (mingw-w64, under wine in the tests) and
 * as an aarch64 one (under qemu-user): only loading and the process figures differ. */
#if defined(_WIN32)
#define PSAPI_VERSION 2 /* K32GetProcessMemoryInfo, in kernel32 */
#include <windows.h>
#include <psapi.h>
static void *open_library(const char *path) { return (void *)LoadLibraryA(path); }
static void *symbol(void *dll, const char *name) { return (void *)GetProcAddress((HMODULE)dll, name); }
static void close_library(void *dll) { FreeLibrary((HMODULE)dll); }
static void load_error(char *err, size_t err_size, const char *path) {
    snprintf(err, err_size, "%s: LoadLibrary failed with Windows error %lu", path, (unsigned long)GetLastError());
}
#else
#include <dlfcn.h>
#include <sys/resource.h>
static void *open_library(const char *path) { return dlopen(path, RTLD_NOW | RTLD_LOCAL); }
static void *symbol(void *dll, const char *name) { return dlsym(dll, name); }
static void close_library(void *dll) { dlclose(dll); }
static void load_error(char *err, size_t err_size, const char *path) {
    (void)path;
    snprintf(err, err_size, "%s", dlerror());
}
#endif

#define LOOKUP(field, name)                                                           \
    do {                                                                              \
        *(void **)(&lib->field) = symbol(lib->dll, name);                             \
        if (!lib->field) {                                                            \
            snprintf(err, err_size, "%s: %s is not exported", path, name);            \
            close_library(lib->dll);                                                  \
            return -1;                                                                \
        }                                                                             \
    } while (0)

int lib_load(FmuLib *lib, const char *path, int version, char *err, size_t err_size) {
    memset(lib, 0, sizeof(*lib));
    lib->version = version;
    lib->dll = open_library(path);
    if (!lib->dll) {
        load_error(err, err_size, path);
        return -1;
    }
    if (version == 2) {
        LOOKUP(instantiate2, "fmi2Instantiate");
        LOOKUP(free2, "fmi2FreeInstance");
        LOOKUP(setup2, "fmi2SetupExperiment");
        LOOKUP(enter2, "fmi2EnterInitializationMode");
        LOOKUP(exit2, "fmi2ExitInitializationMode");
        LOOKUP(terminate2, "fmi2Terminate");
        LOOKUP(reset2, "fmi2Reset");
        LOOKUP(step2, "fmi2DoStep");
        LOOKUP(get_real2, "fmi2GetReal");
        LOOKUP(set_real2, "fmi2SetReal");
        LOOKUP(get_int2, "fmi2GetInteger");
        LOOKUP(set_int2, "fmi2SetInteger");
        LOOKUP(get_bool2, "fmi2GetBoolean");
        LOOKUP(set_bool2, "fmi2SetBoolean");
        LOOKUP(get_string2, "fmi2GetString");
        LOOKUP(set_string2, "fmi2SetString");
        LOOKUP(get_state2, "fmi2GetFMUstate");
        LOOKUP(set_state2, "fmi2SetFMUstate");
        LOOKUP(free_state2, "fmi2FreeFMUstate");
        LOOKUP(state_size2, "fmi2SerializedFMUstateSize");
        LOOKUP(serialize2, "fmi2SerializeFMUstate");
        LOOKUP(deserialize2, "fmi2DeSerializeFMUstate");
        LOOKUP(real_status2, "fmi2GetRealStatus");
        LOOKUP(debug2, "fmi2SetDebugLogging");
        LOOKUP(derivative2, "fmi2GetDirectionalDerivative");
        LOOKUP(cancel2, "fmi2CancelStep");
        LOOKUP(int_status2, "fmi2GetIntegerStatus");
        LOOKUP(set_time2, "fmi2SetTime");
    } else {
        LOOKUP(instantiate3, "fmi3InstantiateCoSimulation");
        LOOKUP(free3, "fmi3FreeInstance");
        LOOKUP(enter3, "fmi3EnterInitializationMode");
        LOOKUP(exit3, "fmi3ExitInitializationMode");
        LOOKUP(terminate3, "fmi3Terminate");
        LOOKUP(reset3, "fmi3Reset");
        LOOKUP(step3, "fmi3DoStep");
        LOOKUP(get_real3, "fmi3GetFloat64");
        LOOKUP(set_real3, "fmi3SetFloat64");
        LOOKUP(get_int3, "fmi3GetInt32");
        LOOKUP(set_int3, "fmi3SetInt32");
        LOOKUP(get_int64_3, "fmi3GetInt64");
        LOOKUP(set_int64_3, "fmi3SetInt64");
        LOOKUP(get_bool3, "fmi3GetBoolean");
        LOOKUP(set_bool3, "fmi3SetBoolean");
        LOOKUP(get_string3, "fmi3GetString");
        LOOKUP(set_string3, "fmi3SetString");
        LOOKUP(get_state3, "fmi3GetFMUState");
        LOOKUP(set_state3, "fmi3SetFMUState");
        LOOKUP(free_state3, "fmi3FreeFMUState");
        LOOKUP(state_size3, "fmi3SerializedFMUStateSize");
        LOOKUP(serialize3, "fmi3SerializeFMUState");
        LOOKUP(deserialize3, "fmi3DeserializeFMUState");
        LOOKUP(debug3, "fmi3SetDebugLogging");
        LOOKUP(derivative3, "fmi3GetDirectionalDerivative");
        LOOKUP(event_mode3, "fmi3EnterEventMode");
        LOOKUP(get_uint8_3, "fmi3GetUInt8");
        LOOKUP(set_time3, "fmi3SetTime");
    }
    return 0;
}

void lib_close(FmuLib *lib) {
    if (lib->dll) close_library(lib->dll);
    lib->dll = NULL;
}

static void note(Inst *inst, int status, const char *message) {
    inst->messages++;
    copy_text(inst->last_message, sizeof(inst->last_message), message);
    if (!inst->quiet) fprintf(stderr, "  [%d] %s\n", status, message);
}

/* FMI 2: the message is a format; ours escape '%' as "%%", which this prints as '%'. */
static void logger2(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                    fmi2String message, ...) {
    (void)name; (void)category;
    char text[4096];
    va_list args;
    va_start(args, message);
    vsnprintf(text, sizeof(text), message, args);
    va_end(args);
    note((Inst *)env, (int)status, text);
}

void host_logger3(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message) {
    (void)category;
    note((Inst *)env, (int)status, message);
}

void inst_prepare(Inst *inst, const FmuLib *lib, bool quiet) {
    memset(inst, 0, sizeof(*inst));
    inst->lib = lib;
    inst->quiet = quiet;
    inst->cb2.logger = logger2;
    inst->cb2.allocateMemory = calloc;
    inst->cb2.freeMemory = free;
    inst->cb2.componentEnvironment = inst;
}

int inst_new(Inst *inst, const FmuLib *lib, const char *name, const char *token, const char *resource,
             bool logging_on, bool quiet) {
    inst_prepare(inst, lib, quiet);
    if (lib->version == 2) {
        inst->c = lib->instantiate2(name, fmi2CoSimulation, token, resource, &inst->cb2, fmi2False,
                                    logging_on ? fmi2True : fmi2False);
    } else {
        inst->c = lib->instantiate3(name, token, resource, fmi3False, logging_on, fmi3False, fmi3False, NULL, 0, inst,
                                    host_logger3, NULL);
    }
    return inst->c ? 0 : -1;
}

void h_free(Inst *inst) {
    if (!inst->c) return;
    if (inst->lib->version == 2) inst->lib->free2(inst->c);
    else inst->lib->free3(inst->c);
    inst->c = NULL;
}

#define V2 (inst->lib->version == 2)
#define L (inst->lib)

int h_setup(Inst *inst, double start_time) {
    if (V2) return L->setup2(inst->c, fmi2False, 0.0, start_time, fmi2False, 0.0);
    inst->start_time = start_time;
    return H_OK;
}

int h_enter_init(Inst *inst) {
    return V2 ? L->enter2(inst->c) : L->enter3(inst->c, fmi3False, 0.0, inst->start_time, fmi3False, 0.0);
}

int h_exit_init(Inst *inst) { return V2 ? L->exit2(inst->c) : L->exit3(inst->c); }

int h_do_step(Inst *inst, double t, double h) {
    if (V2) return L->step2(inst->c, t, h, fmi2True);
    fmi3Boolean event, terminate, early;
    fmi3Float64 last;
    return L->step3(inst->c, t, h, fmi3True, &event, &terminate, &early, &last);
}

int h_terminate(Inst *inst) { return V2 ? L->terminate2(inst->c) : L->terminate3(inst->c); }
int h_reset(Inst *inst) { return V2 ? L->reset2(inst->c) : L->reset3(inst->c); }

int h_get_real(Inst *inst, const unsigned *vr, size_t nvr, double *values, size_t n_values) {
    return V2 ? L->get_real2(inst->c, vr, nvr, values) : L->get_real3(inst->c, vr, nvr, values, n_values);
}

int h_set_real(Inst *inst, const unsigned *vr, size_t nvr, const double *values, size_t n_values) {
    return V2 ? L->set_real2(inst->c, vr, nvr, values) : L->set_real3(inst->c, vr, nvr, values, n_values);
}

int h_get_int(Inst *inst, const unsigned *vr, size_t nvr, int32_t *values, size_t n_values) {
    return V2 ? L->get_int2(inst->c, vr, nvr, (fmi2Integer *)values) : L->get_int3(inst->c, vr, nvr, values, n_values);
}

int h_set_int(Inst *inst, const unsigned *vr, size_t nvr, const int32_t *values, size_t n_values) {
    return V2 ? L->set_int2(inst->c, vr, nvr, (const fmi2Integer *)values)
              : L->set_int3(inst->c, vr, nvr, values, n_values);
}

enum { FMI2_BATCH = 64 }; /* values converted per FMI 2 call (Boolean, Enumeration) */

int h_get_enum(Inst *inst, const unsigned *vr, size_t nvr, int64_t *values, size_t n_values) {
    if (!V2) return L->get_int64_3(inst->c, vr, nvr, values, n_values);
    fmi2Integer n[FMI2_BATCH];
    if (nvr > FMI2_BATCH) return -1; /* never truncated silently */
    const int status = L->get_int2(inst->c, vr, nvr, n);
    for (size_t i = 0; i < nvr; i++) values[i] = n[i];
    return status;
}

int h_set_enum(Inst *inst, const unsigned *vr, size_t nvr, const int64_t *values, size_t n_values) {
    if (!V2) return L->set_int64_3(inst->c, vr, nvr, values, n_values);
    fmi2Integer n[FMI2_BATCH];
    if (nvr > FMI2_BATCH) return -1; /* never truncated silently */
    for (size_t i = 0; i < nvr; i++) {
        if (values[i] < INT32_MIN || values[i] > INT32_MAX) return -1;
        n[i] = (fmi2Integer)values[i];
    }
    return L->set_int2(inst->c, vr, nvr, n);
}

int h_get_bool(Inst *inst, const unsigned *vr, size_t nvr, bool *values, size_t n_values) {
    if (!V2) return L->get_bool3(inst->c, vr, nvr, values, n_values);
    fmi2Boolean b[FMI2_BATCH];
    if (nvr > FMI2_BATCH) return -1; /* never truncated silently */
    const int status = L->get_bool2(inst->c, vr, nvr, b);
    for (size_t i = 0; i < nvr; i++) values[i] = b[i] != 0;
    return status;
}

int h_set_bool(Inst *inst, const unsigned *vr, size_t nvr, const bool *values, size_t n_values) {
    if (!V2) return L->set_bool3(inst->c, vr, nvr, values, n_values);
    fmi2Boolean b[FMI2_BATCH];
    if (nvr > FMI2_BATCH) return -1; /* never truncated silently */
    for (size_t i = 0; i < nvr; i++) b[i] = values[i];
    return L->set_bool2(inst->c, vr, nvr, b);
}

int h_get_string(Inst *inst, const unsigned *vr, size_t nvr, const char **values, size_t n_values) {
    return V2 ? L->get_string2(inst->c, vr, nvr, values) : L->get_string3(inst->c, vr, nvr, values, n_values);
}

int h_set_string(Inst *inst, const unsigned *vr, size_t nvr, const char *const *values, size_t n_values) {
    return V2 ? L->set_string2(inst->c, vr, nvr, (const fmi2String *)values)
              : L->set_string3(inst->c, vr, nvr, (const fmi3String *)values, n_values);
}

int h_get_state(Inst *inst, void **state) {
    return V2 ? L->get_state2(inst->c, (fmi2FMUstate *)state) : L->get_state3(inst->c, (fmi3FMUState *)state);
}

int h_set_state(Inst *inst, void *state) { return V2 ? L->set_state2(inst->c, state) : L->set_state3(inst->c, state); }

int h_free_state(Inst *inst, void **state) {
    return V2 ? L->free_state2(inst->c, (fmi2FMUstate *)state) : L->free_state3(inst->c, (fmi3FMUState *)state);
}

int h_state_size(Inst *inst, void *state, size_t *size) {
    return V2 ? L->state_size2(inst->c, state, size) : L->state_size3(inst->c, state, size);
}

int h_serialize(Inst *inst, void *state, char *buffer, size_t size) {
    return V2 ? L->serialize2(inst->c, state, buffer, size) : L->serialize3(inst->c, state, (fmi3Byte *)buffer, size);
}

int h_deserialize(Inst *inst, const char *buffer, size_t size, void **state) {
    return V2 ? L->deserialize2(inst->c, buffer, size, (fmi2FMUstate *)state)
              : L->deserialize3(inst->c, (const fmi3Byte *)buffer, size, (fmi3FMUState *)state);
}

int h_time(Inst *inst, double *t) {
    if (V2) return L->real_status2(inst->c, fmi2LastSuccessfulTime, t);
    const unsigned time_vr = 0;
    return L->get_real3(inst->c, &time_vr, 1, t, 1);
}

int h_debug_logging(Inst *inst, bool on, size_t n, const char *const *categories) {
    return V2 ? L->debug2(inst->c, on, n, (const fmi2String *)categories)
              : L->debug3(inst->c, on, n, (const fmi3String *)categories);
}

int h_unsupported(Inst *inst, int which) {
    const unsigned vr = 1;
    double seed = 1.0, out = 0.0;
    if (V2) {
        switch (which) {
            case 0: return L->derivative2(inst->c, &vr, 1, &vr, 1, &seed, &out);
            case 1: return L->cancel2(inst->c);
            case 2: {
                fmi2Integer value;
                return L->int_status2(inst->c, fmi2DoStepStatus, &value);
            }
            default: return L->set_time2(inst->c, 1.0);
        }
    }
    switch (which) {
        case 0: return L->derivative3(inst->c, &vr, 1, &vr, 1, &seed, 1, &out, 1);
        case 1: return L->event_mode3(inst->c);
        case 2: {
            fmi3UInt8 value;
            return L->get_uint8_3(inst->c, &vr, 1, &value, 1);
        }
        default: return L->set_time3(inst->c, 1.0);
    }
}

void copy_text(char *dst, size_t size, const char *src) {
    size_t n = strlen(src);
    if (n >= size) n = size - 1;
    memcpy(dst, src, n);
    dst[n] = '\0';
}

#if defined(_WIN32)
long peak_rss_kb(void) {
    PROCESS_MEMORY_COUNTERS counters;
    if (!GetProcessMemoryInfo(GetCurrentProcess(), &counters, sizeof(counters))) return -1;
    return (long)(counters.PeakWorkingSetSize / 1024);
}

double cpu_seconds(void) {
    FILETIME created, exited, kernel, user;
    if (!GetProcessTimes(GetCurrentProcess(), &created, &exited, &kernel, &user)) return -1.0;
    const double ticks = (double)(((unsigned long long)user.dwHighDateTime << 32) | user.dwLowDateTime) +
                         (double)(((unsigned long long)kernel.dwHighDateTime << 32) | kernel.dwLowDateTime);
    return 1e-7 * ticks; /* 100 ns ticks */
}
#else
long peak_rss_kb(void) {
    /* VmHWM belongs to this program's address space; getrusage's ru_maxrss would also count the
     * parent's memory before exec (Linux keeps it across execve). */
    FILE *f = fopen("/proc/self/status", "r");
    if (f) {
        char line[256];
        long kb = -1;
        while (fgets(line, sizeof(line), f))
            if (sscanf(line, "VmHWM: %ld kB", &kb) == 1) break;
        fclose(f);
        if (kb >= 0) return kb;
    }
    struct rusage usage;
    getrusage(RUSAGE_SELF, &usage);
    return usage.ru_maxrss;
}

double cpu_seconds(void) {
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}
#endif
