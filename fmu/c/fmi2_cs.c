/*
 * fmi2_cs.c -- FMI 2.0 co-simulation entry points over the model-independent
 * core. Knows the FMI 2.0 calling conventions; which calls each state allows
 * comes from masks.h (generated from fmu/states.py); knows nothing of the
 * model.
 *
 * Function names: a shared library is built as it is (the standard names);
 * a static or source build defines FMI2_FUNCTION_PREFIX=SprayerRobot_, as
 * FMI 2.0 section 2.1.1 asks, and every entry point gets that prefix.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "core.h"
#include "fmi2Functions.h"
#include "masks.h"

typedef struct {
    CoreInstance core; /* first member: an Instance* is a CoreInstance* */
    char *name;
    fmi2CallbackFunctions cb;
} Instance;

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
    char escaped[2048];
    size_t i, j = 0;
    /* FMI 2.0's logger takes a printf format: a literal '%' is written '%%' */
    for (i = 0; message[i] && j + 2 < sizeof escaped; i++) {
        if (message[i] == '%') escaped[j++] = '%';
        escaped[j++] = message[i];
    }
    escaped[j] = '\0';
    inst->cb.logger(inst->cb.componentEnvironment, inst->name, to_fmi2(status), category, escaped);
}

/* Cast and check the instance and the mode; returns NULL (after logging) on refusal. */
static Instance *enter(fmi2Component c, const char *function, unsigned int allowed) {
    Instance *inst = (Instance *)c;
    if (!inst) return NULL;
    if (core_require(&inst->core, function, allowed) != CORE_OK) return NULL;
    return inst;
}

/* Every entry point starts here: the instance, and the state it is in against the standard's table. */
#define ENTER(function)                                    \
    Instance *inst = enter(c, #function, MASK_##function); \
    if (!inst) return fmi2Error

static fmi2Status refuse(Instance *inst, const char *function, const char *why) {
    core_log(&inst->core, CORE_ERROR, "%s: %s", function, why);
    core_fail(&inst->core);
    return fmi2Error;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    ENTER(fmi2SetDebugLogging);
    return to_fmi2(core_set_debug_logging(&inst->core, "fmi2SetDebugLogging", loggingOn, nCategories, categories));
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Instance *inst;
    (void)fmuResourceLocation;
    (void)visible;
    if (!functions) return NULL; /* no callbacks: nothing to log through */
    if (!functions->allocateMemory || !functions->freeMemory) {
        if (functions->logger && loggingOn) /* no callback when logging is off */
            functions->logger(functions->componentEnvironment, instanceName ? instanceName : "?", fmi2Error,
                              "logStatusError", "fmi2Instantiate: allocateMemory and freeMemory are required");
        return NULL;
    }
    if (!instanceName || !instanceName[0]) {
        if (functions->logger && loggingOn) /* no callback when logging is off */
            functions->logger(functions->componentEnvironment, "?", fmi2Error, "logStatusError",
                              "fmi2Instantiate: missing instance name");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        if (functions->logger && loggingOn) /* no callback when logging is off */
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError",
                              "fmi2Instantiate: " MODEL_NAME " supports co-simulation only");
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, INSTANTIATION_TOKEN) != 0) {
        if (functions->logger && loggingOn) /* no callback when logging is off */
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
    core_setup(&inst->core, functions->logger ? fmi2_logger : NULL, inst, loggingOn);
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
    ENTER(fmi2SetupExperiment);
    (void)toleranceDefined;
    (void)tolerance;
    if (!isfinite(startTime) || (stopTimeDefined && !(stopTime >= startTime))) {
        core_log(&inst->core, CORE_ERROR, "fmi2SetupExperiment: startTime %g and stopTime %g are not a time interval",
                 startTime, stopTime);
        core_fail(&inst->core);
        return fmi2Error;
    }
    inst->core.snap.time = startTime;
    inst->core.stop_time_defined = stopTimeDefined;
    inst->core.stop_time = stopTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    ENTER(fmi2EnterInitializationMode);
    /* the start and stop time of fmi2SetupExperiment */
    core_enter_initialization(&inst->core, inst->core.snap.time, inst->core.stop_time_defined, inst->core.stop_time);
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    ENTER(fmi2ExitInitializationMode);
    return to_fmi2(core_exit_initialization(&inst->core));
}

fmi2Status fmi2Terminate(fmi2Component c) {
    ENTER(fmi2Terminate);
    core_terminate(&inst->core);
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    ENTER(fmi2Reset);
    core_reset_logged(&inst->core, "fmi2Reset");
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    ENTER(fmi2GetReal);
    return to_fmi2(core_get_real(&inst->core, "fmi2GetReal", vr, nvr, value));
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    ENTER(fmi2GetInteger);
    (void)value;
    return to_fmi2(core_no_variables(&inst->core, "fmi2GetInteger", vr, nvr, "Integer"));
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    ENTER(fmi2GetBoolean);
    (void)value;
    return to_fmi2(core_no_variables(&inst->core, "fmi2GetBoolean", vr, nvr, "Boolean"));
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    ENTER(fmi2GetString);
    (void)value;
    return to_fmi2(core_no_variables(&inst->core, "fmi2GetString", vr, nvr, "String"));
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    ENTER(fmi2SetReal);
    return to_fmi2(core_set_real(&inst->core, "fmi2SetReal", vr, nvr, value));
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    ENTER(fmi2SetInteger);
    (void)value;
    return to_fmi2(core_no_variables(&inst->core, "fmi2SetInteger", vr, nvr, "Integer"));
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    ENTER(fmi2SetBoolean);
    (void)value;
    return to_fmi2(core_no_variables(&inst->core, "fmi2SetBoolean", vr, nvr, "Boolean"));
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    ENTER(fmi2SetString);
    (void)value;
    return to_fmi2(core_no_variables(&inst->core, "fmi2SetString", vr, nvr, "String"));
}

/* -- FMU state ------------------------------------------------------------ */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    ENTER(fmi2GetFMUstate);
    return to_fmi2(core_get_state(&inst->core, "fmi2GetFMUstate", (Snapshot **)FMUstate, inst->cb.allocateMemory));
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    ENTER(fmi2SetFMUstate);
    return to_fmi2(core_set_state(&inst->core, "fmi2SetFMUstate", (const Snapshot *)FMUstate));
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    ENTER(fmi2FreeFMUstate);
    if (FMUstate && *FMUstate) {
        inst->cb.freeMemory(*FMUstate);
        *FMUstate = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    ENTER(fmi2SerializedFMUstateSize);
    (void)FMUstate;
    if (!size) {
        core_log(&inst->core, CORE_ERROR, "fmi2SerializedFMUstateSize: null size pointer");
        core_fail(&inst->core);
        return fmi2Error;
    }
    *size = core_serialized_size();
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    ENTER(fmi2SerializeFMUstate);
    return to_fmi2(
        core_serialize_state(&inst->core, "fmi2SerializeFMUstate", (const Snapshot *)FMUstate, serializedState, size));
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    ENTER(fmi2DeSerializeFMUstate);
    return to_fmi2(core_deserialize_state(&inst->core, "fmi2DeSerializeFMUstate", serializedState, size,
                                          (Snapshot **)FMUstate, inst->cb.allocateMemory));
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    ENTER(fmi2GetDirectionalDerivative);
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    return refuse(inst, "fmi2GetDirectionalDerivative", "not provided (providesDirectionalDerivative is false)");
}

/* -- co-simulation ------------------------------------------------------------ */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    ENTER(fmi2SetRealInputDerivatives);
    (void)vr, (void)nvr, (void)order, (void)value;
    return refuse(inst, "fmi2SetRealInputDerivatives", "not provided (canInterpolateInputs is false)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    ENTER(fmi2GetRealOutputDerivatives);
    (void)vr, (void)nvr, (void)order, (void)value;
    return refuse(inst, "fmi2GetRealOutputDerivatives", "not provided (maxOutputDerivativeOrder is 0)");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    ENTER(fmi2DoStep);
    (void)noSetFMUStatePriorToCurrentPoint;
    return to_fmi2(core_do_step(&inst->core, currentCommunicationPoint, communicationStepSize));
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    ENTER(fmi2CancelStep);
    return refuse(inst, "fmi2CancelStep", "steps are synchronous: there is never a step in progress to cancel");
}

/* The status queries: what FMI 2.0 defines for a synchronous slave; any other kind is a Discard, said why. */
static fmi2Status no_status(Instance *inst, const char *function, int kind) {
    core_log(&inst->core, CORE_DISCARD, "%s: status kind %d is not provided for this function", function, kind);
    return fmi2Discard;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    ENTER(fmi2GetStatus);
    if (s == fmi2DoStepStatus && value) {
        /* doStep always completes synchronously: OK, or Discard for the step that failed */
        *value = inst->core.snap.mode == MODE_STEP_FAILED ? fmi2Discard : fmi2OK;
        return fmi2OK;
    }
    return no_status(inst, "fmi2GetStatus", (int)s);
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    ENTER(fmi2GetRealStatus);
    if (s == fmi2LastSuccessfulTime && value) {
        *value = inst->core.snap.time; /* after a Discard: where the failed step began */
        return fmi2OK;
    }
    return no_status(inst, "fmi2GetRealStatus", (int)s);
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    ENTER(fmi2GetIntegerStatus);
    (void)value;
    return no_status(inst, "fmi2GetIntegerStatus", (int)s);
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    ENTER(fmi2GetBooleanStatus);
    if (s == fmi2Terminated && value) {
        *value = fmi2False;
        return fmi2OK;
    }
    return no_status(inst, "fmi2GetBooleanStatus", (int)s);
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    ENTER(fmi2GetStringStatus);
    (void)value;
    return no_status(inst, "fmi2GetStringStatus", (int)s);
}
