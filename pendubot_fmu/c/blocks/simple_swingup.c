/* C twin of the simple swing-up; mirrors pendubot_fmu/controllers/swingup.py operation by operation. */
#include "simple_swingup.h"

int simple_swingup_setup(const simple_swingup_params *p, simple_swingup_state *s, double *y, char *msg,
                         size_t msg_len)
{
    return swingup_setup(p->J1, p->J2, p->J, p->g2, p->margin, p->period, s, y, msg, msg_len);
}

void simple_swingup_step(const simple_swingup_params *p, simple_swingup_state *s, long long tick, const double *u,
                         double *y)
{
    double phi = u[0], phid = u[1], psi = u[2], psid = u[3], energy, psi_ref, pump, volts;
    (void)tick;
    swingup_terms(s, p->J2, p->J, p->g2, p->margin, p->k_energy, p->pump_max, p->spin_psid, phi, phid, psi, psid,
                  &energy, &psi_ref, &pump);
    volts = 0.1 * (-p->kp * pb_wrap(psi - psi_ref, 0) - p->kd * psid + pump);
    y[0] = pb_clamp_voltage(volts, p->u_max);
    y[1] = energy;
    y[2] = psi_ref;
}
