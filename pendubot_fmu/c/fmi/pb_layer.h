/*
 * The part of the FMI layer shared by FMI 2.0 and FMI 3.0 (pb_fmi2.h, pb_fmi3.h): the
 * variable table of a block, the instance core (parameters, state, inputs, outputs, time: the FMU
 * state, a plain struct), the parameter checks of pendubot_fmu.blocks.Var / Block, the step checks
 * of pendubot_fmu.fmi.slave.BlockSlave (one communication step = k periods on the 5 ms grid, finite
 * inputs) and the block calls. A generated adapter (pendubot_fmu/fmi/cbuild.py) defines the block
 * macros, includes pb_vars.h and the table, then includes this file and one of the layers (headers with definitions: one translation unit per FMU).
 *
 * Required before inclusion: PB_TYPE_NAME, PB_TOKEN, PB_PARAMS, PB_STATE, PB_DEFAULT, PB_SETUP,
 * PB_STEP, PB_N_VARS, PB_N_PARAMS, PB_N_INPUTS, PB_N_OUTPUTS, PB_PERIOD_FIELD, and the table
 * PB_VARS[PB_N_VARS] (value reference = index: parameters, inputs, outputs) and PB_INPUT_START[].
 */
#ifndef PB_LAYER_H
#define PB_LAYER_H

#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "pb_vars.h"

enum { PB_INSTANTIATED, PB_INITIALISING, PB_STEPPING, PB_TERMINATED, PB_FAILED };

typedef struct {
    int phase;
    long long next_tick;          /* -1: no step yet */
    long long period_ticks;
    PB_PARAMS p;
    PB_STATE s;
    double u[PB_N_INPUTS > 0 ? PB_N_INPUTS : 1];
    double y[PB_N_OUTPUTS];
} pb_core;

static const char *const PB_PHASE_TEXT[] = {"before initialisation mode", "in initialisation mode",
                                            "after initialisation", "after terminate", "after an error"};

/* Python's repr of a float (the shortest text that reads back), for messages that match Python's. */
static void pb_layer_repr(double v, char *out, size_t n)
{
    int prec;
    if (v != v) {
        snprintf(out, n, "nan");
        return;
    }
    if (isinf(v)) {
        snprintf(out, n, v > 0 ? "inf" : "-inf");
        return;
    }
    for (prec = 1; prec <= 17; prec++) {
        snprintf(out, n, "%.*g", prec, v);
        if (strtod(out, NULL) == v)
            break;
    }
    if (!strpbrk(out, ".en"))
        strncat(out, ".0", n - strlen(out) - 1);
}

static double *pb_real_field(pb_core *c, const pb_var *v)
{
    return (double *)((char *)&c->p + v->offset);
}

static int *pb_int_field(pb_core *c, const pb_var *v)
{
    return (int *)((char *)&c->p + v->offset);
}

/* The text of String parameter v: its choice, or its char array. */
static const char *pb_string_value(pb_core *c, const pb_var *v)
{
    return v->n_choices ? v->choices[*pb_int_field(c, v)] : (const char *)&c->p + v->offset;
}

/* Set String parameter v to text: a choice (stored as its index) or a text that fits the char array. */
static int pb_set_string(pb_core *c, const pb_var *v, const char *text, char *msg, size_t n)
{
    int k;
    if (!text)
        text = "";
    if (!v->n_choices) {
        if (strlen(text) >= v->text_size) {
            snprintf(msg, n, "%s: longer than %lu characters", v->name, (unsigned long)(v->text_size - 1));
            return -1;
        }
        memcpy((char *)&c->p + v->offset, text, strlen(text) + 1);
        return 0;
    }
    for (k = 0; k < v->n_choices; k++)
        if (strcmp(text, v->choices[k]) == 0) {
            *pb_int_field(c, v) = k;
            return 0;
        }
    snprintf(msg, n, "%s: %s (got '%s')", v->name, v->must_be, text);
    return -1;
}

/* The value of variable v as a double (parameters, inputs, outputs). */
static double pb_value(pb_core *c, const pb_var *v)
{
    if (v->causality == PB_INPUT)
        return c->u[v->offset];
    if (v->causality == PB_OUTPUT)
        return c->y[v->offset];
    return v->type == PB_REAL ? *pb_real_field(c, v) : (double)*pb_int_field(c, v);
}

/* Block.resolve_parameters, ticks_of(period) and Block.setup; 0, or -1 with the message. */
static int pb_initialise(pb_core *c, char *msg, size_t n)
{
    int i;
    double period;
    long long ticks;
    char text[40];
    for (i = 0; i < PB_N_PARAMS; i++) {
        const pb_var *v = &PB_VARS[i];
        double x;
        int ok = 1;
        if (v->type == PB_STRING || v->type == PB_BOOLEAN)
            continue;
        x = pb_value(c, v);
        if (v->type == PB_REAL && !isfinite(x)) {
            pb_layer_repr(x, text, sizeof text);
            snprintf(msg, n, "%s: must be finite (got %s)", v->name, text);
            return -1;
        }
        if (v->has_low)
            ok = v->low_open ? x > v->low : x >= v->low;
        if (ok && v->has_high)
            ok = v->high_open ? x < v->high : x <= v->high;
        if (!ok) {
            if (v->type == PB_REAL)
                pb_layer_repr(x, text, sizeof text);
            else
                snprintf(text, sizeof text, "%d", *pb_int_field(c, v));
            snprintf(msg, n, "%s: %s (got %s)", v->name, v->must_be, text);
            return -1;
        }
    }
    period = c->p.PB_PERIOD_FIELD;
    ticks = (long long)round(period / 0.005);
    if (ticks < 1 || fabs((double)ticks * 0.005 - period) > 1e-9) {
        pb_layer_repr(period, text, sizeof text);
        snprintf(msg, n, "period: must be a positive integer multiple of 5 ms (got %s s)", text);
        return -1;
    }
    c->period_ticks = ticks;
    if (PB_SETUP(&c->p, &c->s, c->y, msg, n) != 0)
        return -1;
    return 0;
}

/* Block.check_inputs: 0, or -1 naming the first input that is NaN or infinite. */
static int pb_check_inputs(const pb_core *c, char *msg, size_t n)
{
    int j;
    char text[40];
    for (j = 0; j < PB_N_INPUTS; j++) {
        if (!isfinite(c->u[j])) {
            pb_layer_repr(c->u[j], text, sizeof text);
            snprintf(msg, n, "%s: input '%s' is %s (inputs must be finite)", PB_TYPE_NAME, PB_VARS[PB_N_PARAMS + j].name,
                     text);
            return -1;
        }
    }
    return 0;
}

/* BlockSlave.do_step: a step of h seconds from t = k periods with the inputs held; 0 or -1 with the message. */
static int pb_do_step(pb_core *c, double t, double h, char *msg, size_t n)
{
    double steps = h * 200.0, ticks_f = t * 200.0;
    long long total, tick, repeat, i;
    char a[40], b[40];
    if (c->phase != PB_STEPPING) {
        snprintf(msg, n, "%s: DoStep %s (initialise the FMU first; after terminate only Get, Reset and Free)",
                 PB_TYPE_NAME, PB_PHASE_TEXT[c->phase]);
        return -1;
    }
    if (!(isfinite(h) && h > 0.0)) {
        pb_layer_repr(h, a, sizeof a);
        snprintf(msg, n, "%s: communication step %s s is not a positive finite number", PB_TYPE_NAME, a);
        return -1;
    }
    total = (long long)round(steps);
    if (total > PB_MAX_TICKS) {
        pb_layer_repr(h, a, sizeof a);
        snprintf(msg, n, "%s: communication step %s s exceeds the bound of 10 s (MAX_PERIOD: one DoStep does at most "
                 "that many seconds of steps)", PB_TYPE_NAME, a);
        return -1;
    }
    if (!(fabs((double)total - steps) < 1e-6) || total < c->period_ticks || total % c->period_ticks) {
        pb_layer_repr(h, a, sizeof a);
        snprintf(msg, n, "%s: communication step %s s is not a whole number of its period %g s", PB_TYPE_NAME, a,
                 (double)c->period_ticks * 0.005);
        return -1;
    }
    if (!isfinite(ticks_f)) {
        pb_layer_repr(t, a, sizeof a);
        snprintf(msg, n, "%s: communication point %s s is not finite", PB_TYPE_NAME, a);
        return -1;
    }
    tick = (long long)round(ticks_f);
    if (!(fabs((double)tick - ticks_f) < 1e-6)) {
        pb_layer_repr(t, a, sizeof a);
        snprintf(msg, n, "%s: time %s s is not on the 5 ms grid", PB_TYPE_NAME, a);
        return -1;
    }
    if (c->next_tick >= 0 && tick != c->next_tick) {
        pb_layer_repr(t, a, sizeof a);
        pb_layer_repr((double)c->next_tick / 200.0, b, sizeof b);
        snprintf(msg, n, "%s: DoStep at t = %s s, but the previous step ended at %s s (restore an FMU state to go "
                 "back)", PB_TYPE_NAME, a, b);
        return -1;
    }
    if (pb_check_inputs(c, msg, n))
        return -1;
    repeat = total / c->period_ticks;
    for (i = 0; i < repeat; i++)
        PB_STEP(&c->p, &c->s, tick + i * c->period_ticks, c->u, c->y);
    c->next_tick = tick + total;
    return 0;
}

/* A fresh core: the parameter defaults, the inputs' start values, zero outputs. */
static void pb_reset_core(pb_core *c)
{
    int j;
    memset(c, 0, sizeof *c);
    PB_DEFAULT(&c->p);
    for (j = 0; j < PB_N_INPUTS; j++)
        c->u[j] = PB_INPUT_START[j];
    c->phase = PB_INSTANTIATED;
    c->next_tick = -1;
}

/* Serialised FMU state: a header (magic, token, size) and the core. */
typedef struct {
    char magic[8];
    char token[40];
    unsigned long long size;
} pb_blob_header;

#define PB_SERIAL_SIZE (sizeof(pb_blob_header) + sizeof(pb_core))

static void pb_serialise(const pb_core *c, char *out)
{
    pb_blob_header h;
    memset(&h, 0, sizeof h);
    memcpy(h.magic, "PBFMU01", 8);
    strncpy(h.token, PB_TOKEN, sizeof h.token - 1);
    h.size = sizeof(pb_core);
    memcpy(out, &h, sizeof h);
    memcpy(out + sizeof h, c, sizeof *c);
}

static int pb_deserialise(const char *in, size_t n, pb_core *c, char *msg, size_t msg_len)
{
    pb_blob_header h;
    if (n != PB_SERIAL_SIZE) {
        snprintf(msg, msg_len, "%s: serialised FMU state of %lu bytes, expected %lu", PB_TYPE_NAME, (unsigned long)n,
                 (unsigned long)PB_SERIAL_SIZE);
        return -1;
    }
    memcpy(&h, in, sizeof h);
    if (memcmp(h.magic, "PBFMU01", 8) != 0 || strncmp(h.token, PB_TOKEN, sizeof h.token - 1) != 0
        || h.size != sizeof(pb_core)) {
        snprintf(msg, msg_len, "%s: the serialised FMU state is not one of this FMU (%s)", PB_TYPE_NAME, PB_TOKEN);
        return -1;
    }
    memcpy(c, in + sizeof h, sizeof *c);
    return 0;
}

#endif
