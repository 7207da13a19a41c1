/* The swing-up twins; mirror pendubot_fmu/controllers/swingup.py operation by operation. */
#include "iofl_swingup.h"
#include "simple_swingup.h"

#include "pb_design.h"
#include "pendubot_model.h"

void swingup_terms(swingup_state *s, double J2, double J, double g2, double margin, double k_energy,
                   double pump_max, double spin_psid, double phi, double phid, double psi, double psid,
                   double *energy, double *psi_ref, double *pump)
{
    double e = 0.5 * J2 * phid * phid + g2 * cos(phi), error, w;
    if (e >= s->target - margin)
        s->arm_up = 1;
    *psi_ref = s->arm_up ? 0.0 : PB_PI;
    error = s->target - e;
    if (error < 0.0 && fabs(psid) > spin_psid)
        error = 0.0;
    w = -k_energy * error * J * cos(psi - phi) * phid;
    *pump = pb_min(pb_max(w, -pump_max), pump_max);
    *energy = e;
}

static int base_setup(double J1, double J2, double J, double g2, double margin, double period, swingup_state *s,
                      double *y, char *msg, size_t msg_len)
{
    long long n_ticks;
    if (pb_ticks_of(period, "period", 0, &n_ticks, msg, msg_len) || pb_check_mass_matrix(J1, J2, J, msg, msg_len))
        return -1;
    s->target = g2 + margin;
    s->arm_up = 0;
    y[0] = 0.0;
    y[1] = 0.0;
    y[2] = 0.0;
    return 0;
}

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
    return base_setup(p->J1, p->J2, p->J, p->g2, p->margin, p->period, s, y, msg, msg_len);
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

void simple_swingup_default_params(simple_swingup_params *p)
{
    p->J1 = 0.22;
    p->J2 = 0.019;
    p->J = 0.0185;
    p->g1 = 1.7;
    p->g2 = 0.36;
    p->b = 3.2;
    p->margin = 0.03;
    p->k_energy = 2e5;
    p->pump_max = 300.0;
    p->kp = 30.0;
    p->kd = 6.0;
    p->spin_psid = 5.0;
    p->u_max = 5.0;
    p->period = PB_BASE_STEP;
}

int simple_swingup_setup(const simple_swingup_params *p, simple_swingup_state *s, double *y, char *msg,
                         size_t msg_len)
{
    return base_setup(p->J1, p->J2, p->J, p->g2, p->margin, p->period, s, y, msg, msg_len);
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
