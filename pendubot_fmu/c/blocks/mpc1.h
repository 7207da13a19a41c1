/* C twin of pendubot_fmu.controllers.mpc.MPC1: problem 3.9 on the internal dynamics (3.4) with one lambda,
 * quasi-Newton with the rank-one update of eq. 5.9 (section 5.4.1). Design route: docs/c_blocks.md. */
#ifndef PB_MPC1_H
#define PB_MPC1_H

#include <stddef.h>

#include "mpc_common.h"

#define MPC1_TERMINAL_RICCATI 0
#define MPC1_TERMINAL_EXPLICIT 1
#define MPC1_INTEGRATOR_EULER 0
#define MPC1_INTEGRATOR_RK4 1
#define MPC1_SOLVER_QUASI_NEWTON 0
#define MPC1_SOLVER_EXACT 1

typedef struct {
    double J1, J2, J, g1, g2, b;
    int candidate;
    double q11, q12, q22, r;
    int terminal;
    double p11, p12, p22, horizon, h_pred;
    int integrator, solver, max_iter;
    double tol;
    int delay;
    double alpha, lambda_max, ffgain, eps, period;
} mpc1_params;

typedef mpc_state mpc1_state;

int mpc1_setup(const mpc1_params *p, mpc1_state *s, double *y, char *msg, size_t msg_len);
void mpc1_step(const mpc1_params *p, mpc1_state *s, long long tick, const double *u, double *y);

#endif
