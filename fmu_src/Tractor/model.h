/* Tractor: internal state beyond the FMI variables (see model.c). */
#ifndef MODEL_H
#define MODEL_H

/* Continuous states: 0..4 bounce z, pitch theta, roll phi, fore-aft x, yaw psi; 5..9 their rates;
 * 10..13 the enveloped ground elevation under the fl, fr, rl, rr wheels. */

/* Geometry derived from the (fixed) parameters once, at initialisation, and event flags. */
typedef struct {
    double x[4], y[4];   /* wheel positions relative to the centre of gravity */
    double k[4], c[4];   /* vertical tyre stiffness and damping */
    double load[4];      /* static wheel load [N] */
    double k_yaw, c_yaw; /* yaw stiffness and damping from the lateral and longitudinal tyres */
    unsigned lifted;     /* wheels off the ground at the last step's end (bit i: wheel i) */
} ModelState;

#endif
