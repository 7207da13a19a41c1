/* C twin of the excitation source; mirrors pendubot_fmu/controllers/excitation.py and signals.multisine /
 * signals.chirp operation by operation. */
#include "excitation.h"

#include <math.h>
#include <stdio.h>

#include "pb_design.h"
#include "pendubot_model.h"

int excitation_setup(const excitation_params *p, excitation_state *s, double *y, char *msg, size_t msg_len)
{
    long long n_ticks;
    if (pb_ticks_of(p->period, "period", 0, &n_ticks, msg, msg_len))
        return -1;
    if (p->kind != EXCITATION_KIND_PULSE && p->f_low > p->f_high) {
        snprintf(msg, msg_len, "f_low: must be <= f_high (%g Hz) (got %g)", p->f_high, p->f_low);
        return -1;
    }
    s->n_sines = floor((p->f_high - p->f_low) / p->f_step + 1e-9) + 1.0;
    s->sine_amplitude = p->amplitude * sqrt(2.0 / s->n_sines);
    y[0] = 0.0;
    y[1] = 0.0;
    return 0;
}

/* signals.multisine: Schroeder phases, sine k of n at f_low + (k - 1) f_step. */
static double excitation_multisine(const excitation_params *p, const excitation_state *s, double t)
{
    double total = 0.0, k;
    for (k = 1.0; k <= s->n_sines; k += 1.0)
        total += sin(PB_TWO_PI * (p->f_low + (k - 1.0) * p->f_step) * t - PB_PI * k * (k - 1.0) / s->n_sines);
    return s->sine_amplitude * total;
}

/* Excitation.voltage: the voltage at t (s) before the guard and the clamp. */
static double excitation_voltage(const excitation_params *p, const excitation_state *s, double t)
{
    const double tau = t - p->start;
    if (tau < 0.0 || tau > p->length)
        return 0.0;
    if (p->kind == EXCITATION_KIND_MULTISINE)
        return excitation_multisine(p, s, tau);
    if (p->kind == EXCITATION_KIND_CHIRP) {
        if (!(0.0 <= tau && tau <= p->length))
            return 0.0;
        return p->amplitude * sin(PB_TWO_PI * (p->f_low * tau + 0.5 * (p->f_high - p->f_low) / p->length * tau * tau));
    }
    return tau < p->length ? p->amplitude : 0.0;
}

void excitation_step(const excitation_params *p, excitation_state *s, long long tick, const double *u, double *y)
{
    const double excursion = fabs(pb_wrap(u[0] - p->psi_rest, 0));
    /* blocks.tick_time: tick / 200, correctly rounded */
    y[0] = excursion > p->psi_bound ? 0.0 : pb_clamp_voltage(excitation_voltage(p, s, (double)tick / 200.0), p->u_max);
    y[1] = excursion;
}
