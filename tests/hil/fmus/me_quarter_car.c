/* A passive quarter car as an FMI 2.0 Model Exchange FMU, for the bench's tests only.
 *
 *   ms zs'' = -ks (zs - zu) - c (zs' - zu')
 *   mu zu'' =  ks (zs - zu) - ku (zu - zr) + c (zs' - zu')
 *
 * States x = (zs, zs', zu, zu') from the static equilibrium. One event indicator,
 * susp_defl - defl_threshold; each sign change the importer reports (enterEventMode +
 * newDiscreteStates) increments the discrete output 'crossings', so a test can tell that the
 * importer's event handling ran. From time fail_at on (if >= 0), fmi2GetDerivatives returns
 * fmi2Error: the FMU rejects the step. Value references follow the XML written by the test.
 */
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

enum { VR_MS, VR_MU, VR_KS, VR_KU, VR_C, VR_THR, VR_FAIL_AT, VR_ZR, VR_BODY_ACC, VR_WHEEL_ACC,
       VR_SUSP_DEFL, VR_BODY_VEL, VR_WHEEL_VEL, VR_DEFL_VEL, VR_TIRE_LOAD, VR_NREAL };
enum { VR_CROSSINGS = 0 };

typedef struct {
    double r[VR_NREAL];
    double x[4];
    double time;
    int crossings;
    int above;
} Model;

static void eval(const Model *m, double *dx, double *acc)
{
    const double *r = m->r, *x = m->x;
    double fs = r[VR_KS] * (x[0] - x[2]);
    double fd = r[VR_C] * (x[1] - x[3]);
    double ft = r[VR_KU] * (x[2] - r[VR_ZR]);
    double as = (-fs - fd) / r[VR_MS], au = (fs - ft + fd) / r[VR_MU];
    if (dx) { dx[0] = x[1]; dx[1] = as; dx[2] = x[3]; dx[3] = au; }
    if (acc) { acc[0] = as; acc[1] = au; acc[2] = ft; }
}

static double real_value(const Model *m, fmi2ValueReference vr)
{
    double acc[3];
    const double *x = m->x;
    if (vr <= VR_ZR) return m->r[vr];
    eval(m, NULL, acc);
    switch (vr) {
    case VR_BODY_ACC: return acc[0];
    case VR_WHEEL_ACC: return acc[1];
    case VR_SUSP_DEFL: return x[0] - x[2];
    case VR_BODY_VEL: return x[1];
    case VR_WHEEL_VEL: return x[3];
    case VR_DEFL_VEL: return x[1] - x[3];
    case VR_TIRE_LOAD: return acc[2];
    default: return 0.0;
    }
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[])
{ (void)c; (void)on; (void)n; (void)cat; return fmi2OK; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                              fmi2String resources, const fmi2CallbackFunctions *cb,
                              fmi2Boolean visible, fmi2Boolean logging)
{
    static const double start[VR_NREAL] = {317.5, 45.4, 20000.0, 192000.0, 1600.0, 0.01, -1.0,
                                            0.0};
    Model *m;
    (void)name; (void)guid; (void)resources; (void)cb; (void)visible; (void)logging;
    if (type != fmi2ModelExchange) return NULL;
    m = calloc(1, sizeof(Model));
    if (m) memcpy(m->r, start, sizeof(start));
    return m;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tol_def, fmi2Real tol,
                               fmi2Real t0, fmi2Boolean stop_def, fmi2Real stop)
{ (void)tol_def; (void)tol; (void)stop_def; (void)stop; ((Model *)c)->time = t0; return fmi2OK; }
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    Model *m = c;
    m->above = (m->x[0] - m->x[2]) > m->r[VR_THR];
    return fmi2OK;
}
fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { (void)c; return fmi2Error; }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[])
{
    size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] >= VR_NREAL) return fmi2Error;
        v[i] = real_value(c, vr[i]);
    }
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          fmi2Integer v[])
{
    size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] != VR_CROSSINGS) return fmi2Error;
        v[i] = ((Model *)c)->crossings;
    }
    return fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          fmi2Boolean v[])
{ (void)c; (void)vr; (void)v; return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                         fmi2String v[])
{ (void)c; (void)vr; (void)v; return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                       const fmi2Real v[])
{
    size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] > VR_ZR) return fmi2Error;
        ((Model *)c)->r[vr[i]] = v[i];
    }
    return fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          const fmi2Integer v[])
{ (void)c; (void)vr; (void)v; return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          const fmi2Boolean v[])
{ (void)c; (void)vr; (void)v; return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                         const fmi2String v[])
{ (void)c; (void)vr; (void)v; return n ? fmi2Error : fmi2OK; }

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)c; (void)s; return fmi2Error; }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { (void)c; (void)s; return fmi2Error; }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)c; (void)s; return fmi2Error; }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n)
{ (void)c; (void)s; (void)n; return fmi2Error; }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n)
{ (void)c; (void)s; (void)b; (void)n; return fmi2Error; }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n,
                                   fmi2FMUstate *s)
{ (void)c; (void)b; (void)n; (void)s; return fmi2Error; }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz,
                                        const fmi2Real dv[], fmi2Real dz[])
{ (void)c; (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz; return fmi2Error; }

fmi2Status fmi2EnterEventMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info)
{
    Model *m = c;
    int above = (m->x[0] - m->x[2]) > m->r[VR_THR];
    if (above != m->above) {
        m->crossings++;
        m->above = above;
    }
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2False;
    info->nextEventTimeDefined = fmi2False;
    info->nextEventTime = 0.0;
    return fmi2OK;
}
fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean no_set,
                                       fmi2Boolean *enter_event, fmi2Boolean *terminate)
{
    (void)c; (void)no_set;
    *enter_event = fmi2False;
    *terminate = fmi2False;
    return fmi2OK;
}
fmi2Status fmi2SetTime(fmi2Component c, fmi2Real t) { ((Model *)c)->time = t; return fmi2OK; }
fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx)
{
    if (nx != 4) return fmi2Error;
    memcpy(((Model *)c)->x, x, sizeof(double) * 4);
    return fmi2OK;
}
fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t nx)
{
    const Model *m = c;
    if (nx != 4) return fmi2Error;
    if (m->r[VR_FAIL_AT] >= 0.0 && m->time >= m->r[VR_FAIL_AT]) return fmi2Error;
    eval(c, dx, NULL);
    return fmi2OK;
}
fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t nz)
{
    Model *m = c;
    if (nz != 1) return fmi2Error;
    z[0] = (m->x[0] - m->x[2]) - m->r[VR_THR];
    return fmi2OK;
}
fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx)
{
    if (nx != 4) return fmi2Error;
    memcpy(x, ((Model *)c)->x, sizeof(double) * 4);
    return fmi2OK;
}
fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x[], size_t nx)
{
    size_t i;
    (void)c;
    for (i = 0; i < nx; i++) x[i] = 1.0;
    return fmi2OK;
}
