/* C twin of pendubot_fmu.signals.SignalSource: a piecewise-constant signal (pulse, step or table), the SSP
 * form of a scenario disturbance. Block convention: docs/c_blocks.md. */
#ifndef PB_SIGNAL_H
#define PB_SIGNAL_H

#include <stddef.h>

#define SIGNAL_KIND_PULSE 0
#define SIGNAL_KIND_STEP 1
#define SIGNAL_KIND_TABLE 2

/* Room of the table text (bytes, with the terminating NUL) and most breakpoints of a table. */
#define SIGNAL_TABLE_CHARS 4096
#define SIGNAL_MAX_POINTS 512

typedef struct {
    int kind;
    double start, duration, value;
    char table[SIGNAL_TABLE_CHARS];
    double period;
} signal_params;

typedef struct {
    long long ticks[SIGNAL_MAX_POINTS];   /* breakpoint ticks, increasing */
    double values[SIGNAL_MAX_POINTS];
    int count;
    long long n_ticks;
} signal_state;

int signal_setup(const signal_params *p, signal_state *s, double *y, char *msg, size_t msg_len);
void signal_step(const signal_params *p, signal_state *s, long long tick, const double *u, double *y);

#endif
