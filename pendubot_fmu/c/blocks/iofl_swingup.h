/* C twin of pendubot_fmu.controllers.swingup.IOFLSwingUp: psi as output, eq. 2.1 inverted for the arm,
 * energy pumping of the pendulum (report A.3, state 5). Block convention: docs/c_blocks.md. */
#ifndef PB_IOFL_SWINGUP_H
#define PB_IOFL_SWINGUP_H

#include <stddef.h>

#include "swingup.h"

typedef struct {
    double J1, J2, J, g1, g2, b, b1, c1, margin, k_energy, pump_max, kp, kd, spin_psid, u_max, period;
} iofl_swingup_params;

typedef swingup_state iofl_swingup_state;

int iofl_swingup_setup(const iofl_swingup_params *p, iofl_swingup_state *s, double *y, char *msg, size_t msg_len);
void iofl_swingup_step(const iofl_swingup_params *p, iofl_swingup_state *s, long long tick, const double *u,
                       double *y);

#endif
