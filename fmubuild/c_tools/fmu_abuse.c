/* Part of the abuse matrix (tests/test_fmu_abuse.py) in C, for the platforms where Python cannot
 * load the FMU: the Windows build under wine, the aarch64 build under qemu-user.
 *
 *   fmu_abuse LIBRARY VERSION TOKEN RESOURCE CASES
 *
 * CASES, one directive per line (doubles as the 16 hex digits of their IEEE bits, so that no
 * C library's number parsing stands between the test and the FMU):
 *   input VR AMPLITUDE          a Real input, driven by AMPLITUDE sin(7 t + k) (k: its order)
 *   output VR                   a Real output, compared with a fresh instance's
 *   null                        NULL arrays to every getter and setter; NULL state, size and
 *                               buffer arguments; then 5 good steps
 *   step H WORDS                after 10 steps, doStep(t, H) is refused with WORDS in its message
 *   point T WORDS               after 3 steps, doStep(T, 1 ms) is refused with WORDS
 *   dump FILE                   after 30 steps, the serialized state is written to FILE
 *   state FILE WORDS            deserializing FILE's bytes is refused with WORDS, no state made
 * After each refusal the instance steps on exactly as a fresh one that got only the good calls
 * (outputs bit for bit equal, finite). Every Error must come with a logged message. Prints
 * "checked N" and one "FAIL ..." line per failure; exit 0 when none failed, 1 otherwise. */
#define _POSIX_C_SOURCE 200809L
#include <inttypes.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi_host.h"

enum { MAX_VARS = 64, MAX_STEPS = 40 };
static const double H = 1e-3;

static FmuLib lib;
static const char *token, *resource;
static unsigned inputs[MAX_VARS], outputs[MAX_VARS];
static double amplitudes[MAX_VARS];
static int n_inputs, n_outputs;
static long checked, failures;

static void fail(const char *what, const char *detail) {
    failures++;
    printf("FAIL %s: %s\n", what, detail);
}

static double hex_double(const char *text) {
    const uint64_t bits = strtoull(text, NULL, 16);
    double x;
    memcpy(&x, &bits, sizeof(x));
    return x;
}

static int fresh(Inst *inst) {
    if (inst_new(inst, &lib, "abuse", token, resource, false, true) != 0) return -1;
    if (h_setup(inst, 0.0) > H_WARNING || h_enter_init(inst) > H_WARNING || h_exit_init(inst) > H_WARNING) return -1;
    return 0;
}

/* n good steps from step k0, with the outputs after each into out[k][...] (out may be NULL). */
static int drive(Inst *inst, int k0, int n, double out[][MAX_VARS]) {
    for (int k = k0; k < k0 + n; k++) {
        const double t = k * H;
        for (int i = 0; i < n_inputs; i++) {
            const double u = amplitudes[i] * sin(7.0 * t + i);
            if (h_set_real(inst, &inputs[i], 1, &u, 1) != H_OK) return -1;
        }
        if (h_do_step(inst, t, H) > H_WARNING) return -1;
        double y[MAX_VARS] = {0}; /* whole rows are compared: no undefined tail */
        if (n_outputs && h_get_real(inst, outputs, (size_t)n_outputs, y, (size_t)n_outputs) != H_OK) return -1;
        for (int i = 0; i < n_outputs; i++)
            if (!isfinite(y[i])) return -1;
        if (out) memcpy(out[k - k0], y, sizeof(y));
    }
    return 0;
}

/* The status is Error and a message containing words was logged by this call. */
static void expect_refused(Inst *inst, const char *what, int status, long messages_before, const char *words) {
    checked++;
    char detail[1024];
    if (status != H_ERROR) {
        snprintf(detail, sizeof(detail), "status %d, not Error (last message: %s)", status, inst->last_message);
        fail(what, detail);
    } else if (inst->messages == messages_before) {
        fail(what, "refused without a message");
    } else if (!strstr(inst->last_message, words)) {
        snprintf(detail, sizeof(detail), "message \"%s\" does not say \"%s\"", inst->last_message, words);
        fail(what, detail);
    }
}

/* inst, after its bad calls at step k0, steps on as a fresh instance does from k0. */
static void expect_unchanged(Inst *inst, const char *what, int k0, int n) {
    static double got[MAX_STEPS][MAX_VARS], want[MAX_STEPS][MAX_VARS];
    Inst ref;
    checked++;
    if (fresh(&ref) != 0 || drive(&ref, 0, k0, NULL) != 0 || drive(&ref, k0, n, want) != 0) {
        fail(what, "the reference instance did not run");
    } else if (drive(inst, k0, n, got) != 0) {
        fail(what, "the instance did not run on after the refused call");
    } else if (memcmp(got, want, sizeof(got[0]) * (size_t)n) != 0) {
        fail(what, "the instance runs on differently from a fresh one");
    }
    h_free(&ref);
}

/* The call, then its check (the message count taken before it). */
#define REFUSED(what, call, words)                                    \
    do {                                                              \
        const long before_ = inst.messages;                           \
        const int status_ = (call);                                   \
        expect_refused(&inst, (what), status_, before_, (words));     \
    } while (0)

static void null_arguments(void) {
    Inst inst;
    if (fresh(&inst) != 0) {
        fail("null", "instantiation failed");
        return;
    }
    const char *words = "NULL array for 3 value references";
    const int v2 = lib.version == 2;
    /* a getter and a setter of one type, FMI 2 or FMI 3 */
#define NULL_PAIR(type, get2, set2, get3, set3)                                                              \
    REFUSED("get " type " NULL", v2 ? lib.get2(inst.c, NULL, 3, NULL) : lib.get3(inst.c, NULL, 3, NULL, 3), words); \
    REFUSED("set " type " NULL", v2 ? lib.set2(inst.c, NULL, 3, NULL) : lib.set3(inst.c, NULL, 3, NULL, 3), words)
    NULL_PAIR("real", get_real2, set_real2, get_real3, set_real3);
    NULL_PAIR("int", get_int2, set_int2, get_int3, set_int3);
    NULL_PAIR("bool", get_bool2, set_bool2, get_bool3, set_bool3);
    NULL_PAIR("string", get_string2, set_string2, get_string3, set_string3);
#undef NULL_PAIR
    if (!v2) {
        REFUSED("get int64 NULL", lib.get_int64_3(inst.c, NULL, 3, NULL, 3), words);
        REFUSED("set int64 NULL", lib.set_int64_3(inst.c, NULL, 3, NULL, 3), words);
    }
    const char *no_state = "FMU state argument is NULL";
    REFUSED("get state into NULL", h_get_state(&inst, NULL), no_state);
    REFUSED("set NULL state", h_set_state(&inst, NULL), no_state);
    size_t size = 0;
    REFUSED("size of NULL state", h_state_size(&inst, NULL, &size), no_state);
    void *state = NULL;
    REFUSED("deserialize NULL buffer", h_deserialize(&inst, NULL, 10, &state), "NULL buffer");
    if (h_get_state(&inst, &state) != H_OK) {
        fail("null", "getFMUState failed");
    } else {
        REFUSED("serialize into NULL", h_serialize(&inst, state, NULL, 1000000), "buffer argument is NULL");
        REFUSED("size into NULL", h_state_size(&inst, state, NULL), "size argument is NULL");
        checked++;
        void *none = NULL;
        if (h_free_state(&inst, &state) != H_OK || h_free_state(&inst, &none) != H_OK)
            fail("free state", "freeing a state (or nothing) is not OK");
    }
    expect_unchanged(&inst, "null", 0, 5);
    h_free(&inst);
}

static void bad_step(int k0, double t, double h, const char *what, const char *words) {
    Inst inst;
    if (fresh(&inst) != 0 || drive(&inst, 0, k0, NULL) != 0) {
        fail(what, "the instance did not run");
        h_free(&inst);
        return;
    }
    const long before = inst.messages;
    expect_refused(&inst, what, h_do_step(&inst, t, h), before, words);
    expect_unchanged(&inst, what, k0, 10);
    h_free(&inst);
}

static char *read_file(const char *path, size_t *size) {
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    char *data = NULL;
    size_t n = 0, capacity = 0;
    int ch;
    while ((ch = fgetc(f)) != EOF) {
        if (n == capacity) {
            capacity = capacity ? 2 * capacity : 4096;
            char *grown = realloc(data, capacity);
            if (!grown) {
                free(data);
                fclose(f);
                return NULL;
            }
            data = grown;
        }
        data[n++] = (char)ch;
    }
    fclose(f);
    *size = n;
    return data ? data : calloc(1, 1); /* an empty file is an empty state */
}

static void dump_state(const char *path) {
    Inst inst;
    void *state = NULL;
    size_t size = 0;
    checked++;
    if (fresh(&inst) != 0 || drive(&inst, 0, 30, NULL) != 0 || h_get_state(&inst, &state) != H_OK ||
        h_state_size(&inst, state, &size) != H_OK) {
        fail("dump", "no state to serialize");
        h_free(&inst);
        return;
    }
    char *buffer = malloc(size);
    FILE *f = fopen(path, "wb");
    if (!buffer || !f || h_serialize(&inst, state, buffer, size) != H_OK || fwrite(buffer, 1, size, f) != size)
        fail("dump", path);
    if (f) fclose(f);
    free(buffer);
    h_free_state(&inst, &state);
    h_free(&inst);
}

/* One instance takes every crafted state in turn (each refused) and then steps on unchanged. */
static Inst crafted;
static int crafted_ready;

static void crafted_state(const char *path, const char *words) {
    if (!crafted_ready) {
        if (fresh(&crafted) != 0 || drive(&crafted, 0, 10, NULL) != 0) {
            fail("state", "the instance did not run");
            return;
        }
        crafted_ready = 1;
    }
    size_t size = 0;
    char *data = read_file(path, &size);
    if (!data) {
        fail("state", path);
        return;
    }
    void *state = NULL;
    const long before = crafted.messages;
    char what[1100];
    snprintf(what, sizeof(what), "state %s", path);
    expect_refused(&crafted, what, h_deserialize(&crafted, data, size, &state), before, words);
    if (state) {
        fail(what, "a refused state was returned");
        h_free_state(&crafted, &state);
    }
    free(data);
}

int main(int argc, char **argv) {
    if (argc != 6) {
        fprintf(stderr, "usage: %s LIBRARY VERSION TOKEN RESOURCE CASES\n", argv[0]);
        return 2;
    }
    char err[1024];
    if (lib_load(&lib, argv[1], atoi(argv[2]), err, sizeof(err)) != 0) {
        fprintf(stderr, "%s\n", err);
        return 2;
    }
    token = argv[3];
    resource = strcmp(argv[4], "-") == 0 ? NULL : argv[4];
    FILE *f = fopen(argv[5], "r");
    if (!f) {
        perror(argv[5]);
        return 2;
    }
    char line[4096];
    while (fgets(line, sizeof(line), f)) {
        line[strcspn(line, "\r\n")] = '\0';
        char word[16], a[1024];
        int rest = 0;
        if (sscanf(line, "%15s %1023s %n", word, a, &rest) < 1) continue;
        const char *words = rest ? line + rest : "";
        if (strcmp(word, "input") == 0 && n_inputs < MAX_VARS) {
            inputs[n_inputs] = (unsigned)strtoul(a, NULL, 10);
            amplitudes[n_inputs++] = hex_double(words);
        } else if (strcmp(word, "output") == 0 && n_outputs < MAX_VARS) {
            outputs[n_outputs++] = (unsigned)strtoul(a, NULL, 10);
        } else if (strcmp(word, "null") == 0) {
            null_arguments();
        } else if (strcmp(word, "step") == 0) {
            bad_step(10, 10 * H, hex_double(a), line, words);
        } else if (strcmp(word, "point") == 0) {
            bad_step(3, hex_double(a), H, line, words);
        } else if (strcmp(word, "dump") == 0) {
            dump_state(a);
        } else if (strcmp(word, "state") == 0) {
            crafted_state(a, words);
        } else {
            fprintf(stderr, "%s: cannot read \"%s\"\n", argv[5], line);
            return 2;
        }
    }
    fclose(f);
    if (crafted_ready) {
        expect_unchanged(&crafted, "after the crafted states", 10, 20);
        h_free(&crafted);
    }
    printf("checked %ld\nfailures %ld\n", checked, failures);
    lib_close(&lib);
    return failures ? 1 : 0;
}
