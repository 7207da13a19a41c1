/* The simulated rig; see sim_hal.h. */
#include "sim_hal.h"

#include <string.h>

#define ENCODER_BITS 14

void sim_hal_init(sim_hal *s)
{
    memset(s, 0, sizeof *s);
    eq21_default_params(&s->params);
    s->fault_at_us = -1;
    s->encoder_fault_at_us = -1;
    s->glitch_at_us = -1;
    s->glitch = 2048;
    s->freeze_at_us = -1;
    s->frozen_a = INT32_MIN;
    plant_encoder_counts(&s->x, ENCODER_BITS, &s->get_a, &s->get_b);
}

int sim_hal_set(sim_hal *s, const char *name, double value)
{
    static const char *const times[] = {"fault_at", "encoder_fault_at", "glitch_at", "freeze_at"};
    int64_t *fields[4];
    int rc;
    size_t i;
    fields[0] = &s->fault_at_us;
    fields[1] = &s->encoder_fault_at_us;
    fields[2] = &s->glitch_at_us;
    fields[3] = &s->freeze_at_us;
    for (i = 0; i < 4; i++) {
        if (strcmp(name, times[i]) == 0) {
            if (!(value >= 0.0 && value < 4000.0))
                return -1;
            *fields[i] = (int64_t)(value * 1e6 + 0.5);
            return 0;
        }
    }
    if (strcmp(name, "glitch") == 0) {
        if (!(value >= -8192.0 && value <= 8192.0) || value != (double)(int32_t)value)
            return -1;
        s->glitch = (int32_t)value;
        return 0;
    }
    rc = eq21_set(&s->params, &s->x, name, value);
    plant_encoder_counts(&s->x, ENCODER_BITS, &s->get_a, &s->get_b);
    return rc;
}

double sim_hal_volts(const sim_hal *s)
{
    return s->enabled ? s->dac * 5.0 / 2048 : 0.0;
}

void sim_hal_advance(sim_hal *s, uint32_t now_us)
{
    if (!s->started)
        return;
    while ((uint32_t)(now_us - s->t0_us) >= (s->steps + 1u) * SIM_STEP_US) {
        eq21_step(&s->params, &s->x, sim_hal_volts(s), 0.0, SIM_STEP_US * 1e-6);
        s->steps++;
        plant_encoder_counts(&s->x, ENCODER_BITS, &s->get_a, &s->get_b);
    }
}

int64_t sim_hal_time_us(const sim_hal *s)
{
    return s->started ? (int64_t)s->steps * SIM_STEP_US : -1;
}

static int from(int64_t at_us, int64_t t)
{
    return at_us >= 0 && t >= at_us;
}

int sim_hal_read_encoders(sim_hal *s, int32_t *get_a, int32_t *get_b)
{
    int64_t t = sim_hal_time_us(s);
    int32_t a = s->get_a, b = s->get_b;
    if (from(s->encoder_fault_at_us, t))
        return -1;
    if (from(s->freeze_at_us, t)) {
        if (s->frozen_a == INT32_MIN) {
            s->frozen_a = a;
            s->frozen_b = b;
        }
        a = s->frozen_a;
        b = s->frozen_b;
    }
    if (from(s->glitch_at_us, t) && t < s->glitch_at_us + SIM_GLITCH_US)
        b = (int32_t)(((int64_t)b + s->glitch + 8192 + 16384 * 4) % 16384) - 8192;
    *get_a = a;
    *get_b = b;
    return 0;
}

void sim_hal_write_dac(sim_hal *s, int16_t code, uint32_t now_us)
{
    sim_hal_advance(s, now_us); /* the old voltage held up to now */
    s->dac = code;
}

void sim_hal_motor_enable(sim_hal *s, int on, uint32_t now_us)
{
    sim_hal_advance(s, now_us);
    if (on && !s->started) {
        s->started = 1;
        s->t0_us = now_us;
    }
    s->enabled = on;
}

int sim_hal_fault(const sim_hal *s)
{
    return from(s->fault_at_us, sim_hal_time_us(s));
}
