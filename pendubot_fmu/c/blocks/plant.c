/* C twin of the plant block; mirrors pendubot_fmu/plant/plant.py and encoder.py operation by operation
 * (the dynamics: sim/plant.c, which the firmware compiles too; the noise: CPython's Mersenne Twister and
 * random.gauss, pb_random.h). */
#include "plant.h"

#include "pb_random.h"
#include "pendubot_model.h"

/* Plant._measure: the outputs for the current state and the applied voltage. */
static void measure(const plant_params *p, plant_state *s, double volts, double *y)
{
    int32_t count_a, count_b;
    double res, psi_m, phi_m;
    eq21_state noisy = s->x;
    if (p->noise_std > 0.0) {
        noisy.phi = s->x.phi + pb_gauss(&s->rng, p->noise_std);
        noisy.psi = s->x.psi + pb_gauss(&s->rng, p->noise_std);
    }
    plant_encoder_counts(&noisy, p->encoder_bits, &count_a, &count_b);
    res = PB_TWO_PI / (double)((int64_t)1 << p->encoder_bits);
    psi_m = pb_wrap(count_a * res, 1);
    phi_m = pb_wrap(psi_m + count_b * res, 0);
    y[0] = s->x.phi;
    y[1] = s->x.phid;
    y[2] = s->x.psi;
    y[3] = s->x.psid;
    y[4] = phi_m;
    y[5] = psi_m;
    y[6] = volts;
    y[7] = (double)count_a;
    y[8] = (double)count_b;
}

int plant_setup(const plant_params *p, plant_state *s, double *y, char *msg, size_t msg_len)
{
    if (pb_check_mass_matrix(p->J1, p->J2, p->J, msg, msg_len))
        return -1;
    if (!(p->dac_bits == 0 || (2 <= p->dac_bits && p->dac_bits <= 24))) {
        snprintf(msg, msg_len, "dac_bits: must be 0 or in [2, 24] (got %d)", p->dac_bits);
        return -1;
    }
    s->model.J1 = p->J1;
    s->model.J2 = p->J2;
    s->model.J = p->J;
    s->model.g1 = p->g1;
    s->model.g2 = p->g2;
    s->model.b = p->b;
    s->model.b1 = p->b1;
    s->model.c1 = p->c1;
    s->model.c2 = p->c2;
    s->model.substeps = p->substeps;
    s->x.phi = p->phi0;
    s->x.phid = p->phid0;
    s->x.psi = p->psi0;
    s->x.psid = p->psid0;
    pb_seed_int(&s->rng, p->seed);
    measure(p, s, 0.0, y);
    return 0;
}

/* Plant.actuate: saturation, then the DAC (encoder.dac_code, encoder.dac_volts). */
static double actuate(const plant_params *p, double volts)
{
    if (p->saturation)
        volts = pb_min(pb_max(volts, -p->u_max), p->u_max);
    if (p->dac_bits) {
        double half = (double)((int64_t)1 << (p->dac_bits - 1));
        double code = floor(volts / p->u_max * half + 0.5);
        if (p->saturation)
            code = pb_min(pb_max(code, -half), half - 1.0);
        volts = code * p->u_max / half;
    }
    return volts;
}

void plant_step(const plant_params *p, plant_state *s, long long tick, const double *u, double *y)
{
    double volts = actuate(p, u[0]);
    double torque = p->b * volts + u[2];
    long long n_ticks = (long long)floor(p->period / PB_BASE_STEP + 0.5);
    (void)tick;
    eq21_step_torque(&s->model, &s->x, torque, u[1], (double)n_ticks * PB_BASE_STEP);
    measure(p, s, volts, y);
}
