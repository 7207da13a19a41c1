/*
 * The part of the FMI layer shared by FMI 2.0 and FMI 3.0 (pb_fmi2.h, pb_fmi3.h): the
 * variable table of a block, the instance core (parameters, state, inputs, outputs, time: the FMU
 * state, a plain struct), the parameter checks of pendubot_fmu.blocks.Var / Block, the step checks
 * of pendubot_fmu.fmi.slave.BlockSlave (one communication step = k periods on the 5 ms grid, finite
 * inputs), the block calls, and the instance of either version (pb_instance: the phases, the argument
 * and value-reference checks of every getter and setter, the FMU-state slots, logging), so that each
 * API file only maps its functions onto these. A generated adapter (pendubot_fmu/fmi/cbuild.py) defines
 * the block macros, includes pb_vars.h and the table, then includes this file and one of the layers
 * (headers with definitions: one translation unit per FMU).
 *
 * Required before inclusion: PB_TYPE_NAME, PB_TOKEN, PB_PARAMS, PB_STATE, PB_DEFAULT, PB_SETUP,
 * PB_STEP, PB_N_VARS, PB_N_PARAMS, PB_N_INPUTS, PB_N_OUTPUTS, PB_PERIOD_FIELD, and the table
 * PB_VARS[PB_N_VARS] (value reference = index: parameters, inputs, outputs) and PB_INPUT_START[].
 */
#ifndef PB_LAYER_H
#define PB_LAYER_H

#include <math.h>
#include <stdarg.h>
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

/* Status codes of both versions (fmi2Status and fmi3Status give them the same values; the API files check). */
#define PB_OK 0
#define PB_WARNING 1
#define PB_ERROR 3

typedef struct pb_instance pb_instance;

/* What differs between the versions besides the signatures: the names in messages and the logger. */
typedef struct {
    const char *prefix;                 /* "fmi2" / "fmi3": the functions' prefix */
    const char *state_word;             /* "FMUstate" / "FMUState" */
    const char *const *type_names;      /* the names of PB_REAL, PB_INTEGER, PB_BOOLEAN, PB_STRING */
    int time_vr;                        /* value reference PB_N_VARS is the independent variable time (Real, get only) */
    void (*log)(pb_instance *m, int status, const char *category, const char *text);
} pb_api;

/* An instance of either version: the core, PB_STATE_SLOTS FMU-state slots (no heap after instantiation), the log. */
struct pb_instance {
    pb_core core;
    pb_core slots[PB_STATE_SLOTS];
    int slot_used[PB_STATE_SLOTS];
    const pb_api *api;
    char name[128];
    char resources[1024];
    int logging_on;
    char msg[512];
};

static void pb_log(pb_instance *m, int status, const char *text)
{
    if (m->logging_on || status >= PB_WARNING)
        m->api->log(m, status, status >= PB_WARNING ? "logStatusError" : "logAll", text);
}

/* Log one error line; with latch the instance accepts only Reset and FreeInstance (and the getters) afterwards. */
static int pb_error(pb_instance *m, int latch, const char *fmt, ...)
{
    va_list args;
    va_start(args, fmt);
    vsnprintf(m->msg, sizeof m->msg, fmt, args);
    va_end(args);
    pb_log(m, PB_ERROR, m->msg);
    if (latch)
        m->core.phase = PB_FAILED;
    return PB_ERROR;
}

/* A fresh instance in m (zeroed by the caller's allocation): name, resources, logging, the core. */
static void pb_instantiate(pb_instance *m, const pb_api *api, const char *name, const char *resources, int logging_on)
{
    m->api = api;
    strncpy(m->name, name ? name : "?", sizeof m->name - 1);
    if (resources)
        strncpy(m->resources, resources, sizeof m->resources - 1);
    m->logging_on = logging_on;
    pb_reset_core(&m->core);
    snprintf(m->msg, sizeof m->msg, "%s: instantiated (resources: %s)", PB_TYPE_NAME,
             m->resources[0] ? m->resources : "none given");
    pb_log(m, PB_OK, m->msg);
}

static int pb_unsupported(pb_instance *m, const char *call, const char *why)
{
    return m ? pb_error(m, 0, "%s: %s is not supported (%s)", PB_TYPE_NAME, call, why) : PB_ERROR;
}

static int pb_set_debug_logging(pb_instance *m, int logging_on, size_t n, const char *const categories[])
{
    size_t i;
    for (i = 0; i < n; i++)
        if (!categories[i] || (strcmp(categories[i], "logStatusError") != 0 && strcmp(categories[i], "logAll") != 0))
            return pb_error(m, 0, "%s: unknown log category '%s' (known: logStatusError, logAll)", PB_TYPE_NAME,
                            categories[i] ? categories[i] : "NULL");
    m->logging_on = logging_on;
    return PB_OK;
}

static int pb_refuse_failed(pb_instance *m, const char *call)
{
    if (m->core.phase != PB_FAILED)
        return PB_OK;
    return pb_error(m, 0, "%s: %s refused after an earlier error (only %sReset and %sFreeInstance are allowed)",
                    PB_TYPE_NAME, call, m->api->prefix, m->api->prefix);
}

/* call is allowed only in phase; 0 or the error (logged, latched). */
static int pb_require_phase(pb_instance *m, const char *call, int phase)
{
    if (pb_refuse_failed(m, call))
        return PB_ERROR;
    if (m->core.phase != phase)
        return pb_error(m, 1, "%s: %s is not allowed %s", PB_TYPE_NAME, call, PB_PHASE_TEXT[m->core.phase]);
    return PB_OK;
}

static int pb_enter_initialisation(pb_instance *m, const char *call)
{
    if (pb_require_phase(m, call, PB_INSTANTIATED))
        return PB_ERROR;
    m->core.phase = PB_INITIALISING;
    return PB_OK;
}

static int pb_exit_initialisation(pb_instance *m, const char *call)
{
    char text[400];
    if (pb_require_phase(m, call, PB_INITIALISING))
        return PB_ERROR;
    if (pb_initialise(&m->core, text, sizeof text) || pb_check_inputs(&m->core, text, sizeof text))
        return pb_error(m, 1, "%s failed: %s", call, text);
    m->core.phase = PB_STEPPING;
    return PB_OK;
}

static int pb_terminate(pb_instance *m, const char *call)
{
    if (pb_refuse_failed(m, call))
        return PB_ERROR;
    if (m->core.phase == PB_TERMINATED)
        return pb_error(m, 1, "%s: %s is not allowed %s", PB_TYPE_NAME, call, PB_PHASE_TEXT[m->core.phase]);
    m->core.phase = PB_TERMINATED;
    return PB_OK;
}

static int pb_step(pb_instance *m, const char *call, double t, double h)
{
    char text[400];
    if (pb_refuse_failed(m, call))
        return PB_ERROR;
    if (pb_do_step(&m->core, t, h, text, sizeof text))
        return pb_error(m, 1, "%s failed: %s", call, text);
    return PB_OK;
}

/* Getters and setters: value reference = index in PB_VARS. */
static int pb_check_vr(pb_instance *m, const char *call, unsigned vr, int type)
{
    if (vr >= PB_N_VARS || PB_VARS[vr].type != type)
        return pb_error(m, 1, "%s: %s: value reference %u is not a%s %s variable", PB_TYPE_NAME, call, vr,
                        type == PB_INTEGER ? "n" : "", m->api->type_names[type]);
    return PB_OK;
}

static int pb_check_set(pb_instance *m, const char *call, unsigned vr, int type)
{
    const pb_var *v;
    if (pb_refuse_failed(m, call) || pb_check_vr(m, call, vr, type))
        return PB_ERROR;
    v = &PB_VARS[vr];
    if (v->causality == PB_OUTPUT)
        return pb_error(m, 1, "%s: %s: '%s' is an output", PB_TYPE_NAME, call, v->name);
    if (v->causality == PB_PARAMETER && m->core.phase != PB_INSTANTIATED && m->core.phase != PB_INITIALISING)
        return pb_error(m, 1, "%s: %s: parameter '%s' is fixed after initialisation", PB_TYPE_NAME, call, v->name);
    if (m->core.phase == PB_TERMINATED)
        return pb_error(m, 1, "%s: %s after %sTerminate", PB_TYPE_NAME, call, m->api->prefix);
    return PB_OK;
}

/* The value of a Real, Integer or Boolean variable (and of time, where the version has it) as a double. */
static int pb_get(pb_instance *m, const char *call, unsigned vr, int type, double *x)
{
    if (m->api->time_vr && type == PB_REAL && vr == PB_N_VARS) {  /* where the last step ended */
        *x = m->core.next_tick < 0 ? 0.0 : (double)m->core.next_tick / 200.0;
        return PB_OK;
    }
    if (pb_check_vr(m, call, vr, type))
        return PB_ERROR;
    *x = pb_value(&m->core, &PB_VARS[vr]);
    return PB_OK;
}

static int pb_set(pb_instance *m, const char *call, unsigned vr, int type, double x)
{
    const pb_var *v;
    if (pb_check_set(m, call, vr, type))
        return PB_ERROR;
    v = &PB_VARS[vr];
    if (v->causality == PB_INPUT)
        m->core.u[v->offset] = x;
    else if (v->type == PB_REAL)
        *pb_real_field(&m->core, v) = x;
    else
        *pb_int_field(&m->core, v) = (int)x;
    return PB_OK;
}

static int pb_get_text(pb_instance *m, const char *call, unsigned vr, const char **text)
{
    if (pb_check_vr(m, call, vr, PB_STRING))
        return PB_ERROR;
    *text = pb_string_value(&m->core, &PB_VARS[vr]);
    return PB_OK;
}

static int pb_set_text(pb_instance *m, const char *call, unsigned vr, const char *text)
{
    char why[300];
    if (pb_check_set(m, call, vr, PB_STRING))
        return PB_ERROR;
    if (pb_set_string(&m->core, &PB_VARS[vr], text, why, sizeof why))
        return pb_error(m, 1, "%s", why);
    return PB_OK;
}

/* The body of a typed getter / setter of either version: n scalars, Boolean as 0/1. */
#define PB_GET_EACH(m, call, vr, n, type, values, ctype)                                                          \
    do {                                                                                                         \
        size_t i_;                                                                                               \
        double x_;                                                                                               \
        for (i_ = 0; i_ < (n); i_++) {                                                                           \
            if (pb_get((m), (call), (vr)[i_], (type), &x_))                                                      \
                return PB_ERROR;                                                                                 \
            (values)[i_] = (type) == PB_BOOLEAN ? (ctype)(x_ != 0.0) : (ctype)x_;                               \
        }                                                                                                        \
        return PB_OK;                                                                                            \
    } while (0)

#define PB_SET_EACH(m, call, vr, n, type, values)                                                                 \
    do {                                                                                                         \
        size_t i_;                                                                                               \
        for (i_ = 0; i_ < (n); i_++)                                                                             \
            if (pb_set((m), (call), (vr)[i_], (type), (type) == PB_BOOLEAN ? ((values)[i_] ? 1.0 : 0.0)          \
                                                                            : (double)(values)[i_]))             \
                return PB_ERROR;                                                                                 \
        return PB_OK;                                                                                            \
    } while (0)

#define PB_GET_TEXT_EACH(m, call, vr, n, values)                                                                  \
    do {                                                                                                         \
        size_t i_;                                                                                               \
        for (i_ = 0; i_ < (n); i_++)                                                                             \
            if (pb_get_text((m), (call), (vr)[i_], &(values)[i_]))                                               \
                return PB_ERROR;                                                                                 \
        return PB_OK;                                                                                            \
    } while (0)

#define PB_SET_TEXT_EACH(m, call, vr, n, values)                                                                  \
    do {                                                                                                         \
        size_t i_;                                                                                               \
        for (i_ = 0; i_ < (n); i_++)                                                                             \
            if (pb_set_text((m), (call), (vr)[i_], (values)[i_]))                                                \
                return PB_ERROR;                                                                                 \
        return PB_OK;                                                                                            \
    } while (0)

/* FMU states: the slots of the instance; a state handle is the address of a slot in use. */
static int pb_slot(const pb_instance *m, const void *state)
{
    int k;
    for (k = 0; k < PB_STATE_SLOTS; k++)
        if (state == (const void *)&m->slots[k] && m->slot_used[k])
            return k;
    return -1;
}

static int pb_free_slot(const pb_instance *m)
{
    int k;
    for (k = 0; k < PB_STATE_SLOTS && m->slot_used[k]; k++)
        ;
    return k;
}

static int pb_not_a_state(pb_instance *m, const char *call)
{
    return pb_error(m, 0, "%s: %s: not an FMU state of this instance", PB_TYPE_NAME, call);
}

/* Get the FMU state into *state (the slot it names, when it is one of this instance's, else a free one). */
static int pb_get_state(pb_instance *m, const char *call, void **state)
{
    int k;
    if (pb_refuse_failed(m, call))
        return PB_ERROR;
    k = pb_slot(m, *state);
    if (k < 0)
        k = pb_free_slot(m);
    if (k == PB_STATE_SLOTS)
        return pb_error(m, 0, "%s: %s: all %d FMU state slots are in use (free one with %sFree%s)", PB_TYPE_NAME, call,
                        PB_STATE_SLOTS, m->api->prefix, m->api->state_word);
    m->slots[k] = m->core;
    m->slot_used[k] = 1;
    *state = &m->slots[k];
    return PB_OK;
}

static int pb_set_state(pb_instance *m, const char *call, const void *state)
{
    int k = pb_slot(m, state);
    if (k < 0)
        return pb_not_a_state(m, call);
    m->core = m->slots[k];
    return PB_OK;
}

static int pb_free_state(pb_instance *m, const char *call, void **state)
{
    int k;
    if (!state || !*state)
        return PB_OK;
    k = pb_slot(m, *state);
    if (k < 0)
        return pb_not_a_state(m, call);
    m->slot_used[k] = 0;
    *state = NULL;
    return PB_OK;
}

static int pb_state_size(pb_instance *m, const char *call, const void *state, size_t *size)
{
    if (pb_slot(m, state) < 0)
        return pb_not_a_state(m, call);
    *size = PB_SERIAL_SIZE;
    return PB_OK;
}

static int pb_serialise_state(pb_instance *m, const char *call, const void *state, char *out, size_t size)
{
    int k = pb_slot(m, state);
    if (k < 0)
        return pb_not_a_state(m, call);
    if (size < PB_SERIAL_SIZE)
        return pb_error(m, 0, "%s: %s: buffer of %lu bytes, needs %lu", PB_TYPE_NAME, call, (unsigned long)size,
                        (unsigned long)PB_SERIAL_SIZE);
    pb_serialise(&m->slots[k], out);
    return PB_OK;
}

static int pb_deserialise_state(pb_instance *m, const char *call, const char *in, size_t size, void **state)
{
    int k;
    pb_core core;
    if (pb_deserialise(in, size, &core, m->msg, sizeof m->msg)) {
        pb_log(m, PB_ERROR, m->msg);
        return PB_ERROR;
    }
    k = pb_free_slot(m);
    if (k == PB_STATE_SLOTS)
        return pb_error(m, 0, "%s: %s: all %d FMU state slots are in use", PB_TYPE_NAME, call, PB_STATE_SLOTS);
    m->slots[k] = core;
    m->slot_used[k] = 1;
    *state = &m->slots[k];
    return PB_OK;
}

#endif
