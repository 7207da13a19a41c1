/* C twin of pendubot_fmu.controllers.mpc.MPC2: problem 3.9 on the internal dynamics (3.4) with two lambdas (only
 * lambda1 applied), the gradient of J ('full') or the report's per-piece sensitivities ('report'). Design route: docs/c_blocks.md. */
#ifndef PB_MPC2_H
#define PB_MPC2_H

#include <stddef.h>

#include "mpc_common.h"

#define MPC2_TERMINAL_RICCATI 0
#define MPC2_TERMINAL_EXPLICIT 1
#define MPC2_INTEGRATOR_EULER 0
#define MPC2_INTEGRATOR_RK4 1
#define MPC2_SOLVER_QUASI_NEWTON 0
#define MPC2_SOLVER_EXACT 1
#define MPC2_GRADIENT_FULL 0
#define MPC2_GRADIENT_REPORT 1

typedef struct {
    double J1, J2, J, g1, g2, b;
    int candidate;
    double q11, q12, q22, r;
    int terminal;
    double p11, p12, p22, horizon, h_pred;
    int integrator, solver, max_iter;
    double tol;
    int delay;
    double alpha, lambda_max, ffgain, eps;
    int gradient;
    double period;
} mpc2_params;

typedef mpc_state mpc2_state;

int mpc2_setup(const mpc2_params *p, mpc2_state *s, double *y, char *msg, size_t msg_len);
void mpc2_step(const mpc2_params *p, mpc2_state *s, long long tick, const double *u, double *y);

#endif
