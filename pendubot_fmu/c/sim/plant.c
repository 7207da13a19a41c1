/* The eq. 2.1 plant; see plant.h. Mirrors pendubot_fmu/plant/plant.py operation by operation. */
#include "plant.h"

#include <math.h>
#include <string.h>

#include "plant_defaults.h"

#define TWO_PI (2.0 * 3.14159265358979323846)

void eq21_default_params(eq21_params *p)
{
    p->J1 = EQ21_DEFAULT_J1;
    p->J2 = EQ21_DEFAULT_J2;
    p->J = EQ21_DEFAULT_J;
    p->g1 = EQ21_DEFAULT_g1;
    p->g2 = EQ21_DEFAULT_g2;
    p->b = EQ21_DEFAULT_b;
    p->b1 = EQ21_DEFAULT_b1;
    p->c1 = EQ21_DEFAULT_c1;
    p->c2 = EQ21_DEFAULT_c2;
    p->substeps = EQ21_DEFAULT_substeps;
}

int eq21_set(eq21_params *p, eq21_state *x0, const char *name, double value)
{
    struct { const char *name; double *field; int positive; } table[] = {
        {"J1", &p->J1, 1}, {"J2", &p->J2, 1}, {"J", &p->J, 1}, {"g1", &p->g1, 1},
        {"g2", &p->g2, 1}, {"b", &p->b, 1}, {"b1", &p->b1, 0}, {"c1", &p->c1, 0},
        {"c2", &p->c2, 0}, {"phi0", &x0->phi, -1}, {"phid0", &x0->phid, -1},
        {"psi0", &x0->psi, -1}, {"psid0", &x0->psid, -1},
    };
    size_t i;
    if (!isfinite(value))
        return -1;
    if (strcmp(name, "substeps") == 0) {
        if (value < 1.0 || value > 1000.0 || value != floor(value))
            return -1;
        p->substeps = (int)value;
        return 0;
    }
    for (i = 0; i < sizeof table / sizeof table[0]; i++) {
        if (strcmp(name, table[i].name) == 0) {
            if ((table[i].positive == 1 && !(value > 0.0)) || (table[i].positive == 0 && value < 0.0))
                return -1;
            *table[i].field = value;
            return 0;
        }
    }
    return -1;
}

static double sign(double v)
{
    return v > 0.0 ? 1.0 : (v < 0.0 ? -1.0 : 0.0);
}

/* Accelerations of eq. 2.1 solved for (phi_dd, psi_dd) with the arm's constant torque arm_const. */
static void deriv(const eq21_params *p, double arm_const, double tau_d, double ph, double phd, double ps,
                  double psd, double *acc_phi, double *acc_psi)
{
    double d = ps - ph;
    double jc = p->J * cos(d);
    double js = p->J * sin(d);
    double r_arm = arm_const - p->b1 * psd + p->g1 * sin(ps) - js * phd * phd;
    double r_pend = tau_d + p->g2 * sin(ph) + js * psd * psd;
    double a;
    if (p->c2 != 0.0)
        r_pend -= p->c2 * sign(phd - psd);
    a = p->J1 * p->J2 - jc * jc;
    *acc_phi = (p->J1 * r_pend - jc * r_arm) / a;
    *acc_psi = (p->J2 * r_arm - jc * r_pend) / a;
}

static double stuck_acc(const eq21_params *p, double tau_d, double ph, double phd)
{
    return (tau_d - p->c2 * sign(phd) + p->g2 * sin(ph)) / p->J2;
}

/* RK4 sub-step of the pendulum alone while static friction holds the arm. */
static void stuck_substep(const eq21_params *p, eq21_state *x, double tau_d, double h)
{
    double phi = x->phi, phid = x->phid;
    double hh = 0.5 * h;
    double k1 = stuck_acc(p, tau_d, phi, phid);
    double v2 = phid + hh * k1;
    double k2 = stuck_acc(p, tau_d, phi + hh * phid, v2);
    double v3 = phid + hh * k2;
    double k3 = stuck_acc(p, tau_d, phi + hh * v2, v3);
    double v4 = phid + h * k3;
    double k4 = stuck_acc(p, tau_d, phi + h * v3, v4);
    x->phi = phi + h / 6.0 * (phid + 2.0 * v2 + 2.0 * v3 + v4);
    x->phid = phid + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
    x->psid = 0.0;
}

static void substep(const eq21_params *p, eq21_state *x, double torque, double tau_d, double h)
{
    double phi = x->phi, phid = x->phid, psi = x->psi, psid = x->psid;
    double coulomb, arm_const, hh, h6;
    double k1a, k1b, k2a, k2b, k3a, k3b, k4a, k4b;
    double phid2, psid2, phid3, psid3, phid4, psid4, psid_n;

    if (p->c1 > 0.0 && psid == 0.0) {
        double phi_dd = (tau_d - p->c2 * sign(phid) + p->g2 * sin(phi)) / p->J2;
        double hold = torque + p->g1 * sin(psi) - p->J * sin(psi - phi) * phid * phid
                      - p->J * cos(psi - phi) * phi_dd;
        if (fabs(hold) <= p->c1) {
            stuck_substep(p, x, tau_d, h);
            return;
        }
        coulomb = copysign(p->c1, hold);
    } else {
        coulomb = copysign(p->c1, psid);
    }
    arm_const = torque - coulomb;
    hh = 0.5 * h;
    deriv(p, arm_const, tau_d, phi, phid, psi, psid, &k1a, &k1b);
    phid2 = phid + hh * k1a;
    psid2 = psid + hh * k1b;
    deriv(p, arm_const, tau_d, phi + hh * phid, phid2, psi + hh * psid, psid2, &k2a, &k2b);
    phid3 = phid + hh * k2a;
    psid3 = psid + hh * k2b;
    deriv(p, arm_const, tau_d, phi + hh * phid2, phid3, psi + hh * psid2, psid3, &k3a, &k3b);
    phid4 = phid + h * k3a;
    psid4 = psid + h * k3b;
    deriv(p, arm_const, tau_d, phi + h * phid3, phid4, psi + h * psid3, psid4, &k4a, &k4b);
    h6 = h / 6.0;
    x->phi = phi + h6 * (phid + 2.0 * phid2 + 2.0 * phid3 + phid4);
    x->phid = phid + h6 * (k1a + 2.0 * k2a + 2.0 * k3a + k4a);
    x->psi = psi + h6 * (psid + 2.0 * psid2 + 2.0 * psid3 + psid4);
    psid_n = psid + h6 * (k1b + 2.0 * k2b + 2.0 * k3b + k4b);
    if (p->c1 > 0.0 && psid_n * coulomb < 0.0)
        psid_n = 0.0;
    x->psid = psid_n;
}

void eq21_step_torque(const eq21_params *p, eq21_state *x, double torque, double tau_d, double dt)
{
    double h = dt / p->substeps;
    int i;
    for (i = 0; i < p->substeps; i++)
        substep(p, x, torque, tau_d, h);
}

void eq21_step(const eq21_params *p, eq21_state *x, double u, double tau_d, double dt)
{
    eq21_step_torque(p, x, p->b * u, tau_d, dt);
}

int32_t plant_angle_to_counts(double angle, int bits)
{
    int64_t n = (int64_t)1 << bits;
    int64_t half = n >> 1;
    int64_t c = (int64_t)floor(angle * (double)n / TWO_PI + 0.5);
    int64_t m = (c + half) % n;
    if (m < 0)
        m += n;
    return (int32_t)(m - half);
}

void plant_encoder_counts(const eq21_state *x, int bits, int32_t *get_a, int32_t *get_b)
{
    *get_a = plant_angle_to_counts(x->psi - 3.14159265358979323846, bits);
    *get_b = plant_angle_to_counts(x->phi - x->psi, bits);
}
