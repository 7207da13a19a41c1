/* C twin of pendubot_fmu.controllers.fullstate.FullStateLQR: ubar = -K x on the 4-state linearisation of
 * eq. 2.1 about the upright, with the friction compensation of eq. 2.2. Design route: docs/c_blocks.md. */
#ifndef PB_LQR4_H
#define PB_LQR4_H

#include <stddef.h>

#define LQR4_DISCRETIZATION_AUTO 0
#define LQR4_DISCRETIZATION_CONTINUOUS 1
#define LQR4_DISCRETIZATION_DISCRETE 2

typedef struct {
    double J1, J2, J, g1, g2, b, b1, c1, q_phi, q_phid, q_psi, q_psid, r;
    int discretization, friction_compensation;
    double u_max, period;
} lqr4_params;

typedef struct {
    double K[4];      /* gains on [phi, phid, psi, psid] (V per rad, rad/s) */
    double b1, c1;    /* the compensated friction (0 without compensation) */
} lqr4_state;

int lqr4_setup(const lqr4_params *p, lqr4_state *s, double *y, char *msg, size_t msg_len);
void lqr4_step(const lqr4_params *p, lqr4_state *s, long long tick, const double *u, double *y);

/* fullstate.linearize_upright: A (4 x 4, row-major) by central differences of eq. 2.1 with step
 * 1e-6, B (4) exactly; the same operations as the Python function. */
void lqr4_linearize(const lqr4_params *p, double A[16], double B[4]);

#endif
