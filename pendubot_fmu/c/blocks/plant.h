/* C twin of pendubot_fmu.plant.Plant: eq. 2.1 with stiction and RK4 sub-steps (sim/plant.c, which the
 * rig firmware compiles too), actuator saturation, DAC, 14-bit encoders and Python's Gaussian measurement
 * noise. Block convention: docs/fmus.md, "C twins". */
#ifndef PB_PLANT_H
#define PB_PLANT_H

#include <stddef.h>
#include <stdint.h>

#include "pb_random.h"
#include "sim/plant.h"

typedef struct {
    double J1, J2, J, g1, g2, b, b1, c1, c2, phi0, phid0, psi0, psid0;
    int substeps, saturation;
    double u_max;
    int dac_bits, encoder_bits;
    double noise_std;
    int seed;
    double period;
} plant_params;

typedef struct {
    eq21_params model;        /* the firmware plant's parameters */
    eq21_state x;             /* [phi, phid, psi, psid] */
    pb_random rng;            /* Python's random.Random(seed) of the measurement noise */
} plant_state;

int plant_setup(const plant_params *p, plant_state *s, double *y, char *msg, size_t msg_len);
void plant_step(const plant_params *p, plant_state *s, long long tick, const double *u, double *y);

#endif
