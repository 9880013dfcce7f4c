/* Runs one FMU or a system of FMUs (FMI 2 and/or 3) from a small text configuration, with no
 * Python in the process: for valgrind's memcheck of the closed loop and the 24 h runs.
 *
 *   fmu_harness CONFIG
 *
 * CONFIG, one directive per line ('#' starts a comment):
 *   fmu ID VERSION LIBRARY TOKEN RESOURCE    RESOURCE: FMI 2 URI, FMI 3 path ending in '/', or -
 *   param ID real|int|enum|bool VR VALUE     set in initialization mode (enum: an Enumeration,
 *                                            by its value; FMI 2 Integer, FMI 3 Int64 access)
 *   connect FROM_ID FROM_VR TO_ID TO_VR      Real output to Real input, before each step of TO_ID
 *   sine ID VR AMPLITUDE FREQUENCY_HZ        an input driven by AMPLITUDE sin(2 pi f k h) at step k
 *                                            (from the step count: the same inputs on either clock)
 *   output ID VR                             a Real printed at the end
 *   run STEP N_STEPS multiply|accumulate [START]   the host clock: start + k h, or t += h
 *   states EVERY                             every EVERY steps, each FMU's state is taken,
 *                                            serialized, deserialized and set again
 *   finish reset                             after the run: terminate, reset, initialize again
 *                                            and run 100 more steps (exercises reset)
 *   progress EVERY                           a progress line on stderr every EVERY steps
 *   record EVERY                             every EVERY steps a line "sample STEPS V1 V2 ..." of
 *                                            the outputs (the runs of the platforms compared)
 * FMUs step in the order declared (Gauss-Seidel). Prints "key value" lines: steps, time_s,
 * cpu_s, peak_rss_kb, output ID VR VALUE. Exit 0, or 2 with the FMU's message on a failure.
 * Built natively, for Windows (run under wine) and for aarch64 (under qemu-user) alike. */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi_host.h"

enum { MAX_FMUS = 8, MAX_LINKS = 64, MAX_PARAMS = 256 };

typedef struct { int fmu; char kind; unsigned vr; double value; long long integer; } Param;
typedef struct { int from, to; unsigned from_vr, to_vr; } Link;
typedef struct { int fmu; unsigned vr; double amplitude, frequency; } Sine;
typedef struct { int fmu; unsigned vr; } Output;

typedef struct {
    int n_fmus;
    char ids[MAX_FMUS][64];
    int versions[MAX_FMUS];
    char libraries[MAX_FMUS][1024], tokens[MAX_FMUS][128], resources[MAX_FMUS][1024];
    Param params[MAX_PARAMS];
    int n_params;
    Link links[MAX_LINKS];
    int n_links;
    Sine sines[MAX_LINKS];
    int n_sines;
    Output outputs[MAX_LINKS];
    int n_outputs;
    double step, start;
    long n_steps;
    int accumulate;
    long states_every, progress_every, record_every;
    int finish_reset;
} Config;

static int fmu_index(const Config *cfg, const char *id) {
    for (int i = 0; i < cfg->n_fmus; i++)
        if (strcmp(cfg->ids[i], id) == 0) return i;
    fprintf(stderr, "config: unknown FMU id %s\n", id);
    exit(2);
}

static void read_config(const char *path, Config *cfg) {
    FILE *f = fopen(path, "r");
    if (!f) {
        perror(path);
        exit(2);
    }
    memset(cfg, 0, sizeof(*cfg));
    char line[4096];
    int n = 0;
    while (fgets(line, sizeof(line), f)) {
        n++;
        char *hash = strchr(line, '#');
        if (hash) *hash = '\0';
        char word[32], a[1024], b[1024], c[1024], d[1024], e[1024];
        const int k = sscanf(line, "%31s %1023s %1023s %1023s %1023s %1023s", word, a, b, c, d, e);
        if (k <= 0) continue;
        if (strcmp(word, "fmu") == 0 && k == 6 && cfg->n_fmus < MAX_FMUS) {
            const int i = cfg->n_fmus++;
            copy_text(cfg->ids[i], sizeof(cfg->ids[i]), a);
            cfg->versions[i] = atoi(b);
            copy_text(cfg->libraries[i], sizeof(cfg->libraries[i]), c);
            copy_text(cfg->tokens[i], sizeof(cfg->tokens[i]), d);
            copy_text(cfg->resources[i], sizeof(cfg->resources[i]), e);
        } else if (strcmp(word, "param") == 0 && k == 5 && cfg->n_params < MAX_PARAMS) {
            Param q = {fmu_index(cfg, a), b[0], (unsigned)strtoul(c, NULL, 10), strtod(d, NULL), 0};
            const bool integer = strcmp(b, "int") == 0 || strcmp(b, "enum") == 0;
            if (!integer && strcmp(b, "real") != 0 && strcmp(b, "bool") != 0) {
                fprintf(stderr, "config %s:%d: a parameter is real, int, enum or bool, not %s\n", path, n, b);
                exit(2);
            }
            if (integer) { /* the whole value, not through a double (an Int64 may exceed 2^53) */
                char *end;
                q.integer = strtoll(d, &end, 10);
                const bool int32 = b[0] == 'i' || cfg->versions[q.fmu] == 2; /* FMI 2 has no Int64 */
                if (*end != '\0' || (int32 && (q.integer < INT32_MIN || q.integer > INT32_MAX))) {
                    fprintf(stderr, "config %s:%d: %s is not a value of an %s parameter\n", path, n, d, b);
                    exit(2);
                }
            }
            cfg->params[cfg->n_params++] = q;
        } else if (strcmp(word, "connect") == 0 && k == 5 && cfg->n_links < MAX_LINKS) {
            cfg->links[cfg->n_links++] = (Link){fmu_index(cfg, a), fmu_index(cfg, c), (unsigned)strtoul(b, NULL, 10),
                                                (unsigned)strtoul(d, NULL, 10)};
        } else if (strcmp(word, "sine") == 0 && k == 5 && cfg->n_sines < MAX_LINKS) {
            cfg->sines[cfg->n_sines++] = (Sine){fmu_index(cfg, a), (unsigned)strtoul(b, NULL, 10), strtod(c, NULL),
                                                strtod(d, NULL)};
        } else if (strcmp(word, "output") == 0 && k == 3 && cfg->n_outputs < MAX_LINKS) {
            cfg->outputs[cfg->n_outputs++] = (Output){fmu_index(cfg, a), (unsigned)strtoul(b, NULL, 10)};
        } else if (strcmp(word, "run") == 0 && k >= 4) {
            cfg->step = strtod(a, NULL);
            cfg->n_steps = strtol(b, NULL, 10);
            cfg->accumulate = strcmp(c, "accumulate") == 0;
            cfg->start = k >= 5 ? strtod(d, NULL) : 0.0;
        } else if (strcmp(word, "states") == 0 && k == 2) {
            cfg->states_every = strtol(a, NULL, 10);
        } else if (strcmp(word, "progress") == 0 && k == 2) {
            cfg->progress_every = strtol(a, NULL, 10);
        } else if (strcmp(word, "record") == 0 && k == 2) {
            cfg->record_every = strtol(a, NULL, 10);
        } else if (strcmp(word, "finish") == 0 && k == 2) {
            cfg->finish_reset = strcmp(a, "reset") == 0;
        } else {
            fprintf(stderr, "config %s:%d: cannot read this line\n", path, n);
            exit(2);
        }
    }
    fclose(f);
}

static FmuLib libs[MAX_FMUS];
static Inst insts[MAX_FMUS];
static Config cfg;

static void fail(int i, const char *what, int status) {
    fprintf(stderr, "%s: %s returned %d: %s\n", cfg.ids[i], what, status, insts[i].last_message);
    exit(2);
}

#define CHECK(i, call, what)                                   \
    do {                                                       \
        const int s_ = (call);                                 \
        if (s_ != H_OK && s_ != H_WARNING) fail(i, what, s_);  \
    } while (0)

static void initialize(int i) {
    Inst *inst = &insts[i];
    CHECK(i, h_setup(inst, cfg.start), "setup");
    CHECK(i, h_enter_init(inst), "enterInitializationMode");
    for (int p = 0; p < cfg.n_params; p++) {
        const Param *q = &cfg.params[p];
        if (q->fmu != i) continue;
        if (q->kind == 'r') {
            CHECK(i, h_set_real(inst, &q->vr, 1, &q->value, 1), "set parameter");
        } else if (q->kind == 'i') {
            const int32_t v = (int32_t)q->integer; /* in range: read_config */
            CHECK(i, h_set_int(inst, &q->vr, 1, &v, 1), "set parameter");
        } else if (q->kind == 'e') {
            const int64_t v = q->integer;
            CHECK(i, h_set_enum(inst, &q->vr, 1, &v, 1), "set parameter");
        } else {
            const bool v = q->value != 0.0;
            CHECK(i, h_set_bool(inst, &q->vr, 1, &v, 1), "set parameter");
        }
    }
    CHECK(i, h_exit_init(inst), "exitInitializationMode");
}

/* Take the state, serialize it, deserialize and set the copy: the run must go on unchanged. */
static void state_round_trip(int i) {
    Inst *inst = &insts[i];
    void *state = NULL, *copy = NULL;
    size_t size = 0;
    CHECK(i, h_get_state(inst, &state), "getFMUState");
    CHECK(i, h_state_size(inst, state, &size), "serializedFMUStateSize");
    char *buffer = malloc(size);
    if (!buffer) exit(3);
    CHECK(i, h_serialize(inst, state, buffer, size), "serializeFMUState");
    CHECK(i, h_deserialize(inst, buffer, size, &copy), "deserializeFMUState");
    CHECK(i, h_set_state(inst, copy), "setFMUState");
    free(buffer);
    CHECK(i, h_free_state(inst, &state), "freeFMUState");
    CHECK(i, h_free_state(inst, &copy), "freeFMUState");
}

static void step_all(double t, double h, double t_inputs) {
    for (int i = 0; i < cfg.n_fmus; i++) {
        for (int l = 0; l < cfg.n_links; l++) {
            const Link *link = &cfg.links[l];
            if (link->to != i) continue;
            double value;
            CHECK(link->from, h_get_real(&insts[link->from], &link->from_vr, 1, &value, 1), "get output");
            CHECK(i, h_set_real(&insts[i], &link->to_vr, 1, &value, 1), "set input");
        }
        for (int s = 0; s < cfg.n_sines; s++) {
            const Sine *sine = &cfg.sines[s];
            if (sine->fmu != i) continue;
            const double value = sine->amplitude * sin(2.0 * 3.14159265358979323846 * sine->frequency * t_inputs);
            CHECK(i, h_set_real(&insts[i], &sine->vr, 1, &value, 1), "set input");
        }
        CHECK(i, h_do_step(&insts[i], t, h), "doStep");
    }
}

static void record(long steps) {
    printf("sample %ld", steps);
    for (int o = 0; o < cfg.n_outputs; o++) {
        double value;
        CHECK(cfg.outputs[o].fmu, h_get_real(&insts[cfg.outputs[o].fmu], &cfg.outputs[o].vr, 1, &value, 1), "get");
        printf(" %.17g", value);
    }
    printf("\n");
}

static double run(long n_steps) {
    double t_acc = cfg.start, t = cfg.start;
    for (long k = 0; k < n_steps; k++) {
        t = cfg.accumulate ? t_acc : cfg.start + (double)k * cfg.step;
        step_all(t, cfg.step, (double)k * cfg.step);
        t_acc += cfg.step;
        if (cfg.record_every > 0 && (k + 1) % cfg.record_every == 0) record(k + 1);
        if (cfg.states_every > 0 && (k + 1) % cfg.states_every == 0)
            for (int i = 0; i < cfg.n_fmus; i++) state_round_trip(i);
        if (cfg.progress_every > 0 && (k + 1) % cfg.progress_every == 0)
            fprintf(stderr, "progress %ld steps, t = %.3f s, cpu %.1f s, peak rss %ld kB\n", k + 1, t + cfg.step,
                    cpu_seconds(), peak_rss_kb());
    }
    return cfg.accumulate ? t_acc : cfg.start + (double)n_steps * cfg.step;
}

int main(int argc, char **argv) {
    if (argc != 2) {
        fprintf(stderr, "usage: %s CONFIG\n", argv[0]);
        return 2;
    }
    read_config(argv[1], &cfg);
    if (cfg.n_fmus == 0 || !(cfg.step > 0.0)) {
        fprintf(stderr, "config: needs fmu and run lines\n");
        return 2;
    }
    for (int i = 0; i < cfg.n_fmus; i++) {
        char err[1024];
        if (lib_load(&libs[i], cfg.libraries[i], cfg.versions[i], err, sizeof(err)) != 0) {
            fprintf(stderr, "%s\n", err);
            return 2;
        }
        const char *resource = strcmp(cfg.resources[i], "-") == 0 ? NULL : cfg.resources[i];
        if (inst_new(&insts[i], &libs[i], cfg.ids[i], cfg.tokens[i], resource, false, false) != 0) {
            fprintf(stderr, "%s: instantiation failed: %s\n", cfg.ids[i], insts[i].last_message);
            return 2;
        }
        initialize(i);
    }
    const double end = run(cfg.n_steps);
    for (int i = 0; i < cfg.n_fmus; i++) CHECK(i, h_terminate(&insts[i]), "terminate");
    printf("steps %ld\ntime_s %.17g\n", cfg.n_steps, end);
    for (int o = 0; o < cfg.n_outputs; o++) {
        double value;
        CHECK(cfg.outputs[o].fmu, h_get_real(&insts[cfg.outputs[o].fmu], &cfg.outputs[o].vr, 1, &value, 1), "get");
        printf("output %s %u %.17g\n", cfg.ids[cfg.outputs[o].fmu], cfg.outputs[o].vr, value);
    }
    if (cfg.finish_reset) {
        for (int i = 0; i < cfg.n_fmus; i++) {
            CHECK(i, h_reset(&insts[i]), "reset");
            initialize(i);
        }
        run(100);
        for (int i = 0; i < cfg.n_fmus; i++) CHECK(i, h_terminate(&insts[i]), "terminate");
    }
    printf("cpu_s %.3f\npeak_rss_kb %ld\n", cpu_seconds(), peak_rss_kb());
    for (int i = 0; i < cfg.n_fmus; i++) {
        h_free(&insts[i]);
        lib_close(&libs[i]);
    }
    return 0;
}
