/*
 * FMI 3.0 co-simulation layer of the C twins, included by a generated adapter after pb_layer.h
 * (docs/fmus.md, "C twins"): the same core as the FMI 2.0 layer (pb_fmi2.h). Variable types: Float64,
 * Int32, Boolean, String; value reference PB_N_VARS is the independent variable time (Float64, get only). Capabilities: canGetAndSetFMUState, canSerializeFMUState,
 * canHandleVariableCommunicationStepSize; no event mode, no early return, no clocks, no model
 * exchange or scheduled execution: those functions answer fmi3Error (instantiation: NULL) with a
 * log line. Memory is allocated in fmi3InstantiateCoSimulation only.
 */
#include <stdarg.h>
#include <stdlib.h>

#include "fmi3Functions.h"

typedef struct {
    pb_core core;
    pb_core slots[PB_STATE_SLOTS];
    int slot_used[PB_STATE_SLOTS];
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback logger;
    char name[128];
    char resources[1024];
    int logging_on;
    char msg[512];
} pb_fmi3;

static void pb3_log(pb_fmi3 *m, fmi3Status status, const char *text)
{
    if (m->logger && (m->logging_on || status >= fmi3Warning))
        m->logger(m->env, status, status >= fmi3Warning ? "logStatusError" : "logAll", text);
}

static fmi3Status pb3_error(pb_fmi3 *m, int latch, const char *fmt, ...)
{
    va_list args;
    va_start(args, fmt);
    vsnprintf(m->msg, sizeof m->msg, fmt, args);
    va_end(args);
    pb3_log(m, fmi3Error, m->msg);
    if (latch)
        m->core.phase = PB_FAILED;
    return fmi3Error;
}

static fmi3Status pb3_unsupported(fmi3Instance instance, const char *call, const char *why)
{
    pb_fmi3 *m = (pb_fmi3 *)instance;
    if (!m)
        return fmi3Error;
    return pb3_error(m, 0, "%s: %s is not supported (%s)", PB_TYPE_NAME, call, why);
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate)
{
    pb_fmi3 *m;
    char text[300];
    (void)visible; (void)earlyReturnAllowed; (void)requiredIntermediateVariables; (void)intermediateUpdate;
    text[0] = 0;
    if (!instantiationToken || strcmp(instantiationToken, PB_TOKEN) != 0)
        snprintf(text, sizeof text, "%s: wrong instantiation token (expected %s, got %s)", PB_TYPE_NAME, PB_TOKEN,
                 instantiationToken ? instantiationToken : "NULL");
    else if (eventModeUsed)
        snprintf(text, sizeof text, "%s: event mode is not supported", PB_TYPE_NAME);
    else if (nRequiredIntermediateVariables)
        snprintf(text, sizeof text, "%s: intermediate variable access is not supported", PB_TYPE_NAME);
    if (text[0]) {
        if (logMessage)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError", text);
        return NULL;
    }
    m = (pb_fmi3 *)calloc(1, sizeof(pb_fmi3));
    if (!m) {
        if (logMessage)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError", "out of memory for the instance");
        return NULL;
    }
    m->env = instanceEnvironment;
    m->logger = logMessage;
    strncpy(m->name, instanceName ? instanceName : "?", sizeof m->name - 1);
    if (resourcePath)
        strncpy(m->resources, resourcePath, sizeof m->resources - 1);
    m->logging_on = loggingOn;
    pb_reset_core(&m->core);
    snprintf(m->msg, sizeof m->msg, "%s: instantiated (resources: %s)", PB_TYPE_NAME,
             m->resources[0] ? m->resources : "none given");
    pb3_log(m, fmi3OK, m->msg);
    return m;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage)
{
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError", "model exchange is not supported (co-simulation only)");
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "scheduled execution is not supported (co-simulation only)");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance)
{
    free(instance);
}

#define PB3_INSTANCE                                                                                              \
    pb_fmi3 *m = (pb_fmi3 *)instance;                                                                            \
    if (!m)                                                                                                      \
        return fmi3Error;

#define PB3_REFUSE_FAILED(call)                                                                                   \
    if (m->core.phase == PB_FAILED)                                                                              \
        return pb3_error(m, 0, "%s: %s refused after an earlier error (only fmi3Reset and fmi3FreeInstance are "   \
                         "allowed)", PB_TYPE_NAME, call);

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    size_t i;
    PB3_INSTANCE
    for (i = 0; i < nCategories; i++)
        if (!categories[i] || (strcmp(categories[i], "logStatusError") != 0 && strcmp(categories[i], "logAll") != 0))
            return pb3_error(m, 0, "%s: unknown log category '%s' (known: logStatusError, logAll)", PB_TYPE_NAME,
                             categories[i] ? categories[i] : "NULL");
    m->logging_on = loggingOn;
    return fmi3OK;
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    PB3_INSTANCE
    (void)toleranceDefined; (void)tolerance; (void)startTime; (void)stopTimeDefined; (void)stopTime;
    PB3_REFUSE_FAILED("fmi3EnterInitializationMode")
    if (m->core.phase != PB_INSTANTIATED)
        return pb3_error(m, 1, "%s: fmi3EnterInitializationMode is not allowed %s", PB_TYPE_NAME,
                         PB_PHASE_TEXT[m->core.phase]);
    m->core.phase = PB_INITIALISING;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    char text[400];
    PB3_INSTANCE
    PB3_REFUSE_FAILED("fmi3ExitInitializationMode")
    if (m->core.phase != PB_INITIALISING)
        return pb3_error(m, 1, "%s: fmi3ExitInitializationMode is not allowed %s", PB_TYPE_NAME,
                         PB_PHASE_TEXT[m->core.phase]);
    if (pb_initialise(&m->core, text, sizeof text) || pb_check_inputs(&m->core, text, sizeof text))
        return pb3_error(m, 1, "fmi3ExitInitializationMode failed: %s", text);
    m->core.phase = PB_STEPPING;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    PB3_INSTANCE
    PB3_REFUSE_FAILED("fmi3Terminate")
    if (m->core.phase == PB_TERMINATED)
        return pb3_error(m, 1, "%s: fmi3Terminate is not allowed %s", PB_TYPE_NAME, PB_PHASE_TEXT[m->core.phase]);
    m->core.phase = PB_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    PB3_INSTANCE
    pb_reset_core(&m->core);
    return fmi3OK;
}

static fmi3Status pb3_check_vr(pb_fmi3 *m, const char *call, fmi3ValueReference vr, int type)
{
    static const char *const names[] = {"Float64", "Int32", "Boolean", "String"};
    if (vr >= PB_N_VARS || PB_VARS[vr].type != type)
        return pb3_error(m, 1, "%s: %s: value reference %u is not a%s %s variable", PB_TYPE_NAME, call, (unsigned)vr,
                         type == PB_INTEGER ? "n" : "", names[type]);
    return fmi3OK;
}

static fmi3Status pb3_check_set(pb_fmi3 *m, const char *call, fmi3ValueReference vr, int type)
{
    const pb_var *v;
    PB3_REFUSE_FAILED(call)
    if (pb3_check_vr(m, call, vr, type) != fmi3OK)
        return fmi3Error;
    v = &PB_VARS[vr];
    if (v->causality == PB_OUTPUT)
        return pb3_error(m, 1, "%s: %s: '%s' is an output", PB_TYPE_NAME, call, v->name);
    if (v->causality == PB_PARAMETER && m->core.phase != PB_INSTANTIATED && m->core.phase != PB_INITIALISING)
        return pb3_error(m, 1, "%s: %s: parameter '%s' is fixed after initialisation", PB_TYPE_NAME, call, v->name);
    if (m->core.phase == PB_TERMINATED)
        return pb3_error(m, 1, "%s: %s after fmi3Terminate", PB_TYPE_NAME, call);
    return fmi3OK;
}

static void pb3_store(pb_fmi3 *m, const pb_var *v, double x)
{
    if (v->causality == PB_INPUT)
        m->core.u[v->offset] = x;
    else if (v->type == PB_REAL)
        *pb_real_field(&m->core, v) = x;
    else
        *pb_int_field(&m->core, v) = (int)x;
}

#define PB3_SIZES(call)                                                                                           \
    if (nValues != nValueReferences)                                                                             \
        return pb3_error(m, 1, "%s: %s: %lu values for %lu value references (all scalars)", PB_TYPE_NAME, call,   \
                         (unsigned long)nValues, (unsigned long)nValueReferences);

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          fmi3Float64 values[], size_t nValues)
{
    size_t i;
    PB3_INSTANCE
    PB3_SIZES("fmi3GetFloat64")
    for (i = 0; i < nValueReferences; i++) {
        if (valueReferences[i] == PB_N_VARS) {             /* the independent variable: where the last step ended */
            values[i] = m->core.next_tick < 0 ? 0.0 : (double)m->core.next_tick / 200.0;
            continue;
        }
        if (pb3_check_vr(m, "fmi3GetFloat64", valueReferences[i], PB_REAL) != fmi3OK)
            return fmi3Error;
        values[i] = pb_value(&m->core, &PB_VARS[valueReferences[i]]);
    }
    return fmi3OK;
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Int32 values[], size_t nValues)
{
    size_t i;
    PB3_INSTANCE
    PB3_SIZES("fmi3GetInt32")
    for (i = 0; i < nValueReferences; i++) {
        if (pb3_check_vr(m, "fmi3GetInt32", valueReferences[i], PB_INTEGER) != fmi3OK)
            return fmi3Error;
        values[i] = (fmi3Int32)pb_value(&m->core, &PB_VARS[valueReferences[i]]);
    }
    return fmi3OK;
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          fmi3Boolean values[], size_t nValues)
{
    size_t i;
    PB3_INSTANCE
    PB3_SIZES("fmi3GetBoolean")
    for (i = 0; i < nValueReferences; i++) {
        if (pb3_check_vr(m, "fmi3GetBoolean", valueReferences[i], PB_BOOLEAN) != fmi3OK)
            return fmi3Error;
        values[i] = pb_value(&m->core, &PB_VARS[valueReferences[i]]) != 0.0;
    }
    return fmi3OK;
}

fmi3Status fmi3GetString(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         fmi3String values[], size_t nValues)
{
    size_t i;
    PB3_INSTANCE
    PB3_SIZES("fmi3GetString")
    for (i = 0; i < nValueReferences; i++) {
        const pb_var *v;
        if (pb3_check_vr(m, "fmi3GetString", valueReferences[i], PB_STRING) != fmi3OK)
            return fmi3Error;
        v = &PB_VARS[valueReferences[i]];
        values[i] = pb_string_value(&m->core, v);
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          const fmi3Float64 values[], size_t nValues)
{
    size_t i;
    PB3_INSTANCE
    PB3_SIZES("fmi3SetFloat64")
    for (i = 0; i < nValueReferences; i++) {
        if (pb3_check_set(m, "fmi3SetFloat64", valueReferences[i], PB_REAL) != fmi3OK)
            return fmi3Error;
        pb3_store(m, &PB_VARS[valueReferences[i]], values[i]);
    }
    return fmi3OK;
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Int32 values[], size_t nValues)
{
    size_t i;
    PB3_INSTANCE
    PB3_SIZES("fmi3SetInt32")
    for (i = 0; i < nValueReferences; i++) {
        if (pb3_check_set(m, "fmi3SetInt32", valueReferences[i], PB_INTEGER) != fmi3OK)
            return fmi3Error;
        pb3_store(m, &PB_VARS[valueReferences[i]], (double)values[i]);
    }
    return fmi3OK;
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          const fmi3Boolean values[], size_t nValues)
{
    size_t i;
    PB3_INSTANCE
    PB3_SIZES("fmi3SetBoolean")
    for (i = 0; i < nValueReferences; i++) {
        if (pb3_check_set(m, "fmi3SetBoolean", valueReferences[i], PB_BOOLEAN) != fmi3OK)
            return fmi3Error;
        pb3_store(m, &PB_VARS[valueReferences[i]], values[i] ? 1.0 : 0.0);
    }
    return fmi3OK;
}

fmi3Status fmi3SetString(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         const fmi3String values[], size_t nValues)
{
    size_t i;
    PB3_INSTANCE
    PB3_SIZES("fmi3SetString")
    for (i = 0; i < nValueReferences; i++) {
        char text[300];
        if (pb3_check_set(m, "fmi3SetString", valueReferences[i], PB_STRING) != fmi3OK)
            return fmi3Error;
        if (pb_set_string(&m->core, &PB_VARS[valueReferences[i]], values[i], text, sizeof text))
            return pb3_error(m, 1, "%s", text);
    }
    return fmi3OK;
}

static int pb3_slot(pb_fmi3 *m, fmi3FMUState state)
{
    int k;
    for (k = 0; k < PB_STATE_SLOTS; k++)
        if (state == (fmi3FMUState)&m->slots[k] && m->slot_used[k])
            return k;
    return -1;
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    int k;
    PB3_INSTANCE
    PB3_REFUSE_FAILED("fmi3GetFMUState")
    k = pb3_slot(m, *FMUState);
    if (k < 0)
        for (k = 0; k < PB_STATE_SLOTS && m->slot_used[k]; k++)
            ;
    if (k == PB_STATE_SLOTS)
        return pb3_error(m, 0, "%s: fmi3GetFMUState: all %d FMU state slots are in use (free one with fmi3FreeFMUState)",
                         PB_TYPE_NAME, PB_STATE_SLOTS);
    m->slots[k] = m->core;
    m->slot_used[k] = 1;
    *FMUState = (fmi3FMUState)&m->slots[k];
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    int k;
    PB3_INSTANCE
    k = pb3_slot(m, FMUState);
    if (k < 0)
        return pb3_error(m, 0, "%s: fmi3SetFMUState: not an FMU state of this instance", PB_TYPE_NAME);
    m->core = m->slots[k];
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    int k;
    PB3_INSTANCE
    if (!FMUState || !*FMUState)
        return fmi3OK;
    k = pb3_slot(m, *FMUState);
    if (k < 0)
        return pb3_error(m, 0, "%s: fmi3FreeFMUState: not an FMU state of this instance", PB_TYPE_NAME);
    m->slot_used[k] = 0;
    *FMUState = NULL;
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size)
{
    PB3_INSTANCE
    if (pb3_slot(m, FMUState) < 0)
        return pb3_error(m, 0, "%s: fmi3SerializedFMUStateSize: not an FMU state of this instance", PB_TYPE_NAME);
    *size = PB_SERIAL_SIZE;
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size)
{
    int k;
    PB3_INSTANCE
    k = pb3_slot(m, FMUState);
    if (k < 0)
        return pb3_error(m, 0, "%s: fmi3SerializeFMUState: not an FMU state of this instance", PB_TYPE_NAME);
    if (size < PB_SERIAL_SIZE)
        return pb3_error(m, 0, "%s: fmi3SerializeFMUState: buffer of %lu bytes, needs %lu", PB_TYPE_NAME,
                         (unsigned long)size, (unsigned long)PB_SERIAL_SIZE);
    pb_serialise(&m->slots[k], (char *)serializedState);
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState)
{
    int k;
    pb_core core;
    PB3_INSTANCE
    if (pb_deserialise((const char *)serializedState, size, &core, m->msg, sizeof m->msg)) {
        pb3_log(m, fmi3Error, m->msg);
        return fmi3Error;
    }
    for (k = 0; k < PB_STATE_SLOTS && m->slot_used[k]; k++)
        ;
    if (k == PB_STATE_SLOTS)
        return pb3_error(m, 0, "%s: fmi3DeserializeFMUState: all %d FMU state slots are in use", PB_TYPE_NAME,
                         PB_STATE_SLOTS);
    m->slots[k] = core;
    m->slot_used[k] = 1;
    *FMUState = (fmi3FMUState)&m->slots[k];
    return fmi3OK;
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    char text[400];
    PB3_INSTANCE
    (void)noSetFMUStatePriorToCurrentPoint;
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = currentCommunicationPoint;
    PB3_REFUSE_FAILED("fmi3DoStep")
    if (pb_do_step(&m->core, currentCommunicationPoint, communicationStepSize, text, sizeof text))
        return pb3_error(m, 1, "fmi3DoStep failed: %s", text);
    *lastSuccessfulTime = currentCommunicationPoint + communicationStepSize;
    return fmi3OK;
}

/* The functions of FMI 3.0 that these FMUs do not support (model exchange, event mode, clocks, the other
 * variable types, derivatives): each answers fmi3Error with a log line. */
fmi3Status fmi3EnterEventMode(fmi3Instance instance)
{
    return pb3_unsupported(instance, "fmi3EnterEventMode", "eventModeUsed is not supported");
}

fmi3Status fmi3GetFloat32(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Float32 values[], size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues;
    return pb3_unsupported(instance, "fmi3GetFloat32", "this FMU has no variables of that type");
}

fmi3Status fmi3GetInt8(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Int8 values[], size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues;
    return pb3_unsupported(instance, "fmi3GetInt8", "this FMU has no variables of that type");
}

fmi3Status fmi3GetUInt8(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt8 values[], size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues;
    return pb3_unsupported(instance, "fmi3GetUInt8", "this FMU has no variables of that type");
}

fmi3Status fmi3GetInt16(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Int16 values[], size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues;
    return pb3_unsupported(instance, "fmi3GetInt16", "this FMU has no variables of that type");
}

fmi3Status fmi3GetUInt16(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt16 values[], size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues;
    return pb3_unsupported(instance, "fmi3GetUInt16", "this FMU has no variables of that type");
}

fmi3Status fmi3GetUInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt32 values[], size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues;
    return pb3_unsupported(instance, "fmi3GetUInt32", "this FMU has no variables of that type");
}

fmi3Status fmi3GetInt64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Int64 values[], size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues;
    return pb3_unsupported(instance, "fmi3GetInt64", "this FMU has no variables of that type");
}

fmi3Status fmi3GetUInt64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt64 values[], size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues;
    return pb3_unsupported(instance, "fmi3GetUInt64", "this FMU has no variables of that type");
}

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, size_t valueSizes[], fmi3Binary values[], size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)valueSizes; (void)values; (void)nValues;
    return pb3_unsupported(instance, "fmi3GetBinary", "this FMU has no variables of that type");
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Clock values[])
{
    (void)valueReferences; (void)nValueReferences; (void)values;
    return pb3_unsupported(instance, "fmi3GetClock", "this FMU has no clocks or structural parameters");
}

fmi3Status fmi3SetFloat32(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Float32 values[], size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues;
    return pb3_unsupported(instance, "fmi3SetFloat32", "this FMU has no variables of that type");
}

fmi3Status fmi3SetInt8(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Int8 values[], size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues;
    return pb3_unsupported(instance, "fmi3SetInt8", "this FMU has no variables of that type");
}

fmi3Status fmi3SetUInt8(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt8 values[], size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues;
    return pb3_unsupported(instance, "fmi3SetUInt8", "this FMU has no variables of that type");
}

fmi3Status fmi3SetInt16(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Int16 values[], size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues;
    return pb3_unsupported(instance, "fmi3SetInt16", "this FMU has no variables of that type");
}

fmi3Status fmi3SetUInt16(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt16 values[], size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues;
    return pb3_unsupported(instance, "fmi3SetUInt16", "this FMU has no variables of that type");
}

fmi3Status fmi3SetUInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt32 values[], size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues;
    return pb3_unsupported(instance, "fmi3SetUInt32", "this FMU has no variables of that type");
}

fmi3Status fmi3SetInt64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Int64 values[], size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues;
    return pb3_unsupported(instance, "fmi3SetInt64", "this FMU has no variables of that type");
}

fmi3Status fmi3SetUInt64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt64 values[], size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues;
    return pb3_unsupported(instance, "fmi3SetUInt64", "this FMU has no variables of that type");
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const size_t valueSizes[], const fmi3Binary values[], size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)valueSizes; (void)values; (void)nValues;
    return pb3_unsupported(instance, "fmi3SetBinary", "this FMU has no variables of that type");
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Clock values[])
{
    (void)valueReferences; (void)nValueReferences; (void)values;
    return pb3_unsupported(instance, "fmi3SetClock", "this FMU has no clocks or structural parameters");
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference, size_t* nDependencies)
{
    (void)valueReference; (void)nDependencies;
    return pb3_unsupported(instance, "fmi3GetNumberOfVariableDependencies", "the dependencies are in modelDescription.xml");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent, size_t elementIndicesOfDependent[], fmi3ValueReference independents[], size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[], size_t nDependencies)
{
    (void)dependent; (void)elementIndicesOfDependent; (void)independents; (void)elementIndicesOfIndependents; (void)dependencyKinds; (void)nDependencies;
    return pb3_unsupported(instance, "fmi3GetVariableDependencies", "the dependencies are in modelDescription.xml");
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity; (void)nSensitivity;
    return pb3_unsupported(instance, "fmi3GetDirectionalDerivative", "providesDirectionalDerivatives is false");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity; (void)nSensitivity;
    return pb3_unsupported(instance, "fmi3GetAdjointDerivative", "providesAdjointDerivatives is false");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance)
{
    return pb3_unsupported(instance, "fmi3EnterConfigurationMode", "this FMU has no clocks or structural parameters");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance)
{
    return pb3_unsupported(instance, "fmi3ExitConfigurationMode", "this FMU has no clocks or structural parameters");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[])
{
    (void)valueReferences; (void)nValueReferences; (void)intervals; (void)qualifiers;
    return pb3_unsupported(instance, "fmi3GetIntervalDecimal", "this FMU has no variables of that type");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[])
{
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions; (void)qualifiers;
    return pb3_unsupported(instance, "fmi3GetIntervalFraction", "this FMU has no variables of that type");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Float64 shifts[])
{
    (void)valueReferences; (void)nValueReferences; (void)shifts;
    return pb3_unsupported(instance, "fmi3GetShiftDecimal", "this FMU has no clocks or structural parameters");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    return pb3_unsupported(instance, "fmi3GetShiftFraction", "this FMU has no clocks or structural parameters");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Float64 intervals[])
{
    (void)valueReferences; (void)nValueReferences; (void)intervals;
    return pb3_unsupported(instance, "fmi3SetIntervalDecimal", "this FMU has no variables of that type");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    return pb3_unsupported(instance, "fmi3SetIntervalFraction", "this FMU has no variables of that type");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Float64 shifts[])
{
    (void)valueReferences; (void)nValueReferences; (void)shifts;
    return pb3_unsupported(instance, "fmi3SetShiftDecimal", "this FMU has no clocks or structural parameters");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    return pb3_unsupported(instance, "fmi3SetShiftFraction", "this FMU has no clocks or structural parameters");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance)
{
    return pb3_unsupported(instance, "fmi3EvaluateDiscreteStates", "this FMU has no clocks or structural parameters");
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean* discreteStatesNeedUpdate, fmi3Boolean* terminateSimulation, fmi3Boolean* nominalsOfContinuousStatesChanged, fmi3Boolean* valuesOfContinuousStatesChanged, fmi3Boolean* nextEventTimeDefined, fmi3Float64* nextEventTime)
{
    (void)discreteStatesNeedUpdate; (void)terminateSimulation; (void)nominalsOfContinuousStatesChanged; (void)valuesOfContinuousStatesChanged; (void)nextEventTimeDefined; (void)nextEventTime;
    return pb3_unsupported(instance, "fmi3UpdateDiscreteStates", "this FMU has no clocks or structural parameters");
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance)
{
    return pb3_unsupported(instance, "fmi3EnterContinuousTimeMode", "co-simulation only (no model exchange)");
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean* enterEventMode, fmi3Boolean* terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation;
    return pb3_unsupported(instance, "fmi3CompletedIntegratorStep", "co-simulation only (no model exchange)");
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time)
{
    (void)time;
    return pb3_unsupported(instance, "fmi3SetTime", "co-simulation only (no model exchange)");
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[], size_t nContinuousStates)
{
    (void)continuousStates; (void)nContinuousStates;
    return pb3_unsupported(instance, "fmi3SetContinuousStates", "co-simulation only (no model exchange)");
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[], size_t nContinuousStates)
{
    (void)derivatives; (void)nContinuousStates;
    return pb3_unsupported(instance, "fmi3GetContinuousStateDerivatives", "co-simulation only (no model exchange)");
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators)
{
    (void)eventIndicators; (void)nEventIndicators;
    return pb3_unsupported(instance, "fmi3GetEventIndicators", "co-simulation only (no model exchange)");
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates)
{
    (void)continuousStates; (void)nContinuousStates;
    return pb3_unsupported(instance, "fmi3GetContinuousStates", "co-simulation only (no model exchange)");
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[], size_t nContinuousStates)
{
    (void)nominals; (void)nContinuousStates;
    return pb3_unsupported(instance, "fmi3GetNominalsOfContinuousStates", "co-simulation only (no model exchange)");
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t* nEventIndicators)
{
    (void)nEventIndicators;
    return pb3_unsupported(instance, "fmi3GetNumberOfEventIndicators", "co-simulation only (no model exchange)");
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t* nContinuousStates)
{
    (void)nContinuousStates;
    return pb3_unsupported(instance, "fmi3GetNumberOfContinuousStates", "co-simulation only (no model exchange)");
}

fmi3Status fmi3EnterStepMode(fmi3Instance instance)
{
    return pb3_unsupported(instance, "fmi3EnterStepMode", "eventModeUsed is not supported");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)orders; (void)values; (void)nValues;
    return pb3_unsupported(instance, "fmi3GetOutputDerivatives", "maxOutputDerivativeOrder is 0");
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference, fmi3Float64 activationTime)
{
    (void)clockReference; (void)activationTime;
    return pb3_unsupported(instance, "fmi3ActivateModelPartition", "this FMU has no clocks or structural parameters");
}
