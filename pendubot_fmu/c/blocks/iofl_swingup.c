/* C twin of the IOFL swing-up; mirrors pendubot_fmu/controllers/swingup.py operation by operation. */
#include "iofl_swingup.h"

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
