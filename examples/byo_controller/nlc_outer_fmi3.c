/*
 * The NLC outer loop of nlc_outer.c as a hand-written FMI 3.0 co-simulation FMU (docs/byo_controller.md):
 * the same law (nlc_law.h), the same variables (value references 0-10, and 11 the independent variable
 * time that FMI 3.0 requires), the FMI 3.0 interface.
 * Compile against the FMI 3.0 headers, e.g. those fmpy ships (see build_fmu.py).
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "nlc_law.h"

#define TOKEN "{0b6f2a7e-3c1d-4e58-9a40-7d2c5e8f1b63}"

enum { VR_PHI, VR_PHID, VR_PSI, VR_PSID, VR_YREF, VR_LAM, VR_K1, VR_K2, VR_J, VR_J2, VR_LAMBDA_MAX, VR_TIME, N_VR };
enum { PHASE_INSTANTIATED, PHASE_INITIALIZATION, PHASE_STEPPING, PHASE_TERMINATED };

typedef struct {
    fmi3Float64 v[N_VR];
    int phase;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
} Controller;

static const fmi3Float64 START[N_VR] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 4.166666666666667, 6.944444444444445,
                                        0.0185, 0.019, 0.7, 0.0};

static fmi3Status fail(Controller *c, const char *message) {
    if (c && c->log) c->log(c->env, fmi3Error, "logStatusError", message);
    return fmi3Error;
}

static void compute(Controller *c) {
    fmi3Float64 *v = c->v;
    v[VR_YREF] = nlc_law(v[VR_PHI], v[VR_PHID], v[VR_PSI], v[VR_PSID], v[VR_K1], v[VR_K2], v[VR_J], v[VR_J2],
                         v[VR_LAMBDA_MAX], &v[VR_LAM]);
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    (void)instance; (void)loggingOn; (void)nCategories; (void)categories;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)instanceName; (void)resourcePath; (void)visible; (void)loggingOn; (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables; (void)nRequiredIntermediateVariables; (void)intermediateUpdate;
    Controller probe = {{0}, PHASE_INSTANTIATED, instanceEnvironment, logMessage};
    if (!instantiationToken || strcmp(instantiationToken, TOKEN) != 0) {
        fail(&probe, "NlcOuterC3: the instantiation token does not match this binary");
        return NULL;
    }
    if (eventModeUsed) {
        fail(&probe, "NlcOuterC3: event mode is not supported");
        return NULL;
    }
    Controller *c = calloc(1, sizeof *c);
    if (!c) return NULL;
    *c = probe;
    memcpy(c->v, START, sizeof START);
    return c;
}

void fmi3FreeInstance(fmi3Instance instance) { free(instance); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    ((Controller *)instance)->phase = PHASE_INITIALIZATION;
    ((Controller *)instance)->v[VR_TIME] = startTime;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    Controller *c = instance;
    char message[120];
    if (!(c->v[VR_J] > 0.0) || !(c->v[VR_J2] > 0.0)) return fail(c, "NlcOuterC3: J and J2 must be > 0");
    if (!(c->v[VR_LAMBDA_MAX] > 0.0 && c->v[VR_LAMBDA_MAX] < 1.0)) {
        snprintf(message, sizeof message, "NlcOuterC3: lambda_max must be in (0, 1) (got %g)", c->v[VR_LAMBDA_MAX]);
        return fail(c, message);
    }
    compute(c);
    c->phase = PHASE_STEPPING;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    ((Controller *)instance)->phase = PHASE_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    Controller *c = instance;
    memcpy(c->v, START, sizeof START);
    c->phase = PHASE_INSTANTIATED;
    return fmi3OK;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues) {
    Controller *c = instance;
    if (nValues != nvr) return fail(c, "NlcOuterC3: fmi3GetFloat64: only scalar variables");
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] >= N_VR) return fail(c, "NlcOuterC3: fmi3GetFloat64: unknown value reference");
        values[i] = c->v[vr[i]];
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues) {
    Controller *c = instance;
    if (nValues != nvr) return fail(c, "NlcOuterC3: fmi3SetFloat64: only scalar variables");
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] >= N_VR || vr[i] == VR_YREF || vr[i] == VR_LAM || vr[i] == VR_TIME)
            return fail(c, "NlcOuterC3: fmi3SetFloat64: not an input or parameter");
        if (vr[i] >= VR_K1 && c->phase == PHASE_STEPPING)
            return fail(c, "NlcOuterC3: fmi3SetFloat64: parameters are fixed after initialisation");
        c->v[vr[i]] = values[i];
    }
    return fmi3OK;
}

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    (void)instance;
    return fmi3OK;
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime) {
    Controller *c = instance;
    (void)noSetFMUStatePriorToCurrentPoint;
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = currentCommunicationPoint;
    if (c->phase != PHASE_STEPPING) return fail(c, "NlcOuterC3: fmi3DoStep outside step mode");
    if (!(communicationStepSize > 0.0)) return fail(c, "NlcOuterC3: the communication step must be > 0");
    compute(c);
    if (!isfinite(c->v[VR_YREF])) return fail(c, "NlcOuterC3: yref is not finite (an input is NaN)");
    *lastSuccessfulTime = c->v[VR_TIME] = currentCommunicationPoint + communicationStepSize;
    return fmi3OK;
}

/* Everything else: this FMU has only Float64 variables, no model exchange, no scheduled execution,
 * no clocks, no FMU state, no derivatives. Each refuses with fmi3Error and a log line. */
#define REFUSE(function) return fail((Controller *)instance, "NlcOuterC3: " #function " is not supported")

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError", "NlcOuterC3: co-simulation only");
    return NULL;
}
fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError", "NlcOuterC3: co-simulation only");
    return NULL;
}
fmi3Status fmi3EnterEventMode(fmi3Instance instance) { REFUSE(fmi3EnterEventMode); }

#define GET_SET(T)                                                                                          \
    fmi3Status fmi3Get##T(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3##T values[], \
                          size_t nValues) {                                                                 \
        (void)vr; (void)values; (void)nValues;                                                              \
        if (nvr) REFUSE(fmi3Get##T);                                                                        \
        return fmi3OK;                                                                                      \
    }                                                                                                       \
    fmi3Status fmi3Set##T(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,                  \
                          const fmi3##T values[], size_t nValues) {                                         \
        (void)vr; (void)values; (void)nValues;                                                              \
        if (nvr) REFUSE(fmi3Set##T);                                                                        \
        return fmi3OK;                                                                                      \
    }
GET_SET(Float32) GET_SET(Int8) GET_SET(UInt8) GET_SET(Int16) GET_SET(UInt16) GET_SET(Int32) GET_SET(UInt32)
GET_SET(Int64) GET_SET(UInt64) GET_SET(Boolean) GET_SET(String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[],
                         fmi3Binary values[], size_t nValues) {
    (void)vr; (void)nvr; (void)valueSizes; (void)values; (void)nValues;
    REFUSE(fmi3GetBinary);
}
fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues) {
    (void)vr; (void)nvr; (void)valueSizes; (void)values; (void)nValues;
    REFUSE(fmi3SetBinary);
}
fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[]) {
    (void)vr; (void)nvr; (void)values;
    REFUSE(fmi3GetClock);
}
fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[]) {
    (void)vr; (void)nvr; (void)values;
    REFUSE(fmi3SetClock);
}
fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference vr, size_t *n) {
    (void)vr; (void)n;
    REFUSE(fmi3GetNumberOfVariableDependencies);
}
fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    (void)dependent; (void)elementIndicesOfDependent; (void)independents; (void)elementIndicesOfIndependents;
    (void)dependencyKinds; (void)nDependencies;
    REFUSE(fmi3GetVariableDependencies);
}
fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *state) {
    (void)state;
    REFUSE(fmi3GetFMUState);
}
fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState state) {
    (void)state;
    REFUSE(fmi3SetFMUState);
}
fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *state) {
    (void)state;
    REFUSE(fmi3FreeFMUState);
}
fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState state, size_t *size) {
    (void)state; (void)size;
    REFUSE(fmi3SerializedFMUStateSize);
}
fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState state, fmi3Byte serialized[], size_t size) {
    (void)state; (void)serialized; (void)size;
    REFUSE(fmi3SerializeFMUState);
}
fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serialized[], size_t size,
                                   fmi3FMUState *state) {
    (void)serialized; (void)size; (void)state;
    REFUSE(fmi3DeserializeFMUState);
}
fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
    (void)nSensitivity;
    REFUSE(fmi3GetDirectionalDerivative);
}
fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
    (void)nSensitivity;
    REFUSE(fmi3GetAdjointDerivative);
}
fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) { REFUSE(fmi3EnterConfigurationMode); }
fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) { REFUSE(fmi3ExitConfigurationMode); }
fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]) {
    (void)vr; (void)nvr; (void)intervals; (void)qualifiers;
    REFUSE(fmi3GetIntervalDecimal);
}
fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[]) {
    (void)vr; (void)nvr; (void)counters; (void)resolutions; (void)qualifiers;
    REFUSE(fmi3GetIntervalFraction);
}
fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 shifts[]) {
    (void)vr; (void)nvr; (void)shifts;
    REFUSE(fmi3GetShiftDecimal);
}
fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    REFUSE(fmi3GetShiftFraction);
}
fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  const fmi3Float64 intervals[]) {
    (void)vr; (void)nvr; (void)intervals;
    REFUSE(fmi3SetIntervalDecimal);
}
fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    REFUSE(fmi3SetIntervalFraction);
}
fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Float64 shifts[]) {
    (void)vr; (void)nvr; (void)shifts;
    REFUSE(fmi3SetShiftDecimal);
}
fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    REFUSE(fmi3SetShiftFraction);
}
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) { REFUSE(fmi3EvaluateDiscreteStates); }
fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsChanged,
                                    fmi3Boolean *valuesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    (void)discreteStatesNeedUpdate; (void)terminateSimulation; (void)nominalsChanged; (void)valuesChanged;
    (void)nextEventTimeDefined; (void)nextEventTime;
    REFUSE(fmi3UpdateDiscreteStates);
}
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) { REFUSE(fmi3EnterContinuousTimeMode); }
fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation;
    REFUSE(fmi3CompletedIntegratorStep);
}
fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    (void)time;
    REFUSE(fmi3SetTime);
}
fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 states[], size_t n) {
    (void)states; (void)n;
    REFUSE(fmi3SetContinuousStates);
}
fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[], size_t n) {
    (void)derivatives; (void)n;
    REFUSE(fmi3GetContinuousStateDerivatives);
}
fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 indicators[], size_t n) {
    (void)indicators; (void)n;
    REFUSE(fmi3GetEventIndicators);
}
fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 states[], size_t n) {
    (void)states; (void)n;
    REFUSE(fmi3GetContinuousStates);
}
fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[], size_t n) {
    (void)nominals; (void)n;
    REFUSE(fmi3GetNominalsOfContinuousStates);
}
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *n) {
    (void)n;
    REFUSE(fmi3GetNumberOfEventIndicators);
}
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *n) {
    (void)n;
    REFUSE(fmi3GetNumberOfContinuousStates);
}
fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues) {
    (void)vr; (void)nvr; (void)orders; (void)values; (void)nValues;
    REFUSE(fmi3GetOutputDerivatives);
}
fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference; (void)activationTime;
    REFUSE(fmi3ActivateModelPartition);
}
