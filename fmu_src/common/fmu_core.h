/* Version-independent core of the shared FMI 2.0 / 3.0 layer (co-simulation and Model Exchange).
 *
 * fmi2_api.c and fmi3_api.c translate the FMI calls of their version into these functions;
 * the core owns the instance, the call-sequence state machine, logging, variable access with
 * validation, fixed-step sub-stepping inside doStep, the Model Exchange calls (continuous
 * states, derivatives, event indicators, time events of sampled models), sampled updates, FMU
 * state and reset. A model supplies its variables and continuous states (generated
 * model_variables.h), its state (model.h) and the hooks below (model.c). */
#ifndef FMU_CORE_H
#define FMU_CORE_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "fmu_variables.h"
#include "model_variables.h"
#include "model.h"

#define FMU_PI 3.14159265358979323846 /* M_PI is not C99 */

#if MODEL_N_STATES > 0
#define FMU_STATE_ALLOC MODEL_N_STATES
#else
#define FMU_STATE_ALLOC 1
#endif

typedef enum { FMU_OK = 0, FMU_WARNING = 1, FMU_DISCARD = 2, FMU_ERROR = 3, FMU_FATAL = 4 } FmuStatus;

/* Modes of the call-sequence state machine, as bits so that a function lists where it is allowed. */
typedef enum {
    MODE_INSTANTIATED = 1u << 0,
    MODE_INIT = 1u << 1,
    MODE_STEP = 1u << 2,
    MODE_TERMINATED = 1u << 3,
    MODE_ERROR = 1u << 4,
    MODE_EVENT = 1u << 5,     /* Model Exchange: event mode */
    MODE_CONTINUOUS = 1u << 6 /* Model Exchange: continuous-time mode */
} FmuMode;

#define MODE_ANY (MODE_INSTANTIATED | MODE_INIT | MODE_STEP | MODE_TERMINATED | MODE_ERROR | MODE_EVENT | MODE_CONTINUOUS)
/* After initialization: stepping (co-simulation) or integrating (Model Exchange). */
#define MODE_RUNNING (MODE_STEP | MODE_EVENT | MODE_CONTINUOUS)

struct Instance;

/* Passes an already formatted message to the host's logger (version-specific adapter). */
typedef void (*FmuEmitFunction)(const struct Instance *inst, FmuStatus status, const char *category,
                                const char *message);

/* Everything that makes up the FMU state: copied by get/set FMU state and serialized byte by byte,
 * so it holds no pointers. */
typedef struct {
    double time;             /* current communication point [s] */
    double start_time;       /* [s] */
    double input_time;       /* time at which an input was last set [s] */
    double sample_wait;      /* [s] from time to the next sample instant (models with a sample period):
                              * kept from the host's step sizes, so that the sample grid follows the
                              * host's clock whether it multiplies or accumulates (co-simulation) */
    bool initialized;        /* the initial state has been computed from the current values */
    bool outputs_valid;      /* outputs are up to date with state and inputs */
    double samples_done;     /* sample instants run since the start (Model Exchange: the next one is
                              * at start_time + samples_done Ts, from a count, not a sum) */
    double elapsed, elapsed_lo; /* [s] co-simulation: the host's step sizes summed exactly since the start
                              * (a compensated sum, rounded once in elapsed): the FMU's own clock, which
                              * gives the same value whether the host multiplies (t = k h) or adds up
                              * (t += h) its communication points; 0 in Model Exchange */
    ModelVariables v;        /* all FMI-visible variables */
    double x[FMU_STATE_ALLOC]; /* continuous states */
    ModelState s;            /* model-specific internal state */
} FmuSnapshot;

/* Model data derived from the parameters at initialisation (such as a loaded profile): one
 * immutable block owned by the core, shared with the FMU states taken while it is current and
 * serialized with them, so that restoring a state never reads a file again (fmu_cache_new). */
typedef struct FmuCache FmuCache;
typedef struct FmuState FmuState; /* an FMU state (fmu_core.c) */

typedef struct Instance {
    char *instance_name;
    char *resource_dir;       /* resources folder without trailing separator, or NULL */
    FmuEmitFunction emit;
    void (*host_logger)(void); /* the host's logger callback, cast back by the adapter */
    void *host_environment;   /* the host's environment pointer */
    bool log_on[FMU_N_LOG_CATEGORIES]; /* per category (index FMU_LOG_*, generated) */
    FmuMode mode;
    bool model_exchange;      /* instantiated for Model Exchange (else co-simulation) */
    FmuSnapshot d;
    FmuCache *cache;          /* see fmu_cache_new; NULL for models without such data */
    FmuState **states;        /* the FMU states this instance made and has not freed: set, free and */
    size_t n_states, states_capacity; /* serialize look a state up here before they touch it */
} Instance;

/* Limits of the shared layer (the FMUs' documentation states them). */
#define FMU_TIME_RTOL 1e-13        /* communication points are equal within FMU_TIME_RTOL (1 + |t|) */
#define FMU_MAX_TIME 1e10          /* |time| [s]: beyond it time steps lose their resolution */
#define FMU_MAX_SUBSTEPS 1000000.0 /* RK4 sub-steps, and sample instants, that one doStep may take */
#define FMU_SAMPLE_RTOL 1e-9       /* a sample instant within FMU_SAMPLE_RTOL Ts of a communication point is on it */

/* Hooks a model implements; NULL where not used. */
typedef struct {
    /* Check the parameter set as a whole and compute the initial state; FMU_OK or FMU_ERROR
     * (after logging which value is wrong). Called in initialization mode, possibly repeatedly. */
    FmuStatus (*initialize)(Instance *inst);
    /* Called at the start of every doStep, before any sample or integration. */
    void (*begin_step)(Instance *inst, double t0, double step_size);
    /* Largest internal integration step [s]; the core sub-steps doStep with RK4. */
    double (*max_step)(const Instance *inst);
    void (*derivatives)(const Instance *inst, double t, const double x[], double dxdt[]);
    /* Model Exchange: the right-hand side the host's solver integrates, at inst->d.time with the
     * inputs as set. NULL: `derivatives` is it. A model whose sub-steps freeze or integrate parts
     * themselves (begin_substep, end_substep) gives here the same equations unfrozen. */
    void (*continuous_derivatives)(const Instance *inst, const double x[], double dxdt[]);
    /* Model Exchange: the MODEL_N_EVENT_INDICATORS event indicators at inst->d.time and x; each
     * changes sign where the right-hand side switches (variables.toml says which). */
    void (*event_indicators)(const Instance *inst, const double x[], double z[]);
    /* Called before each RK4 sub-step of length h from the state x: prepare what the model keeps
     * frozen over the sub-step (e.g. friction levels). */
    void (*begin_substep)(Instance *inst, double t, double h, const double x[]);
    /* Called after each sub-step with the state at its start (x0) and at its end (x, writable):
     * ideal constraints such as relief or check valves, and states the model integrates itself
     * over the sub-step (stiff ones, such as friction bristles, whose derivative it reports as 0). */
    void (*end_substep)(Instance *inst, double h, const double x0[], double x[]);
    /* Sample period [s] of a discrete model, and its update at a sample instant (with the inputs
     * as they are: a sample instant inside a communication step sees the inputs held). FMU_ERROR
     * (after logging why) stops the step and puts the instance into the error state. */
    double (*sample_period)(const Instance *inst);
    FmuStatus (*sample)(Instance *inst);
    /* Compute the outputs at d.time from the state and the current inputs. */
    void (*outputs)(Instance *inst);
    /* Called at the end of every successful doStep (Model Exchange: every completed integrator
     * step and event): detect and log the model's events (fmu_event) by comparing with flags
     * kept in ModelState; FMU_WARNING makes doStep warn. */
    FmuStatus (*end_step)(Instance *inst);
    /* Check the model's part of a deserialized state before it is used: ModelState (Booleans as
     * bytes, see fmu_valid_bool; flags; finiteness) and relations between the parameters that
     * initialize would refuse. Variables, times and continuous states are checked by the core
     * already. Return false after writing the reason into why. NULL: ModelState is taken as it
     * is, which is only safe for a ModelState of finite-checked doubles. */
    bool (*check_state)(const FmuSnapshot *d, char *why, size_t why_size);
    /* Check the model data (fmu_cache_new) serialized with a state: false with the reason.
     * A model that creates such data must provide it; NULL: the model has none. */
    bool (*check_cache)(const FmuSnapshot *d, const void *data, size_t size, char *why, size_t why_size);
} ModelHooks;

extern const ModelHooks model_hooks;

/* --- life cycle --- */
Instance *fmu_create(const char *instance_name, const char *resource_dir, bool logging_on, bool model_exchange,
                     FmuEmitFunction emit, void (*host_logger)(void), void *host_environment);
void fmu_destroy(Instance *inst);
FmuStatus fmu_setup_experiment(Instance *inst, double start_time);
FmuStatus fmu_enter_initialization(Instance *inst);
FmuStatus fmu_exit_initialization(Instance *inst);
FmuStatus fmu_terminate(Instance *inst);
FmuStatus fmu_reset(Instance *inst);
FmuStatus fmu_do_step(Instance *inst, const char *function, double current_time, double step_size);
/* Time since the start [s] on the FMU's own clock, what time-indexed quantities (noise samples,
 * profile lookups) use: co-simulation, the step sizes summed exactly (d.elapsed), so that results do
 * not depend on how the host forms its communication points; Model Exchange, the time the host set. */
double fmu_model_time(const Instance *inst);
/* Index of the period of length `period` [s] that the model time lies in, counted from the start:
 * floor(model time / period) with a tolerance of FMU_SAMPLE_RTOL periods (a time on the grid is
 * in the period it starts), reduced modulo 2^53 so that it converts to an integer whatever the time. */
uint64_t fmu_period_index(const Instance *inst, double period);
/* True when the current time is a sample instant whose update has not run yet (Model Exchange:
 * in initialization and event mode only; in continuous-time mode the outputs hold). */
bool fmu_sample_due(const Instance *inst);

/* --- Model Exchange (fmu_me.c) ---
 * The array calls check their length against MODEL_N_STATES / MODEL_N_EVENT_INDICATORS and
 * refuse NULL arrays; a non-finite state is refused naming it and changes nothing. */
typedef struct {
    bool needs_update;      /* call update again (never: all due samples run in one call) */
    bool terminate;
    bool nominals_changed;
    bool values_changed;    /* continuous states changed at the event (never here) */
    bool next_time_defined; /* sampled models: the next sample instant */
    double next_time;       /* [s] */
} FmuEventInfo;
FmuStatus fmu_me_set_time(Instance *inst, const char *function, double time);
FmuStatus fmu_me_set_states(Instance *inst, const char *function, const double x[], size_t nx);
FmuStatus fmu_me_get_states(Instance *inst, const char *function, double x[], size_t nx);
FmuStatus fmu_me_get_derivatives(Instance *inst, const char *function, double dxdt[], size_t nx);
FmuStatus fmu_me_get_event_indicators(Instance *inst, const char *function, double z[], size_t nz);
FmuStatus fmu_me_get_nominals(Instance *inst, const char *function, double nominals[], size_t nx);
FmuStatus fmu_me_enter_event_mode(Instance *inst);
FmuStatus fmu_me_update_discrete_states(Instance *inst, const char *function, FmuEventInfo *info);
FmuStatus fmu_me_enter_continuous_mode(Instance *inst);
FmuStatus fmu_me_completed_step(Instance *inst, const char *function, bool *enter_event_mode, bool *terminate);

/* --- logging ---
 * Messages are formatted here and passed to the host under one of the generated categories
 * (FMU_LOG_EVENTS, FMU_LOG_STATUS_WARNING, FMU_LOG_STATUS_ERROR). Events reach the host only
 * with debug logging on for their category; warnings and errors unless their category was
 * switched off by name. */
void fmu_log(const Instance *inst, FmuStatus status, int category, const char *format, ...)
#if defined(__MINGW32__) && defined(__USE_MINGW_ANSI_STDIO) /* mingw's C99 printf (the build sets it), not msvcrt's */
    __attribute__((format(gnu_printf, 4, 5)))
#elif defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;
#define fmu_error(inst, ...) fmu_log((inst), FMU_ERROR, FMU_LOG_STATUS_ERROR, __VA_ARGS__)
#define fmu_warning(inst, ...) fmu_log((inst), FMU_WARNING, FMU_LOG_STATUS_WARNING, __VA_ARGS__)
#define fmu_event(inst, ...) fmu_log((inst), FMU_OK, FMU_LOG_EVENTS, __VA_ARGS__)
/* True when a message of this category would reach the host (skip costly formatting otherwise). */
bool fmu_logging(const Instance *inst, int category);
/* fmi2/fmi3SetDebugLogging: n == 0 sets the debug categories (events) to logging_on; n > 0
 * sets the named ones, and with logging_on the debug categories not named are switched off.
 * An unknown name is an error that names it. */
FmuStatus fmu_set_debug_logging(Instance *inst, const char *function, bool logging_on, size_t n,
                                const char *const categories[]);

/* Returns true when the current mode is in `allowed`; otherwise logs and returns false. */
bool fmu_allowed(const Instance *inst, const char *function, unsigned allowed);
/* Returns true when the instance was instantiated for the interface of `function` (Model Exchange
 * when me); otherwise logs which and returns false. */
bool fmu_interface(const Instance *inst, const char *function, bool me);

/* --- variable access ---
 * Values cross the API in the host's representation; the adapter supplies a converter
 * between that and the stored one (double, int32_t, bool, char buffer). With whole_arrays
 * (FMI 3) a value reference addresses all elements of an array variable; without (FMI 2) each
 * element has its own value reference. n_values is the length of the value array (FMI 3
 * checks it against the elements addressed; pass SIZE_MAX to skip). */
typedef union {
    double f;
    int64_t i; /* Int32 and Enumeration (FMI 3 gives an Enumeration as Int64; the range is checked) */
    bool b;
    const char *s; /* the host's string, copied when stored */
} FmuValue;
typedef void (*FmuExport)(void *values, size_t k, const void *stored);
typedef void (*FmuImport)(const void *values, size_t k, FmuValue *value);

/* types: the VT_SET of the types the calling function accesses (FMI 2 Integer: Int32 and Enumeration). */
FmuStatus fmu_get_values(Instance *inst, const char *function, unsigned types, bool whole_arrays,
                         const unsigned vr[], size_t nvr, void *values, size_t n_values, FmuExport convert);
/* All values are validated (finite, > 0, min/max, string length) before any is stored. */
FmuStatus fmu_set_values(Instance *inst, const char *function, unsigned types, bool whole_arrays,
                         const unsigned vr[], size_t nvr, const void *values, size_t n_values, FmuImport convert);

/* --- FMU state --- */
/* A state holds the snapshot, the mode it was taken in (restored with it) and a reference to the
 * model data. It belongs to the instance that made it (get or deserialize): an argument that is
 * not one of its live states (freed, another instance's, any other pointer) is refused before it
 * is read. Freeing the instance frees the states it still has. A failed set or deserialize leaves the instance as it was:
 * deserialize checks every field (header, mode, times, each variable against its declaration,
 * continuous states, the model's check_state and check_cache) before a state exists. */
FmuStatus fmu_get_state(Instance *inst, const char *function, void **state);
FmuStatus fmu_set_state(Instance *inst, const char *function, const void *state);
FmuStatus fmu_free_state(Instance *inst, const char *function, void **state);
FmuStatus fmu_serialized_size(Instance *inst, const char *function, const void *state, size_t *size);
FmuStatus fmu_serialize(Instance *inst, const char *function, const void *state, char *buffer, size_t size);
FmuStatus fmu_deserialize(Instance *inst, const char *function, const char *buffer, size_t size, void **state);

/* --- helpers for models --- */
/* Replace the instance's model data by a new block of `size` bytes (aligned for doubles) and
 * return it for writing; NULL (and logged) when out of memory. Call it from initialize only:
 * once initialize returns, the block is immutable (FMU states share it). */
void *fmu_cache_new(Instance *inst, size_t size);
/* The instance's model data and its size; NULL (size 0) when there is none. */
const void *fmu_cache_data(const Instance *inst, size_t *size);
/* A Boolean read from a state that may have been crafted: true when its byte is 0 or 1. */
bool fmu_valid_bool(const bool *b);
/* Full path of a file in the FMU's resources folder; NULL (and logged) when unavailable.
 * The caller frees the result. */
char *fmu_resource_path(const Instance *inst, const char *file_name);
/* Name of array element `element` of `info` as in FMI 2 structured naming, e.g. "A[2,3]". */
void fmu_element_name(const VariableInfo *info, size_t element, char *buffer, size_t size);
/* x limited to [lo, hi]. */
static inline double fmu_clamp(double x, double lo, double hi) { return x < lo ? lo : (x > hi ? hi : x); }

#endif
