/* BoomPlant's own layout, shared by its files (model.c: hydraulics, mechanics, sensors, events;
 * friction.c: LuGre friction). */
#ifndef PLANT_H
#define PLANT_H

#include "fmu_core.h"

/* The state vector (variables.toml [states], checked in model.c), the sides, the contacts. */
enum { X, PSI, Q1L, Q2L, Q1R, Q2R, RATES = N_DOF, PA_L = 2 * N_DOF, PB_L, PA_R, PB_R, VALVES, BRISTLES = VALVES + 8 };
enum { LEFT, RIGHT };
enum { SEAL_L, SEAL_R, SLEDGE, JOINT };

/* The share alpha of a bristle's deflection rate that relaxes, at velocity v and deflection z. */
double plastic_share(const Friction *f, int k, double v, double z);
/* dz/dt = v - alpha sigma0 |v| z / g of contact k. */
double bristle_rate(const Friction *f, int k, double v, double z);
/* The friction force sigma0 z + sigma1 dz/dt of contact k (viscous friction is added by the caller). */
double lugre(const Friction *f, int k, double v, double z);
/* The levels at the states x and the contacts' relative velocities `rate` (friction.c says how). */
void friction_levels(const ModelVariables *p, const ModelState *s, const double x[], const double rate[], Friction *f);

#endif
