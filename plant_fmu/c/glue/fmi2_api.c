/* FMI 2.0 Co-Simulation front end over the generic instance. */
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "instance.h"
#include "model_vars.h"

#define INST ((Instance *)c)
#define S_READ (ST_INIT | ST_STEP | ST_TERMINATED | ST_ERROR)
#define S_WRITE (ST_INSTANTIATED | ST_INIT | ST_STEP)

static void sink(const Instance *inst, IStatus status, const char *category,
                 const char *message)
{
    const fmi2CallbackFunctions *cb = inst->callbacks;
    char safe[512];
    size_t i;

    if (!cb || !cb->logger) return;
    /* the logger treats the message as a printf format: keep it literal */
    for (i = 0; message[i] && i + 1 < sizeof safe; i++)
        safe[i] = message[i] == '%' ? '#' : message[i];
    safe[i] = '\0';
    cb->logger(cb->componentEnvironment, inst->name, (fmi2Status)status, category, safe);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    if (!inst_allowed(INST, "fmi2SetDebugLogging", ST_ANY)) return fmi2Error;
    return (fmi2Status)inst_set_debug_logging(INST, loggingOn, nCategories, categories);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    Instance *inst;
    (void)fmuResourceLocation;
    (void)visible;

    if (!functions || !functions->logger) return NULL;
    if (fmuType != fmi2CoSimulation) {
        functions->logger(functions->componentEnvironment, instanceName, fmi2Error,
                          "logStatusError", "fmi2Instantiate: only Co-Simulation is supported");
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, MODEL_GUID) != 0) {
        functions->logger(functions->componentEnvironment, instanceName, fmi2Error,
                          "logStatusError",
                          "fmi2Instantiate: GUID does not match this binary (" MODEL_GUID ")");
        return NULL;
    }
    inst = instance_new(instanceName, functions->componentEnvironment, functions, sink,
                        loggingOn);
    if (!inst)
        functions->logger(functions->componentEnvironment, instanceName, fmi2Error,
                          "logStatusError", "fmi2Instantiate: out of memory");
    return inst;
}

void fmi2FreeInstance(fmi2Component c) { instance_free(INST); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (!inst_allowed(INST, "fmi2SetupExperiment", ST_INSTANTIATED)) return fmi2Error;
    INST->start_time = startTime;
    INST->time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    if (!inst_allowed(INST, "fmi2EnterInitializationMode", ST_INSTANTIATED)) return fmi2Error;
    return (fmi2Status)inst_enter_init(INST, INST->start_time);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    if (!inst_allowed(INST, "fmi2ExitInitializationMode", ST_INIT)) return fmi2Error;
    return (fmi2Status)inst_exit_init(INST);
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    if (!inst_allowed(INST, "fmi2Terminate", ST_STEP)) return fmi2Error;
    return (fmi2Status)inst_terminate(INST);
}

fmi2Status fmi2Reset(fmi2Component c)
{
    if (!inst_allowed(INST, "fmi2Reset", ST_ANY)) return fmi2Error;
    return (fmi2Status)inst_reset(INST);
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[])
{
    if (!inst_allowed(INST, "fmi2GetReal", S_READ)) return fmi2Error;
    return (fmi2Status)inst_get_real(INST, "fmi2GetReal", vr, nvr, value);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[])
{
    if (!inst_allowed(INST, "fmi2GetInteger", S_READ)) return fmi2Error;
    return (fmi2Status)inst_get_integer(INST, "fmi2GetInteger", vr, nvr, value);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[])
{
    if (!inst_allowed(INST, "fmi2SetReal", S_WRITE)) return fmi2Error;
    return (fmi2Status)inst_set_real(INST, "fmi2SetReal", vr, nvr, value);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[])
{
    if (!inst_allowed(INST, "fmi2SetInteger", S_WRITE)) return fmi2Error;
    return (fmi2Status)inst_set_integer(INST, "fmi2SetInteger", vr, nvr, value);
}

/* The models have no Boolean or String variables. */
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[])
{
    (void)vr;
    (void)value;
    if (!inst_allowed(INST, "fmi2GetBoolean", S_READ)) return fmi2Error;
    return nvr ? (fmi2Status)inst_unsupported(INST, "fmi2GetBoolean (no Boolean variables)")
               : fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[])
{
    (void)vr;
    (void)value;
    if (!inst_allowed(INST, "fmi2GetString", S_READ)) return fmi2Error;
    return nvr ? (fmi2Status)inst_unsupported(INST, "fmi2GetString (no String variables)")
               : fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[])
{
    (void)vr;
    (void)value;
    if (!inst_allowed(INST, "fmi2SetBoolean", S_WRITE)) return fmi2Error;
    return nvr ? (fmi2Status)inst_unsupported(INST, "fmi2SetBoolean (no Boolean variables)")
               : fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[])
{
    (void)vr;
    (void)value;
    if (!inst_allowed(INST, "fmi2SetString", S_WRITE)) return fmi2Error;
    return nvr ? (fmi2Status)inst_unsupported(INST, "fmi2SetString (no String variables)")
               : fmi2OK;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    if (!inst_allowed(INST, "fmi2GetFMUstate", ST_ANY)) return fmi2Error;
    *FMUstate = inst_get_state(INST, *FMUstate);
    return *FMUstate ? fmi2OK : fmi2Error;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    if (!inst_allowed(INST, "fmi2SetFMUstate", ST_ANY)) return fmi2Error;
    return (fmi2Status)inst_set_state(INST, FMUstate);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    if (!inst_allowed(INST, "fmi2FreeFMUstate", ST_ANY)) return fmi2Error;
    free(*FMUstate);
    *FMUstate = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    (void)FMUstate;
    if (!inst_allowed(INST, "fmi2SerializedFMUstateSize", ST_ANY)) return fmi2Error;
    *size = inst_state_size();
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte data[],
                                 size_t size)
{
    if (!inst_allowed(INST, "fmi2SerializeFMUstate", ST_ANY)) return fmi2Error;
    return (fmi2Status)inst_serialize(INST, FMUstate, data, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte data[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    if (!inst_allowed(INST, "fmi2DeSerializeFMUstate", ST_ANY)) return fmi2Error;
    return (fmi2Status)inst_deserialize(INST, data, size, FMUstate);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[],
                                        size_t nUnknown, const fmi2ValueReference vKnown[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[])
{
    (void)vUnknown; (void)nUnknown; (void)vKnown; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    return (fmi2Status)inst_unsupported(INST, "fmi2GetDirectionalDerivative");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return (fmi2Status)inst_unsupported(INST, "fmi2SetRealInputDerivatives");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return (fmi2Status)inst_unsupported(INST, "fmi2GetRealOutputDerivatives");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!inst_allowed(INST, "fmi2DoStep", ST_STEP)) return fmi2Error;
    return (fmi2Status)inst_do_step(INST, currentCommunicationPoint, communicationStepSize);
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    return (fmi2Status)inst_unsupported(INST, "fmi2CancelStep (doStep never returns Pending)");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s;
    (void)value;
    return (fmi2Status)inst_unsupported(INST, "fmi2GetStatus");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    if (s == fmi2LastSuccessfulTime) {
        if (!inst_allowed(INST, "fmi2GetRealStatus", S_READ)) return fmi2Error;
        *value = INST->time;
        return fmi2OK;
    }
    return (fmi2Status)inst_unsupported(INST, "fmi2GetRealStatus for this status kind");
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s;
    (void)value;
    return (fmi2Status)inst_unsupported(INST, "fmi2GetIntegerStatus");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    if (s == fmi2Terminated) {
        *value = fmi2False;
        return fmi2OK;
    }
    return (fmi2Status)inst_unsupported(INST, "fmi2GetBooleanStatus for this status kind");
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s;
    (void)value;
    return (fmi2Status)inst_unsupported(INST, "fmi2GetStringStatus");
}
