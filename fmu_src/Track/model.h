/* Track: no continuous state; the loaded profile lives in inst->cache (derived from parameters). */
#ifndef MODEL_H
#define MODEL_H

#define MODEL_N_STATES 0

typedef struct {
    int unused; /* the outputs are a function of time only */
} ModelState;

#endif
