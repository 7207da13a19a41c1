/* C twin of the PD outer loop; mirrors pendubot_fmu/controllers/outer.py operation by operation
 * (the gains: outer_design.h). */
#include "pd.h"

#include "outer_design.h"
#include "pendubot_model.h"

int pd_setup(const pd_params *p, pd_state *s, double *y, char *msg, size_t msg_len)
{
    int i;
    if (pb_check_mass_matrix(p->J1, p->J2, p->J, msg, msg_len))
        return -1;
    if (pb_outer_gains(p->gain_design == PD_GAIN_DESIGN_LQR, p->pole1, p->pole2, p->candidate, p->q11, p->q12,
                       p->q22, p->r, p->discretization, p->g2, p->period, &s->K1, &s->K2, msg, msg_len))
        return -1;
    for (i = 0; i < 4; i++)
        y[i] = 0.0;
    return 0;
}

void pd_step(const pd_params *p, pd_state *s, long long tick, const double *u, double *y)
{
    double eta1, eta2, lam;
    (void)tick;
    eta1 = p->J * u[2];
    eta2 = p->J * u[3];
    lam = -s->K1 * eta1 - s->K2 * eta2;
    y[0] = lam;
    y[1] = lam;
    y[2] = eta1;
    y[3] = eta2;
}
