/* BoomPlant equations: hydraulics, position loops, boom mechanics with two bending modes per arm,
 * sensors; the LuGre friction of the seals, the sledge and the joint is in friction.c. Variables, units and the sources of their defaults are in variables.toml. */
#include <math.h>
#include <stdio.h>
#include <stdint.h>
#include <string.h>

#include "fmu_core.h"
#include "plant.h"


/* max/min of two numbers; the model's values are never NaN (doStep refuses non-finite states), so
 * these give libm's fmax/fmin without a call (-O2 does not inline those). */
static inline double larger(double a, double b) { return a > b ? a : b; }
static inline double smaller(double a, double b) { return a < b ? a : b; }

typedef char the_mass_product_is_written_for_six_dofs[N_DOF == 6 ? 1 : -1];

/* Cantilever eigenvalues b_i (cos b cosh b = -1) of the arms' two bending modes (plant/arm_modes.py). */
static const double MODE_B[2] = {1.875104068711961, 4.694091132974175};

/* Mount motion at time t. The inputs are values at the time they were set; within a step they are
 * extrapolated with their rates and with accelerations estimated from the rates of the previous
 * step, so that the mount velocity does not jump at communication points (the friction responds
 * to relative velocity, far below the jumps a held velocity makes). In Model Exchange the same
 * holds between the times the host sets the inputs (without the acceleration estimate, which
 * needs steps): a host that sets them at every evaluation gets them as they are, one that holds
 * them over its integrator steps (fmpy's CVode) gets the position moved on with its rate. */
typedef struct {
    double x, v, psi, r;
} Mount;

static Mount mount_at(const Instance *inst, double t) {
    const ModelVariables *p = &inst->d.v;
    const ModelState *s = &inst->d.s;
    const double tau = t - inst->d.input_time;
    return (Mount){p->x_mount + (p->v_mount + 0.5 * s->a_mount_est * tau) * tau, p->v_mount + s->a_mount_est * tau,
                   p->psi_mount + (p->r_mount + 0.5 * s->yaw_acc_est * tau) * tau, p->r_mount + s->yaw_acc_est * tau};
}


static void begin_step(Instance *inst, double t0, double step_size) {
    (void)step_size;
    ModelState *s = &inst->d.s;
    const ModelVariables *p = &inst->d.v;
    const double dt = t0 - s->t_prev;
    if (s->have_prev && dt > 0.0) {
        s->a_mount_est = (p->v_mount - s->v_mount_prev) / dt;
        s->yaw_acc_est = (p->r_mount - s->r_mount_prev) / dt;
    } else {
        s->a_mount_est = s->yaw_acc_est = 0.0;
    }
    s->v_mount_prev = p->v_mount;
    s->r_mount_prev = p->r_mount;
    s->t_prev = t0;
    s->have_prev = true;
}

/* Rod position and velocity of cylinder `side` relative to mid-stroke, from frame and mount. */
static void rod_motion(const ModelVariables *p, const double x[], const Mount *m, int side, double *r, double *rdot) {
    const double y = side == LEFT ? p->y_cylinder : -p->y_cylinder; /* a point at +y moves by -y*psi */
    *r = (x[X] - m->x) - y * (x[PSI] - m->psi);
    *rdot = (x[RATES + X] - m->v) - y * (x[RATES + PSI] - m->r);
}

/* Relative displacement of the four friction contacts (rods, sledge on its shafts, joint). */
static void contact_positions(const ModelVariables *p, const double x[], const Mount *m, double out[N_FRICTION]) {
    double rdot;
    rod_motion(p, x, m, LEFT, &out[SEAL_L], &rdot);
    rod_motion(p, x, m, RIGHT, &out[SEAL_R], &rdot);
    out[SLEDGE] = x[X] - m->x;
    out[JOINT] = x[PSI] - m->psi;
}

static double lvdt(const ModelVariables *p, double r) {
    return p->limits_enabled ? fmu_clamp(r, -p->lvdt_range, p->lvdt_range) : r;
}

/* Largest flow through an open valve port for the pressure drop dp (orifice law, capped at rated flow). */
static double port_capacity(const ModelVariables *p, double dp) {
    if (dp <= 0.0) return 0.0;
    const double ratio = dp / p->dp_valve_rated;
    return p->Q_valve_max * (ratio >= 1.0 ? 1.0 : sqrt(ratio));
}

/* The friction levels for the coming co-simulation sub-step. */
static void begin_substep(Instance *inst, double t, double h, const double x[]) {
    (void)h;
    ModelState *s = &inst->d.s;
    s->substep_t0 = t;
    friction_levels(&inst->d.v, s, x, s->last_rate, &s->fr);
}

/* The relative velocities of the four contacts (rods in their seals, sledge, joint). */
static void contact_rates(const ModelVariables *p, const double x[], const Mount *m, double rate[N_FRICTION]) {
    double r;
    rod_motion(p, x, m, LEFT, &r, &rate[SEAL_L]);
    rod_motion(p, x, m, RIGHT, &r, &rate[SEAL_R]);
    rate[SLEDGE] = x[RATES + X] - m->v;
    rate[JOINT] = x[RATES + PSI] - m->r;
}

/* The friction in force at x: co-simulation's frozen levels of the current sub-step, or in Model
 * Exchange the levels at the current velocities (computed into `own`). */
static const Friction *friction_now(const Instance *inst, const double x[], const Mount *m, Friction *own) {
    if (!inst->model_exchange) return &inst->d.s.fr;
    double rate[N_FRICTION];
    contact_rates(&inst->d.v, x, m, rate);
    friction_levels(&inst->d.v, &inst->d.s, x, rate, own);
    return own;
}

/* What the equations pass through on the way, for the outputs and the events of end_step. */
typedef struct {
    double rod[2], command[2]; /* rod position [m], valve command before its clamp [Pa] */
    double seal_force[2];      /* seal friction on each rod [N] */
    double fill_total;         /* sum of the valves' inflows before the pump limit [m3/s] */
} Observation;

/* The state derivatives at the mount motion m with the friction f. In co-simulation the bristles'
 * are 0 (end_substep integrates them) and the pressure limits are applied after each sub-step;
 * in Model Exchange (`continuous`) the bristles' are their LuGre rates and a chamber at a limit
 * stays there while it is pushed beyond it (the relief and check valves, ideal in both). */
static void evaluate(const Instance *inst, const double x[], const Mount *m, const Friction *f, bool continuous,
                     double dxdt[], Observation *obs) {
    const ModelVariables *p = &inst->d.v;
    const ModelState *s = &inst->d.s;
    const double w_valve = s->omega_valve;
    const double setpoint[2] = {p->u_left, p->u_right};
    double force[2], flow[4];
    double rod[2], rod_rate[2];
    double fill_total = 0.0;

    for (int side = LEFT; side <= RIGHT; side++) {
        rod_motion(p, x, m, side, &rod[side], &rod_rate[side]);
        double command = p->Kp * (setpoint[side] - lvdt(p, rod[side]));
        obs->rod[side] = rod[side];
        obs->command[side] = command;
        if (p->limits_enabled) command = fmu_clamp(command, -p->p_valve_max, p->p_valve_max);
        /* One signed command: positive pressurises the bore side, negative the rod side. */
        const double target_command[2] = {larger(command, 0.0), larger(-command, 0.0)};
        for (int chamber = 0; chamber < 2; chamber++) {
            const int k = 2 * side + chamber;                 /* 0 A_left, 1 B_left, 2 A_right, 3 B_right */
            const double *ref = &x[VALVES + 2 * k];
            double *dref = &dxdt[VALVES + 2 * k];
            dref[0] = ref[1];
            dref[1] = w_valve * w_valve * (target_command[chamber] - ref[0]) - 2.0 * p->zeta_valve * w_valve * ref[1];
            const double pressure = x[PA_L + k];
            double target = ref[0];
            if (p->limits_enabled) target = fmu_clamp(target, 0.0, p->p_valve_max);
            double q = s->valve_conductance * (target - pressure);
            if (p->limits_enabled) {
                q = q > 0.0 ? smaller(q, port_capacity(p, p->p_supply - pressure))
                            : larger(q, -port_capacity(p, pressure));
            }
            flow[k] = q;
            if (q > 0.0) fill_total += q;
        }
    }
    obs->fill_total = fill_total;
    /* The gear pump feeds all valves: inflows beyond its delivery are scaled down. */
    const double pump_scale = (p->limits_enabled && fill_total > p->Q_pump) ? p->Q_pump / fill_total : 1.0;

    for (int side = LEFT; side <= RIGHT; side++) {
        const int a = 2 * side, b = 2 * side + 1;
        const double qa = flow[a] > 0.0 ? flow[a] * pump_scale : flow[a];
        const double qb = flow[b] > 0.0 ? flow[b] * pump_scale : flow[b];
        const double extension = fmu_clamp(rod[side] + 0.5 * p->stroke, 0.0, p->stroke);
        const double volume_a = p->V_hose + s->area_bore * extension;
        const double volume_b = p->V_hose + s->area_annulus * (p->stroke - extension);
        dxdt[PA_L + a] = p->beta_oil / volume_a * (qa - s->area_bore * rod_rate[side]);
        dxdt[PA_L + b] = p->beta_oil / volume_b * (qb + s->area_annulus * rod_rate[side]);
        const double seal = lugre(f, SEAL_L + side, rod_rate[side], x[BRISTLES + SEAL_L + side]) +
                            p->c_viscous * rod_rate[side];
        obs->seal_force[side] = seal;
        force[side] = x[PA_L + a] * s->area_bore - x[PA_L + b] * s->area_annulus - seal;
        /* end-stop contact over stop_zone before each end (positive extends) */
        const double free_travel = 0.5 * p->stroke - p->stop_zone;
        if (rod[side] > free_travel) {
            force[side] -= larger(0.0, p->k_stop * (rod[side] - free_travel) + p->c_stop * rod_rate[side]);
        } else if (rod[side] < -free_travel) {
            force[side] += larger(0.0, p->k_stop * (-free_travel - rod[side]) - p->c_stop * rod_rate[side]);
        }
    }

    double q[N_DOF];
    q[X] = force[LEFT] + force[RIGHT] - lugre(f, SLEDGE, x[RATES + X] - m->v, x[BRISTLES + SLEDGE]);
    q[PSI] = p->y_cylinder * (force[RIGHT] - force[LEFT]) - lugre(f, JOINT, x[RATES + PSI] - m->r, x[BRISTLES + JOINT]);
    for (int i = 0; i < 4; i++) q[Q1L + i] = -s->k_mode[i] * x[Q1L + i] - s->c_mode[i] * x[RATES + Q1L + i];

    for (int i = 0; i < N_DOF; i++) {
        const double *m_row = s->mass_inverse[i];
        dxdt[i] = x[RATES + i];
        /* written out: the loop's sum in its order, without the loop (the hottest lines of the plant) */
        dxdt[RATES + i] = m_row[0] * q[0] + m_row[1] * q[1] + m_row[2] * q[2] + m_row[3] * q[3] + m_row[4] * q[4] +
                          m_row[5] * q[5];
    }
    if (!continuous) {
        for (int k = 0; k < N_FRICTION; k++) dxdt[BRISTLES + k] = 0.0;
        return;
    }
    /* the contacts' rates, as contact_rates gives them: the rods' are those computed above */
    const double rate[N_FRICTION] = {[SEAL_L] = rod_rate[LEFT], [SEAL_R] = rod_rate[RIGHT],
                                     [SLEDGE] = x[RATES + X] - m->v, [JOINT] = x[RATES + PSI] - m->r};
    for (int k = 0; k < N_FRICTION; k++) dxdt[BRISTLES + k] = bristle_rate(f, k, rate[k], x[BRISTLES + k]);
    if (p->limits_enabled) {
        for (int k = 0; k < 4; k++) {
            const double pk = x[PA_L + k];
            if ((pk >= p->p_supply && dxdt[PA_L + k] > 0.0) || (pk <= 0.0 && dxdt[PA_L + k] < 0.0)) dxdt[PA_L + k] = 0.0;
        }
    }
}

static void derivatives(const Instance *inst, double t, const double x[], double dxdt[]) {
    Observation obs;
    const Mount m = mount_at(inst, t);
    evaluate(inst, x, &m, &inst->d.s.fr, false, dxdt, &obs);
}

/* Model Exchange: the same equations with the friction levels at the current velocities and the
 * bristles' rates, which co-simulation's end_substep integrates exactly over a sub-step instead. */
static void continuous_derivatives(const Instance *inst, const double x[], double dxdt[]) {
    Observation obs;
    Friction own;
    const Mount m = mount_at(inst, inst->d.time);
    evaluate(inst, x, &m, friction_now(inst, x, &m, &own), true, dxdt, &obs);
}

/* After a sub-step: ideal relief valves (at p_supply) and anti-cavitation check valves (from tank)
 * bound the pressures; each bristle is integrated exactly over the sub-step at the contact's mean
 * relative velocity v (with the levels and the plastic share frozen: dz/dt = v - a z,
 * a = alpha sigma0 |v| / g), which is stable however fast the relaxation (a h >> 1 while sliding). */
static void end_substep(Instance *inst, double h, const double x0[], double x[]) {
    const ModelVariables *p = &inst->d.v;
    ModelState *s = &inst->d.s;
    if (p->limits_enabled)
        for (int k = 0; k < 4; k++) x[PA_L + k] = fmu_clamp(x[PA_L + k], 0.0, p->p_supply);
    const Mount m0 = mount_at(inst, s->substep_t0), m1 = mount_at(inst, s->substep_t0 + h);
    double before[N_FRICTION], after[N_FRICTION];
    contact_positions(p, x0, &m0, before);
    contact_positions(p, x, &m1, after);
    for (int k = 0; k < N_FRICTION; k++) {
        const double v = (after[k] - before[k]) / h;
        const double g = s->fr.stribeck_level[k];
        const double z_start = x0[BRISTLES + k];
        const double a = g > 0.0 ? plastic_share(&s->fr, k, v, z_start) * s->fr.sigma0[k] * fabs(v) / g : 0.0;
        const double ah = a * h;
        const double phi1 = ah > 1e-8 ? -expm1(-ah) / ah : 1.0 - 0.5 * ah; /* (1 - exp(-ah)) / ah */
        x[BRISTLES + k] = z_start + (v - a * z_start) * h * phi1;
        s->last_rate[k] = v;
    }
}

static double max_step(const Instance *inst) { return inst->d.v.solver_step; }

/* Gauss-Jordan inverse of an N_DOF x N_DOF symmetric positive definite matrix; false if singular. */
static bool invert(double a[N_DOF][N_DOF], double inv[N_DOF][N_DOF]) {
    for (int i = 0; i < N_DOF; i++)
        for (int j = 0; j < N_DOF; j++) inv[i][j] = (i == j) ? 1.0 : 0.0;
    for (int c = 0; c < N_DOF; c++) {
        int pivot = c;
        for (int r = c + 1; r < N_DOF; r++)
            if (fabs(a[r][c]) > fabs(a[pivot][c])) pivot = r;
        if (fabs(a[pivot][c]) < 1e-12) return false;
        for (int j = 0; j < N_DOF; j++) {
            double t = a[c][j]; a[c][j] = a[pivot][j]; a[pivot][j] = t;
            t = inv[c][j]; inv[c][j] = inv[pivot][j]; inv[pivot][j] = t;
        }
        const double d = a[c][c];
        for (int j = 0; j < N_DOF; j++) { a[c][j] /= d; inv[c][j] /= d; }
        for (int r = 0; r < N_DOF; r++) {
            if (r == c) continue;
            const double f = a[r][c];
            for (int j = 0; j < N_DOF; j++) { a[r][j] -= f * a[c][j]; inv[r][j] -= f * inv[c][j]; }
        }
    }
    return true;
}

/* Tip-normalised cantilever mode shape i at xi in [0, 1], and its integrals over the arm
 * (closed forms of plant/arm_modes.py): int phi dxi and int xi phi dxi. */
static double raw_shape(double b, double xi) {
    const double s = (cosh(b) + cos(b)) / (sinh(b) + sin(b));
    return cosh(b * xi) - cos(b * xi) - s * (sinh(b * xi) - sin(b * xi));
}

static double mode_shape(int i, double xi) { return raw_shape(MODE_B[i], xi) / raw_shape(MODE_B[i], 1.0); }

static void mode_moments(int i, double *first, double *second) {
    const double b = MODE_B[i], s = (cosh(b) + cos(b)) / (sinh(b) + sin(b)), tip = raw_shape(b, 1.0);
    *first = (sinh(b) - sin(b) - s * (cosh(b) + cos(b) - 2.0)) / b / tip;
    const double xcosh = sinh(b) / b - (cosh(b) - 1.0) / (b * b), xcos = sin(b) / b + (cos(b) - 1.0) / (b * b);
    const double xsinh = cosh(b) / b - sinh(b) / (b * b), xsin = -cos(b) / b + sin(b) / (b * b);
    *second = (xcosh - xcos - s * (xsinh - xsin)) / tip;
}

/* Mass matrix of (x, psi, q1L, q2L, q1R, q2R) for small angles: frame, sledge and two uniform arms
 * clamped at +-y_hinge, whose points at rho from the hinge move fore-aft by
 * x -+ (y_hinge + rho) psi + sum_i q_i phi_i(rho / L) (left: minus). A tip-normalised mode has
 * the modal mass m_arm / 4 (int phi_i^2 dxi = 1/4) and the modes are orthogonal. */
static void mass_matrix(const ModelVariables *p, double M[N_DOF][N_DOF]) {
    const double m = p->m_arm, L = p->L_arm, h = p->y_hinge;
    memset(M, 0, sizeof(double) * N_DOF * N_DOF);
    M[X][X] = p->m_frame + p->m_sledge + 2.0 * m;
    M[X][PSI] = -p->m_frame * p->y_cg_frame;
    M[PSI][PSI] = p->J_frame + p->m_frame * p->y_cg_frame * p->y_cg_frame + 2.0 * m * (h * h + h * L + L * L / 3.0);
    for (int i = 0; i < 2; i++) {
        double first, second;
        mode_moments(i, &first, &second);
        const int left = Q1L + i, right = Q1R + i;
        M[X][left] = M[X][right] = m * first;
        M[PSI][left] = -m * (h * first + L * second);
        M[PSI][right] = m * (h * first + L * second);
        M[left][left] = M[right][right] = 0.25 * m;
    }
    for (int i = 0; i < N_DOF; i++)
        for (int j = 0; j < i; j++) M[i][j] = M[j][i];
}

/* The state's parts derived from the parameters (initialize, and check_state to judge a restored
 * state): false, with the reason, for parameters no boom has. */
static bool derive(const ModelVariables *p, ModelState *s, char *why, size_t why_size) {
    if (p->d_rod >= p->d_piston) {
        snprintf(why, why_size, "d_rod = %g m must be smaller than d_piston = %g m", p->d_rod, p->d_piston);
        return false;
    }
    if (p->stop_zone >= 0.5 * p->stroke) {
        snprintf(why, why_size, "stop_zone = %g m must be shorter than half the stroke (%g m)", p->stop_zone,
                 0.5 * p->stroke);
        return false;
    }
    double M[N_DOF][N_DOF];
    mass_matrix(p, M);
    const double holding[N_FRICTION] = {0.5 * M[X][X], 0.5 * M[X][X], M[X][X], M[PSI][PSI]};
    if (!invert(M, s->mass_inverse)) {
        snprintf(why, why_size, "the boom mass matrix is singular: check m_frame, J_frame, m_arm, L_arm, y_cg_frame");
        return false;
    }
    s->area_bore = FMU_PI / 4.0 * p->d_piston * p->d_piston;
    s->area_annulus = FMU_PI / 4.0 * (p->d_piston * p->d_piston - p->d_rod * p->d_rod);
    const double zeta[2] = {p->zeta_arm1, p->zeta_arm2};
    for (int i = 0; i < 2; i++) {
        const double b4 = pow(MODE_B[i], 4.0);
        const double k = 0.25 * b4 * p->EI_arm / (p->L_arm * p->L_arm * p->L_arm), modal_mass = 0.25 * p->m_arm;
        s->k_mode[i] = s->k_mode[2 + i] = k;
        s->c_mode[i] = s->c_mode[2 + i] = 2.0 * zeta[i] * sqrt(k * modal_mass);
        s->phi_accel[i] = mode_shape(i, p->r_accel / p->L_arm);
    }
    s->valve_conductance = p->Q_valve_max / p->dp_valve_band;
    s->omega_valve = 2.0 * FMU_PI * p->f_valve;
    for (int k = 0; k < N_FRICTION; k++) s->holding_mass[k] = holding[k];
    return true;
}

static FmuStatus initialize(Instance *inst) {
    const ModelVariables *p = &inst->d.v;
    ModelState *s = &inst->d.s;
    char why[200];
    if (!derive(p, s, why, sizeof(why))) {
        fmu_error(inst, "%s", why);
        return FMU_ERROR;
    }
    if (p->solver_step > 0.01) {
        fmu_error(inst, "solver_step = %g s is too large for the hydraulics (at most 0.01 s)", p->solver_step);
        return FMU_ERROR;
    }
    for (int k = 0; k < N_FRICTION; k++) s->last_rate[k] = 0.0;
    s->have_prev = false;
    s->a_mount_est = s->yaw_acc_est = 0.0;
    s->events = 0;
    /* Start at rest at mid-stroke, moving with the mount, the arms straight and the bristles relaxed. */
    double *x = inst->d.x;
    for (int i = 0; i < MODEL_N_STATES; i++) x[i] = 0.0;
    x[X] = p->x_mount;
    x[PSI] = p->psi_mount;
    x[RATES + X] = p->v_mount;
    x[RATES + PSI] = p->r_mount;
    begin_substep(inst, inst->d.time, p->solver_step, x); /* friction levels for the outputs at start */
    return FMU_OK;
}

/* Counter-based Gaussian noise: a pure function of (seed, channel, sample index), so the same seed
 * gives the same noise whatever the communication step, and no generator state needs saving. */
static uint64_t splitmix64(uint64_t z) {
    z += 0x9E3779B97F4A7C15ull;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

static double gaussian(uint64_t seed, uint64_t channel, uint64_t index) {
    const uint64_t h1 = splitmix64(seed * 0x100000001B3ull ^ splitmix64(channel * 2 + 0) ^ splitmix64(index));
    const uint64_t h2 = splitmix64(h1 ^ splitmix64(channel * 2 + 1));
    const double u1 = ((double)(h1 >> 11) + 0.5) * (1.0 / 9007199254740992.0);
    const double u2 = ((double)(h2 >> 11) + 0.5) * (1.0 / 9007199254740992.0);
    return sqrt(-2.0 * log(u1)) * cos(2.0 * FMU_PI * u2);
}

/* The accelerometers (before noise and range) from the state derivatives. */
static void accelerometers(const Instance *inst, const double dxdt[], double a[2]) {
    const ModelVariables *p = &inst->d.v;
    const ModelState *s = &inst->d.s;
    const double r_acc = p->y_hinge + p->r_accel;
    a[LEFT] = dxdt[RATES + X] - r_acc * dxdt[RATES + PSI] + s->phi_accel[0] * dxdt[RATES + Q1L] +
              s->phi_accel[1] * dxdt[RATES + Q2L];
    a[RIGHT] = dxdt[RATES + X] + r_acc * dxdt[RATES + PSI] + s->phi_accel[0] * dxdt[RATES + Q1R] +
               s->phi_accel[1] * dxdt[RATES + Q2R];
}

static void outputs(Instance *inst) {
    ModelVariables *p = &inst->d.v;
    const double *x = inst->d.x;
    double dxdt[MODEL_N_STATES];
    Observation obs;
    Friction own;
    const Mount m = mount_at(inst, inst->d.time);
    evaluate(inst, x, &m, friction_now(inst, x, &m, &own), inst->model_exchange, dxdt, &obs);

    const double r_tip = p->y_hinge + p->L_arm;
    double a[2];
    accelerometers(inst, dxdt, a);
    double a_left = a[LEFT], a_right = a[RIGHT];
    if (p->noise_rms > 0.0) {
        const uint64_t k = fmu_period_index(inst, p->noise_period); /* the FMU's clock: the host's makes no difference */
        a_left += p->noise_rms * gaussian((uint64_t)p->noise_seed, 0, k);
        a_right += p->noise_rms * gaussian((uint64_t)p->noise_seed, 1, k);
    }
    if (p->limits_enabled) {
        a_left = fmu_clamp(a_left, -p->a_range, p->a_range);
        a_right = fmu_clamp(a_right, -p->a_range, p->a_range);
    }
    p->a_left = a_left;
    p->a_right = a_right;
    p->defl1_left = x[Q1L];
    p->defl2_left = x[Q2L];
    p->defl1_right = x[Q1R];
    p->defl2_right = x[Q2R];
    p->tip_left = x[X] - r_tip * x[PSI] + x[Q1L] + x[Q2L];
    p->tip_right = x[X] + r_tip * x[PSI] + x[Q1R] + x[Q2R];
    p->F_seal_left = obs.seal_force[LEFT];
    p->F_seal_right = obs.seal_force[RIGHT];
    p->rod_left = lvdt(p, obs.rod[LEFT]);
    p->rod_right = lvdt(p, obs.rod[RIGHT]);
    p->x_frame = x[X];
    p->psi_frame = x[PSI];
    p->pA_left = x[PA_L];
    p->pB_left = x[PB_L];
    p->pA_right = x[PA_R];
    p->pB_right = x[PB_R];
}

/* Conditions that end_step reports when they begin and end (bits of ModelState.events). */
enum {
    EV_STOP_LEFT = 1u << 0, EV_STOP_RIGHT = 1u << 1, EV_VALVE_LEFT = 1u << 2, EV_VALVE_RIGHT = 1u << 3,
    EV_PUMP = 1u << 4, EV_ACCEL = 1u << 5, EV_LVDT = 1u << 6,
    EV_SLIP = 1u << 7 /* ... << 10: contact k slides */
};

/* A contact counts as sliding above 0.1 mm/s (at the cylinder radius for the joint). */
static bool sliding(const ModelVariables *p, double rate, int k) {
    return fabs(rate) > (k == JOINT ? 1e-4 / p->y_cylinder : 1e-4);
}

static unsigned conditions(Instance *inst) {
    const ModelVariables *p = &inst->d.v;
    double dxdt[MODEL_N_STATES];
    Observation obs;
    Friction own;
    const Mount m = mount_at(inst, inst->d.time);
    evaluate(inst, inst->d.x, &m, friction_now(inst, inst->d.x, &m, &own), inst->model_exchange, dxdt, &obs);
    /* co-simulation: the last sub-step's mean velocity; Model Exchange: the current one */
    double rate[N_FRICTION];
    if (inst->model_exchange) contact_rates(p, inst->d.x, &m, rate);
    else memcpy(rate, inst->d.s.last_rate, sizeof(rate));
    const double free_travel = 0.5 * p->stroke - p->stop_zone;
    double a[2];
    accelerometers(inst, dxdt, a);
    unsigned c = 0;
    for (int side = LEFT; side <= RIGHT; side++) {
        if (fabs(obs.rod[side]) > free_travel) c |= side == LEFT ? EV_STOP_LEFT : EV_STOP_RIGHT;
        if (p->limits_enabled && fabs(obs.command[side]) > p->p_valve_max) c |= side == LEFT ? EV_VALVE_LEFT : EV_VALVE_RIGHT;
        if (p->limits_enabled && fabs(a[side]) > p->a_range) c |= EV_ACCEL;
        if (p->limits_enabled && fabs(obs.rod[side]) > p->lvdt_range) c |= EV_LVDT;
    }
    if (p->limits_enabled && obs.fill_total > p->Q_pump) c |= EV_PUMP;
    for (int k = 0; k < N_FRICTION; k++)
        if (sliding(p, rate[k], k)) c |= EV_SLIP << k;
    return c;
}

/* Log the conditions that began or ended in this step: events; sensor saturation also warns. */
static FmuStatus end_step(Instance *inst) {
    ModelState *s = &inst->d.s;
    const unsigned now = conditions(inst), changed = now ^ s->events;
    s->events = now;
    if (!changed) return FMU_OK;
    const double t = inst->d.time;
    static const struct { unsigned bit; const char *on, *off; } TEXT[] = {
        {EV_STOP_LEFT, "left rod on its end stop", "left rod off its end stop"},
        {EV_STOP_RIGHT, "right rod on its end stop", "right rod off its end stop"},
        {EV_VALVE_LEFT, "left valve command saturated at p_valve_max", "left valve command back within range"},
        {EV_VALVE_RIGHT, "right valve command saturated at p_valve_max", "right valve command back within range"},
        {EV_PUMP, "valves ask for more than the pump delivers (Q_pump): inflows scaled down", "pump delivery suffices again"},
        {EV_SLIP << SEAL_L, "left seal slips", "left seal sticks"},
        {EV_SLIP << SEAL_R, "right seal slips", "right seal sticks"},
        {EV_SLIP << SLEDGE, "sledge slides", "sledge sticks"},
        {EV_SLIP << JOINT, "yaw joint slides", "yaw joint sticks"},
    };
    for (size_t i = 0; i < sizeof(TEXT) / sizeof(TEXT[0]); i++)
        if (changed & TEXT[i].bit) fmu_event(inst, "t = %.6f s: %s", t, (now & TEXT[i].bit) ? TEXT[i].on : TEXT[i].off);
    FmuStatus status = FMU_OK;
    if (changed & now & EV_ACCEL) {
        fmu_warning(inst, "t = %.6f s: an accelerometer is saturated at a_range = %g m/s2: a_left/a_right no longer "
                    "measure the acceleration", t, inst->d.v.a_range);
        status = FMU_WARNING;
    }
    if (changed & now & EV_LVDT) {
        fmu_warning(inst, "t = %.6f s: an LVDT is beyond lvdt_range = %g m: rod_left/rod_right and the position "
                    "loop see the clamped value", t, inst->d.v.lvdt_range);
        status = FMU_WARNING;
    }
    if (changed & ~now & (EV_ACCEL | EV_LVDT)) fmu_event(inst, "t = %.6f s: sensors back within range", t);
    return status;
}

static bool all_finite(const double *x, size_t n) {
    for (size_t i = 0; i < n; i++)
        if (!isfinite(x[i])) return false;
    return true;
}

/* A restored state: every number finite, the flags ones the model sets, and the derived parts
 * exactly what the state's parameters give. */
static bool check_state(const FmuSnapshot *d, char *why, size_t why_size) {
    const ModelState *s = &d->s;
    const double *friction[] = {s->fr.level, s->fr.stribeck_level, s->fr.sigma0, s->fr.sigma1, s->fr.z_breakaway,
                                s->last_rate, s->holding_mass, s->fr.blend_z, s->fr.blend};
    bool finite = all_finite(&s->area_bore, 1) && all_finite(&s->area_annulus, 1) &&
                  all_finite(&s->mass_inverse[0][0], N_DOF * N_DOF) && all_finite(s->k_mode, 4) &&
                  all_finite(s->c_mode, 4) && all_finite(s->phi_accel, 2) && all_finite(&s->valve_conductance, 1) &&
                  all_finite(&s->omega_valve, 1) && all_finite(&s->substep_t0, 1) && all_finite(&s->v_mount_prev, 1) &&
                  all_finite(&s->r_mount_prev, 1) && all_finite(&s->t_prev, 1) && all_finite(&s->a_mount_est, 1) &&
                  all_finite(&s->yaw_acc_est, 1);
    for (size_t i = 0; i < sizeof(friction) / sizeof(friction[0]); i++) finite = finite && all_finite(friction[i], N_FRICTION);
    if (!finite) {
        snprintf(why, why_size, "a number of the plant's state is not finite");
        return false;
    }
    if (!fmu_valid_bool(&s->have_prev) || s->events >= (EV_SLIP << N_FRICTION)) {
        snprintf(why, why_size, "the plant's flags are not ones it sets");
        return false;
    }
    if (!d->initialized) return true; /* derived at initialisation */
    ModelState expected;
    memcpy(&expected, s, sizeof(expected));
    if (!derive(&d->v, &expected, why, why_size)) return false;
    if (memcmp(&expected, s, sizeof(expected)) != 0) {
        snprintf(why, why_size, "its derived parts (areas, masses, modes, valves) do not belong to its parameters");
        return false;
    }
    return true;
}

/* Model Exchange: where the right-hand side switches (variables.toml's [event_indicators], in
 * order). Indicators of limits that are switched off (limits_enabled false) stay at 1. */
static void event_indicators(const Instance *inst, const double x[], double z[]) {
    const ModelVariables *p = &inst->d.v;
    double dxdt[MODEL_N_STATES];
    Observation obs;
    Friction own;
    const Mount m = mount_at(inst, inst->d.time);
    const Friction *f = friction_now(inst, x, &m, &own);
    evaluate(inst, x, &m, f, true, dxdt, &obs);
    for (int k = 0; k < N_FRICTION; k++) z[k] = fabs(x[BRISTLES + k]) - f->z_breakaway[k];
    const double free_travel = 0.5 * p->stroke - p->stop_zone;
    const bool limits = p->limits_enabled;
    for (int side = LEFT; side <= RIGHT; side++) {
        z[4 + side] = free_travel - fabs(obs.rod[side]);
        z[6 + side] = limits ? p->p_valve_max - fabs(obs.command[side]) : 1.0;
    }
    for (int k = 0; k < 4; k++) z[8 + k] = limits ? p->p_supply - x[PA_L + k] : 1.0;
    z[12] = limits ? p->Q_pump - obs.fill_total : 1.0;
}

/* The state vector and the indicators of variables.toml are the ones this file uses. */
typedef char state_layout_matches_table[(MODEL_N_STATES == BRISTLES + N_FRICTION && STATE_p_A_left == PA_L &&
                                         STATE_valve_A_left == VALVES && STATE_z_seal_left == BRISTLES &&
                                         STATE_jolt_rate == RATES && MODEL_N_EVENT_INDICATORS == 13) ? 1 : -1];

const ModelHooks model_hooks = {
    .initialize = initialize,
    .check_state = check_state,
    .begin_step = begin_step,
    .max_step = max_step,
    .derivatives = derivatives,
    .continuous_derivatives = continuous_derivatives,
    .event_indicators = event_indicators,
    .begin_substep = begin_substep,
    .end_substep = end_substep,
    .outputs = outputs,
    .end_step = end_step,
};
