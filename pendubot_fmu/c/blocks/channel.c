/* C twin of the signal channel; mirrors pendubot_fmu/channel.py, and CPython's random module
 * (Modules/_randommodule.c: init_genrand, init_by_array, genrand_uint32, random_random; Lib/random.py:
 * Random.gauss) for the noise, so that a seed gives the same numbers as the Python block. */
#include "channel.h"

#include <math.h>
#include <stdio.h>

#include "pb_design.h"
#include "pendubot_model.h"

#define MT_N 624
#define MT_M 397

void channel_default_params(channel_params *p)
{
    p->transport_delay = 0.0;
    p->k_resp = 1.0;
    p->noise_std = 0.0;
    p->seed = 0;
    p->period = PB_BASE_STEP;
}

static void init_genrand(channel_state *s, uint32_t seed)
{
    int i;
    s->mt[0] = seed;
    for (i = 1; i < MT_N; i++)
        s->mt[i] = (uint32_t)(1812433253u * (s->mt[i - 1] ^ (s->mt[i - 1] >> 30)) + (uint32_t)i);
    s->mti = MT_N;
}

/* random.seed(n) for an int n: the 32-bit words of |n|, least significant first ([0] for 0). */
static void seed_int(channel_state *s, long long n)
{
    unsigned long long a = n < 0 ? 0ull - (unsigned long long)n : (unsigned long long)n;
    uint32_t key[2];
    int length = 0, i = 1, j = 0, k;
    do {
        key[length++] = (uint32_t)(a & 0xffffffffu);
        a >>= 32;
    } while (a != 0);
    init_genrand(s, 19650218u);
    for (k = MT_N > length ? MT_N : length; k; k--) {
        s->mt[i] = (uint32_t)((s->mt[i] ^ ((s->mt[i - 1] ^ (s->mt[i - 1] >> 30)) * 1664525u)) + key[j] + (uint32_t)j);
        i++;
        j++;
        if (i >= MT_N) {
            s->mt[0] = s->mt[MT_N - 1];
            i = 1;
        }
        if (j >= length)
            j = 0;
    }
    for (k = MT_N - 1; k; k--) {
        s->mt[i] = (uint32_t)((s->mt[i] ^ ((s->mt[i - 1] ^ (s->mt[i - 1] >> 30)) * 1566083941u)) - (uint32_t)i);
        i++;
        if (i >= MT_N) {
            s->mt[0] = s->mt[MT_N - 1];
            i = 1;
        }
    }
    s->mt[0] = 0x80000000u;
}

static uint32_t genrand_uint32(channel_state *s)
{
    static const uint32_t mag01[2] = {0x0u, 0x9908b0dfu};
    uint32_t y;
    if (s->mti >= MT_N) {
        int kk;
        for (kk = 0; kk < MT_N - MT_M; kk++) {
            y = (s->mt[kk] & 0x80000000u) | (s->mt[kk + 1] & 0x7fffffffu);
            s->mt[kk] = s->mt[kk + MT_M] ^ (y >> 1) ^ mag01[y & 0x1u];
        }
        for (; kk < MT_N - 1; kk++) {
            y = (s->mt[kk] & 0x80000000u) | (s->mt[kk + 1] & 0x7fffffffu);
            s->mt[kk] = s->mt[kk + (MT_M - MT_N)] ^ (y >> 1) ^ mag01[y & 0x1u];
        }
        y = (s->mt[MT_N - 1] & 0x80000000u) | (s->mt[0] & 0x7fffffffu);
        s->mt[MT_N - 1] = s->mt[MT_M - 1] ^ (y >> 1) ^ mag01[y & 0x1u];
        s->mti = 0;
    }
    y = s->mt[s->mti++];
    y ^= (y >> 11);
    y ^= (y << 7) & 0x9d2c5680u;
    y ^= (y << 15) & 0xefc60000u;
    y ^= (y >> 18);
    return y;
}

/* random.random(): 53 random bits in [0, 1). */
static double random_random(channel_state *s)
{
    uint32_t a = genrand_uint32(s) >> 5, b = genrand_uint32(s) >> 6;
    return ((double)a * 67108864.0 + (double)b) * (1.0 / 9007199254740992.0);
}

/* random.gauss(0.0, sigma) */
static double gauss(channel_state *s, double sigma)
{
    double z;
    if (s->has_gauss_next) {
        z = s->gauss_next;
        s->has_gauss_next = 0;
    } else {
        double x2pi = random_random(s) * (2.0 * PB_PI);
        double g2rad = sqrt(-2.0 * log(1.0 - random_random(s)));
        z = cos(x2pi) * g2rad;
        s->gauss_next = sin(x2pi) * g2rad;
        s->has_gauss_next = 1;
    }
    return 0.0 + z * sigma;
}

int channel_setup(const channel_params *p, channel_state *s, double *y, char *msg, size_t msg_len)
{
    long long n_ticks, delay_ticks;
    char text[32];
    if (pb_ticks_of(p->period, "period", 0, &n_ticks, msg, msg_len)
        || pb_ticks_of(p->transport_delay, "transport_delay", 1, &delay_ticks, msg, msg_len))
        return -1;
    if (delay_ticks % n_ticks) {
        snprintf(msg, msg_len, "transport_delay: must be a whole number of periods of %g s (got %s s)",
                 (double)n_ticks * PB_BASE_STEP, pb_repr(p->transport_delay, text, 32));
        return -1;
    }
    if (delay_ticks / n_ticks > CHANNEL_MAX_DELAY) {
        snprintf(msg, msg_len, "transport_delay: at most %d periods in the C twin (got %lld)", CHANNEL_MAX_DELAY,
                 delay_ticks / n_ticks);
        return -1;
    }
    s->n_delay = (int)(delay_ticks / n_ticks);
    s->head = 0;
    s->filled = 0;
    s->has_r = 0;
    s->r = 0.0;
    s->has_gauss_next = 0;
    s->gauss_next = 0.0;
    seed_int(s, (long long)p->seed);
    y[0] = 0.0;
    return 0;
}

void channel_step(const channel_params *p, channel_state *s, long long tick, const double *u, double *y)
{
    const int size = s->n_delay + 1;
    double value = u[0], delayed;
    int i;
    (void)tick;
    if (!s->filled) {                        /* the signal is taken as constant before the start */
        for (i = 0; i < size; i++)
            s->buffer[i] = value;
        s->filled = 1;
    } else {                                 /* append, dropping the oldest */
        s->buffer[s->head] = value;
        s->head = (s->head + 1) % size;
    }
    delayed = s->buffer[s->head];
    s->r = s->has_r ? s->r + p->k_resp * (delayed - s->r) : delayed;
    s->has_r = 1;
    y[0] = p->noise_std > 0.0 ? s->r + gauss(s, p->noise_std) : s->r;
}
