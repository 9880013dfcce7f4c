/* BoomPlant: internal state beyond the FMI variables (see model.c for the equations). */
#ifndef MODEL_H
#define MODEL_H

/* Continuous states:
 *  0..5   x_frame, psi_frame, q1_left, q2_left, q1_right, q2_right (frame jolt/yaw; the arms'
 *         modal coordinates = tip deflection in bending mode 1, 2 relative to the frame line)
 *  6..11  their rates
 *  12..15 pA_left, pB_left, pA_right, pB_right           (chamber gauge pressures)
 *  16..23 valve pressure references and their rates: (A_left, B_left, A_right, B_right) x (p, dp/dt)
 *  24..27 friction bristles: seal_left, seal_right, sledge [m], joint [rad] (integrated by the model
 *         in co-simulation, by the host in Model Exchange)
 * Their names, units and nominals are variables.toml's [states] (MODEL_N_STATES, STATE_*). */
#define N_DOF 6
#define N_FRICTION 4

/* Friction levels of the four contacts: Coulomb level, Stribeck curve at a velocity, bristle
 * stiffness and damping, the deflection below which the bristle is purely elastic, and the
 * plastic blend at the bristles blend_z. */
typedef struct {
    double level[N_FRICTION], stribeck_level[N_FRICTION], sigma0[N_FRICTION], sigma1[N_FRICTION];
    double z_breakaway[N_FRICTION];
    double blend_z[N_FRICTION], blend[N_FRICTION];
} Friction;

typedef struct {
    /* Derived from the parameters at initialization. */
    double area_bore;              /* piston area [m2] */
    double area_annulus;           /* rod-side area [m2] */
    double mass_inverse[N_DOF][N_DOF]; /* inverse mass matrix of the mechanical degrees of freedom */
    double k_mode[4], c_mode[4];   /* modal stiffness [N/m] and damping [N s/m] of q1L, q2L, q1R, q2R */
    double phi_accel[2];           /* mode shapes at the accelerometers (tip-normalised) */
    double holding_mass[N_FRICTION]; /* mass (inertia for the joint) each friction contact holds */
    double valve_conductance;      /* regulation gain of a valve [m3/(s Pa)] */
    double omega_valve;            /* [rad/s] */
    /* Friction, frozen over a co-simulation sub-step (begin_substep); Model Exchange computes the
     * same at each evaluation, from the current velocities (model.c, friction_levels). */
    Friction fr;
    double last_rate[N_FRICTION];  /* mean relative velocity of the last sub-step */
    double substep_t0;             /* start of the current sub-step [s] */
    /* Mount rates seen at the previous step, to estimate the mount accelerations. */
    double v_mount_prev, r_mount_prev, t_prev;
    bool have_prev;
    double a_mount_est, yaw_acc_est; /* [m/s2], [rad/s2] held over the current step */
    unsigned events;                 /* conditions in force at the last step's end (model.c) */
} ModelState;

#endif
