/* C twin of pendubot_fmu.controllers.swingup.SimpleSwingUp: arm PD and energy pumping straight in volts
 * (report A.3, state 7). Block convention: docs/c_blocks.md. */
#ifndef PB_SIMPLE_SWINGUP_H
#define PB_SIMPLE_SWINGUP_H

#include <stddef.h>

#include "swingup.h"

typedef struct {
    double J1, J2, J, g1, g2, b, margin, k_energy, pump_max, kp, kd, spin_psid, u_max, period;
} simple_swingup_params;

typedef swingup_state simple_swingup_state;

int simple_swingup_setup(const simple_swingup_params *p, simple_swingup_state *s, double *y, char *msg,
                         size_t msg_len);
void simple_swingup_step(const simple_swingup_params *p, simple_swingup_state *s, long long tick, const double *u,
                         double *y);

#endif
