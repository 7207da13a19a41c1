/* C twin of the signal channel; mirrors pendubot_fmu/channel.py operation by operation, the noise drawn by
 * pb_random.h as random.Random(seed).gauss draws it. */
#include "channel.h"

#include <math.h>
#include <stdio.h>

#include "pb_design.h"
#include "pendubot_model.h"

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
    pb_seed_int(&s->rng, (long long)p->seed);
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
    y[0] = p->noise_std > 0.0 ? s->r + pb_gauss(&s->rng, p->noise_std) : s->r;
}
