/* Tractor: internal state beyond the FMI variables (see model.c). */
#ifndef MODEL_H
#define MODEL_H

/* Continuous states: 0..4 bounce z, pitch theta, roll phi, fore-aft x, yaw psi; 5..9 their rates;
 * 10..13 the enveloped ground elevation under the fl, fr, rl, rr wheels. */
#define MODEL_N_STATES 14

typedef struct {
    int unused; /* everything derived is cheap enough to compute per call */
} ModelState;

#endif
