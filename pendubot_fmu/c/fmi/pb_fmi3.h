/*
 * FMI 3.0 co-simulation layer of the C twins, included by a generated adapter after pb_layer.h
 * (docs/fmus.md, "C twins"): each function maps onto the shared instance of pb_layer.h, as the FMI 2.0
 * layer (pb_fmi2.h) does. Variable types: Float64, Int32, Boolean, String; value reference PB_N_VARS is
 * the independent variable time (Float64, get only). Capabilities: canGetAndSetFMUState,
 * canSerializeFMUState, canHandleVariableCommunicationStepSize; no event mode, no early return, no
 * clocks, no model exchange or scheduled execution: those functions answer fmi3Error (instantiation:
 * NULL) with a log line. Memory is allocated in fmi3InstantiateCoSimulation only.
 */
#include <stdlib.h>

#include "fmi3Functions.h"

typedef char pb3_status_codes_are_the_layer_s[fmi3OK == PB_OK && fmi3Warning == PB_WARNING && fmi3Error == PB_ERROR ? 1 : -1];

typedef struct {
    pb_instance base;             /* first: a pb_fmi3 * is a pb_instance * */
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback logger;
} pb_fmi3;

static void pb3_log(pb_instance *base, int status, const char *category, const char *text)
{
    pb_fmi3 *m = (pb_fmi3 *)base;
    if (m->logger)
        m->logger(m->env, (fmi3Status)status, category, text);
}

static const char *const PB3_TYPE_NAMES[] = {"Float64", "Int32", "Boolean", "String"};
static const pb_api PB3_API = {"fmi3", "FMUState", PB3_TYPE_NAMES, 1, pb3_log};

#define PB3_INSTANCE                                                                                              \
    pb_instance *m = (pb_instance *)instance;                                                                    \
    if (!m)                                                                                                      \
        return fmi3Error;

/* Every array argument holds scalars: one value per value reference. */
#define PB3_SIZES(call)                                                                                           \
    if (nValues != nValueReferences)                                                                             \
        return pb_error(m, 1, "%s: %s: %lu values for %lu value references (all scalars)", PB_TYPE_NAME, call,    \
                        (unsigned long)nValues, (unsigned long)nValueReferences);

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
    pb_instantiate(&m->base, &PB3_API, instanceName, resourcePath, loggingOn);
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

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    PB3_INSTANCE
    return pb_set_debug_logging(m, loggingOn, nCategories, categories);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    PB3_INSTANCE
    (void)toleranceDefined; (void)tolerance; (void)startTime; (void)stopTimeDefined; (void)stopTime;
    return pb_enter_initialisation(m, "fmi3EnterInitializationMode");
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    PB3_INSTANCE
    return pb_exit_initialisation(m, "fmi3ExitInitializationMode");
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    PB3_INSTANCE
    return pb_terminate(m, "fmi3Terminate");
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    PB3_INSTANCE
    pb_reset_core(&m->core);
    return fmi3OK;
}

#define PB3_ARGS const fmi3ValueReference valueReferences[], size_t nValueReferences

fmi3Status fmi3GetFloat64(fmi3Instance instance, PB3_ARGS, fmi3Float64 values[], size_t nValues)
{
    PB3_INSTANCE
    PB3_SIZES("fmi3GetFloat64")
    PB_GET_EACH(m, "fmi3GetFloat64", valueReferences, nValueReferences, PB_REAL, values, fmi3Float64);
}

fmi3Status fmi3GetInt32(fmi3Instance instance, PB3_ARGS, fmi3Int32 values[], size_t nValues)
{
    PB3_INSTANCE
    PB3_SIZES("fmi3GetInt32")
    PB_GET_EACH(m, "fmi3GetInt32", valueReferences, nValueReferences, PB_INTEGER, values, fmi3Int32);
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, PB3_ARGS, fmi3Boolean values[], size_t nValues)
{
    PB3_INSTANCE
    PB3_SIZES("fmi3GetBoolean")
    PB_GET_EACH(m, "fmi3GetBoolean", valueReferences, nValueReferences, PB_BOOLEAN, values, fmi3Boolean);
}

fmi3Status fmi3GetString(fmi3Instance instance, PB3_ARGS, fmi3String values[], size_t nValues)
{
    PB3_INSTANCE
    PB3_SIZES("fmi3GetString")
    PB_GET_TEXT_EACH(m, "fmi3GetString", valueReferences, nValueReferences, values);
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, PB3_ARGS, const fmi3Float64 values[], size_t nValues)
{
    PB3_INSTANCE
    PB3_SIZES("fmi3SetFloat64")
    PB_SET_EACH(m, "fmi3SetFloat64", valueReferences, nValueReferences, PB_REAL, values);
}

fmi3Status fmi3SetInt32(fmi3Instance instance, PB3_ARGS, const fmi3Int32 values[], size_t nValues)
{
    PB3_INSTANCE
    PB3_SIZES("fmi3SetInt32")
    PB_SET_EACH(m, "fmi3SetInt32", valueReferences, nValueReferences, PB_INTEGER, values);
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, PB3_ARGS, const fmi3Boolean values[], size_t nValues)
{
    PB3_INSTANCE
    PB3_SIZES("fmi3SetBoolean")
    PB_SET_EACH(m, "fmi3SetBoolean", valueReferences, nValueReferences, PB_BOOLEAN, values);
}

fmi3Status fmi3SetString(fmi3Instance instance, PB3_ARGS, const fmi3String values[], size_t nValues)
{
    PB3_INSTANCE
    PB3_SIZES("fmi3SetString")
    PB_SET_TEXT_EACH(m, "fmi3SetString", valueReferences, nValueReferences, values);
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    PB3_INSTANCE
    return pb_get_state(m, "fmi3GetFMUState", FMUState);
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    PB3_INSTANCE
    return pb_set_state(m, "fmi3SetFMUState", FMUState);
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    PB3_INSTANCE
    return pb_free_state(m, "fmi3FreeFMUState", FMUState);
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size)
{
    PB3_INSTANCE
    return pb_state_size(m, "fmi3SerializedFMUStateSize", FMUState, size);
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size)
{
    PB3_INSTANCE
    return pb_serialise_state(m, "fmi3SerializeFMUState", FMUState, (char *)serializedState, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState)
{
    PB3_INSTANCE
    return pb_deserialise_state(m, "fmi3DeserializeFMUState", (const char *)serializedState, size, FMUState);
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    PB3_INSTANCE
    (void)noSetFMUStatePriorToCurrentPoint;
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = currentCommunicationPoint;
    if (pb_step(m, "fmi3DoStep", currentCommunicationPoint, communicationStepSize))
        return fmi3Error;
    *lastSuccessfulTime = currentCommunicationPoint + communicationStepSize;
    return fmi3OK;
}

/* The functions of FMI 3.0 that these FMUs do not support (model exchange, event mode, clocks, the other
 * variable types, derivatives): each answers fmi3Error with a log line. */
fmi3Status fmi3EnterEventMode(fmi3Instance instance)
{
    return pb_unsupported(instance, "fmi3EnterEventMode", "eventModeUsed is not supported");
}

/* Getters and setters of the variable types these FMUs have none of. */
#define PB3_NO_TYPE(NAME, VALUES)                                                                                 \
    fmi3Status NAME(fmi3Instance instance, PB3_ARGS, VALUES, size_t nValues)                                     \
    {                                                                                                            \
        (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues;                              \
        return pb_unsupported(instance, #NAME, "this FMU has no variables of that type");                        \
    }

PB3_NO_TYPE(fmi3GetFloat32, fmi3Float32 values[])
PB3_NO_TYPE(fmi3GetInt8, fmi3Int8 values[])
PB3_NO_TYPE(fmi3GetUInt8, fmi3UInt8 values[])
PB3_NO_TYPE(fmi3GetInt16, fmi3Int16 values[])
PB3_NO_TYPE(fmi3GetUInt16, fmi3UInt16 values[])
PB3_NO_TYPE(fmi3GetUInt32, fmi3UInt32 values[])
PB3_NO_TYPE(fmi3GetInt64, fmi3Int64 values[])
PB3_NO_TYPE(fmi3GetUInt64, fmi3UInt64 values[])
PB3_NO_TYPE(fmi3SetFloat32, const fmi3Float32 values[])
PB3_NO_TYPE(fmi3SetInt8, const fmi3Int8 values[])
PB3_NO_TYPE(fmi3SetUInt8, const fmi3UInt8 values[])
PB3_NO_TYPE(fmi3SetInt16, const fmi3Int16 values[])
PB3_NO_TYPE(fmi3SetUInt16, const fmi3UInt16 values[])
PB3_NO_TYPE(fmi3SetUInt32, const fmi3UInt32 values[])
PB3_NO_TYPE(fmi3SetInt64, const fmi3Int64 values[])
PB3_NO_TYPE(fmi3SetUInt64, const fmi3UInt64 values[])

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, size_t valueSizes[], fmi3Binary values[], size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)valueSizes; (void)values; (void)nValues;
    return pb_unsupported(instance, "fmi3GetBinary", "this FMU has no variables of that type");
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Clock values[])
{
    (void)valueReferences; (void)nValueReferences; (void)values;
    return pb_unsupported(instance, "fmi3GetClock", "this FMU has no clocks or structural parameters");
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const size_t valueSizes[], const fmi3Binary values[], size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)valueSizes; (void)values; (void)nValues;
    return pb_unsupported(instance, "fmi3SetBinary", "this FMU has no variables of that type");
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Clock values[])
{
    (void)valueReferences; (void)nValueReferences; (void)values;
    return pb_unsupported(instance, "fmi3SetClock", "this FMU has no clocks or structural parameters");
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference, size_t* nDependencies)
{
    (void)valueReference; (void)nDependencies;
    return pb_unsupported(instance, "fmi3GetNumberOfVariableDependencies", "the dependencies are in modelDescription.xml");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent, size_t elementIndicesOfDependent[], fmi3ValueReference independents[], size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[], size_t nDependencies)
{
    (void)dependent; (void)elementIndicesOfDependent; (void)independents; (void)elementIndicesOfIndependents; (void)dependencyKinds; (void)nDependencies;
    return pb_unsupported(instance, "fmi3GetVariableDependencies", "the dependencies are in modelDescription.xml");
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity; (void)nSensitivity;
    return pb_unsupported(instance, "fmi3GetDirectionalDerivative", "providesDirectionalDerivatives is false");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity; (void)nSensitivity;
    return pb_unsupported(instance, "fmi3GetAdjointDerivative", "providesAdjointDerivatives is false");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance)
{
    return pb_unsupported(instance, "fmi3EnterConfigurationMode", "this FMU has no clocks or structural parameters");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance)
{
    return pb_unsupported(instance, "fmi3ExitConfigurationMode", "this FMU has no clocks or structural parameters");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[])
{
    (void)valueReferences; (void)nValueReferences; (void)intervals; (void)qualifiers;
    return pb_unsupported(instance, "fmi3GetIntervalDecimal", "this FMU has no variables of that type");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[])
{
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions; (void)qualifiers;
    return pb_unsupported(instance, "fmi3GetIntervalFraction", "this FMU has no variables of that type");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Float64 shifts[])
{
    (void)valueReferences; (void)nValueReferences; (void)shifts;
    return pb_unsupported(instance, "fmi3GetShiftDecimal", "this FMU has no clocks or structural parameters");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    return pb_unsupported(instance, "fmi3GetShiftFraction", "this FMU has no clocks or structural parameters");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Float64 intervals[])
{
    (void)valueReferences; (void)nValueReferences; (void)intervals;
    return pb_unsupported(instance, "fmi3SetIntervalDecimal", "this FMU has no variables of that type");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    return pb_unsupported(instance, "fmi3SetIntervalFraction", "this FMU has no variables of that type");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Float64 shifts[])
{
    (void)valueReferences; (void)nValueReferences; (void)shifts;
    return pb_unsupported(instance, "fmi3SetShiftDecimal", "this FMU has no clocks or structural parameters");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    return pb_unsupported(instance, "fmi3SetShiftFraction", "this FMU has no clocks or structural parameters");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance)
{
    return pb_unsupported(instance, "fmi3EvaluateDiscreteStates", "this FMU has no clocks or structural parameters");
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean* discreteStatesNeedUpdate, fmi3Boolean* terminateSimulation, fmi3Boolean* nominalsOfContinuousStatesChanged, fmi3Boolean* valuesOfContinuousStatesChanged, fmi3Boolean* nextEventTimeDefined, fmi3Float64* nextEventTime)
{
    (void)discreteStatesNeedUpdate; (void)terminateSimulation; (void)nominalsOfContinuousStatesChanged; (void)valuesOfContinuousStatesChanged; (void)nextEventTimeDefined; (void)nextEventTime;
    return pb_unsupported(instance, "fmi3UpdateDiscreteStates", "this FMU has no clocks or structural parameters");
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance)
{
    return pb_unsupported(instance, "fmi3EnterContinuousTimeMode", "co-simulation only (no model exchange)");
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean* enterEventMode, fmi3Boolean* terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation;
    return pb_unsupported(instance, "fmi3CompletedIntegratorStep", "co-simulation only (no model exchange)");
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time)
{
    (void)time;
    return pb_unsupported(instance, "fmi3SetTime", "co-simulation only (no model exchange)");
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[], size_t nContinuousStates)
{
    (void)continuousStates; (void)nContinuousStates;
    return pb_unsupported(instance, "fmi3SetContinuousStates", "co-simulation only (no model exchange)");
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[], size_t nContinuousStates)
{
    (void)derivatives; (void)nContinuousStates;
    return pb_unsupported(instance, "fmi3GetContinuousStateDerivatives", "co-simulation only (no model exchange)");
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators)
{
    (void)eventIndicators; (void)nEventIndicators;
    return pb_unsupported(instance, "fmi3GetEventIndicators", "co-simulation only (no model exchange)");
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates)
{
    (void)continuousStates; (void)nContinuousStates;
    return pb_unsupported(instance, "fmi3GetContinuousStates", "co-simulation only (no model exchange)");
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[], size_t nContinuousStates)
{
    (void)nominals; (void)nContinuousStates;
    return pb_unsupported(instance, "fmi3GetNominalsOfContinuousStates", "co-simulation only (no model exchange)");
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t* nEventIndicators)
{
    (void)nEventIndicators;
    return pb_unsupported(instance, "fmi3GetNumberOfEventIndicators", "co-simulation only (no model exchange)");
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t* nContinuousStates)
{
    (void)nContinuousStates;
    return pb_unsupported(instance, "fmi3GetNumberOfContinuousStates", "co-simulation only (no model exchange)");
}

fmi3Status fmi3EnterStepMode(fmi3Instance instance)
{
    return pb_unsupported(instance, "fmi3EnterStepMode", "eventModeUsed is not supported");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)orders; (void)values; (void)nValues;
    return pb_unsupported(instance, "fmi3GetOutputDerivatives", "maxOutputDerivativeOrder is 0");
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference, fmi3Float64 activationTime)
{
    (void)clockReference; (void)activationTime;
    return pb_unsupported(instance, "fmi3ActivateModelPartition", "this FMU has no clocks or structural parameters");
}
