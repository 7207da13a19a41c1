/*
 * A minimal FMI 2.0 co-simulation FMU that asks to end the simulation (tests/test_cfmu.py): output
 * "count" (Real) counts its steps; the step that would pass the parameter "stop_time" (s) returns
 * fmi2Discard and fmi2GetBooleanStatus(fmi2Terminated) then answers true, as the Reference FMU Stair
 * does at its end. Value references: 0 stop_time, 1 count.
 */
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

typedef struct {
    double stop_time, count;
    int terminated;
    fmi2CallbackFunctions cb;
} stop_at;

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging)
{
    stop_at *m;
    (void)name; (void)resources; (void)visible; (void)logging;
    if (type != fmi2CoSimulation || !guid || strcmp(guid, "{5e6f0a1c-0000-4000-8000-000000000001}") != 0)
        return NULL;
    m = (stop_at *)calloc(1, sizeof *m);
    if (m) {
        m->stop_time = 1.0;
        m->cb = *cb;
    }
    return m;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[])
{
    (void)c; (void)on; (void)n; (void)cat;
    return fmi2OK;
}
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean a, fmi2Real b, fmi2Real d, fmi2Boolean e, fmi2Real f)
{
    (void)c; (void)a; (void)b; (void)d; (void)e; (void)f;
    return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { (void)c; return fmi2OK; }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[])
{
    stop_at *m = (stop_at *)c;
    size_t i;
    for (i = 0; i < n; i++)
        v[i] = vr[i] == 0 ? m->stop_time : m->count;
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[])
{
    stop_at *m = (stop_at *)c;
    size_t i;
    for (i = 0; i < n; i++)
        if (vr[i] == 0)
            m->stop_time = v[i];
    return fmi2OK;
}

#define UNUSED_GET(name, type)                                                                                     \
    fmi2Status name(fmi2Component c, const fmi2ValueReference vr[], size_t n, type v[])                          \
    {                                                                                                             \
        (void)c; (void)vr; (void)v;                                                                               \
        return n ? fmi2Error : fmi2OK;                                                                            \
    }
#define UNUSED_SET(name, type)                                                                                     \
    fmi2Status name(fmi2Component c, const fmi2ValueReference vr[], size_t n, const type v[])                    \
    {                                                                                                             \
        (void)c; (void)vr; (void)v;                                                                               \
        return n ? fmi2Error : fmi2OK;                                                                            \
    }
UNUSED_GET(fmi2GetInteger, fmi2Integer)
UNUSED_GET(fmi2GetBoolean, fmi2Boolean)
UNUSED_GET(fmi2GetString, fmi2String)
UNUSED_SET(fmi2SetInteger, fmi2Integer)
UNUSED_SET(fmi2SetBoolean, fmi2Boolean)
UNUSED_SET(fmi2SetString, fmi2String)

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_set)
{
    stop_at *m = (stop_at *)c;
    (void)no_set;
    if (t + h > m->stop_time + 1e-9) {
        m->terminated = 1;
        return fmi2Discard;
    }
    m->count += 1.0;
    return fmi2OK;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    stop_at *m = (stop_at *)c;
    if (s != fmi2Terminated)
        return fmi2Discard;
    *value = m->terminated ? fmi2True : fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v) { (void)c; (void)s; (void)v; return fmi2Discard; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v) { (void)c; (void)s; (void)v; return fmi2Discard; }
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *v) { (void)c; (void)s; (void)v; return fmi2Discard; }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *v) { (void)c; (void)s; (void)v; return fmi2Discard; }
fmi2Status fmi2CancelStep(fmi2Component c) { (void)c; return fmi2Error; }
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)c; (void)s; return fmi2Error; }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { (void)c; (void)s; return fmi2Error; }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)c; (void)s; return fmi2Error; }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) { (void)c; (void)s; (void)n; return fmi2Error; }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) { (void)c; (void)s; (void)b; (void)n; return fmi2Error; }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) { (void)c; (void)b; (void)n; (void)s; return fmi2Error; }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu, const fmi2ValueReference k[], size_t nk, const fmi2Real dk[], fmi2Real du[])
{
    (void)c; (void)u; (void)nu; (void)k; (void)nk; (void)dk; (void)du;
    return fmi2Error;
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], const fmi2Real v[])
{
    (void)c; (void)vr; (void)n; (void)o; (void)v;
    return fmi2Error;
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], fmi2Real v[])
{
    (void)c; (void)vr; (void)n; (void)o; (void)v;
    return fmi2Error;
}
