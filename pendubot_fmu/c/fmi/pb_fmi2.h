/*
 * FMI 2.0 co-simulation layer of the C twins, included by a generated adapter after pb_layer.h
 * (docs/fmus.md, "C FMUs"). Capabilities: canGetAndSetFMUstate and canSerializeFMUstate (the state
 * is the plain struct pb_core, kept in PB_STATE_SLOTS slots allocated at instantiation);
 * canHandleVariableCommunicationStepSize (any whole number of periods); nothing else: every other
 * optional function answers fmi2Error with a log line. Memory is allocated in fmi2Instantiate only.
 */
#include <stdarg.h>
#include <stdlib.h>

#include "fmi2Functions.h"

typedef struct {
    pb_core core;
    pb_core slots[PB_STATE_SLOTS];
    int slot_used[PB_STATE_SLOTS];
    fmi2CallbackFunctions cb;
    char name[128];
    char resources[1024];
    int logging_on;
    char msg[512];
} pb_fmi2;

#define PB_CATEGORY "logStatusError"

static void pb2_log(pb_fmi2 *m, fmi2Status status, const char *text)
{
    if (m->cb.logger && (m->logging_on || status >= fmi2Warning))
        m->cb.logger(m->cb.componentEnvironment, m->name, status, status >= fmi2Warning ? PB_CATEGORY : "logAll",
                     "%s", text);
}

static fmi2Status pb2_error(pb_fmi2 *m, int latch, const char *fmt, ...)
{
    va_list args;
    va_start(args, fmt);
    vsnprintf(m->msg, sizeof m->msg, fmt, args);
    va_end(args);
    pb2_log(m, fmi2Error, m->msg);
    if (latch)
        m->core.phase = PB_FAILED;
    return fmi2Error;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    pb_fmi2 *m;
    const char *name = instanceName ? instanceName : "?";
    (void)visible;
    if (!functions || !functions->allocateMemory || !functions->freeMemory)
        return NULL;
    if (fmuType != fmi2CoSimulation || !fmuGUID || strcmp(fmuGUID, PB_TOKEN) != 0) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, name, fmi2Error, PB_CATEGORY,
                              fmuType != fmi2CoSimulation ? "%s: only co-simulation is supported"
                                                          : "%s: wrong GUID (expected %s, got %s)",
                              PB_TYPE_NAME, PB_TOKEN, fmuGUID ? fmuGUID : "NULL");
        return NULL;
    }
    m = (pb_fmi2 *)functions->allocateMemory(1, sizeof(pb_fmi2));
    if (!m) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, name, fmi2Error, PB_CATEGORY,
                              "%s: out of memory for the instance", PB_TYPE_NAME);
        return NULL;
    }
    memset(m, 0, sizeof *m);
    m->cb = *functions;
    strncpy(m->name, name, sizeof m->name - 1);
    if (fmuResourceLocation)
        strncpy(m->resources, fmuResourceLocation, sizeof m->resources - 1);
    m->logging_on = loggingOn;
    pb_reset_core(&m->core);
    snprintf(m->msg, sizeof m->msg, "%s: instantiated (resources: %s)", PB_TYPE_NAME,
             m->resources[0] ? m->resources : "none given");
    pb2_log(m, fmi2OK, m->msg);
    return m;
}

void fmi2FreeInstance(fmi2Component c)
{
    pb_fmi2 *m = (pb_fmi2 *)c;
    if (m)
        m->cb.freeMemory(m);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t n, const fmi2String categories[])
{
    pb_fmi2 *m = (pb_fmi2 *)c;
    size_t i;
    if (!m)
        return fmi2Error;
    for (i = 0; i < n; i++)
        if (!categories[i] || (strcmp(categories[i], PB_CATEGORY) != 0 && strcmp(categories[i], "logAll") != 0))
            return pb2_error(m, 0, "%s: unknown log category '%s' (known: logStatusError, logAll)", PB_TYPE_NAME,
                             categories[i] ? categories[i] : "NULL");
    m->logging_on = loggingOn;
    return fmi2OK;
}

#define PB2_INSTANCE                                                                                              \
    pb_fmi2 *m = (pb_fmi2 *)c;                                                                                   \
    if (!m)                                                                                                      \
        return fmi2Error;

#define PB2_REFUSE_FAILED(call)                                                                                   \
    if (m->core.phase == PB_FAILED)                                                                              \
        return pb2_error(m, 0, "%s: %s refused after an earlier error (%s)", PB_TYPE_NAME, call, "only fmi2Reset and " \
                         "fmi2FreeInstance are allowed");

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    PB2_INSTANCE
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime; (void)startTime;
    PB2_REFUSE_FAILED("fmi2SetupExperiment")
    if (m->core.phase != PB_INSTANTIATED)
        return pb2_error(m, 1, "%s: fmi2SetupExperiment is not allowed %s", PB_TYPE_NAME,
                         PB_PHASE_TEXT[m->core.phase]);
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    PB2_INSTANCE
    PB2_REFUSE_FAILED("fmi2EnterInitializationMode")
    if (m->core.phase != PB_INSTANTIATED)
        return pb2_error(m, 1, "%s: fmi2EnterInitializationMode is not allowed %s", PB_TYPE_NAME,
                         PB_PHASE_TEXT[m->core.phase]);
    m->core.phase = PB_INITIALISING;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    char text[400];
    PB2_INSTANCE
    PB2_REFUSE_FAILED("fmi2ExitInitializationMode")
    if (m->core.phase != PB_INITIALISING)
        return pb2_error(m, 1, "%s: fmi2ExitInitializationMode is not allowed %s", PB_TYPE_NAME,
                         PB_PHASE_TEXT[m->core.phase]);
    if (pb_initialise(&m->core, text, sizeof text) || pb_check_inputs(&m->core, text, sizeof text))
        return pb2_error(m, 1, "fmi2ExitInitializationMode failed: %s", text);
    m->core.phase = PB_STEPPING;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    PB2_INSTANCE
    PB2_REFUSE_FAILED("fmi2Terminate")
    if (m->core.phase == PB_TERMINATED)
        return pb2_error(m, 1, "%s: fmi2Terminate is not allowed %s", PB_TYPE_NAME, PB_PHASE_TEXT[m->core.phase]);
    m->core.phase = PB_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    PB2_INSTANCE
    pb_reset_core(&m->core);
    return fmi2OK;
}

/* Getters and setters: value reference = index in PB_VARS. */
static fmi2Status pb2_check_vr(pb_fmi2 *m, const char *call, fmi2ValueReference vr, int type)
{
    static const char *const names[] = {"Real", "Integer", "Boolean", "String"};
    if (vr >= PB_N_VARS || PB_VARS[vr].type != type)
        return pb2_error(m, 1, "%s: %s: value reference %u is not a%s %s variable", PB_TYPE_NAME, call, (unsigned)vr,
                         type == PB_INTEGER ? "n" : "", names[type]);
    return fmi2OK;
}

static fmi2Status pb2_check_set(pb_fmi2 *m, const char *call, fmi2ValueReference vr, int type)
{
    const pb_var *v;
    PB2_REFUSE_FAILED(call)
    if (pb2_check_vr(m, call, vr, type) != fmi2OK)
        return fmi2Error;
    v = &PB_VARS[vr];
    if (v->causality == PB_OUTPUT)
        return pb2_error(m, 1, "%s: %s: '%s' is an output", PB_TYPE_NAME, call, v->name);
    if (v->causality == PB_PARAMETER && m->core.phase != PB_INSTANTIATED && m->core.phase != PB_INITIALISING)
        return pb2_error(m, 1, "%s: %s: parameter '%s' is fixed after initialisation", PB_TYPE_NAME, call, v->name);
    if (m->core.phase == PB_TERMINATED)
        return pb2_error(m, 1, "%s: %s after fmi2Terminate", PB_TYPE_NAME, call);
    return fmi2OK;
}

static void pb2_store(pb_fmi2 *m, const pb_var *v, double x)
{
    if (v->causality == PB_INPUT)
        m->core.u[v->offset] = x;
    else if (v->type == PB_REAL)
        *pb_real_field(&m->core, v) = x;
    else
        *pb_int_field(&m->core, v) = (int)x;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    size_t i;
    PB2_INSTANCE
    for (i = 0; i < nvr; i++) {
        if (pb2_check_vr(m, "fmi2GetReal", vr[i], PB_REAL) != fmi2OK)
            return fmi2Error;
        value[i] = pb_value(&m->core, &PB_VARS[vr[i]]);
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    size_t i;
    PB2_INSTANCE
    for (i = 0; i < nvr; i++) {
        if (pb2_check_vr(m, "fmi2GetInteger", vr[i], PB_INTEGER) != fmi2OK)
            return fmi2Error;
        value[i] = (fmi2Integer)pb_value(&m->core, &PB_VARS[vr[i]]);
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    size_t i;
    PB2_INSTANCE
    for (i = 0; i < nvr; i++) {
        if (pb2_check_vr(m, "fmi2GetBoolean", vr[i], PB_BOOLEAN) != fmi2OK)
            return fmi2Error;
        value[i] = pb_value(&m->core, &PB_VARS[vr[i]]) != 0.0;
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    size_t i;
    PB2_INSTANCE
    for (i = 0; i < nvr; i++) {
        const pb_var *v;
        if (pb2_check_vr(m, "fmi2GetString", vr[i], PB_STRING) != fmi2OK)
            return fmi2Error;
        v = &PB_VARS[vr[i]];
        value[i] = pb_string_value(&m->core, v);
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    size_t i;
    PB2_INSTANCE
    for (i = 0; i < nvr; i++) {
        if (pb2_check_set(m, "fmi2SetReal", vr[i], PB_REAL) != fmi2OK)
            return fmi2Error;
        pb2_store(m, &PB_VARS[vr[i]], value[i]);
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    size_t i;
    PB2_INSTANCE
    for (i = 0; i < nvr; i++) {
        if (pb2_check_set(m, "fmi2SetInteger", vr[i], PB_INTEGER) != fmi2OK)
            return fmi2Error;
        pb2_store(m, &PB_VARS[vr[i]], (double)value[i]);
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    size_t i;
    PB2_INSTANCE
    for (i = 0; i < nvr; i++) {
        if (pb2_check_set(m, "fmi2SetBoolean", vr[i], PB_BOOLEAN) != fmi2OK)
            return fmi2Error;
        pb2_store(m, &PB_VARS[vr[i]], value[i] ? 1.0 : 0.0);
    }
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    size_t i;
    PB2_INSTANCE
    for (i = 0; i < nvr; i++) {
        char text[300];
        if (pb2_check_set(m, "fmi2SetString", vr[i], PB_STRING) != fmi2OK)
            return fmi2Error;
        if (pb_set_string(&m->core, &PB_VARS[vr[i]], value[i], text, sizeof text))
            return pb2_error(m, 1, "%s", text);
    }
    return fmi2OK;
}

/* FMU states: slots of the instance. */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    int k;
    PB2_INSTANCE
    PB2_REFUSE_FAILED("fmi2GetFMUstate")
    for (k = 0; k < PB_STATE_SLOTS; k++)
        if (*state == (fmi2FMUstate)&m->slots[k] && m->slot_used[k])
            break;
    if (k == PB_STATE_SLOTS)
        for (k = 0; k < PB_STATE_SLOTS && m->slot_used[k]; k++)
            ;
    if (k == PB_STATE_SLOTS)
        return pb2_error(m, 0, "%s: fmi2GetFMUstate: all %d FMU state slots are in use (free one with fmi2FreeFMUstate)",
                         PB_TYPE_NAME, PB_STATE_SLOTS);
    m->slots[k] = m->core;
    m->slot_used[k] = 1;
    *state = (fmi2FMUstate)&m->slots[k];
    return fmi2OK;
}

static int pb2_slot(pb_fmi2 *m, fmi2FMUstate state)
{
    int k;
    for (k = 0; k < PB_STATE_SLOTS; k++)
        if (state == (fmi2FMUstate)&m->slots[k] && m->slot_used[k])
            return k;
    return -1;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    int k;
    PB2_INSTANCE
    k = pb2_slot(m, state);
    if (k < 0)
        return pb2_error(m, 0, "%s: fmi2SetFMUstate: not an FMU state of this instance", PB_TYPE_NAME);
    m->core = m->slots[k];
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    int k;
    PB2_INSTANCE
    if (!state || !*state)
        return fmi2OK;
    k = pb2_slot(m, *state);
    if (k < 0)
        return pb2_error(m, 0, "%s: fmi2FreeFMUstate: not an FMU state of this instance", PB_TYPE_NAME);
    m->slot_used[k] = 0;
    *state = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    PB2_INSTANCE
    if (pb2_slot(m, state) < 0)
        return pb2_error(m, 0, "%s: fmi2SerializedFMUstateSize: not an FMU state of this instance", PB_TYPE_NAME);
    *size = PB_SERIAL_SIZE;
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte serializedState[], size_t size)
{
    int k;
    PB2_INSTANCE
    k = pb2_slot(m, state);
    if (k < 0)
        return pb2_error(m, 0, "%s: fmi2SerializeFMUstate: not an FMU state of this instance", PB_TYPE_NAME);
    if (size < PB_SERIAL_SIZE)
        return pb2_error(m, 0, "%s: fmi2SerializeFMUstate: buffer of %lu bytes, needs %lu", PB_TYPE_NAME,
                         (unsigned long)size, (unsigned long)PB_SERIAL_SIZE);
    pb_serialise(&m->slots[k], serializedState);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *state)
{
    int k;
    pb_core core;
    PB2_INSTANCE
    if (pb_deserialise(serializedState, size, &core, m->msg, sizeof m->msg)) {
        pb2_log(m, fmi2Error, m->msg);
        return fmi2Error;
    }
    for (k = 0; k < PB_STATE_SLOTS && m->slot_used[k]; k++)
        ;
    if (k == PB_STATE_SLOTS)
        return pb2_error(m, 0, "%s: fmi2DeSerializeFMUstate: all %d FMU state slots are in use", PB_TYPE_NAME,
                         PB_STATE_SLOTS);
    m->slots[k] = core;
    m->slot_used[k] = 1;
    *state = (fmi2FMUstate)&m->slots[k];
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    PB2_INSTANCE
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    return pb2_error(m, 0, "%s: fmi2GetDirectionalDerivative is not supported (providesDirectionalDerivative is "
                     "false)", PB_TYPE_NAME);
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    PB2_INSTANCE
    (void)vr; (void)nvr; (void)order; (void)value;
    return pb2_error(m, 0, "%s: fmi2SetRealInputDerivatives is not supported (canInterpolateInputs is false)",
                     PB_TYPE_NAME);
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    PB2_INSTANCE
    (void)vr; (void)nvr; (void)order; (void)value;
    return pb2_error(m, 0, "%s: fmi2GetRealOutputDerivatives is not supported (maxOutputDerivativeOrder is 0)",
                     PB_TYPE_NAME);
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    char text[400];
    PB2_INSTANCE
    (void)noSetFMUStatePriorToCurrentPoint;
    PB2_REFUSE_FAILED("fmi2DoStep")
    if (pb_do_step(&m->core, currentCommunicationPoint, communicationStepSize, text, sizeof text))
        return pb2_error(m, 1, "fmi2DoStep failed: %s", text);
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    PB2_INSTANCE
    return pb2_error(m, 0, "%s: fmi2CancelStep is not supported (canRunAsynchronuously is false)", PB_TYPE_NAME);
}

static fmi2Status pb2_no_status(fmi2Component c, const char *call)
{
    PB2_INSTANCE
    return pb2_error(m, 0, "%s: %s: fmi2DoStep never returns fmi2Pending, so there is no status to ask for",
                     PB_TYPE_NAME, call);
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s; (void)value;
    return pb2_no_status(c, "fmi2GetStatus");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    (void)s; (void)value;
    return pb2_no_status(c, "fmi2GetRealStatus");
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s; (void)value;
    return pb2_no_status(c, "fmi2GetIntegerStatus");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    (void)s; (void)value;
    return pb2_no_status(c, "fmi2GetBooleanStatus");
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s; (void)value;
    return pb2_no_status(c, "fmi2GetStringStatus");
}
