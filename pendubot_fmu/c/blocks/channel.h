/* C twin of pendubot_fmu.channel.Channel: transport delay, first-order response and seeded Gaussian noise on
 * one signal, the noise drawn exactly as CPython's random.Random(seed).gauss (MT19937, Box-Muller pairs).
 * Block convention: docs/c_blocks.md. */
#ifndef PB_CHANNEL_H
#define PB_CHANNEL_H

#include <stddef.h>

#include "pb_random.h"

/* Most periods of transport delay the C twin holds (its state is a fixed struct). */
#define CHANNEL_MAX_DELAY 4096

typedef struct {
    double transport_delay, k_resp, noise_std;
    int seed;
    double period;
} channel_params;

typedef struct {
    double buffer[CHANNEL_MAX_DELAY + 1];   /* the last n_delay + 1 inputs, a ring */
    int n_delay, head, filled;               /* head: index of the oldest entry */
    int has_r;
    double r;
    pb_random rng;                           /* random.Random(seed) */
} channel_state;

int channel_setup(const channel_params *p, channel_state *s, double *y, char *msg, size_t msg_len);
void channel_step(const channel_params *p, channel_state *s, long long tick, const double *u, double *y);

#endif
