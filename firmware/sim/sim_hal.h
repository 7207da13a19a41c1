/*
 * The simulated rig behind a HAL: the eq. 2.1 plant held at its initial state until the
 * motor driver is first enabled (as a technician holds the pendulum until the controller
 * takes over), then advanced every 5 ms with the DAC voltage held (zero-order hold), as the
 * Python rig emulator (cosim/hil/emulator.py) does. The 14-bit encoders read the plant.
 * Fault injection (plant time, from the first enable): the rig fault input, encoder read
 * failures, an encoder glitch (GetB jumps for 15 ms, as in the rig emulator) and frozen counts.
 */
#ifndef SIM_HAL_H
#define SIM_HAL_H

#include <stdint.h>

#include "plant.h"

#define SIM_STEP_US 5000u

typedef struct {
    eq21_params params;
    eq21_state x;
    int16_t dac;              /* code on the DAC pins */
    int enabled;              /* the driver enable line */
    int started;              /* the plant runs (first enable seen) */
    uint32_t t0_us;           /* HAL time of the first enable */
    uint32_t steps;           /* plant steps taken */
    int32_t get_a, get_b;     /* encoder counts of the current state */
    int64_t fault_at_us;      /* rig fault input asserted from this plant time on; -1 never */
    int64_t encoder_fault_at_us; /* encoder reads fail from this plant time on; -1 never */
    int64_t glitch_at_us;     /* GetB jumps by glitch counts for SIM_GLITCH_US from then on; -1 never */
    int32_t glitch;
    int64_t freeze_at_us;     /* counts frozen from then on; -1 never */
    int32_t frozen_a, frozen_b;
} sim_hal;

#define SIM_GLITCH_US 15000

/* Plant time (us since the first enable), -1 before it. */
int64_t sim_hal_time_us(const sim_hal *s);

void sim_hal_init(sim_hal *s);
/* Set a plant parameter (see eq21_set) or a fault time: fault_at, encoder_fault_at,
 * glitch_at, freeze_at (s), or glitch (counts, default 2048 as the rig emulator's). 0 or -1. */
int sim_hal_set(sim_hal *s, const char *name, double value);
/* Step the plant up to the HAL time now_us (5 ms steps since the first enable). */
void sim_hal_advance(sim_hal *s, uint32_t now_us);

/* HAL pieces (ctx is a sim_hal*). */
int sim_hal_read_encoders(sim_hal *s, int32_t *get_a, int32_t *get_b);
void sim_hal_write_dac(sim_hal *s, int16_t code, uint32_t now_us);
void sim_hal_motor_enable(sim_hal *s, int on, uint32_t now_us);
int sim_hal_fault(const sim_hal *s);

/* The voltage reaching the motor (V). */
double sim_hal_volts(const sim_hal *s);

#endif
