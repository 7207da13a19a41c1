/*
 * NLC outer loop of the Pendubot cascade (report eqs. 3.3, 3.8) as a hand-written
 * FMI 2.0 co-simulation FMU in C: an example of a controller FMU made without pythonfmu
 * (docs/byo_controller.md). Compile against the FMI 2.0 headers, e.g. those fmpy ships:
 *
 *   gcc -shared -fPIC -O2 -I"$(python -c 'import fmpy, os; print(os.path.dirname(fmpy.__file__))')/c-code" \
 *       nlc_outer.c -o NlcOuterC.so -lm
 *
 *   eta1 = J sin(psi - phi),  eta2 = J psid cos(psi - phi) + J2 phid
 *   lam  = sat(-K1 eta1 - K2 eta2, lambda_max),  yref = asin(lam)
 *
 * The law is static: doStep samples the inputs and holds the outputs over any step.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "nlc_law.h"

#define GUID "{5d3c1f4e-8a0b-4c1e-9f6a-2b7d9e0c4a11}"

enum { VR_PHI, VR_PHID, VR_PSI, VR_PSID, VR_YREF, VR_LAM, VR_K1, VR_K2, VR_J, VR_J2, VR_LAMBDA_MAX, N_VR };
enum { PHASE_INSTANTIATED, PHASE_INITIALIZATION, PHASE_STEPPING, PHASE_TERMINATED, PHASE_ERROR };

typedef struct {
    fmi2Real v[N_VR];
    int phase;
    char *name;
    const fmi2CallbackFunctions *cb;
    fmi2Boolean logging;
} Controller;

static const fmi2Real START[N_VR] = {
    0.0, 0.0, 0.0, 0.0,          /* phi, phid, psi, psid (rad, rad/s) */
    0.0, 0.0,                    /* yref (rad), lam */
    4.166666666666667,           /* K1: poles -1, -1.5 with g2 = 0.36 N m: 1.5 / g2 */
    6.944444444444445,           /* K2: 2.5 / g2 */
    0.0185, 0.019,               /* J, J2 (kg m^2), report Table 2.1 */
    0.7                          /* lambda_max */
};

static void say(Controller *c, fmi2Status status, const char *category, const char *message) {
    if (c->cb && c->cb->logger && (c->logging || status >= fmi2Error))
        c->cb->logger(c->cb->componentEnvironment, c->name, status, category, message);
}

static fmi2Status fail(Controller *c, const char *message) {
    say(c, fmi2Error, "logStatusError", message);
    return fmi2Error;
}

static void compute(Controller *c) {
    fmi2Real *v = c->v;
    v[VR_YREF] = nlc_law(v[VR_PHI], v[VR_PHID], v[VR_PSI], v[VR_PSID], v[VR_K1], v[VR_K2], v[VR_J], v[VR_J2],
                         v[VR_LAMBDA_MAX], &v[VR_LAM]);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    (void)fmuResourceLocation; (void)visible;
    Controller probe = {{0}, PHASE_ERROR, (char *)(instanceName ? instanceName : ""), functions, fmi2True};
    if (fmuType != fmi2CoSimulation) {
        fail(&probe, "NlcOuterC: only co-simulation is supported");
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, GUID) != 0) {
        fail(&probe, "NlcOuterC: the GUID does not match this binary");
        return NULL;
    }
    Controller *c = calloc(1, sizeof *c);
    if (c) c->name = strdup(probe.name);
    if (!c || !c->name) {
        free(c);
        fail(&probe, "NlcOuterC: out of memory");
        return NULL;
    }
    memcpy(c->v, START, sizeof START);
    c->phase = PHASE_INSTANTIATED;
    c->cb = functions;
    c->logging = loggingOn;
    return c;
}

void fmi2FreeInstance(fmi2Component component) {
    Controller *c = component;
    if (c) free(c->name);
    free(c);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t n, const fmi2String categories[]) {
    (void)n; (void)categories;
    ((Controller *)c)->logging = loggingOn;
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)c; (void)toleranceDefined; (void)tolerance; (void)startTime; (void)stopTimeDefined; (void)stopTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    ((Controller *)c)->phase = PHASE_INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component component) {
    Controller *c = component;
    char message[160];
    if (!(c->v[VR_J] > 0.0) || !(c->v[VR_J2] > 0.0)) {
        c->phase = PHASE_ERROR;
        return fail(c, "NlcOuterC: J and J2 must be > 0");
    }
    if (!(c->v[VR_LAMBDA_MAX] > 0.0 && c->v[VR_LAMBDA_MAX] < 1.0)) {
        snprintf(message, sizeof message, "NlcOuterC: lambda_max must be in (0, 1) (got %g)", c->v[VR_LAMBDA_MAX]);
        c->phase = PHASE_ERROR;
        return fail(c, message);
    }
    compute(c);
    c->phase = PHASE_STEPPING;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    ((Controller *)c)->phase = PHASE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component component) {
    Controller *c = component;
    memcpy(c->v, START, sizeof START);
    c->phase = PHASE_INSTANTIATED;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component component, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
    Controller *c = component;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= N_VR) return fail(c, "NlcOuterC: fmi2GetReal: unknown value reference");
        value[i] = c->v[vr[i]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component component, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
    Controller *c = component;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= N_VR || vr[i] == VR_YREF || vr[i] == VR_LAM)
            return fail(c, "NlcOuterC: fmi2SetReal: not an input or parameter");
        if (vr[i] >= VR_K1 && c->phase == PHASE_STEPPING)
            return fail(c, "NlcOuterC: fmi2SetReal: parameters are fixed after initialisation");
        c->v[vr[i]] = value[i];
    }
    return fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component component, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    Controller *c = component;
    (void)currentCommunicationPoint; (void)noSetFMUStatePriorToCurrentPoint;
    if (c->phase != PHASE_STEPPING) return fail(c, "NlcOuterC: fmi2DoStep outside step mode");
    if (!(communicationStepSize > 0.0)) return fail(c, "NlcOuterC: the communication step must be > 0");
    compute(c);
    if (!isfinite(c->v[VR_YREF])) return fail(c, "NlcOuterC: yref is not finite (an input is NaN)");
    return fmi2OK;
}

/* This FMU has only Real variables and no optional capability: the rest refuse. */
static fmi2Status unsupported(fmi2Component c, const char *function) {
    char message[120];
    snprintf(message, sizeof message, "NlcOuterC: %s is not supported", function);
    return fail(c, message);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer value[]) {
    (void)vr; (void)value;
    return n ? unsupported(c, "fmi2GetInteger") : fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean value[]) {
    (void)vr; (void)value;
    return n ? unsupported(c, "fmi2GetBoolean") : fmi2OK;
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String value[]) {
    (void)vr; (void)value;
    return n ? unsupported(c, "fmi2GetString") : fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer value[]) {
    (void)vr; (void)value;
    return n ? unsupported(c, "fmi2SetInteger") : fmi2OK;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean value[]) {
    (void)vr; (void)value;
    return n ? unsupported(c, "fmi2SetBoolean") : fmi2OK;
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String value[]) {
    (void)vr; (void)value;
    return n ? unsupported(c, "fmi2SetString") : fmi2OK;
}
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    (void)state;
    return unsupported(c, "fmi2GetFMUstate");
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    (void)state;
    return unsupported(c, "fmi2SetFMUstate");
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    (void)state;
    return unsupported(c, "fmi2FreeFMUstate");
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    (void)state; (void)size;
    return unsupported(c, "fmi2SerializedFMUstateSize");
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    (void)state; (void)bytes; (void)size;
    return unsupported(c, "fmi2SerializeFMUstate");
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state) {
    (void)bytes; (void)size; (void)state;
    return unsupported(c, "fmi2DeSerializeFMUstate");
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference unknown[], size_t nUnknown,
                                        const fmi2ValueReference known[], size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    (void)unknown; (void)nUnknown; (void)known; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    return unsupported(c, "fmi2GetDirectionalDerivative");
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr; (void)n; (void)order; (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives");
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr; (void)n; (void)order; (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives");
}
fmi2Status fmi2CancelStep(fmi2Component c) { return unsupported(c, "fmi2CancelStep"); }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s; (void)value;
    return unsupported(c, "fmi2GetStatus");
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    (void)s; (void)value;
    return unsupported(c, "fmi2GetRealStatus");
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s; (void)value;
    return unsupported(c, "fmi2GetIntegerStatus");
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    (void)s; (void)value;
    return unsupported(c, "fmi2GetBooleanStatus");
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s; (void)value;
    return unsupported(c, "fmi2GetStringStatus");
}
