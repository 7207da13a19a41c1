/* C twin of pendubot_fmu.controllers.inner.InnerLoop: IOFL (eq. 3.1) + linear PD (eq. 5.1) with friction
 * compensation (eq. 2.2). Block convention: docs/fmus.md, "C twins". */
#ifndef PB_INNER_H
#define PB_INNER_H

#include <stddef.h>

typedef struct {
    double J1, J2, J, g1, g2, b, b1, c1, eps;
    int friction_compensation;
    double u_max, cos_min, period;
} inner_params;

typedef struct {
    double k_phi, k_phid, b1, c1;   /* the gains of eq. 5.1 and the compensated friction */
} inner_state;

void inner_default_params(inner_params *p);
int inner_setup(const inner_params *p, inner_state *s, double *y, char *msg, size_t msg_len);
void inner_step(const inner_params *p, inner_state *s, long long tick, const double *u, double *y);

#endif
