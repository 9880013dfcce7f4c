/* What the benchmark harnesses share: a logger that prints, dlsym with a check, CPU time. */
#ifndef BENCH_HOST_H
#define BENCH_HOST_H

#define _POSIX_C_SOURCE 199309L
#include <dlfcn.h>
#include <stdio.h>
#include <time.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    (void)env; (void)category;
    fprintf(stderr, "[%s %d] %s\n", name, (int)status, message);
}

/* The FMU binary argv[1] once argc is `expected`; NULL (after printing why) otherwise. */
static void *open_library(int argc, char **argv, int expected, const char *usage) {
    if (argc != expected) {
        fprintf(stderr, "usage: %s %s\n", argv[0], usage);
        return NULL;
    }
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) fprintf(stderr, "%s\n", dlerror());
    return lib;
}

#define LOAD(T, name)                                              \
    T name = (T)dlsym(lib, #name);                                 \
    if (!name) { fprintf(stderr, "missing %s\n", #name); return 2; }

static double cpu_seconds(void) {
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

#endif
