/* C twin of the inner loop; mirrors pendubot_fmu/controllers/inner.py operation by operation. */
#include "inner.h"

#include "pb_design.h"
#include "pendubot_model.h"

int inner_setup(const inner_params *p, inner_state *s, double *y, char *msg, size_t msg_len)
{
    int i;
    long long n_ticks;
    if (pb_check_mass_matrix(p->J1, p->J2, p->J, msg, msg_len))
        return -1;
    if (pb_ticks_of(p->period, "period", 0, &n_ticks, msg, msg_len))
        return -1;
    s->k_phi = 1.0 / (p->eps * p->eps);
    s->k_phid = 2.0 / p->eps;
    s->b1 = p->friction_compensation ? p->b1 : 0.0;
    s->c1 = p->friction_compensation ? p->c1 : 0.0;
    s->adapt = p->adapt_friction && p->friction_compensation;
    s->step_s = (double)n_ticks * PB_BASE_STEP;
    s->bounds[0] = (1.0 - p->adapt_range) * s->b1;
    s->bounds[1] = (1.0 + p->adapt_range) * s->b1;
    s->bounds[2] = (1.0 - p->adapt_range) * s->c1;
    s->bounds[3] = (1.0 + p->adapt_range) * s->c1;
    s->p11 = p->adapt_p0;
    s->p12 = 0.0;
    s->p22 = p->adapt_p0;
    s->u_prev[0] = s->u_prev[1] = 0.0;
    s->torque_head = s->torque_count = 0;
    s->have_prev = 0;
    s->moving = 0;
    s->pending_head = s->pending_count = 0;
    for (i = 0; i < 6; i++)
        y[i] = 0.0;
    return 0;
}

/* model.arm_torque: eq. 2.1 inverted for the arm, the torque besides friction that gives psi_dd. */
static double arm_torque(const inner_params *p, double phi, double phid, double psi, double psid, double psi_dd)
{
    double d = psi - phi;
    double jc = p->J * cos(d), js = p->J * sin(d);
    double r_arm = p->g1 * sin(psi) - js * phid * phid;
    double r_pend = p->g2 * sin(phi) + js * psid * psid;
    double phi_dd = (r_pend - jc * psi_dd) / p->J2;
    return p->J1 * psi_dd + jc * phi_dd - r_arm;
}

/* inner.rls_friction_update, operation by operation. */
static void rls_friction_update(double *b1, double *c1, double *p11, double *p12, double *p22, double x1,
                                double x2, double yv, double lam)
{
    double q1 = *p11 * x1 + *p12 * x2;
    double q2 = *p12 * x1 + *p22 * x2;
    double d = lam + x1 * q1 + x2 * q2;
    double k1 = q1 / d;
    double k2 = q2 / d;
    double e = yv - (*b1 * x1 + *c1 * x2);
    *b1 = *b1 + k1 * e;
    *c1 = *c1 + k2 * e;
    *p11 = (*p11 - k1 * q1) / lam;
    *p12 = (*p12 - k1 * q2) / lam;
    *p22 = (*p22 - k2 * q2) / lam;
}

/* InnerLoop.adapt_step: a new row of the arm equation at the previous tick, and the update by the row
 * adapt_hold ticks older once the arm has kept moving since. */
static void adapt_step(const inner_params *p, inner_state *s, double phi, double phid, double psi, double psid,
                       int singular)
{
    double torque_f, psid_mid, psi_dd, yv, b1, c1, p11, p12, p22, trace;
    double *row;
    int cap = p->adapt_delay + 1, slot;
    slot = (s->torque_head + s->torque_count) % cap;
    s->torques[slot] = p->b * 0.5 * (s->u_prev[0] + s->u_prev[1]);
    s->torque_count++;
    if (s->torque_count <= p->adapt_delay)
        return;
    torque_f = s->torques[s->torque_head];
    s->torque_head = (s->torque_head + 1) % cap;
    s->torque_count--;
    if (!s->have_prev) {
        s->have_prev = 1;
        s->prev[0] = phi; s->prev[1] = phid; s->prev[2] = psi; s->prev[3] = psid;
        return;
    }
    {
        double prev[4];
        prev[0] = s->prev[0]; prev[1] = s->prev[1]; prev[2] = s->prev[2]; prev[3] = s->prev[3];
        s->prev[0] = phi; s->prev[1] = phid; s->prev[2] = psi; s->prev[3] = psid;
        psid_mid = 0.5 * (psid + prev[3]);
        if (singular || fabs(psid_mid) < p->adapt_v_dead || pb_sign(psid) != pb_sign(prev[3])) {
            s->moving = 0;
            s->pending_count = 0;
            s->pending_head = 0;
            return;
        }
        s->moving++;
        if (s->moving <= p->adapt_hold)
            return;
        psi_dd = (psid - prev[3]) / s->step_s;
        yv = torque_f - arm_torque(p, prev[0], 0.5 * (phid + prev[1]), prev[2], psid_mid, psi_dd);
    }
    cap = p->adapt_hold + 1;
    row = s->pending[(s->pending_head + s->pending_count) % cap];
    row[0] = psid_mid;
    row[1] = pb_sign(psid_mid);
    row[2] = yv;
    s->pending_count++;
    if (s->pending_count <= p->adapt_hold)
        return;
    row = s->pending[s->pending_head];
    s->pending_head = (s->pending_head + 1) % cap;
    s->pending_count--;
    b1 = s->b1;
    c1 = s->c1;
    p11 = s->p11;
    p12 = s->p12;
    p22 = s->p22;
    rls_friction_update(&b1, &c1, &p11, &p12, &p22, row[0], row[1], row[2], p->adapt_forgetting);
    trace = p11 + p22;
    if (trace > 2.0 * p->adapt_p0) {
        double scale = 2.0 * p->adapt_p0 / trace;
        p11 = p11 * scale;
        p12 = p12 * scale;
        p22 = p22 * scale;
    }
    s->p11 = p11;
    s->p12 = p12;
    s->p22 = p22;
    s->b1 = pb_min(pb_max(b1, s->bounds[0]), s->bounds[1]);
    s->c1 = pb_min(pb_max(c1, s->bounds[2]), s->bounds[3]);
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
    if (s->adapt)
        adapt_step(p, s, phi, phid, psi, psid, singular);
    friction = pb_arm_friction(s->b1, s->c1, psid);
    y[0] = pb_clamp_voltage((tau + friction) / p->b, p->u_max);
    if (s->adapt) {
        s->u_prev[0] = s->u_prev[1];
        s->u_prev[1] = y[0];
    }
    y[1] = v;
    y[2] = tau;
    y[3] = singular ? 1.0 : 0.0;
    y[4] = s->b1;
    y[5] = s->c1;
}
