/* Times fmi2DoStep of an FMU binary without any Python in the way.
 * usage: dostep_harness LIBRARY GUID RESOURCE_URI STEP_S N_STEPS INPUT_VR
 * Prints the mean CPU time of one doStep (with the input INPUT_VR changed every step). */
#include "bench_host.h"

#include <math.h>
#include <stdlib.h>

int main(int argc, char **argv) {
    void *lib = open_library(argc, argv, 7, "LIBRARY GUID RESOURCE_URI STEP_S N_STEPS INPUT_VR");
    if (!lib) return 2;
    LOAD(fmi2InstantiateTYPE *, fmi2Instantiate)
    LOAD(fmi2SetupExperimentTYPE *, fmi2SetupExperiment)
    LOAD(fmi2EnterInitializationModeTYPE *, fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationModeTYPE *, fmi2ExitInitializationMode)
    LOAD(fmi2SetRealTYPE *, fmi2SetReal)
    LOAD(fmi2DoStepTYPE *, fmi2DoStep)
    LOAD(fmi2FreeInstanceTYPE *, fmi2FreeInstance)
    const double h = atof(argv[4]);
    const long n = atol(argv[5]);
    const fmi2ValueReference vr = (fmi2ValueReference)atol(argv[6]);
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("bench", fmi2CoSimulation, argv[2], argv[3], &callbacks, fmi2False, fmi2False);
    if (!c) return 3;
    if (fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) > fmi2Warning ||
        fmi2EnterInitializationMode(c) > fmi2Warning || fmi2ExitInitializationMode(c) > fmi2Warning) return 4;
    double t = 0.0;
    const double start = cpu_seconds();
    for (long k = 0; k < n; k++) {
        const double u = 0.02 * sin(2.0 * 3.141592653589793 * 0.7 * t);
        fmi2SetReal(c, &vr, 1, &u);
        if (fmi2DoStep(c, t, h, fmi2True) > fmi2Warning) return 5;
        t = (double)(k + 1) * h;
    }
    const double elapsed = cpu_seconds() - start;
    printf("%.6f\n", elapsed / (double)n * 1e6);
    fmi2FreeInstance(c);
    return 0;
}
