/* BoomController: the discrete controller state (sizes from the design, see model_variables.h). */
#ifndef MODEL_H
#define MODEL_H


/* The friction compensation of one output: direction of the command with hysteresis. */
typedef struct {
    double filtered;   /* the command after the direction low-pass [m] */
    double extremum;   /* its extremum since the last reversal [m] */
    int direction;     /* +1 rising, -1 falling, 0 not yet known */
    double offset;     /* the compensation added to the command [m] */
} Compensation;

typedef struct {
    double x[MODEL_DIM_n_x];      /* controller state x[k] */
    Compensation fc[MODEL_DIM_n_u]; /* friction compensation per output */
    double u_held[MODEL_DIM_n_u]; /* output of the last sample, held until the next */
    unsigned clamped;             /* outputs held at the clamp at the last sample (bit per output) */
    bool enabled;                 /* the controller ran at the last sample (for the on/off events) */
} ModelState;

#endif
