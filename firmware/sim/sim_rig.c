/* The simulated rig; see sim_rig.h. */
#include "sim_rig.h"

#include <string.h>

#define ENCODER_BITS 14

void sim_rig_init(sim_rig *s)
{
    memset(s, 0, sizeof *s);
    plant_default_params(&s->params);
    s->fault_at_us = -1;
    s->encoder_fault_at_us = -1;
    plant_encoder_counts(&s->x, ENCODER_BITS, &s->get_a, &s->get_b);
}

int sim_rig_set(sim_rig *s, const char *name, double value)
{
    int rc;
    if (strcmp(name, "fault_at") == 0 || strcmp(name, "encoder_fault_at") == 0) {
        if (!(value >= 0.0 && value < 4000.0))
            return -1;
        *(strcmp(name, "fault_at") == 0 ? &s->fault_at_us : &s->encoder_fault_at_us) = (int64_t)(value * 1e6 + 0.5);
        return 0;
    }
    rc = plant_set(&s->params, &s->x, name, value);
    plant_encoder_counts(&s->x, ENCODER_BITS, &s->get_a, &s->get_b);
    return rc;
}

double sim_rig_volts(const sim_rig *s)
{
    return s->enabled ? s->dac * 5.0 / 2048 : 0.0;
}

void sim_rig_advance(sim_rig *s, uint32_t now_us)
{
    if (!s->started)
        return;
    while ((uint32_t)(now_us - s->t0_us) >= (s->steps + 1u) * SIM_STEP_US) {
        plant_step(&s->params, &s->x, sim_rig_volts(s), 0.0, SIM_STEP_US * 1e-6);
        s->steps++;
        plant_encoder_counts(&s->x, ENCODER_BITS, &s->get_a, &s->get_b);
    }
}

static int64_t plant_time_us(const sim_rig *s)
{
    return s->started ? (int64_t)s->steps * SIM_STEP_US : -1;
}

int sim_rig_read_encoders(sim_rig *s, int32_t *get_a, int32_t *get_b)
{
    if (s->encoder_fault_at_us >= 0 && plant_time_us(s) >= s->encoder_fault_at_us)
        return -1;
    *get_a = s->get_a;
    *get_b = s->get_b;
    return 0;
}

void sim_rig_write_dac(sim_rig *s, int16_t code, uint32_t now_us)
{
    sim_rig_advance(s, now_us); /* the old voltage held up to now */
    s->dac = code;
}

void sim_rig_motor_enable(sim_rig *s, int on, uint32_t now_us)
{
    sim_rig_advance(s, now_us);
    if (on && !s->started) {
        s->started = 1;
        s->t0_us = now_us;
    }
    s->enabled = on;
}

int sim_rig_fault(const sim_rig *s)
{
    return s->fault_at_us >= 0 && plant_time_us(s) >= s->fault_at_us;
}
