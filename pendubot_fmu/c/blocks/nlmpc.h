/* C twin of pendubot_fmu.controllers.mpc.NonlinearMPC: the nonlinear MPC of Appendix A.2 (states (psi, eta2),
 * dynamics A.10, two lambdas, Q of A.12), solved by the real-time Gauss-Newton iteration (gauss_newton.py,
 * solver 'rti') or by the report's SR1 quasi-Newton method (quasi_newton.py, solver 'quasi-newton').
 * Design route: docs/c_blocks.md. */
#ifndef PB_NLMPC_H
#define PB_NLMPC_H

#include <stddef.h>

#include "mpc_common.h"

#define NLMPC_TERMINAL_RICCATI 0
#define NLMPC_TERMINAL_EXPLICIT 1
#define NLMPC_INTEGRATOR_EULER 0
#define NLMPC_INTEGRATOR_RK4 1
#define NLMPC_SOLVER_RTI 0
#define NLMPC_SOLVER_QUASI_NEWTON 1

/* mpc.NLMPC_WORK_PER_SECOND, mpc.NEWTON_WORK_PER_SECOND, mpc.NEWTON_PASS_OVERHEAD */
#define NLMPC_WORK_PER_SECOND 25000
#define NLMPC_NEWTON_WORK_PER_SECOND 40000
#define NLMPC_NEWTON_PASS_OVERHEAD 5

typedef struct {
    double J1, J2, J, g1, g2, b;
    int candidate;
    double q11, q12, q22, r;
    int terminal;
    double p11, p12, p22, horizon, h_pred;
    int integrator, solver, max_iter;
    double tol;
    int delay;
    double alpha, lambda_max, ffgain, eps, cos_min;
    int newton_steps;
    double period;
} nlmpc_params;

/* The design first (P, Q, R, the feed-forward gain), then the real-time iteration's linearisation and the warm
 * start. H holds H00, H01, H11 (symmetric); G and K are row-major 2 x 2. */
typedef struct {
    double P[4], Q[4], R, ff;
    double shift, ahead_rest;       /* RealTimeIteration.shift and .ahead_rest */
    double x0_bar[2], lam_bar[2];   /* the point of the prepared linearisation */
    double g[2], H[3], G[4];        /* gradient, Gauss-Newton Hessian, d g / d x0 there */
    double d0[2], K[4];             /* H^-1 g, H^-1 G */
    double x0[2];                   /* the start state of the last call */
    double lam[2];                  /* the previous solution (warm start) */
    double applied;                 /* lambda applied in the current period */
    int half_steps;                 /* prediction steps per lambda piece (horizon / h_pred / 2) */
    int sub_steps, ahead_steps;
} nlmpc_state;

int nlmpc_setup(const nlmpc_params *p, nlmpc_state *s, double *y, char *msg, size_t msg_len);
void nlmpc_step(const nlmpc_params *p, nlmpc_state *s, long long tick, const double *u, double *y);

#endif
