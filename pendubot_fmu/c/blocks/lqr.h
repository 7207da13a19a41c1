/* C twin of pendubot_fmu.controllers.outer.LQROuter: lambda = -K eta (eq. 3.3), yref = arcsin(sat lambda)
 * (Appendix A.1). Block convention and design route: docs/c_blocks.md. */
#ifndef PB_LQR_H
#define PB_LQR_H

#include <stddef.h>

#define LQR_GAIN_DESIGN_PLACE 0
#define LQR_GAIN_DESIGN_LQR 1
#define LQR_DISCRETIZATION_AUTO 0
#define LQR_DISCRETIZATION_CONTINUOUS 1
#define LQR_DISCRETIZATION_DISCRETE 2

typedef struct {
    double J1, J2, J, g1, g2, b;
    int gain_design;
    double pole1, pole2;
    int candidate;
    double q11, q12, q22, r;
    int discretization;
    double lambda_max, period;
} lqr_params;

typedef struct {
    double K[2];      /* gains on [eta1, eta2] */
} lqr_state;

int lqr_setup(const lqr_params *p, lqr_state *s, double *y, char *msg, size_t msg_len);
void lqr_step(const lqr_params *p, lqr_state *s, long long tick, const double *u, double *y);

#endif
