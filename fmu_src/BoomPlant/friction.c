/* BoomPlant friction: the elasto-plastic LuGre model of the two seals, the sledge and the yaw
 * joint (variables.toml, section friction, gives the equations and the sources). */
#include <math.h>

#include "fmu_core.h"
#include "plant.h"

/* Elasto-plastic LuGre: the share alpha of the bristle's deflection rate that relaxes (Dupont,
 * Hayward, Armstrong & Altpeter, IEEE TAC 47 (2002) 787-792). Below the breakaway deflection
 * z_ba (and whenever the contact unloads) the bristle is purely elastic, so a rod under a load
 * below it does not creep even when shaken (plain LuGre drifts); between z_ba and the steady
 * deflection z_ss = g / sigma0 it blends smoothly into LuGre's sliding. */
static double plastic_blend(const Friction *f, int k, double z) {
    const double z_ss = f->stribeck_level[k] / f->sigma0[k], z_ba = f->z_breakaway[k];
    const double az = fabs(z);
    if (az <= z_ba) return 0.0;
    if (az >= z_ss) return 1.0;
    return 0.5 * (1.0 + sin(FMU_PI * (az - 0.5 * (z_ss + z_ba)) / (z_ss - z_ba)));
}

/* In co-simulation the bristles are frozen over a sub-step (end_substep integrates them), so the
 * blend of every stage is the one friction_levels computed for them: taken from there, the same
 * number. */
double plastic_share(const Friction *f, int k, double v, double z) {
    if (v * z <= 0.0) return 0.0;
    return z == f->blend_z[k] ? f->blend[k] : plastic_blend(f, k, z);
}

/* The bristle's deflection rate dz/dt = v - alpha sigma0 |v| z / g of contact k. */
double bristle_rate(const Friction *f, int k, double v, double z) {
    const double g = f->stribeck_level[k];
    if (!(g > 0.0)) return v;
    return v - plastic_share(f, k, v, z) * f->sigma0[k] * fabs(v) * z / g;
}

/* Friction force of contact k at relative velocity v with its bristle z: sigma0 z + sigma1 dz/dt
 * (+ viscous, added by the caller). */
double lugre(const Friction *f, int k, double v, double z) {
    if (!(f->stribeck_level[k] > 0.0)) return 0.0;
    return f->sigma0[k] * z + f->sigma1[k] * bristle_rate(f, k, v, z);
}

/* Stribeck velocity and presliding range of contact k (the joint's at the cylinder radius). */
static double stribeck_velocity(const ModelVariables *p, int k) {
    return k == JOINT ? p->v_stribeck / p->y_cylinder : p->v_stribeck;
}

static double presliding(const ModelVariables *p, int k) {
    if (k == JOINT) return p->x_presliding_guide / p->y_cylinder;
    return k == SLEDGE ? p->x_presliding_guide : p->x_presliding_seal;
}

/* Friction levels at the states x and the contacts' relative velocities `rate`: Coulomb level
 * (seals: with dither and pressure), the Stribeck curve at that velocity, sigma0 = static_ratio L
 * / x_presliding and sigma1 = sqrt(sigma0 m), the latter faded out with the Stribeck weight so
 * that it damps presliding but adds nothing while sliding. Co-simulation takes the last
 * sub-step's mean velocity and freezes the result over the next sub-step; Model Exchange takes
 * the current velocity at each evaluation. */
void friction_levels(const ModelVariables *p, const ModelState *s, const double x[], const double rate[],
                            Friction *f) {
    const double pi_w = FMU_PI * p->mu_seal * p->w_seal;
    for (int side = LEFT; side <= RIGHT; side++) {
        const double pa = x[PA_L + 2 * side], pb = x[PB_L + 2 * side];
        const double pressed = pi_w * (p->d_piston * fabs(pa - pb) + p->d_rod * pb);
        f->level[SEAL_L + side] = p->dither_factor * (p->F_coulomb + pressed);
    }
    f->level[SLEDGE] = p->F_sledge;
    f->level[JOINT] = p->M_joint;
    for (int k = 0; k < N_FRICTION; k++) {
        const double ratio = rate[k] / stribeck_velocity(p, k);
        const double weight = exp(-ratio * ratio);
        f->stribeck_level[k] = f->level[k] * (1.0 + (p->static_ratio - 1.0) * weight);
        f->sigma0[k] = p->static_ratio * f->level[k] / presliding(p, k);
        f->sigma1[k] = sqrt(f->sigma0[k] * s->holding_mass[k]) * weight;
        /* purely elastic below 70 % of the Coulomb deflection (the smallest steady deflection) */
        f->z_breakaway[k] = 0.7 * presliding(p, k) / p->static_ratio;
        f->blend_z[k] = x[BRISTLES + k];
        f->blend[k] = plastic_blend(f, k, f->blend_z[k]);
    }
}

