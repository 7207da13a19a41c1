/* The shared part of the swing-up twins (pendubot_fmu.controllers.swingup.SwingUpBase): energy error,
 * arm reference and pumping term, header-only (static inline) for iofl_swingup.c and simple_swingup.c. */
#ifndef PB_SWINGUP_H
#define PB_SWINGUP_H

#include <math.h>
#include <stddef.h>

#include "pb_design.h"
#include "pendubot_model.h"

/* What a swing-up remembers: the energy target and whether the arm reference went up. */
typedef struct {
    double target;
    int arm_up;
} swingup_state;

/* SwingUpBase.terms: energy (J), psi_ref (rad) and the pumping term (rad/s^2), updating arm_up. */
static inline void swingup_terms(swingup_state *s, double J2, double J, double g2, double margin, double k_energy,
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

/* SwingUpBase.setup: the period, the mass matrix, the energy target; zero initial outputs. */
static inline int swingup_setup(double J1, double J2, double J, double g2, double margin, double period, swingup_state *s,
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

#endif
