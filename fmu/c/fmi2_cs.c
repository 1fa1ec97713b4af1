/*
 * fmi2_cs.c -- FMI 2.0 co-simulation entry points over the model-independent
 * core. Knows the FMI 2.0 state machine and calling conventions; knows
 * nothing of the model.
 */
#include <stdlib.h>
#include <string.h>

#include "core.h"
#include "fmi2Functions.h"

typedef struct {
    CoreInstance core; /* first member: an Instance* is a CoreInstance* */
    char *name;
    fmi2CallbackFunctions cb;
} Instance;

#define ALL_MODES (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_STEP_COMPLETE | MODE_TERMINATED | MODE_ERROR)

static fmi2Status to_fmi2(CoreStatus s) {
    switch (s) {
    case CORE_OK:
        return fmi2OK;
    case CORE_WARNING:
        return fmi2Warning;
    case CORE_DISCARD:
        return fmi2Discard;
    default:
        return fmi2Error;
    }
}

static void fmi2_logger(void *env, CoreStatus status, const char *category, const char *message) {
    Instance *inst = (Instance *)env;
    inst->cb.logger(inst->cb.componentEnvironment, inst->name, to_fmi2(status), category, message);
}

/* Cast and check the instance and the mode; returns NULL (after logging) on refusal. */
static Instance *enter(fmi2Component c, const char *function, unsigned int allowed) {
    Instance *inst = (Instance *)c;
    if (!inst) return NULL;
    if (core_require(&inst->core, function, allowed) != CORE_OK) return NULL;
    return inst;
}

#define ENTER(function, allowed)                          \
    Instance *inst = enter(c, function, (allowed));      \
    if (!inst) return fmi2Error

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    ENTER("fmi2SetDebugLogging", ALL_MODES);
    return to_fmi2(core_set_debug_logging(&inst->core, loggingOn, nCategories, categories));
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Instance *inst;
    (void)fmuResourceLocation;
    (void)visible;
    if (!functions || !functions->allocateMemory || !functions->freeMemory) return NULL;
    if (!instanceName || !instanceName[0]) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, "?", fmi2Error, "logStatusError",
                              "fmi2Instantiate: missing instance name");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError",
                              "fmi2Instantiate: " MODEL_NAME " supports co-simulation only");
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, INSTANTIATION_TOKEN) != 0) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError",
                              "fmi2Instantiate: GUID does not match this binary (" INSTANTIATION_TOKEN ")");
        return NULL;
    }
    inst = (Instance *)functions->allocateMemory(1, sizeof(Instance));
    if (!inst) return NULL;
    inst->cb = *functions;
    inst->name = (char *)functions->allocateMemory(strlen(instanceName) + 1, 1);
    if (!inst->name) {
        functions->freeMemory(inst);
        return NULL;
    }
    strcpy(inst->name, instanceName);
    core_setup(&inst->core, functions->logger ? fmi2_logger : NULL, inst);
    if (loggingOn) inst->core.log_mask |= LOG_EVENTS | LOG_STATUS_WARNING;
    core_log(&inst->core, CORE_OK, "fmi2Instantiate: instance '%s' created", instanceName);
    return inst;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *inst = (Instance *)c;
    fmi2CallbackFreeMemory free_memory;
    if (!inst) return;
    free_memory = inst->cb.freeMemory;
    free_memory(inst->name);
    free_memory(inst);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    ENTER("fmi2SetupExperiment", MODE_INSTANTIATED);
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    inst->core.snap.time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    ENTER("fmi2EnterInitializationMode", MODE_INSTANTIATED);
    core_enter_initialization(&inst->core, inst->core.snap.time); /* the start time of fmi2SetupExperiment */
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    ENTER("fmi2ExitInitializationMode", MODE_INITIALIZATION);
    return to_fmi2(core_exit_initialization(&inst->core));
}

fmi2Status fmi2Terminate(fmi2Component c) {
    ENTER("fmi2Terminate", MODE_STEP_COMPLETE);
    core_terminate(&inst->core);
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    ENTER("fmi2Reset", ALL_MODES);
    core_reset_logged(&inst->core, "fmi2Reset");
    return fmi2OK;
}

#define GET_MODES (MODE_INITIALIZATION | MODE_STEP_COMPLETE | MODE_TERMINATED | MODE_ERROR)
#define SET_MODES (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_STEP_COMPLETE)

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    ENTER("fmi2GetReal", GET_MODES);
    return to_fmi2(core_get_real(&inst->core, "fmi2GetReal", vr, nvr, value));
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    ENTER("fmi2GetInteger", GET_MODES);
    (void)value;
    return to_fmi2(core_no_variables(&inst->core, "fmi2GetInteger", vr, nvr, "Integer"));
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    ENTER("fmi2GetBoolean", GET_MODES);
    (void)value;
    return to_fmi2(core_no_variables(&inst->core, "fmi2GetBoolean", vr, nvr, "Boolean"));
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    ENTER("fmi2GetString", GET_MODES);
    (void)value;
    return to_fmi2(core_no_variables(&inst->core, "fmi2GetString", vr, nvr, "String"));
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    ENTER("fmi2SetReal", SET_MODES);
    return to_fmi2(core_set_real(&inst->core, "fmi2SetReal", vr, nvr, value));
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    ENTER("fmi2SetInteger", SET_MODES);
    (void)value;
    return to_fmi2(core_no_variables(&inst->core, "fmi2SetInteger", vr, nvr, "Integer"));
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    ENTER("fmi2SetBoolean", SET_MODES);
    (void)value;
    return to_fmi2(core_no_variables(&inst->core, "fmi2SetBoolean", vr, nvr, "Boolean"));
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    ENTER("fmi2SetString", SET_MODES);
    (void)value;
    return to_fmi2(core_no_variables(&inst->core, "fmi2SetString", vr, nvr, "String"));
}

/* -- FMU state ------------------------------------------------------------ */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    ENTER("fmi2GetFMUstate", SET_MODES | MODE_TERMINATED);
    return to_fmi2(core_get_state(&inst->core, "fmi2GetFMUstate", (Snapshot **)FMUstate, inst->cb.allocateMemory));
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    ENTER("fmi2SetFMUstate", SET_MODES | MODE_TERMINATED);
    return to_fmi2(core_set_state(&inst->core, "fmi2SetFMUstate", (const Snapshot *)FMUstate));
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    ENTER("fmi2FreeFMUstate", ALL_MODES);
    if (FMUstate && *FMUstate) {
        inst->cb.freeMemory(*FMUstate);
        *FMUstate = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    ENTER("fmi2SerializedFMUstateSize", ALL_MODES);
    (void)FMUstate;
    if (!size) return fmi2Error;
    *size = core_serialized_size();
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    ENTER("fmi2SerializeFMUstate", ALL_MODES);
    return to_fmi2(
        core_serialize_state(&inst->core, "fmi2SerializeFMUstate", (const Snapshot *)FMUstate, serializedState, size));
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    ENTER("fmi2DeSerializeFMUstate", ALL_MODES);
    return to_fmi2(core_deserialize_state(&inst->core, serializedState, size, (Snapshot **)FMUstate,
                                          inst->cb.allocateMemory, inst->cb.freeMemory));
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    ENTER("fmi2GetDirectionalDerivative", ALL_MODES);
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    core_log(&inst->core, CORE_ERROR, "fmi2GetDirectionalDerivative: not provided (providesDirectionalDerivative=false)");
    return fmi2Error;
}

/* -- co-simulation ------------------------------------------------------------ */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    ENTER("fmi2SetRealInputDerivatives", ALL_MODES);
    (void)vr, (void)nvr, (void)order, (void)value;
    core_log(&inst->core, CORE_ERROR, "fmi2SetRealInputDerivatives: canInterpolateInputs is false");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    ENTER("fmi2GetRealOutputDerivatives", ALL_MODES);
    (void)vr, (void)nvr, (void)order, (void)value;
    core_log(&inst->core, CORE_ERROR, "fmi2GetRealOutputDerivatives: maxOutputDerivativeOrder is 0");
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    ENTER("fmi2DoStep", MODE_STEP_COMPLETE);
    (void)noSetFMUStatePriorToCurrentPoint;
    return to_fmi2(core_do_step(&inst->core, currentCommunicationPoint, communicationStepSize));
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    ENTER("fmi2CancelStep", ALL_MODES);
    core_log(&inst->core, CORE_ERROR, "fmi2CancelStep: steps are synchronous and cannot be cancelled");
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    ENTER("fmi2GetStatus", ALL_MODES);
    if (s == fmi2DoStepStatus && value) {
        *value = fmi2OK; /* doStep always completes synchronously */
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    ENTER("fmi2GetRealStatus", ALL_MODES);
    if (s == fmi2LastSuccessfulTime && value) {
        *value = inst->core.snap.time;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    ENTER("fmi2GetIntegerStatus", ALL_MODES);
    (void)s, (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    ENTER("fmi2GetBooleanStatus", ALL_MODES);
    if (s == fmi2Terminated && value) {
        *value = fmi2False;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    ENTER("fmi2GetStringStatus", ALL_MODES);
    (void)s, (void)value;
    return fmi2Discard;
}
