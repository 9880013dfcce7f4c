/* Times one Model Exchange derivative evaluation of an FMU binary without any Python in the way.
 * usage: derivative_harness LIBRARY GUID RESOURCE_URI NX N_CALLS
 * Instantiates for Model Exchange, initializes, enters continuous-time mode, then N_CALLS times
 * sets the time and the states (the initial states, slightly moved) and gets the derivatives.
 * Prints the mean CPU time [us] of one fmi2GetDerivatives and of one fmi2SetTime +
 * fmi2SetContinuousStates + fmi2GetDerivatives. */
#include "bench_host.h"

#include <math.h>
#include <stdlib.h>

enum { MAX_STATES = 256 };

int main(int argc, char **argv) {
    void *lib = open_library(argc, argv, 6, "LIBRARY GUID RESOURCE_URI NX N_CALLS");
    if (!lib) return 2;
    LOAD(fmi2InstantiateTYPE *, fmi2Instantiate)
    LOAD(fmi2SetupExperimentTYPE *, fmi2SetupExperiment)
    LOAD(fmi2EnterInitializationModeTYPE *, fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationModeTYPE *, fmi2ExitInitializationMode)
    LOAD(fmi2NewDiscreteStatesTYPE *, fmi2NewDiscreteStates)
    LOAD(fmi2EnterContinuousTimeModeTYPE *, fmi2EnterContinuousTimeMode)
    LOAD(fmi2GetContinuousStatesTYPE *, fmi2GetContinuousStates)
    LOAD(fmi2SetContinuousStatesTYPE *, fmi2SetContinuousStates)
    LOAD(fmi2GetDerivativesTYPE *, fmi2GetDerivatives)
    LOAD(fmi2SetTimeTYPE *, fmi2SetTime)
    LOAD(fmi2FreeInstanceTYPE *, fmi2FreeInstance)
    const size_t nx = (size_t)atol(argv[4]);
    const long n = atol(argv[5]);
    if (nx > MAX_STATES) return 2;
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("bench", fmi2ModelExchange, argv[2], argv[3], &callbacks, fmi2False, fmi2False);
    if (!c) return 3;
    fmi2EventInfo info;
    if (fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) > fmi2Warning ||
        fmi2EnterInitializationMode(c) > fmi2Warning || fmi2ExitInitializationMode(c) > fmi2Warning ||
        fmi2NewDiscreteStates(c, &info) > fmi2Warning || fmi2EnterContinuousTimeMode(c) > fmi2Warning) return 4;
    double x0[MAX_STATES], x[MAX_STATES], dx[MAX_STATES];
    if (fmi2GetContinuousStates(c, x0, nx) != fmi2OK) return 5;
    double sink = 0.0;
    double start = cpu_seconds();
    for (long k = 0; k < n; k++) {
        if (fmi2GetDerivatives(c, dx, nx) != fmi2OK) return 6;
        sink += dx[k % (long)(nx ? nx : 1)];
    }
    const double get_only = (cpu_seconds() - start) / (double)n * 1e6;
    start = cpu_seconds();
    for (long k = 0; k < n; k++) {
        const double t = 1e-6 * (double)k;
        for (size_t j = 0; j < nx; j++) x[j] = x0[j] + 1e-9 * sin(0.001 * (double)k + (double)j);
        if (fmi2SetTime(c, t) != fmi2OK || fmi2SetContinuousStates(c, x, nx) != fmi2OK ||
            fmi2GetDerivatives(c, dx, nx) != fmi2OK) return 7;
        sink += dx[k % (long)(nx ? nx : 1)];
    }
    const double full = (cpu_seconds() - start) / (double)n * 1e6;
    printf("%zu %.6f %.6f %g\n", nx, get_only, full, sink * 0.0);
    fmi2FreeInstance(c);
    return 0;
}
