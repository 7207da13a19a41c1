/* C twin of the NLC outer loop; mirrors pendubot_fmu/controllers/outer.py operation by operation
 * (the gains: outer_design.h). */
#include "nlc.h"

#include "outer_design.h"
#include "pendubot_model.h"

int nlc_setup(const nlc_params *p, nlc_state *s, double *y, char *msg, size_t msg_len)
{
    int i;
    if (pb_check_mass_matrix(p->J1, p->J2, p->J, msg, msg_len))
        return -1;
    if (pb_outer_gains(p->gain_design == NLC_GAIN_DESIGN_LQR, p->pole1, p->pole2, p->candidate, p->q11, p->q12,
                       p->q22, p->r, p->discretization, p->g2, p->period, &s->K1, &s->K2, msg, msg_len))
        return -1;
    for (i = 0; i < 4; i++)
        y[i] = 0.0;
    return 0;
}

void nlc_step(const nlc_params *p, nlc_state *s, long long tick, const double *u, double *y)
{
    double eta1, eta2, lam;
    (void)tick;
    pb_internal_states(p->J, p->J2, u[0], u[1], u[2], u[3], !p->drop_phid, &eta1, &eta2);
    lam = -s->K1 * eta1 - s->K2 * eta2;
    lam = pb_min(pb_max(lam, -p->lambda_max), p->lambda_max);
    y[0] = asin(lam);
    y[1] = lam;
    y[2] = eta1;
    y[3] = eta2;
}
