/* C twin of pendubot_fmu.controllers.outer.PDOuter: yref = -K [J psi, J psid] (eqs. 3.6-3.7).
 * Block convention: docs/fmus.md, "C twins". */
#ifndef PB_PD_H
#define PB_PD_H

#include <stddef.h>

#define PD_GAIN_DESIGN_PLACE 0
#define PD_GAIN_DESIGN_LQR 1
#define PD_DISCRETIZATION_AUTO 0
#define PD_DISCRETIZATION_CONTINUOUS 1
#define PD_DISCRETIZATION_DISCRETE 2

typedef struct {
    double J1, J2, J, g1, g2, b;
    int gain_design;
    double pole1, pole2;
    int candidate;
    double q11, q12, q22, r;
    int discretization;
    double period;
} pd_params;

typedef struct {
    double K1, K2;
} pd_state;

int pd_setup(const pd_params *p, pd_state *s, double *y, char *msg, size_t msg_len);
void pd_step(const pd_params *p, pd_state *s, long long tick, const double *u, double *y);

#endif
