/* C twin of pendubot_fmu.controllers.outer.NLCOuter: lambda = -K eta (eq. 3.3), yref = asin(sat lambda)
 * (eqs. 3.8, 5.3). Block convention: docs/fmus.md, "C twins". */
#ifndef PB_NLC_H
#define PB_NLC_H

#include <stddef.h>

#define NLC_GAIN_DESIGN_PLACE 0
#define NLC_GAIN_DESIGN_LQR 1
#define NLC_DISCRETIZATION_AUTO 0
#define NLC_DISCRETIZATION_CONTINUOUS 1
#define NLC_DISCRETIZATION_DISCRETE 2

typedef struct {
    double J1, J2, J, g1, g2, b;
    int gain_design;
    double pole1, pole2;
    int candidate;
    double q11, q12, q22, r;
    int discretization;
    double lambda_max;
    int drop_phid;
    double period;
} nlc_params;

typedef struct {
    double K1, K2;
} nlc_state;

int nlc_setup(const nlc_params *p, nlc_state *s, double *y, char *msg, size_t msg_len);
void nlc_step(const nlc_params *p, nlc_state *s, long long tick, const double *u, double *y);

#endif
