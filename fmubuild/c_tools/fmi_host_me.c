/* See fmi_host_me.h. */
#define _POSIX_C_SOURCE 200809L
#include "fmi_host_me.h"

#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define LOOKUP_ME(field, name)                                                        \
    do {                                                                              \
        *(void **)(&me->field) = dlsym(lib->dll, name);                               \
        if (!me->field) {                                                             \
            snprintf(err, err_size, "%s is not exported", name);                      \
            return -1;                                                                \
        }                                                                             \
    } while (0)

int me_load(MeLib *me, const FmuLib *lib, char *err, size_t err_size) {
    memset(me, 0, sizeof(*me));
    me->version = lib->version;
    if (lib->version == 2) {
        LOOKUP_ME(set_time2, "fmi2SetTime");
        LOOKUP_ME(set_states2, "fmi2SetContinuousStates");
        LOOKUP_ME(get_states2, "fmi2GetContinuousStates");
        LOOKUP_ME(derivatives2, "fmi2GetDerivatives");
        LOOKUP_ME(indicators2, "fmi2GetEventIndicators");
        LOOKUP_ME(nominals2, "fmi2GetNominalsOfContinuousStates");
        LOOKUP_ME(event_mode2, "fmi2EnterEventMode");
        LOOKUP_ME(new_states2, "fmi2NewDiscreteStates");
        LOOKUP_ME(continuous2, "fmi2EnterContinuousTimeMode");
        LOOKUP_ME(completed2, "fmi2CompletedIntegratorStep");
    } else {
        LOOKUP_ME(instantiate3, "fmi3InstantiateModelExchange");
        LOOKUP_ME(set_time3, "fmi3SetTime");
        LOOKUP_ME(set_states3, "fmi3SetContinuousStates");
        LOOKUP_ME(get_states3, "fmi3GetContinuousStates");
        LOOKUP_ME(derivatives3, "fmi3GetContinuousStateDerivatives");
        LOOKUP_ME(indicators3, "fmi3GetEventIndicators");
        LOOKUP_ME(nominals3, "fmi3GetNominalsOfContinuousStates");
        LOOKUP_ME(event_mode3, "fmi3EnterEventMode");
        LOOKUP_ME(update3, "fmi3UpdateDiscreteStates");
        LOOKUP_ME(continuous3, "fmi3EnterContinuousTimeMode");
        LOOKUP_ME(completed3, "fmi3CompletedIntegratorStep");
    }
    return 0;
}

int inst_new_me(Inst *inst, const FmuLib *lib, const MeLib *me, const char *name, const char *token,
                const char *resource, bool logging_on, bool quiet) {
    inst_prepare(inst, lib, quiet);
    if (lib->version == 2) {
        inst->c = lib->instantiate2(name, fmi2ModelExchange, token, resource, &inst->cb2, fmi2False,
                                    logging_on ? fmi2True : fmi2False);
    } else {
        inst->c = me->instantiate3(name, token, resource, fmi3False, logging_on, inst, host_logger3);
    }
    return inst->c ? 0 : -1;
}

int me_set_time(Inst *inst, const MeLib *me, double t) {
    return me->version == 2 ? me->set_time2(inst->c, t) : me->set_time3(inst->c, t);
}

int me_set_states(Inst *inst, const MeLib *me, const double *x, size_t n) {
    return me->version == 2 ? me->set_states2(inst->c, x, n) : me->set_states3(inst->c, x, n);
}

int me_get_states(Inst *inst, const MeLib *me, double *x, size_t n) {
    return me->version == 2 ? me->get_states2(inst->c, x, n) : me->get_states3(inst->c, x, n);
}

int me_derivatives(Inst *inst, const MeLib *me, double *dx, size_t n) {
    return me->version == 2 ? me->derivatives2(inst->c, dx, n) : me->derivatives3(inst->c, dx, n);
}

int me_indicators(Inst *inst, const MeLib *me, double *z, size_t n) {
    return me->version == 2 ? me->indicators2(inst->c, z, n) : me->indicators3(inst->c, z, n);
}

int me_nominals(Inst *inst, const MeLib *me, double *x, size_t n) {
    return me->version == 2 ? me->nominals2(inst->c, x, n) : me->nominals3(inst->c, x, n);
}

int me_enter_event_mode(Inst *inst, const MeLib *me) {
    return me->version == 2 ? me->event_mode2(inst->c) : me->event_mode3(inst->c);
}

int me_update(Inst *inst, const MeLib *me, MeEvent *event) {
    memset(event, 0, sizeof(*event));
    if (me->version == 2) {
        fmi2EventInfo info;
        memset(&info, 0, sizeof(info));
        const int status = me->new_states2(inst->c, &info);
        event->needs_update = info.newDiscreteStatesNeeded;
        event->terminate = info.terminateSimulation;
        event->next_time_defined = info.nextEventTimeDefined;
        event->next_time = info.nextEventTime;
        return status;
    }
    fmi3Boolean update = fmi3False, terminate = fmi3False, nominals = fmi3False, values = fmi3False, defined = fmi3False;
    double next = 0.0;
    const int status = me->update3(inst->c, &update, &terminate, &nominals, &values, &defined, &next);
    event->needs_update = update;
    event->terminate = terminate;
    event->next_time_defined = defined;
    event->next_time = next;
    return status;
}

int me_enter_continuous(Inst *inst, const MeLib *me) {
    return me->version == 2 ? me->continuous2(inst->c) : me->continuous3(inst->c);
}

int me_completed_step(Inst *inst, const MeLib *me, bool *enter_event_mode) {
    if (me->version == 2) {
        fmi2Boolean enter = fmi2False, terminate = fmi2False;
        const int status = me->completed2(inst->c, fmi2True, &enter, &terminate);
        *enter_event_mode = enter;
        return status;
    }
    fmi3Boolean enter = fmi3False, terminate = fmi3False;
    const int status = me->completed3(inst->c, fmi3True, &enter, &terminate);
    *enter_event_mode = enter;
    return status;
}
