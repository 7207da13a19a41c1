/* C twin of the full-state LQR; mirrors pendubot_fmu/controllers/fullstate.py operation by operation. */
#include "lqr4.h"

#include <stdio.h>

#include "pb_design.h"
#include "pendubot_model.h"

/* linearize_upright's field(x, arm_torque) = [phid, phi_dd, psid, psi_dd] */
static void field(const lqr4_params *p, const double x[4], double arm_torque, double f[4])
{
    double phi_dd, psi_dd;
    pb_accelerations(p->J1, p->J2, p->J, p->g1, p->g2, x[0], x[1], x[2], x[3], arm_torque, 0.0, &phi_dd, &psi_dd);
    f[0] = x[1];
    f[1] = phi_dd;
    f[2] = x[3];
    f[3] = psi_dd;
}

void lqr4_linearize(const lqr4_params *p, double A[16], double B[4])
{
    const double step = 1e-6;
    double plus[4], minus[4], fp[4], fm[4], zero[4] = {0.0, 0.0, 0.0, 0.0};
    int i, j;
    for (j = 0; j < 4; j++) {
        for (i = 0; i < 4; i++) {
            double e = i == j ? 1.0 : 0.0;
            plus[i] = step * e;
            minus[i] = -step * e;
        }
        field(p, plus, 0.0, fp);
        field(p, minus, 0.0, fm);
        for (i = 0; i < 4; i++)
            A[i * 4 + j] = (fp[i] - fm[i]) / (2.0 * step);
    }
    field(p, zero, p->b, fp);
    field(p, zero, 0.0, fm);
    for (i = 0; i < 4; i++)
        B[i] = fp[i] - fm[i];
}

int lqr4_setup(const lqr4_params *p, lqr4_state *s, double *y, char *msg, size_t msg_len)
{
    double A[16], B[4], Q[16] = {0.0}, X[16];
    long long n_ticks;
    int status;
    if (pb_ticks_of(p->period, "period", 0, &n_ticks, msg, msg_len))
        return -1;
    if (pb_check_mass_matrix(p->J1, p->J2, p->J, msg, msg_len))
        return -1;
    lqr4_linearize(p, A, B);
    Q[0] = p->q_phi;
    Q[5] = p->q_phid;
    Q[10] = p->q_psi;
    Q[15] = p->q_psid;
    if (p->discretization == LQR4_DISCRETIZATION_DISCRETE
        || (p->discretization == LQR4_DISCRETIZATION_AUTO && n_ticks > 1)) {
        double Ad[16], Bd[4];
        pb_c2d_zoh(4, A, B, (double)n_ticks * PB_BASE_STEP, Ad, Bd);
        status = pb_dare(4, Ad, Bd, Q, p->r, X, s->K);
    } else {
        status = pb_care(4, A, B, Q, p->r, X, s->K);
    }
    if (status) {
        snprintf(msg, msg_len, "q_phi: LQR design failed: no stabilising Riccati solution for "
                 "Q = diag(%g, %g, %g, %g), R = %g", p->q_phi, p->q_phid, p->q_psi, p->q_psid, p->r);
        return -1;
    }
    s->b1 = p->friction_compensation ? p->b1 : 0.0;
    s->c1 = p->friction_compensation ? p->c1 : 0.0;
    y[0] = 0.0;
    y[1] = 0.0;
    return 0;
}

void lqr4_step(const lqr4_params *p, lqr4_state *s, long long tick, const double *u, double *y)
{
    double u_lqr = -(s->K[0] * u[0] + s->K[1] * u[1] + s->K[2] * u[2] + s->K[3] * u[3]);
    double volts = u_lqr + pb_arm_friction(s->b1, s->c1, u[3]) / p->b;
    (void)tick;
    y[0] = pb_min(pb_max(volts, -p->u_max), p->u_max);
    y[1] = u_lqr;
}
