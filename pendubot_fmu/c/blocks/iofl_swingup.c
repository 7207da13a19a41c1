/* C twin of the IOFL swing-up; mirrors pendubot_fmu/controllers/swingup.py operation by operation. */
#include "iofl_swingup.h"

void iofl_swingup_default_params(iofl_swingup_params *p)
{
    p->J1 = 0.22;
    p->J2 = 0.019;
    p->J = 0.0185;
    p->g1 = 1.7;
    p->g2 = 0.36;
    p->b = 3.2;
    p->b1 = 0.5;
    p->c1 = 2.41;
    p->margin = 0.03;
    p->k_energy = 20000.0;
    p->pump_max = 300.0;
    p->kp = 30.0;
    p->kd = 6.0;
    p->spin_psid = 0.0;
    p->u_max = 5.0;
    p->period = PB_BASE_STEP;
}

int iofl_swingup_setup(const iofl_swingup_params *p, iofl_swingup_state *s, double *y, char *msg, size_t msg_len)
{
    return swingup_setup(p->J1, p->J2, p->J, p->g2, p->margin, p->period, s, y, msg, msg_len);
}

void iofl_swingup_step(const iofl_swingup_params *p, iofl_swingup_state *s, long long tick, const double *u,
                       double *y)
{
    double phi = u[0], phid = u[1], psi = u[2], psid = u[3], energy, psi_ref, pump, w, torque;
    (void)tick;
    swingup_terms(s, p->J2, p->J, p->g2, p->margin, p->k_energy, p->pump_max, p->spin_psid, phi, phid, psi, psid,
                  &energy, &psi_ref, &pump);
    w = -p->kp * pb_wrap(psi - psi_ref, 0) - p->kd * psid + pump;
    torque = pb_arm_torque(p->J1, p->J2, p->J, p->g1, p->g2, phi, phid, psi, psid, w) + p->b1 * psid
             + p->c1 * pb_sign(psid);
    y[0] = pb_clamp_voltage(torque / p->b, p->u_max);
    y[1] = energy;
    y[2] = psi_ref;
}
