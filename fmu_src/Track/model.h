/* Track: no continuous state (the outputs are a function of time); the loaded profile lives in
 * inst->cache (derived from parameters). */
#ifndef MODEL_H
#define MODEL_H


#include <stdint.h>

typedef struct {
    int32_t lap; /* laps of the profile completed by the front axle (for the events) */
} ModelState;

#endif
