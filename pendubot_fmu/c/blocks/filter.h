/* C twin of pendubot_fmu.filters.ButterworthFilter: digital Butterworth low-pass (SOS, steady-state
 * start) of both measured angles with backward-difference velocities. Block convention: docs/fmus.md,
 * "C twins". */
#ifndef PB_FILTER_H
#define PB_FILTER_H

#include <stddef.h>

#define FILTER_MAX_SECTIONS 4     /* order <= 8 */

typedef struct {
    int order;
    double f_cut, eps;
    int bypass;
    double period;
} filter_params;

typedef struct {
    int n_sections;
    double sos[FILTER_MAX_SECTIONS][6];   /* scipy.signal.butter(..., output="sos") */
    double zi_unit[FILTER_MAX_SECTIONS][2]; /* scipy.signal.sosfilt_zi */
    double z[2][FILTER_MAX_SECTIONS][2];    /* per channel (phi, psi): the sections' state */
    int started;
    double raw[2], prev[2];
} filter_state;

int filter_setup(const filter_params *p, filter_state *s, double *y, char *msg, size_t msg_len);
void filter_step(const filter_params *p, filter_state *s, long long tick, const double *u, double *y);

#endif
