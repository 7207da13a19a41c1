/* C twins of pendubot_fmu.controllers.mpc.MPC1 and MPC2: problem 3.9 on the internal dynamics (3.4),
 * quasi-Newton with the rank-one update of eq. 5.9 (section 5.4.1), MPC-2 with the gradient of J
 * ('full') or the report's per-piece sensitivities ('report'). Design route: docs/c_blocks.md. */
#ifndef PB_MPC_H
#define PB_MPC_H

#include <stddef.h>

#define MPC1_TERMINAL_RICCATI 0
#define MPC1_TERMINAL_EXPLICIT 1
#define MPC1_INTEGRATOR_EULER 0
#define MPC1_INTEGRATOR_RK4 1
#define MPC1_SOLVER_QUASI_NEWTON 0
#define MPC1_SOLVER_EXACT 1
#define MPC2_TERMINAL_RICCATI 0
#define MPC2_TERMINAL_EXPLICIT 1
#define MPC2_INTEGRATOR_EULER 0
#define MPC2_INTEGRATOR_RK4 1
#define MPC2_SOLVER_QUASI_NEWTON 0
#define MPC2_SOLVER_EXACT 1
#define MPC2_GRADIENT_FULL 0
#define MPC2_GRADIENT_REPORT 1

/* mpc.MAX_PREDICTION_STEPS and mpc.LINEAR_ITERATIONS_PER_TICK */
#define MPC_MAX_PREDICTION_STEPS 2000
#define MPC_LINEAR_ITERATIONS_PER_TICK 500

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

/* The state of both: the design first (P, Hg, Fg, the prediction step), then the warm start. */
typedef struct {
    double P[4];            /* terminal weight */
    double H[4], F[4];      /* gradient map g = H lambda + F eta0 (n_lambda x n_lambda, n_lambda x 2) */
    double phi[4], gamma[2];/* one prediction step eta+ = phi eta + gamma lambda */
    double ff;              /* feed-forward gain on yref */
    double lam[2];          /* the previous solution (warm start) */
    double applied;         /* lambda applied in the current period */
    int n_lambda, sub_steps;
} mpc_state;

typedef mpc_state mpc1_state;
typedef mpc_state mpc2_state;

void mpc1_default_params(mpc1_params *p);
int mpc1_setup(const mpc1_params *p, mpc1_state *s, double *y, char *msg, size_t msg_len);
void mpc1_step(const mpc1_params *p, mpc1_state *s, long long tick, const double *u, double *y);

void mpc2_default_params(mpc2_params *p);
int mpc2_setup(const mpc2_params *p, mpc2_state *s, double *y, char *msg, size_t msg_len);
void mpc2_step(const mpc2_params *p, mpc2_state *s, long long tick, const double *u, double *y);

#endif
