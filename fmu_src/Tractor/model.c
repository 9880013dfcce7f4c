/* Tractor equations: rigid body on four tyres, slope-induced longitudinal forces. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "fmu_core.h"

enum { Z, PITCH, ROLL, X, YAW, RATES = 5, ENVELOPE = 10 };
enum { FL, FR, RL, RR };

static void geometry(const ModelVariables *p, ModelState *g) {
    const double b = p->wheelbase - p->a_front, half = 0.5 * p->track_width;
    const double front_load = p->mass * p->gravity * b / p->wheelbase / 2.0;
    const double rear_load = p->mass * p->gravity * p->a_front / p->wheelbase / 2.0;
    const double xs[4] = {p->a_front, p->a_front, -b, -b}, ys[4] = {half, -half, half, -half};
    for (int i = 0; i < 4; i++) {
        g->x[i] = xs[i];
        g->y[i] = ys[i];
        g->k[i] = i < RL ? p->k_front : p->k_rear;
        g->c[i] = i < RL ? p->c_front : p->c_rear;
        g->load[i] = i < RL ? front_load : rear_load;
    }
    g->k_yaw = 2.0 * p->k_lat * (p->a_front * p->a_front + b * b) + 4.0 * p->k_long * half * half;
    g->c_yaw = 2.0 * p->c_lat * (p->a_front * p->a_front + b * b) + 4.0 * p->c_long * half * half;
}

static void road(const ModelVariables *p, double z[4]) {
    z[FL] = p->z_fl;
    z[FR] = p->z_fr;
    z[RL] = p->z_rl;
    z[RR] = p->z_rr;
}

/* The state derivatives; bit i of *lifted is set when wheel i has lifted off the ground, and
 * wheel_contact[i] (may be NULL) is its vertical force plus its static load (negative: lifted off). */
static void evaluate(const Instance *inst, const double x[], double dxdt[], unsigned *lifted, double *wheel_contact) {
    const ModelVariables *p = &inst->d.v;
    const ModelState *g = &inst->d.s;
    double ground[4];
    road(p, ground);
    double q[5] = {0.0, 0.0, 0.0, 0.0, 0.0}; /* generalized forces on z, pitch, roll, x, yaw */
    *lifted = 0;
    for (int i = 0; i < 4; i++) {
        const double slope = (ground[i] - x[ENVELOPE + i]) / p->envelope_length;
        const double envelope_rate = p->speed * slope;
        dxdt[ENVELOPE + i] = envelope_rate;
        /* body point above wheel i: z - x_i theta + y_i phi */
        const double height = x[Z] - g->x[i] * x[PITCH] + g->y[i] * x[ROLL];
        const double rate = x[RATES + Z] - g->x[i] * x[RATES + PITCH] + g->y[i] * x[RATES + ROLL];
        double vertical = g->k[i] * (x[ENVELOPE + i] - height) + g->c[i] * (envelope_rate - rate);
        if (wheel_contact) wheel_contact[i] = vertical + g->load[i];
        if (vertical < -g->load[i]) { /* the tyre lifts off: no pull */
            vertical = -g->load[i];
            *lifted |= 1u << i;
        }
        /* climbing a slope, the contact force tilts backwards */
        const double longitudinal = -(g->load[i] + vertical) * slope;
        q[Z] += vertical;
        q[PITCH] += -g->x[i] * vertical - p->h_cg * longitudinal;
        q[ROLL] += g->y[i] * vertical;
        q[X] += longitudinal;
        q[YAW] += -g->y[i] * longitudinal;
    }
    /* longitudinal tyre deflection at the contact points, h_cg below the centre of gravity */
    const double contact = x[X] - p->h_cg * x[PITCH], contact_rate = x[RATES + X] - p->h_cg * x[RATES + PITCH];
    const double tyre_force = -4.0 * (p->k_long * contact + p->c_long * contact_rate);
    q[X] += tyre_force;
    q[PITCH] += -p->h_cg * tyre_force;
    q[YAW] -= g->k_yaw * x[YAW] + g->c_yaw * x[RATES + YAW];
    const double inertia[5] = {p->mass, p->I_pitch, p->I_roll, p->mass, p->I_yaw};
    for (int j = 0; j < 5; j++) {
        dxdt[j] = x[RATES + j];
        dxdt[RATES + j] = q[j] / inertia[j];
    }
}

static void derivatives(const Instance *inst, double t, const double x[], double dxdt[]) {
    (void)t;
    unsigned lifted;
    evaluate(inst, x, dxdt, &lifted, NULL);
}

static double max_step(const Instance *inst) { return inst->d.v.solver_step; }

/* Start in static equilibrium on the ground under the wheels (no start-up transient). */
static FmuStatus initialize(Instance *inst) {
    const ModelVariables *p = &inst->d.v;
    if (p->a_front >= p->wheelbase) {
        fmu_error(inst, "a_front = %g m must be shorter than the wheelbase = %g m", p->a_front, p->wheelbase);
        return FMU_ERROR;
    }
    ModelState *g = &inst->d.s;
    geometry(p, g);
    double ground[4];
    road(p, ground);
    /* K q = f for q = (z, theta, phi) with wheel heights z - x_i theta + y_i phi */
    double K[3][3] = {{0}}, f[3] = {0};
    for (int i = 0; i < 4; i++) {
        const double row[3] = {1.0, -g->x[i], g->y[i]};
        for (int r = 0; r < 3; r++) {
            f[r] += g->k[i] * row[r] * ground[i];
            for (int c = 0; c < 3; c++) K[r][c] += g->k[i] * row[r] * row[c];
        }
    }
    for (int c = 0; c < 3; c++) { /* Gauss elimination; K is symmetric positive definite */
        for (int r = c + 1; r < 3; r++) {
            const double m = K[r][c] / K[c][c];
            for (int j = c; j < 3; j++) K[r][j] -= m * K[c][j];
            f[r] -= m * f[c];
        }
    }
    double q[3];
    for (int r = 2; r >= 0; r--) {
        double s = f[r];
        for (int j = r + 1; j < 3; j++) s -= K[r][j] * q[j];
        q[r] = s / K[r][r];
    }
    double *x = inst->d.x;
    for (int i = 0; i < MODEL_N_STATES; i++) x[i] = 0.0;
    g->lifted = 0;
    x[Z] = q[0];
    x[PITCH] = q[1];
    x[ROLL] = q[2];
    for (int i = 0; i < 4; i++) x[ENVELOPE + i] = ground[i];
    return FMU_OK;
}

static void outputs(Instance *inst) {
    ModelVariables *p = &inst->d.v;
    const double *x = inst->d.x;
    double dxdt[MODEL_N_STATES];
    derivatives(inst, inst->d.time, x, dxdt);
    p->x_mount = x[X] + p->h_mount * x[PITCH];
    p->v_mount = x[RATES + X] + p->h_mount * x[RATES + PITCH];
    p->a_mount = dxdt[RATES + X] + p->h_mount * dxdt[RATES + PITCH];
    p->psi_mount = x[YAW];
    p->r_mount = x[RATES + YAW];
    p->bounce = x[Z];
    p->pitch = x[PITCH];
    p->roll = x[ROLL];
}

/* Wheels that lift off the ground or touch it again (events). */
static FmuStatus end_step(Instance *inst) {
    double dxdt[MODEL_N_STATES];
    unsigned lifted;
    evaluate(inst, inst->d.x, dxdt, &lifted, NULL);
    ModelState *g = &inst->d.s;
    static const char *const WHEEL[4] = {"front left", "front right", "rear left", "rear right"};
    for (int i = 0; i < 4; i++) {
        const unsigned bit = 1u << i;
        if ((lifted ^ g->lifted) & bit)
            fmu_event(inst, "t = %.6f s: the %s wheel %s", inst->d.time, WHEEL[i],
                      (lifted & bit) ? "lifts off the ground" : "is on the ground again");
    }
    g->lifted = lifted;
    return FMU_OK;
}

/* A deserialized Tractor state: the geometry is the one its parameters give, flags are wheels. */
static bool check_state(const FmuSnapshot *d, char *why, size_t why_size) {
    if (d->s.lifted >= 1u << 4) {
        snprintf(why, why_size, "the lift-off flags 0x%x are not four wheels", d->s.lifted);
        return false;
    }
    if (!d->initialized) return true; /* the geometry is computed at initialisation */
    if (d->v.a_front >= d->v.wheelbase) {
        snprintf(why, why_size, "a_front = %g m is not shorter than the wheelbase = %g m", d->v.a_front, d->v.wheelbase);
        return false;
    }
    ModelState expected;
    memcpy(&expected, &d->s, sizeof(expected)); /* padding included, for memcmp */
    geometry(&d->v, &expected);
    if (memcmp(&expected, &d->s, sizeof(expected)) != 0) {
        snprintf(why, why_size, "its derived geometry does not belong to its parameters");
        return false;
    }
    return true;
}

/* Model Exchange: a tyre's contact force crosses zero where it lifts off or lands. */
static void event_indicators(const Instance *inst, const double x[], double z[]) {
    double dxdt[MODEL_N_STATES];
    unsigned lifted;
    evaluate(inst, x, dxdt, &lifted, z);
}

typedef char state_layout_matches_table[(MODEL_N_STATES == ENVELOPE + 4 && STATE_ground_fl == ENVELOPE &&
                                         STATE_body_z_rate == RATES && MODEL_N_EVENT_INDICATORS == 4) ? 1 : -1];

const ModelHooks model_hooks = {
    .initialize = initialize,
    .check_state = check_state,
    .max_step = max_step,
    .derivatives = derivatives,
    .event_indicators = event_indicators,
    .outputs = outputs,
    .end_step = end_step,
};
