/* Model Exchange calls for the C tools (fmu_fuzz): an FMU of either version instantiated for
 * Model Exchange and its calls, on top of fmi_host.h (same Inst, same message counting). */
#ifndef FMI_HOST_ME_H
#define FMI_HOST_ME_H

#include "fmi_host.h"

typedef struct {
    int version;
    fmi2SetTimeTYPE *set_time2;
    fmi2SetContinuousStatesTYPE *set_states2;
    fmi2GetContinuousStatesTYPE *get_states2;
    fmi2GetDerivativesTYPE *derivatives2;
    fmi2GetEventIndicatorsTYPE *indicators2;
    fmi2GetNominalsOfContinuousStatesTYPE *nominals2;
    fmi2EnterEventModeTYPE *event_mode2;
    fmi2NewDiscreteStatesTYPE *new_states2;
    fmi2EnterContinuousTimeModeTYPE *continuous2;
    fmi2CompletedIntegratorStepTYPE *completed2;
    fmi3InstantiateModelExchangeTYPE *instantiate3;
    fmi3SetTimeTYPE *set_time3;
    fmi3SetContinuousStatesTYPE *set_states3;
    fmi3GetContinuousStatesTYPE *get_states3;
    fmi3GetContinuousStateDerivativesTYPE *derivatives3;
    fmi3GetEventIndicatorsTYPE *indicators3;
    fmi3GetNominalsOfContinuousStatesTYPE *nominals3;
    fmi3EnterEventModeTYPE *event_mode3;
    fmi3UpdateDiscreteStatesTYPE *update3;
    fmi3EnterContinuousTimeModeTYPE *continuous3;
    fmi3CompletedIntegratorStepTYPE *completed3;
} MeLib;

/* Look up the Model Exchange functions in lib's binary; 0, or -1 with the reason in err. */
int me_load(MeLib *me, const FmuLib *lib, char *err, size_t err_size);
/* inst_new for Model Exchange. */
int inst_new_me(Inst *inst, const FmuLib *lib, const MeLib *me, const char *name, const char *token,
                const char *resource, bool logging_on, bool quiet);

typedef struct {
    bool needs_update, terminate, next_time_defined;
    double next_time;
} MeEvent;

int me_set_time(Inst *inst, const MeLib *me, double t);
int me_set_states(Inst *inst, const MeLib *me, const double *x, size_t n);
int me_get_states(Inst *inst, const MeLib *me, double *x, size_t n);
int me_derivatives(Inst *inst, const MeLib *me, double *dx, size_t n);
int me_indicators(Inst *inst, const MeLib *me, double *z, size_t n);
int me_nominals(Inst *inst, const MeLib *me, double *x, size_t n);
int me_enter_event_mode(Inst *inst, const MeLib *me);
int me_update(Inst *inst, const MeLib *me, MeEvent *event);
int me_enter_continuous(Inst *inst, const MeLib *me);
int me_completed_step(Inst *inst, const MeLib *me, bool *enter_event_mode);

#endif
