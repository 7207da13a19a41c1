/* C twin of the supervisor; mirrors pendubot_fmu/controllers/swingup.py operation by operation. */
#include "supervisor.h"

#include "pb_design.h"
#include "pendubot_model.h"

/* SupervisorState */
enum { CONFIGURE, WAIT_SAMPLE, FAST_MOVE, SLOW_MOVE, WAIT, IOFL_SWINGUP, BALANCE, SIMPLE_SWINGUP, STOPPED };

int supervisor_setup(const supervisor_params *p, supervisor_state *s, double *y, char *msg, size_t msg_len)
{
    if (pb_ticks_of(p->period, "period", 0, &s->n_ticks, msg, msg_len))
        return -1;
    s->state = p->calibrate ? CONFIGURE : WAIT;
    s->event = -1;
    s->integral = 0.0;
    s->entered = 0;
    s->held = 0;
    s->has_hold_at = 0;
    s->hold_at = 0.0;
    s->last_phid = 0.0;
    y[0] = 0.0;
    y[1] = (double)s->state;
    y[2] = (double)s->event;
    return 0;
}

static void go(supervisor_state *s, int state, int event, long long tick, double psi)
{
    s->state = state;
    s->event = event;
    s->entered = tick;
    s->integral = 0.0;
    s->hold_at = psi;
    s->has_hold_at = 1;
}

static double speed(const supervisor_params *p, supervisor_state *s, double psid, double target)
{
    double error = -target - psid;
    s->integral += error * (double)s->n_ticks * PB_BASE_STEP;
    return p->speed_kp * error + p->speed_ki * s->integral;
}

static double hold(const supervisor_params *p, double psi, double psid, double target)
{
    return -p->hold_kp * pb_wrap(psi - target, 0) - p->hold_kd * psid;
}

void supervisor_step(const supervisor_params *p, supervisor_state *s, long long tick, const double *u, double *y)
{
    double phi = u[0], phid = u[1], psi = u[2], psid = u[3], u_balance = u[4], u_swingup = u[5];
    double last_phid = s->last_phid, down = pb_wrap(psi - PB_PI, 0), volts;
    int st = s->state, swingup = p->swingup == SUPERVISOR_SWINGUP_IOFL ? IOFL_SWINGUP : SIMPLE_SWINGUP;
    s->last_phid = phid;
    if (st == CONFIGURE) {
        go(s, WAIT_SAMPLE, 0, tick, PB_PI);
    } else if (st == WAIT_SAMPLE) {
        go(s, FAST_MOVE, 1, tick, PB_PI);
    } else if (st == FAST_MOVE && fabs(down) < p->down_band) {
        go(s, SLOW_MOVE, 2, tick, PB_PI);
    } else if (st == SLOW_MOVE && !s->held && down < -0.05) {
        s->held = 1;
        s->event = 3;
    } else if (st == SLOW_MOVE && s->held && fabs(down) < 0.1 && fabs(psid) < p->rest_speed
               && (phid == 0.0 || phid * last_phid < 0.0)) {
        go(s, WAIT, 4, tick, psi);
    } else if (st == WAIT && (double)(tick - s->entered) * PB_BASE_STEP >= p->wait_s) {
        go(s, swingup, 5, tick, PB_PI);
    } else if ((st == IOFL_SWINGUP || st == SIMPLE_SWINGUP) && fabs(pb_wrap(psi, 0)) < PB_PI / 2
               && fabs(pb_wrap(phi, 0)) < PB_PI / 4
               && fabs(phid) < (st == SIMPLE_SWINGUP ? p->catch_phid : p->iofl_catch_phid)
               && fabs(psid) < p->catch_psid) {
        go(s, BALANCE, 6, tick, PB_PI);
    } else if (st == BALANCE && fabs(pb_wrap(psi, 0)) > PB_PI / 2) {
        go(s, p->recover ? swingup : STOPPED, 7, tick, PB_PI);
    }
    st = s->state;
    if (st == FAST_MOVE) {
        volts = speed(p, s, psid, p->fast_speed);
    } else if (st == SLOW_MOVE) {
        volts = s->held ? hold(p, psi, psid, PB_PI) : speed(p, s, psid, p->slow_speed);
    } else if (st == WAIT) {
        if (!s->has_hold_at) {
            s->hold_at = psi;
            s->has_hold_at = 1;
        }
        volts = hold(p, psi, psid, s->hold_at);
    } else if (st == IOFL_SWINGUP || st == SIMPLE_SWINGUP) {
        volts = u_swingup;
    } else if (st == BALANCE) {
        volts = u_balance;
    } else {
        volts = 0.0;
    }
    y[0] = pb_clamp_voltage(volts, p->u_max);
    y[1] = (double)st;
    y[2] = (double)s->event;
}
