/*
 * FMI 2.0 co-simulation layer of the C twins, included by a generated adapter after pb_layer.h
 * (docs/fmus.md, "C FMUs"): each function maps onto the shared instance of pb_layer.h. Capabilities:
 * canGetAndSetFMUstate and canSerializeFMUstate (the state is the plain struct pb_core, kept in
 * PB_STATE_SLOTS slots allocated at instantiation); canHandleVariableCommunicationStepSize (any whole
 * number of periods); nothing else: every other optional function answers fmi2Error with a log line.
 * Memory is allocated in fmi2Instantiate only.
 */
#include "fmi2Functions.h"

typedef char pb2_status_codes_are_the_layer_s[fmi2OK == PB_OK && fmi2Warning == PB_WARNING && fmi2Error == PB_ERROR ? 1 : -1];

typedef struct {
    pb_instance base;             /* first: a pb_fmi2 * is a pb_instance * */
    fmi2CallbackFunctions cb;
} pb_fmi2;

static void pb2_log(pb_instance *base, int status, const char *category, const char *text)
{
    pb_fmi2 *m = (pb_fmi2 *)base;
    if (m->cb.logger)
        m->cb.logger(m->cb.componentEnvironment, base->name, (fmi2Status)status, category, "%s", text);
}

static const char *const PB2_TYPE_NAMES[] = {"Real", "Integer", "Boolean", "String"};
static const pb_api PB2_API = {"fmi2", "FMUstate", PB2_TYPE_NAMES, 0, pb2_log};

#define PB2_INSTANCE                                                                                              \
    pb_instance *m = (pb_instance *)c;                                                                           \
    if (!m)                                                                                                      \
        return fmi2Error;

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
            functions->logger(functions->componentEnvironment, name, fmi2Error, "logStatusError",
                              fmuType != fmi2CoSimulation ? "%s: only co-simulation is supported"
                                                          : "%s: wrong GUID (expected %s, got %s)",
                              PB_TYPE_NAME, PB_TOKEN, fmuGUID ? fmuGUID : "NULL");
        return NULL;
    }
    m = (pb_fmi2 *)functions->allocateMemory(1, sizeof(pb_fmi2));
    if (!m) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, name, fmi2Error, "logStatusError",
                              "%s: out of memory for the instance", PB_TYPE_NAME);
        return NULL;
    }
    memset(m, 0, sizeof *m);
    m->cb = *functions;
    pb_instantiate(&m->base, &PB2_API, name, fmuResourceLocation, loggingOn);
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
    PB2_INSTANCE
    return pb_set_debug_logging(m, loggingOn, n, categories);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    PB2_INSTANCE
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime; (void)startTime;
    return pb_require_phase(m, "fmi2SetupExperiment", PB_INSTANTIATED);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    PB2_INSTANCE
    return pb_enter_initialisation(m, "fmi2EnterInitializationMode");
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    PB2_INSTANCE
    return pb_exit_initialisation(m, "fmi2ExitInitializationMode");
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    PB2_INSTANCE
    return pb_terminate(m, "fmi2Terminate");
}

fmi2Status fmi2Reset(fmi2Component c)
{
    PB2_INSTANCE
    pb_reset_core(&m->core);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    PB2_INSTANCE
    PB_GET_EACH(m, "fmi2GetReal", vr, nvr, PB_REAL, value, fmi2Real);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    PB2_INSTANCE
    PB_GET_EACH(m, "fmi2GetInteger", vr, nvr, PB_INTEGER, value, fmi2Integer);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    PB2_INSTANCE
    PB_GET_EACH(m, "fmi2GetBoolean", vr, nvr, PB_BOOLEAN, value, fmi2Boolean);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    PB2_INSTANCE
    PB_GET_TEXT_EACH(m, "fmi2GetString", vr, nvr, value);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    PB2_INSTANCE
    PB_SET_EACH(m, "fmi2SetReal", vr, nvr, PB_REAL, value);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    PB2_INSTANCE
    PB_SET_EACH(m, "fmi2SetInteger", vr, nvr, PB_INTEGER, value);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    PB2_INSTANCE
    PB_SET_EACH(m, "fmi2SetBoolean", vr, nvr, PB_BOOLEAN, value);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    PB2_INSTANCE
    PB_SET_TEXT_EACH(m, "fmi2SetString", vr, nvr, value);
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    PB2_INSTANCE
    return pb_get_state(m, "fmi2GetFMUstate", state);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    PB2_INSTANCE
    return pb_set_state(m, "fmi2SetFMUstate", state);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    PB2_INSTANCE
    return pb_free_state(m, "fmi2FreeFMUstate", state);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    PB2_INSTANCE
    return pb_state_size(m, "fmi2SerializedFMUstateSize", state, size);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte serializedState[], size_t size)
{
    PB2_INSTANCE
    return pb_serialise_state(m, "fmi2SerializeFMUstate", state, serializedState, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *state)
{
    PB2_INSTANCE
    return pb_deserialise_state(m, "fmi2DeSerializeFMUstate", serializedState, size, state);
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    PB2_INSTANCE
    (void)noSetFMUStatePriorToCurrentPoint;
    return pb_step(m, "fmi2DoStep", currentCommunicationPoint, communicationStepSize);
}

/* The optional functions these FMUs do not support: each answers fmi2Error with a log line. */
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    return pb_unsupported(c, "fmi2GetDirectionalDerivative", "providesDirectionalDerivative is false");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return pb_unsupported(c, "fmi2SetRealInputDerivatives", "canInterpolateInputs is false");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return pb_unsupported(c, "fmi2GetRealOutputDerivatives", "maxOutputDerivativeOrder is 0");
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    return pb_unsupported(c, "fmi2CancelStep", "canRunAsynchronuously is false");
}

/* fmi2Get*Status: fmi2DoStep never returns fmi2Pending, so there is no status to ask for. */
#define PB2_NO_STATUS(NAME, TYPE)                                                                                 \
    fmi2Status NAME(fmi2Component c, const fmi2StatusKind s, TYPE *value)                                        \
    {                                                                                                            \
        PB2_INSTANCE                                                                                             \
        (void)s; (void)value;                                                                                    \
        return pb_error(m, 0, "%s: %s: fmi2DoStep never returns fmi2Pending, so there is no status to ask for",   \
                        PB_TYPE_NAME, #NAME);                                                                    \
    }

PB2_NO_STATUS(fmi2GetStatus, fmi2Status)
PB2_NO_STATUS(fmi2GetRealStatus, fmi2Real)
PB2_NO_STATUS(fmi2GetIntegerStatus, fmi2Integer)
PB2_NO_STATUS(fmi2GetBooleanStatus, fmi2Boolean)
PB2_NO_STATUS(fmi2GetStringStatus, fmi2String)
