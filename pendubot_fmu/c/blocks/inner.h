/* C twin of pendubot_fmu.controllers.inner.InnerLoop: IOFL (eq. 3.1) + linear PD (eq. 5.1) with friction
 * compensation (eq. 2.2) and the optional online friction estimate (recursive least squares on the arm
 * row of eq. 2.1). Block convention: docs/fmus.md, "C twins". */
#ifndef PB_INNER_H
#define PB_INNER_H

#include <stddef.h>

/* The bounds of the estimate's delay lines: adapt_delay and adapt_hold are declared at most these. */
#define INNER_MAX_DELAY 200
#define INNER_MAX_HOLD 1000

typedef struct {
    double J1, J2, J, g1, g2, b, b1, c1, eps;
    int friction_compensation;
    double u_max, cos_min;
    int adapt_friction;
    double adapt_forgetting, adapt_p0, adapt_range, adapt_v_dead;
    int adapt_hold, adapt_delay;
    double period;
} inner_params;

typedef struct {
    double k_phi, k_phid, b1, c1;   /* the gains of eq. 5.1 and the compensated friction */
    int adapt;                      /* adapt_friction and friction_compensation */
    double step_s;                  /* the period in s, n_ticks * 5 ms */
    double bounds[4];               /* b1 low, b1 high, c1 low, c1 high */
    double p11, p12, p22;           /* the estimate's covariance */
    double u_prev[2];               /* the voltages of the two previous ticks, oldest first */
    double torques[INNER_MAX_DELAY + 1];   /* ring of the last adapt_delay (+1) torques */
    int torque_head, torque_count;
    int have_prev;
    double prev[4];                 /* phi, phid, psi, psid of the previous tick */
    int moving;                     /* ticks the arm has moved in one direction */
    double pending[INNER_MAX_HOLD + 1][3];  /* ring of rows (x1, x2, y) waiting for adapt_hold more ticks */
    int pending_head, pending_count;
} inner_state;

int inner_setup(const inner_params *p, inner_state *s, double *y, char *msg, size_t msg_len);
void inner_step(const inner_params *p, inner_state *s, long long tick, const double *u, double *y);

#endif
