/* Seeded random call sequences against one FMU binary (FMI 2 or 3).
 *
 *   fmu_fuzz LIBRARY VERSION TOKEN RESOURCE VARIABLES SEED N [FIRST [NX NZ]]
 *
 * VARIABLES: one line per variable, "VR KIND CAUSALITY COUNT LOW HIGH" with KIND r/i/e/b/s (e: an
 * Enumeration), CAUSALITY p(arameter)/i(nput)/o(utput), LOW HIGH the range of an Integer or
 * Enumeration (0 0 otherwise; written from modelDescription.xml by sprayboom.fmubuild.harness). Sequence
 * k (FIRST <= k < FIRST + N) is a pure function of (SEED, k): instantiate (now and then with a
 * wrong token or without resources), 1 to 40 calls drawn from the whole API with good, bad and
 * extreme arguments (wrong modes, NaN/inf/huge/subnormal values and steps, unknown value
 * references, FMU states got, set, freed, serialized and deserialized from damaged buffers,
 * unsupported functions), then free. The rules checked on every call: no crash, no hang (10 s
 * per sequence), every status other than OK comes with a logged message, every Real an OK getter
 * returns is finite; an Enumeration (accessed with the Integer functions in FMI 2 and the Int64
 * ones in FMI 3) accepts only values in its range and gives back what was set (a value beyond
 * int32 is refused, not truncated), an OK getter returns a value in its range, and in FMI 3 the
 * Int32 functions refuse it. A third of the sequences instantiate for Model Exchange (NX continuous
 * states, NZ event indicators, from modelDescription.xml) and add its calls: set time (also NaN,
 * inf, before the start), set continuous states (also NaN or inf, wrong lengths, NULL), get
 * states, derivatives, event indicators and nominals (before initialization too; an OK one is
 * finite), event mode and event iteration (an OK next event time is finite), continuous-time
 * mode, completed integrator steps and explicit Euler steps; every call also reaches the other
 * interface's instances, which must refuse it with a message. Prints a summary; exit 0, or 1
 * with the first violations. */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "fmi_host.h"
#include "fmi_host_me.h"

#if defined(__SANITIZE_ADDRESS__)
#include <sanitizer/asan_interface.h>
#endif

enum { MAX_VARS = 4096, SLOTS = 3, MAX_CALLS = 40 };

typedef struct { unsigned vr; char kind, causality; int count; long long low, high; } Var;

static Var vars[MAX_VARS];
static int n_vars;
static volatile long current_sequence = -1;
static volatile int current_call = -1;
static long violations, calls, steps_ok, restores_ok, deserialized_ok;
static long enum_round_trips, enum_int32_refused; /* Enumeration values set and read back; Int32 calls refused for the type */
static long by_status[5];
static long me_sequences, me_steps_ok, me_events_ok; /* Model Exchange: sequences, Euler steps and events accepted */
static MeLib me_lib;
static int n_states, n_indicators; /* of the FMU (Model Exchange) */

static uint64_t rng;
static uint64_t next_random(void) { /* splitmix64 */
    uint64_t z = (rng += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}
static int below(int n) { return (int)(next_random() % (uint64_t)n); }
static double uniform(void) { return (double)(next_random() >> 11) / 9007199254740992.0; }

static void write_text(const char *s) {
    const ssize_t ignored = write(2, s, strlen(s));
    (void)ignored;
}

static void write_where(void) {
    char text[128];
    snprintf(text, sizeof(text), "in sequence %ld, call %d\n", current_sequence, current_call);
    write_text(text);
}

static void on_alarm(int sig) {
    (void)sig;
    write_text("fmu_fuzz: HANG (no progress for 10 s) ");
    write_where();
    _exit(3);
}

#if !defined(__SANITIZE_ADDRESS__) /* AddressSanitizer reports crashes itself (and calls write_where) */
static void on_crash(int sig) {
    write_text("fmu_fuzz: CRASH ");
    write_where();
    signal(sig, SIG_DFL);
    raise(sig);
}
#endif

static void read_variables(const char *path) {
    FILE *f = fopen(path, "r");
    if (!f) {
        perror(path);
        exit(2);
    }
    while (n_vars < MAX_VARS) {
        Var v;
        if (fscanf(f, "%u %c %c %d %lld %lld", &v.vr, &v.kind, &v.causality, &v.count, &v.low, &v.high) != 6) break;
        vars[n_vars++] = v;
    }
    fclose(f);
}

static const Var *pick(char kind) {
    for (int tries = 0; tries < 64; tries++) {
        const Var *v = &vars[below(n_vars)];
        if (v->kind == kind) return v;
    }
    return NULL;
}

/* A Real to set: mostly plausible, sometimes extreme. */
static double real_value(void) {
    static const double extreme[] = {NAN, INFINITY, -INFINITY, 1e300, -1e300, 5e-324, -0.0, 1e-300, 1e20};
    static const double plausible[] = {0.0, 1.0, -1.0, 0.5, 1e-3, 2e-4, 0.01, 100.0, 1e5, 3.0};
    if (below(5) == 0) return extreme[below(9)];
    const double x = plausible[below(10)];
    return below(2) ? x : x * (0.5 + uniform());
}

static double step_size(void) {
    static const double bad[] = {0.0, -1e-3, NAN, INFINITY, 1e-14, 5e-324, 1e7, 1e300, 2e10};
    static const double good[] = {1e-3, 1e-3, 1e-3, 2e-3, 5e-4, 0.01, 0.05, 3.7e-4, 0.1};
    return below(6) == 0 ? bad[below(9)] : good[below(9)];
}

static double start_time(void) {
    static const double starts[] = {0.0, 0.0, 0.0, 0.0, 1.5, -3.0, 1e9, 1e20, NAN, 86400.0};
    return starts[below(10)];
}

typedef struct {
    Inst inst;
    void *slots[SLOTS];
    char *buffer;
    size_t buffer_size;
    double t;
    int version;
    bool me; /* instantiated for Model Exchange */
} Run;

/* Count a violation; print the first 20 with where they happened. */
static void violation(const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 1, 2)))
#endif
    ;
static void violation(const char *format, ...) {
    if (++violations > 20) return;
    char text[512];
    va_list args;
    va_start(args, format);
    vsnprintf(text, sizeof(text), format, args);
    va_end(args);
    fprintf(stderr, "VIOLATION: %s (sequence %ld, call %d)\n", text, current_sequence, current_call);
}

static void check(Run *r, const char *what, int status, long messages_before) {
    calls++;
    if (status >= 0 && status <= 4) by_status[status]++;
    if (status != H_OK && r->inst.messages == messages_before) violation("%s returned %d without a message", what, status);
}

#define CALL(r, what, expr)                             \
    do {                                                \
        const long before_ = (r)->inst.messages;         \
        const int status_ = (expr);                      \
        check((r), (what), status_, before_);            \
        last = status_;                                  \
    } while (0)

static void require_finite(const double *v, size_t n, const char *what) {
    for (size_t i = 0; i < n; i++)
        if (!isfinite(v[i])) violation("%s gave %g with status OK", what, v[i]);
}

/* An Enumeration to set: its items and their neighbours, 0..3, int32's extremes and, in FMI 3
 * (Int64), values beyond int32, among them 2^32 + 1, which a truncation to int32 would make 1. */
static int64_t enum_value(const Var *v, int version) {
    static const int64_t common[] = {0, 1, 2, 3, -1, 7000000, INT32_MAX, INT32_MIN};
    static const int64_t wide[] = {(int64_t)INT32_MAX + 1, (int64_t)INT32_MIN - 1, 4294967297LL, -4294967294LL,
                                   INT64_MAX, INT64_MIN};
    const int n_common = (int)(sizeof(common) / sizeof(common[0])), n_wide = (int)(sizeof(wide) / sizeof(wide[0]));
    const int choice = below(n_common + (version == 3 ? n_wide : 0) + (v ? 4 : 0));
    if (choice < n_common) return common[choice];
    if (version == 3 && choice < n_common + n_wide) return wide[choice - n_common];
    const int64_t near[] = {v->low, v->high, v->low - 1, v->high + 1};
    const int64_t x = near[below(4)];
    return version == 2 && (x < INT32_MIN || x > INT32_MAX) ? v->low : x; /* FMI 2 has no wider values */
}

/* Whether a call on the Enumeration v was refused for its type (the message names it). */
static bool refused_as_enumeration(const Run *r, int status, const Var *v) {
    return v && status != H_OK && strstr(r->inst.last_message, "is of type Enumeration") != NULL;
}

/* The Enumeration rules (see the top of the file) for one call on variable v (NULL: vr is no
 * Enumeration of the FMU, and every call must be refused). */
static void enumeration_call(Run *r, const Var *v, unsigned vr) {
    Inst *inst = &r->inst;
    int last = H_OK;
    int64_t x = enum_value(v, r->version), got = 0;
    int32_t narrow = (int32_t)(below(2) ? 1 : 0);
    switch (below(r->version == 3 ? 4 : 2)) {
        case 0:
            CALL(r, "setEnumeration", h_set_enum(inst, &vr, 1, &x, 1));
            if (last != H_OK || !v) break;
            if (x < v->low || x > v->high) violation("setEnumeration accepted %lld outside [%lld, %lld]", (long long)x,
                                                     v->low, v->high);
            CALL(r, "getEnumeration", h_get_enum(inst, &vr, 1, &got, 1));
            if (last != H_OK) break;
            if (got != x) violation("setEnumeration(%lld) gave back %lld", (long long)x, (long long)got);
            else enum_round_trips++;
            break;
        case 1:
            CALL(r, "getEnumeration", h_get_enum(inst, &vr, 1, &got, 1));
            if (last == H_OK && v && (got < v->low || got > v->high))
                violation("getEnumeration gave %lld outside [%lld, %lld]", (long long)got, v->low, v->high);
            break;
        case 2: /* FMI 3: the Int32 functions do not access an Enumeration */
            CALL(r, "getInt32 of an Enumeration", h_get_int(inst, &vr, 1, &narrow, 1));
            if (last == H_OK && v) violation("fmi3GetInt32 accessed the Enumeration with valueReference %u", vr);
            enum_int32_refused += refused_as_enumeration(r, last, v);
            break;
        default:
            CALL(r, "setInt32 of an Enumeration", h_set_int(inst, &vr, 1, &narrow, 1));
            if (last == H_OK && v) violation("fmi3SetInt32 accessed the Enumeration with valueReference %u", vr);
            enum_int32_refused += refused_as_enumeration(r, last, v);
            break;
    }
}

/* A length for a Model Exchange array: mostly right, sometimes one off or absurd. */
static size_t me_length(int n) {
    switch (below(8)) {
        case 0: return (size_t)n + 1;
        case 1: return n > 0 ? (size_t)n - 1 : 5;
        case 2: return (size_t)-1;
        default: return (size_t)n;
    }
}

/* One Model Exchange call (which: 0..7), on an instance of either interface. */
static void me_call(Run *r, int which) {
    Inst *inst = &r->inst;
    int last = H_OK;
    enum { CAP = 256 };
    double x[CAP + 2], dx[CAP + 2];
    const int nx = n_states < CAP ? n_states : CAP, nz = n_indicators < CAP ? n_indicators : CAP;
    switch (which) {
        case 0: { /* set time: mostly forward from the FMU's time */
            static const double bad[] = {NAN, INFINITY, -INFINITY, 1e20, -5.0, 2e10};
            const double t = below(6) == 0 ? bad[below(6)] : r->t + (below(3) == 0 ? 0.0 : 1e-3 * uniform());
            CALL(r, "setTime", me_set_time(inst, &me_lib, t));
            if (last == H_OK) r->t = t;
            break;
        }
        case 1: { /* set continuous states: perturbed, non-finite, wrong length or NULL */
            for (int j = 0; j < nx + 2; j++) x[j] = 1e-3 * (uniform() - 0.5);
            if (below(2)) {
                const long before = inst->messages;
                const int s = me_get_states(inst, &me_lib, x, (size_t)nx);
                check(r, "getContinuousStates", s, before);
            }
            if (nx > 0 && below(4) == 0) x[below(nx)] = below(2) ? NAN : INFINITY;
            const size_t n = me_length(nx);
            if (n == (size_t)-1) CALL(r, "setContinuousStates(NULL)", me_set_states(inst, &me_lib, NULL, 3));
            else if (n <= (size_t)nx + 2) CALL(r, "setContinuousStates", me_set_states(inst, &me_lib, x, n));
            break;
        }
        case 2: { /* get states, derivatives, indicators or nominals: OK values are finite */
            const int what = below(4);
            const int n_right = what == 2 ? nz : nx;
            size_t n = me_length(n_right);
            double *out = below(12) == 0 ? NULL : dx;
            if (n == (size_t)-1 || n > (size_t)n_right + 2) n = (size_t)n_right;
            static const char *const names[] = {"getContinuousStates", "getDerivatives", "getEventIndicators",
                                                "getNominals"};
            switch (what) {
                case 0: CALL(r, names[0], me_get_states(inst, &me_lib, out, n)); break;
                case 1: CALL(r, names[1], me_derivatives(inst, &me_lib, out, n)); break;
                case 2: CALL(r, names[2], me_indicators(inst, &me_lib, out, n)); break;
                default: CALL(r, names[3], me_nominals(inst, &me_lib, out, n)); break;
            }
            if (last == H_OK && out) require_finite(out, n, names[what]);
            break;
        }
        case 3: CALL(r, "enterEventMode", me_enter_event_mode(inst, &me_lib)); break;
        case 4: { /* event iteration */
            MeEvent event;
            for (int i = 0; i < 3; i++) {
                CALL(r, "updateDiscreteStates", me_update(inst, &me_lib, &event));
                if (last != H_OK) break;
                me_events_ok++;
                if (event.next_time_defined) require_finite(&event.next_time, 1, "nextEventTime");
                if (!event.needs_update) break;
            }
            break;
        }
        case 5: CALL(r, "enterContinuousTimeMode", me_enter_continuous(inst, &me_lib)); break;
        case 6: {
            bool enter = false;
            CALL(r, "completedIntegratorStep", me_completed_step(inst, &me_lib, &enter));
            break;
        }
        default: { /* an explicit Euler step of 0.1 ms */
            CALL(r, "getContinuousStates", me_get_states(inst, &me_lib, x, (size_t)nx));
            if (last != H_OK) break;
            CALL(r, "getDerivatives", me_derivatives(inst, &me_lib, dx, (size_t)nx));
            if (last != H_OK) break;
            const double h = 1e-4;
            for (int j = 0; j < nx; j++) x[j] += h * dx[j];
            CALL(r, "setTime", me_set_time(inst, &me_lib, r->t + h));
            if (last != H_OK) break;
            r->t += h;
            CALL(r, "setContinuousStates", me_set_states(inst, &me_lib, x, (size_t)nx));
            if (last != H_OK) break;
            bool enter = false;
            CALL(r, "completedIntegratorStep", me_completed_step(inst, &me_lib, &enter));
            me_steps_ok += last <= H_WARNING;
            break;
        }
    }
}

/* One random call. */
static void random_call(Run *r) {
    Inst *inst = &r->inst;
    int last = H_OK;
    unsigned vr[4];
    double reals[4 * 289 + 8];
    int32_t ints[8];
    bool bools[8];
    const char *strings[8];
    /* 25, 28, 29: a good initialization, so that sequences reach step mode often; 31-38 Model Exchange */
    const int action = below(r->me ? 45 : 33);
    switch (action) {
        case 0: CALL(r, "setup", h_setup(inst, start_time())); break;
        case 1: CALL(r, "enterInit", h_enter_init(inst)); break;
        case 2: CALL(r, "exitInit", h_exit_init(inst)); break;
        case 3: CALL(r, "terminate", h_terminate(inst)); break;
        case 4: CALL(r, "reset", h_reset(inst)); if (last == H_OK) r->t = 0.0; break;
        case 5: case 6: case 7: case 8: case 26: case 27: { /* doStep: mostly at the FMU's time */
            double t = r->t;
            if (below(3) == 0) {
                double now;
                const long before = inst->messages;
                const int s = h_time(inst, &now);
                check(r, "time", s, before);
                if (s == H_OK) t = now;
            }
            if (below(12) == 0) t = below(2) ? t + 1e-3 : NAN;
            const double h = step_size();
            CALL(r, "doStep", h_do_step(inst, t, h));
            if (last <= H_WARNING) {
                r->t = t + h;
                steps_ok++;
            }
            break;
        }
        case 9: case 10: { /* set Reals */
            const int n = 1 + below(3);
            size_t k = 0;
            for (int i = 0; i < n; i++) {
                const Var *v = pick('r');
                vr[i] = v ? v->vr : 999999u;
                if (below(20) == 0) vr[i] = below(2) ? 0u : 999999u;
                const int count = (r->version == 3 && v) ? v->count : 1;
                for (int e = 0; e < count && k < sizeof(reals) / sizeof(reals[0]); e++) reals[k++] = real_value();
            }
            CALL(r, "setReal", h_set_real(inst, vr, (size_t)n, reals, k));
            break;
        }
        case 11: case 12: { /* get Reals: an OK value is finite */
            const int n = 1 + below(3);
            size_t k = 0;
            for (int i = 0; i < n; i++) {
                const Var *v = pick('r');
                vr[i] = v ? v->vr : 0u;
                if (below(10) == 0) vr[i] = r->version == 3 ? 0u : 999999u; /* FMI 3: time */
                k += (r->version == 3 && v && vr[i] != 0u) ? (size_t)v->count : 1;
            }
            if (k > sizeof(reals) / sizeof(reals[0])) break;
            CALL(r, "getReal", h_get_real(inst, vr, (size_t)n, reals, k));
            if (last == H_OK) require_finite(reals, k, "getReal");
            break;
        }
        case 13: {
            const Var *v = pick('i');
            vr[0] = v ? v->vr : 999999u;
            static const int32_t values[] = {0, 1, 2, 3, -1, 2147483647, -2147483647 - 1, 7000000};
            ints[0] = values[below(8)];
            if (below(2)) CALL(r, "setInteger", h_set_int(inst, vr, 1, ints, 1));
            else CALL(r, "getInteger", h_get_int(inst, vr, 1, ints, 1));
            break;
        }
        case 14: {
            const Var *v = pick('b');
            vr[0] = v ? v->vr : 999999u;
            bools[0] = below(2);
            if (below(2)) CALL(r, "setBoolean", h_set_bool(inst, vr, 1, bools, 1));
            else CALL(r, "getBoolean", h_get_bool(inst, vr, 1, bools, 1));
            break;
        }
        case 15: {
            const Var *v = pick('s');
            vr[0] = v ? v->vr : 999999u;
            static char big[5001];
            if (!big[0]) memset(big, 'x', 5000);
            const char *choices[] = {"", "/nonexistent/profile.csv", "/", "/dev/zero", "/proc/self/status", big, NULL};
            strings[0] = choices[below(7)];
            if (below(3)) CALL(r, "setString", h_set_string(inst, vr, 1, strings, 1));
            else CALL(r, "getString", h_get_string(inst, vr, 1, strings, 1));
            break;
        }
        case 16: case 17: { /* get a state into a slot (new or overwritten) */
            const int s = below(SLOTS);
            CALL(r, "getFMUState", h_get_state(inst, &r->slots[s]));
            break;
        }
        case 18: {
            void *state = below(8) == 0 ? NULL : r->slots[below(SLOTS)];
            CALL(r, "setFMUState", h_set_state(inst, state));
            if (last == H_OK) {
                r->t = NAN; /* unknown: ask the FMU */
                restores_ok++;
            }
            break;
        }
        case 19: {
            const int s = below(SLOTS);
            CALL(r, "freeFMUState", h_free_state(inst, &r->slots[s]));
            break;
        }
        case 20: { /* serialize a state */
            void *state = r->slots[below(SLOTS)];
            size_t size = 0;
            CALL(r, "serializedSize", h_state_size(inst, state, &size));
            if (last != H_OK) break;
            free(r->buffer);
            r->buffer = malloc(size);
            r->buffer_size = size;
            if (!r->buffer) exit(3);
            const size_t given = below(10) == 0 ? size / 2 : size;
            CALL(r, "serialize", h_serialize(inst, state, r->buffer, given));
            if (last != H_OK) r->buffer_size = 0;
            break;
        }
        case 21: { /* deserialize the last buffer, often damaged */
            if (!r->buffer || r->buffer_size == 0) break;
            size_t size = r->buffer_size;
            char *copy = malloc(size + 8);
            if (!copy) exit(3);
            memcpy(copy, r->buffer, size);
            memset(copy + size, 0, 8);
            const int damage = below(4);
            if (damage == 1) copy[below((int)size)] ^= (char)(1 + below(255));
            if (damage == 2) size = (size_t)below((int)size);
            if (damage == 3) size += 1 + (size_t)below(8);
            const int s = below(SLOTS);
            CALL(r, "deserialize", h_deserialize(inst, copy, size, &r->slots[s]));
            deserialized_ok += last == H_OK;
            free(copy);
            break;
        }
        case 22: { /* never switches the status categories off: then refusals are silent by request */
            static const char *const events[] = {"logEvents"};
            static const char *const status[] = {"logStatusWarning", "logStatusError"};
            static const char *const bad[] = {"logEvents", "logEverything"};
            switch (below(4)) {
                case 0: CALL(r, "setDebugLogging", h_debug_logging(inst, below(2), 0, NULL)); break;
                case 1: CALL(r, "setDebugLogging", h_debug_logging(inst, below(2), 1, events)); break;
                case 2: CALL(r, "setDebugLogging", h_debug_logging(inst, true, 2, status)); break;
                default: CALL(r, "setDebugLogging", h_debug_logging(inst, true, 2, bad)); break;
            }
            break;
        }
        case 23: CALL(r, "unsupported", h_unsupported(inst, below(4))); break;
        case 30: {
            const Var *v = pick('e');
            enumeration_call(r, v, v ? v->vr : 999999u);
            break;
        }
        case 24: { /* the time */
            double now;
            CALL(r, "time", h_time(inst, &now));
            if (last == H_OK) {
                require_finite(&now, 1, "time");
                r->t = now;
            }
            break;
        }
        case 31: case 32: case 33: case 34: case 35: case 36: case 37: case 38: me_call(r, action - 31); break;
        default: {
            CALL(r, "setup", h_setup(inst, 0.0));
            CALL(r, "enterInit", h_enter_init(inst));
            CALL(r, "exitInit", h_exit_init(inst));
            if (last == H_OK) r->t = 0.0;
            if (r->me && last == H_OK) { /* the initial event, then integrate */
                MeEvent event;
                CALL(r, "updateDiscreteStates", me_update(inst, &me_lib, &event));
                me_events_ok += last == H_OK;
                CALL(r, "enterContinuousTimeMode", me_enter_continuous(inst, &me_lib));
            }
            break;
        }
    }
    if (isnan(r->t)) {
        double now;
        if (h_time(inst, &now) == H_OK) r->t = now;
        else r->t = 0.0;
    }
}

int main(int argc, char **argv) {
    if (argc < 8) {
        fprintf(stderr, "usage: %s LIBRARY VERSION TOKEN RESOURCE VARIABLES SEED N [FIRST]\n", argv[0]);
        return 2;
    }
    const int version = atoi(argv[2]);
    const char *token = argv[3], *resource = strcmp(argv[4], "-") == 0 ? NULL : argv[4];
    read_variables(argv[5]);
    const uint64_t seed = strtoull(argv[6], NULL, 10);
    const long n = strtol(argv[7], NULL, 10), first = argc > 8 ? strtol(argv[8], NULL, 10) : 0;
    n_states = argc > 10 ? atoi(argv[9]) : 0;
    n_indicators = argc > 10 ? atoi(argv[10]) : 0;
    FmuLib lib;
    char err[1024];
    if (lib_load(&lib, argv[1], version, err, sizeof(err)) != 0 || me_load(&me_lib, &lib, err, sizeof(err)) != 0) {
        fprintf(stderr, "%s\n", err);
        return 2;
    }
    signal(SIGALRM, on_alarm);
#if defined(__SANITIZE_ADDRESS__)
    __asan_set_death_callback(write_where);
#else
    signal(SIGSEGV, on_crash);
    signal(SIGBUS, on_crash);
    signal(SIGFPE, on_crash);
    signal(SIGILL, on_crash);
    signal(SIGABRT, on_crash);
#endif
    long instantiated = 0;
    for (long k = first; k < first + n; k++) {
        current_sequence = k;
        current_call = -1;
        rng = seed * 0x100000001B3ull ^ (uint64_t)k * 0x9E3779B97F4A7C15ull;
        alarm(10);
        Run r;
        memset(&r, 0, sizeof(r));
        r.version = version;
        const int how = below(40);
        const char *use_token = how == 0 ? "{00000000-0000-0000-0000-000000000000}" : token;
        const char *use_resource = how == 1 ? NULL : resource;
        r.me = below(3) == 0;
        me_sequences += r.me;
        const bool logging = below(4) == 0;
        const int made = r.me ? inst_new_me(&r.inst, &lib, &me_lib, "fuzz", use_token, use_resource, logging, true)
                              : inst_new(&r.inst, &lib, "fuzz", use_token, use_resource, logging, true);
        if (made != 0) {
            if (r.inst.messages == 0) {
                violations++;
                fprintf(stderr, "VIOLATION: instantiation failed without a message (sequence %ld)\n", k);
            }
            continue;
        }
        instantiated++;
        const int n_calls = 1 + below(MAX_CALLS);
        for (int c = 0; c < n_calls; c++) {
            current_call = c;
            random_call(&r);
        }
        for (int s = 0; s < SLOTS; s++) h_free_state(&r.inst, &r.slots[s]);
        free(r.buffer);
        h_free(&r.inst);
    }
    alarm(0);
    lib_close(&lib);
    printf("sequences %ld\ninstantiated %ld\ncalls %ld\nok %ld\nwarning %ld\ndiscard %ld\nerror %ld\nfatal %ld\n"
           "steps_ok %ld\nrestores_ok %ld\ndeserialized_ok %ld\nenum_round_trips %ld\nenum_int32_refused %ld\n"
           "me_sequences %ld\nme_steps_ok %ld\nme_events_ok %ld\nviolations %ld\npeak_rss_kb %ld\ncpu_s %.3f\n",
           n, instantiated, calls, by_status[0], by_status[1], by_status[2], by_status[3], by_status[4], steps_ok,
           restores_ok, deserialized_ok, enum_round_trips, enum_int32_refused, me_sequences, me_steps_ok,
           me_events_ok, violations, peak_rss_kb(), cpu_seconds());
    return violations ? 1 : 0;
}
