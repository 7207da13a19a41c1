/* CPython's random module in C99 (Modules/_randommodule.c: init_genrand, init_by_array, genrand_uint32,
 * random_random; Lib/random.py: Random.gauss), so that a seed gives the numbers the Python blocks draw
 * from random.Random(seed). Header-only (static inline). */
#ifndef PB_RANDOM_H
#define PB_RANDOM_H

#include <math.h>
#include <stdint.h>

#define PB_MT_N 624
#define PB_MT_M 397

/* A random.Random: the Mersenne Twister and gauss's second value of a pair. */
typedef struct {
    uint32_t mt[PB_MT_N];
    int mti, has_gauss_next;
    double gauss_next;
} pb_random;

static inline void pb_init_genrand(pb_random *s, uint32_t seed)
{
    int i;
    s->mt[0] = seed;
    for (i = 1; i < PB_MT_N; i++)
        s->mt[i] = (uint32_t)(1812433253u * (s->mt[i - 1] ^ (s->mt[i - 1] >> 30)) + (uint32_t)i);
    s->mti = PB_MT_N;
}

/* random.seed(n) for an int n: the 32-bit words of |n|, least significant first ([0] for 0). */
static inline void pb_seed_int(pb_random *s, long long n)
{
    unsigned long long a = n < 0 ? 0ull - (unsigned long long)n : (unsigned long long)n;
    uint32_t key[2];
    int length = 0, i = 1, j = 0, k;
    do {
        key[length++] = (uint32_t)(a & 0xffffffffu);
        a >>= 32;
    } while (a != 0);
    s->has_gauss_next = 0;
    s->gauss_next = 0.0;
    pb_init_genrand(s, 19650218u);
    for (k = PB_MT_N > length ? PB_MT_N : length; k; k--) {
        s->mt[i] = (uint32_t)((s->mt[i] ^ ((s->mt[i - 1] ^ (s->mt[i - 1] >> 30)) * 1664525u)) + key[j] + (uint32_t)j);
        i++;
        j++;
        if (i >= PB_MT_N) {
            s->mt[0] = s->mt[PB_MT_N - 1];
            i = 1;
        }
        if (j >= length)
            j = 0;
    }
    for (k = PB_MT_N - 1; k; k--) {
        s->mt[i] = (uint32_t)((s->mt[i] ^ ((s->mt[i - 1] ^ (s->mt[i - 1] >> 30)) * 1566083941u)) - (uint32_t)i);
        i++;
        if (i >= PB_MT_N) {
            s->mt[0] = s->mt[PB_MT_N - 1];
            i = 1;
        }
    }
    s->mt[0] = 0x80000000u;
}

static inline uint32_t pb_genrand_uint32(pb_random *s)
{
    static const uint32_t mag01[2] = {0x0u, 0x9908b0dfu};
    uint32_t y;
    if (s->mti >= PB_MT_N) {
        int kk;
        for (kk = 0; kk < PB_MT_N - PB_MT_M; kk++) {
            y = (s->mt[kk] & 0x80000000u) | (s->mt[kk + 1] & 0x7fffffffu);
            s->mt[kk] = s->mt[kk + PB_MT_M] ^ (y >> 1) ^ mag01[y & 0x1u];
        }
        for (; kk < PB_MT_N - 1; kk++) {
            y = (s->mt[kk] & 0x80000000u) | (s->mt[kk + 1] & 0x7fffffffu);
            s->mt[kk] = s->mt[kk + (PB_MT_M - PB_MT_N)] ^ (y >> 1) ^ mag01[y & 0x1u];
        }
        y = (s->mt[PB_MT_N - 1] & 0x80000000u) | (s->mt[0] & 0x7fffffffu);
        s->mt[PB_MT_N - 1] = s->mt[PB_MT_M - 1] ^ (y >> 1) ^ mag01[y & 0x1u];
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
static inline double pb_random_random(pb_random *s)
{
    uint32_t a = pb_genrand_uint32(s) >> 5, b = pb_genrand_uint32(s) >> 6;
    return ((double)a * 67108864.0 + (double)b) * (1.0 / 9007199254740992.0);
}

/* random.gauss(0.0, sigma) */
static inline double pb_gauss(pb_random *s, double sigma)
{
    double z;
    if (s->has_gauss_next) {
        z = s->gauss_next;
        s->has_gauss_next = 0;
    } else {
        double x2pi = pb_random_random(s) * (2.0 * 3.14159265358979323846);
        double g2rad = sqrt(-2.0 * log(1.0 - pb_random_random(s)));
        z = cos(x2pi) * g2rad;
        s->gauss_next = sin(x2pi) * g2rad;
        s->has_gauss_next = 1;
    }
    return 0.0 + z * sigma;
}

#endif
