/* C twin of the inner loop; mirrors pendubot_fmu/controllers/inner.py operation by operation. */
#include "inner.h"

#include "pendubot_model.h"

void inner_default_params(inner_params *p)
{
    p->J1 = 0.22;
    p->J2 = 0.019;
    p->J = 0.0185;
    p->g1 = 1.7;
    p->g2 = 0.36;
    p->b = 3.2;
    p->b1 = 0.5;
    p->c1 = 2.41;
    p->eps = 0.05;
    p->friction_compensation = 1;
    p->u_max = 5.0;
    p->cos_min = 0.05;
    p->period = PB_BASE_STEP;
}

int inner_setup(const inner_params *p, inner_state *s, double *y, char *msg, size_t msg_len)
{
    int i;
    if (pb_check_mass_matrix(p->J1, p->J2, p->J, msg, msg_len))
        return -1;
    s->k_phi = 1.0 / (p->eps * p->eps);
    s->k_phid = 2.0 / p->eps;
    s->b1 = p->friction_compensation ? p->b1 : 0.0;
    s->c1 = p->friction_compensation ? p->c1 : 0.0;
    for (i = 0; i < 4; i++)
        y[i] = 0.0;
    return 0;
}

void inner_step(const inner_params *p, inner_state *s, long long tick, const double *u, double *y)
{
    double phi = u[0], phid = u[1], psi = u[2], psid = u[3], yref = u[4];
    double lf2h, lglfh, c, tau, friction;
    double v = -s->k_phi * (phi - yref) - s->k_phid * phid;
    int singular;
    (void)tick;
    pb_lie_terms(p->J1, p->J2, p->J, p->g1, p->g2, phi, phid, psi, psid, &lf2h, &lglfh, &c);
    singular = fabs(c) < p->cos_min;
    if (singular) {
        double a = p->J1 * p->J2 - pb_pow2(p->J * c);
        lglfh = -p->J * copysign(p->cos_min, c) / a;
    }
    tau = (v - lf2h) / lglfh;
    friction = pb_arm_friction(s->b1, s->c1, psid);
    y[0] = pb_clamp_voltage((tau + friction) / p->b, p->u_max);
    y[1] = v;
    y[2] = tau;
    y[3] = singular ? 1.0 : 0.0;
}
