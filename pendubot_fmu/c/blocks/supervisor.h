/* C twin of pendubot_fmu.controllers.swingup.Supervisor: the real-time program of Fig. 4.2 (calibration
 * moves, swing-up, catch, balancing, safe stop). Block convention: docs/c_blocks.md. */
#ifndef PB_SUPERVISOR_H
#define PB_SUPERVISOR_H

#include <stddef.h>

#define SUPERVISOR_SWINGUP_IOFL 0
#define SUPERVISOR_SWINGUP_SIMPLE 1

typedef struct {
    int swingup, calibrate;
    double wait_s, fast_speed, slow_speed, speed_kp, speed_ki, hold_kp, hold_kd, down_band, rest_speed, catch_phid,
        iofl_catch_phid, catch_psid, u_max;
    int recover;
    double period;
} supervisor_params;

typedef struct {
    int state, event, held, has_hold_at;
    long long entered, n_ticks;
    double integral, hold_at, last_phid;
} supervisor_state;

int supervisor_setup(const supervisor_params *p, supervisor_state *s, double *y, char *msg, size_t msg_len);
void supervisor_step(const supervisor_params *p, supervisor_state *s, long long tick, const double *u, double *y);

#endif
