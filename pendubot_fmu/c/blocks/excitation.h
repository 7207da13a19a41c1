/* C twin of pendubot_fmu.controllers.excitation.Excitation: the identification experiments' open-loop voltage
 * (multi-sine, chirp or pulse of pendubot_fmu/signals.py) with the arm-excursion guard. Block convention:
 * docs/c_blocks.md. */
#ifndef PB_EXCITATION_H
#define PB_EXCITATION_H

#include <stddef.h>

#define EXCITATION_KIND_MULTISINE 0
#define EXCITATION_KIND_CHIRP 1
#define EXCITATION_KIND_PULSE 2

typedef struct {
    int kind;
    double amplitude, f_low, f_high, f_step, start, length, psi_rest, psi_bound, u_max, period;
} excitation_params;

/* The multi-sine's number of sines and the amplitude of each (signals.multisine computes them per call from the
 * parameters alone; the twin once, with the same operations). */
typedef struct {
    double n_sines, sine_amplitude;
} excitation_state;

int excitation_setup(const excitation_params *p, excitation_state *s, double *y, char *msg, size_t msg_len);
void excitation_step(const excitation_params *p, excitation_state *s, long long tick, const double *u, double *y);

#endif
