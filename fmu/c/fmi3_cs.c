/*
 * fmi3_cs.c -- FMI 3.0 co-simulation entry points over the model-independent
 * core (core.c), the same core and variable table as the FMI 2.0 front end
 * (fmi2_cs.c). Float64 variables only; no event mode, clocks or model
 * exchange: those entry points exist (importers bind every symbol), log why
 * and return fmi3Error. Which calls each state allows comes from masks.h
 * (generated from fmu/states.py).
 *
 * Function names (FMI 3.0 section 2.2.2): the source defines
 * FMI3_FUNCTION_PREFIX as SprayerRobot_, so a static or source build gets
 * prefixed entry points; a shared library is built with
 * FMI3_OVERRIDE_FUNCTION_PREFIX and keeps the standard names.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "core.h"
#define FMI3_FUNCTION_PREFIX MODEL_FUNCTION_PREFIX
#include "fmi3Functions.h"
#include "masks.h"

typedef struct {
    CoreInstance core; /* first member: an Instance* is a CoreInstance* */
    char *name;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
} Instance;

#define VR_TIME 0u /* the independent variable `time` */

static fmi3Status to_fmi3(CoreStatus s) {
    switch (s) {
    case CORE_OK:
        return fmi3OK;
    case CORE_WARNING:
        return fmi3Warning;
    case CORE_DISCARD:
        return fmi3Discard;
    default:
        return fmi3Error;
    }
}

static void fmi3_logger(void *env, CoreStatus status, const char *category, const char *message) {
    Instance *inst = (Instance *)env;
    inst->log(inst->env, to_fmi3(status), category, message);
}

static Instance *enter(fmi3Instance c, const char *function, unsigned int allowed) {
    Instance *inst = (Instance *)c;
    if (!inst) return NULL;
    if (core_require(&inst->core, function, allowed) != CORE_OK) return NULL;
    return inst;
}

/* Every entry point starts here: the instance, and the state it is in against the standard's table. */
#define ENTER(function)                                    \
    Instance *inst = enter(c, #function, MASK_##function); \
    if (!inst) return fmi3Error

static fmi3Status refuse(Instance *inst, const char *function, const char *why) {
    core_log(&inst->core, CORE_ERROR, "%s: %s", function, why);
    core_fail(&inst->core);
    return fmi3Error;
}

/* nValues must match nvr (scalar variables only), and no array may be null where values are expected. */
static fmi3Status check_arrays(Instance *inst, const char *function, const void *vr, size_t nvr, const void *values,
                               size_t nValues) {
    if (nvr != nValues) {
        core_log(&inst->core, CORE_ERROR, "%s: %lu values for %lu scalar variables", function,
                 (unsigned long)nValues, (unsigned long)nvr);
        core_fail(&inst->core);
        return fmi3Error;
    }
    if (nvr > 0 && (!vr || !values)) return refuse(inst, function, "null value reference or value array");
    return fmi3OK;
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    ENTER(fmi3SetDebugLogging);
    return to_fmi3(core_set_debug_logging(&inst->core, "fmi3SetDebugLogging", loggingOn, nCategories, categories));
}

/* -- instances -------------------------------------------------------------- */

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    Instance *inst;
    (void)resourcePath, (void)visible, (void)earlyReturnAllowed, (void)requiredIntermediateVariables;
    (void)intermediateUpdate;
    if (!instanceName || !instanceName[0]) {
        if (logMessage && loggingOn) /* no callback when logging is off */
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       "fmi3InstantiateCoSimulation: missing instance name");
        return NULL;
    }
    if (!instantiationToken || strcmp(instantiationToken, INSTANTIATION_TOKEN) != 0) {
        if (logMessage && loggingOn) /* no callback when logging is off */
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       "fmi3InstantiateCoSimulation: instantiation token does not match this binary "
                       "(" INSTANTIATION_TOKEN ")");
        return NULL;
    }
    if (eventModeUsed || nRequiredIntermediateVariables > 0) {
        if (logMessage && loggingOn) /* no callback when logging is off */
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       "fmi3InstantiateCoSimulation: " MODEL_NAME " has no event mode and no intermediate "
                       "variables (hasEventMode and providesIntermediateUpdate are false)");
        return NULL;
    }
    inst = (Instance *)calloc(1, sizeof(Instance));
    if (!inst) return NULL;
    inst->name = (char *)malloc(strlen(instanceName) + 1);
    if (!inst->name) {
        free(inst);
        return NULL;
    }
    strcpy(inst->name, instanceName);
    inst->env = instanceEnvironment;
    inst->log = logMessage;
    core_setup(&inst->core, logMessage ? fmi3_logger : NULL, inst, loggingOn);
    core_log(&inst->core, CORE_OK, "fmi3InstantiateCoSimulation: instance '%s' created", instanceName);
    return inst;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)instantiationToken, (void)resourcePath, (void)visible;
    if (logMessage && loggingOn)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateModelExchange: " MODEL_NAME " supports co-simulation only");
    (void)instanceName;
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible;
    (void)clockUpdate, (void)lockPreemption, (void)unlockPreemption;
    if (logMessage && loggingOn)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateScheduledExecution: " MODEL_NAME " supports co-simulation only");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance c) {
    Instance *inst = (Instance *)c;
    if (!inst) return;
    free(inst->name);
    free(inst);
}

/* -- modes ------------------------------------------------------------------- */

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    ENTER(fmi3EnterInitializationMode);
    (void)toleranceDefined, (void)tolerance;
    if (!isfinite(startTime) || (stopTimeDefined && !(stopTime >= startTime)))
        return refuse(inst, "fmi3EnterInitializationMode", "startTime and stopTime are not a time interval");
    core_enter_initialization(&inst->core, startTime, stopTimeDefined, stopTime);
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c) {
    ENTER(fmi3ExitInitializationMode);
    return to_fmi3(core_exit_initialization(&inst->core));
}

fmi3Status fmi3Terminate(fmi3Instance c) {
    ENTER(fmi3Terminate);
    core_terminate(&inst->core);
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance c) {
    ENTER(fmi3Reset);
    core_reset_logged(&inst->core, "fmi3Reset");
    return fmi3OK;
}

/* -- values ------------------------------------------------------------------------ */

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues) {
    size_t k;
    ENTER(fmi3GetFloat64);
    if (check_arrays(inst, "fmi3GetFloat64", vr, nvr, values, nValues) != fmi3OK) return fmi3Error;
    for (k = 0; k < nvr; k++) {
        if (vr[k] == VR_TIME) {
            values[k] = inst->core.snap.time;
        } else if (core_get_real(&inst->core, "fmi3GetFloat64", &vr[k], 1, &values[k]) != CORE_OK) {
            return fmi3Error;
        }
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 values[],
                          size_t nValues) {
    size_t k;
    ENTER(fmi3SetFloat64);
    if (check_arrays(inst, "fmi3SetFloat64", vr, nvr, values, nValues) != fmi3OK) return fmi3Error;
    for (k = 0; k < nvr; k++)
        if (vr[k] == VR_TIME) return refuse(inst, "fmi3SetFloat64", "time (value reference 0) cannot be set");
    return to_fmi3(core_set_real(&inst->core, "fmi3SetFloat64", vr, nvr, values));
}

/* Every other variable type: the FMU has none, so any value reference is refused by the core. */
#define NO_VARIABLES_OF_TYPE(T)                                                                              \
    fmi3Status fmi3Get##T(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3##T values[],    \
                          size_t nValues) {                                                                \
        ENTER(fmi3Get##T);                                                                    \
        (void)values, (void)nValues;                                                                       \
        return to_fmi3(core_no_variables(&inst->core, "fmi3Get" #T, vr, nvr, #T));                          \
    }                                                                                                      \
    fmi3Status fmi3Set##T(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3##T values[], \
                          size_t nValues) {                                                                \
        ENTER(fmi3Set##T);                                                                    \
        (void)values, (void)nValues;                                                                       \
        return to_fmi3(core_no_variables(&inst->core, "fmi3Set" #T, vr, nvr, #T));                          \
    }

NO_VARIABLES_OF_TYPE(Float32)
NO_VARIABLES_OF_TYPE(Int8)
NO_VARIABLES_OF_TYPE(UInt8)
NO_VARIABLES_OF_TYPE(Int16)
NO_VARIABLES_OF_TYPE(UInt16)
NO_VARIABLES_OF_TYPE(Int32)
NO_VARIABLES_OF_TYPE(UInt32)
NO_VARIABLES_OF_TYPE(Int64)
NO_VARIABLES_OF_TYPE(UInt64)
NO_VARIABLES_OF_TYPE(Boolean)
NO_VARIABLES_OF_TYPE(String)

/* -- FMU state ------------------------------------------------------------------------ */

fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *FMUState) {
    ENTER(fmi3GetFMUState);
    return to_fmi3(core_get_state(&inst->core, "fmi3GetFMUState", (Snapshot **)FMUState, calloc));
}

fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState FMUState) {
    ENTER(fmi3SetFMUState);
    return to_fmi3(core_set_state(&inst->core, "fmi3SetFMUState", (const Snapshot *)FMUState));
}

fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *FMUState) {
    ENTER(fmi3FreeFMUState);
    if (FMUState && *FMUState) {
        free(*FMUState);
        *FMUState = NULL;
    }
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState FMUState, size_t *size) {
    ENTER(fmi3SerializedFMUStateSize);
    (void)FMUState;
    if (!size) return refuse(inst, "fmi3SerializedFMUStateSize", "null size pointer");
    *size = core_serialized_size();
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState FMUState, fmi3Byte serializedState[], size_t size) {
    ENTER(fmi3SerializeFMUState);
    return to_fmi3(core_serialize_state(&inst->core, "fmi3SerializeFMUState", (const Snapshot *)FMUState,
                                        (char *)serializedState, size));
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState) {
    ENTER(fmi3DeserializeFMUState);
    return to_fmi3(core_deserialize_state(&inst->core, "fmi3DeserializeFMUState", (const char *)serializedState, size,
                                          (Snapshot **)FMUState, calloc));
}

/* -- co-simulation ------------------------------------------------------------------ */

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    CoreStatus s;
    ENTER(fmi3DoStep);
    (void)noSetFMUStatePriorToCurrentPoint;
    s = core_do_step(&inst->core, currentCommunicationPoint, communicationStepSize);
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = inst->core.snap.time;
    return to_fmi3(s);
}

/* -- not provided: each logs why and returns fmi3Error ------------------------------ */

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[],
                         fmi3Binary values[], size_t nValues) {
    ENTER(fmi3GetBinary);
    (void)vr, (void)nvr, (void)valueSizes, (void)values, (void)nValues;
    return refuse(inst, "fmi3GetBinary", "the FMU has no Binary variables");
}

fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues) {
    ENTER(fmi3SetBinary);
    (void)vr, (void)nvr, (void)valueSizes, (void)values, (void)nValues;
    return refuse(inst, "fmi3SetBinary", "the FMU has no Binary variables");
}

fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[]) {
    ENTER(fmi3GetClock);
    (void)vr, (void)nvr, (void)values;
    return refuse(inst, "fmi3GetClock", "the FMU has no clocks");
}

fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[]) {
    ENTER(fmi3SetClock);
    (void)vr, (void)nvr, (void)values;
    return refuse(inst, "fmi3SetClock", "the FMU has no clocks");
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference vr, size_t *nDependencies) {
    ENTER(fmi3GetNumberOfVariableDependencies);
    (void)vr, (void)nDependencies;
    return refuse(inst, "fmi3GetNumberOfVariableDependencies", "dependencies are given in the model structure only");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    ENTER(fmi3GetVariableDependencies);
    (void)dependent, (void)elementIndicesOfDependent, (void)independents, (void)elementIndicesOfIndependents, (void)dependencyKinds, (void)nDependencies;
    return refuse(inst, "fmi3GetVariableDependencies", "dependencies are given in the model structure only");
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                    fmi3Float64 sensitivity[], size_t nSensitivity) {
    ENTER(fmi3GetDirectionalDerivative);
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed, (void)sensitivity, (void)nSensitivity;
    return refuse(inst, "fmi3GetDirectionalDerivative", "not provided (providesDirectionalDerivatives and providesAdjointDerivatives are false)");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                    fmi3Float64 sensitivity[], size_t nSensitivity) {
    ENTER(fmi3GetAdjointDerivative);
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed, (void)sensitivity, (void)nSensitivity;
    return refuse(inst, "fmi3GetAdjointDerivative", "not provided (providesDirectionalDerivatives and providesAdjointDerivatives are false)");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance c) {
    ENTER(fmi3EnterConfigurationMode);
    return refuse(inst, "fmi3EnterConfigurationMode", "the FMU has no structural parameters or clocks");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance c) {
    ENTER(fmi3ExitConfigurationMode);
    return refuse(inst, "fmi3ExitConfigurationMode", "the FMU has no structural parameters or clocks");
}

fmi3Status fmi3EnterEventMode(fmi3Instance c) {
    ENTER(fmi3EnterEventMode);
    return refuse(inst, "fmi3EnterEventMode", "the FMU has no event mode (hasEventMode is false)");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c) {
    ENTER(fmi3EvaluateDiscreteStates);
    return refuse(inst, "fmi3EvaluateDiscreteStates", "the FMU has no structural parameters or clocks");
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) {
    ENTER(fmi3EnterContinuousTimeMode);
    return refuse(inst, "fmi3EnterContinuousTimeMode", "co-simulation only");
}

fmi3Status fmi3EnterStepMode(fmi3Instance c) {
    ENTER(fmi3EnterStepMode);
    return refuse(inst, "fmi3EnterStepMode", "only used with event mode, which this FMU does not have");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]) {
    ENTER(fmi3GetIntervalDecimal);
    (void)vr, (void)nvr, (void)intervals, (void)qualifiers;
    return refuse(inst, "fmi3GetIntervalDecimal", "the FMU has no clocks");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    ENTER(fmi3GetIntervalFraction);
    (void)vr, (void)nvr, (void)counters, (void)resolutions, (void)qualifiers;
    return refuse(inst, "fmi3GetIntervalFraction", "the FMU has no clocks");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 shifts[]) {
    ENTER(fmi3GetShiftDecimal);
    (void)vr, (void)nvr, (void)shifts;
    return refuse(inst, "fmi3GetShiftDecimal", "the FMU has no clocks");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    ENTER(fmi3GetShiftFraction);
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    return refuse(inst, "fmi3GetShiftFraction", "the FMU has no clocks");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 intervals[]) {
    ENTER(fmi3SetIntervalDecimal);
    (void)vr, (void)nvr, (void)intervals;
    return refuse(inst, "fmi3SetIntervalDecimal", "the FMU has no clocks");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[]) {
    ENTER(fmi3SetIntervalFraction);
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    return refuse(inst, "fmi3SetIntervalFraction", "the FMU has no clocks");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 shifts[]) {
    ENTER(fmi3SetShiftDecimal);
    (void)vr, (void)nvr, (void)shifts;
    return refuse(inst, "fmi3SetShiftDecimal", "the FMU has no clocks");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    ENTER(fmi3SetShiftFraction);
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    return refuse(inst, "fmi3SetShiftFraction", "the FMU has no clocks");
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *discreteStatesNeedUpdate, fmi3Boolean *terminateSimulation,
                                   fmi3Boolean *nominalsOfContinuousStatesChanged,
                                   fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                   fmi3Float64 *nextEventTime) {
    ENTER(fmi3UpdateDiscreteStates);
    (void)discreteStatesNeedUpdate, (void)terminateSimulation, (void)nominalsOfContinuousStatesChanged, (void)valuesOfContinuousStatesChanged, (void)nextEventTimeDefined, (void)nextEventTime;
    return refuse(inst, "fmi3UpdateDiscreteStates", "the FMU has no event mode");
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *enterEventMode,
                                      fmi3Boolean *terminateSimulation) {
    ENTER(fmi3CompletedIntegratorStep);
    (void)noSetFMUStatePriorToCurrentPoint, (void)enterEventMode, (void)terminateSimulation;
    return refuse(inst, "fmi3CompletedIntegratorStep", "co-simulation only (no model exchange interface)");
}

fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time) {
    ENTER(fmi3SetTime);
    (void)time;
    return refuse(inst, "fmi3SetTime", "co-simulation only (no model exchange interface)");
}

fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 continuousStates[], size_t nContinuousStates) {
    ENTER(fmi3SetContinuousStates);
    (void)continuousStates, (void)nContinuousStates;
    return refuse(inst, "fmi3SetContinuousStates", "co-simulation only (no model exchange interface)");
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 derivatives[], size_t nContinuousStates) {
    ENTER(fmi3GetContinuousStateDerivatives);
    (void)derivatives, (void)nContinuousStates;
    return refuse(inst, "fmi3GetContinuousStateDerivatives", "co-simulation only (no model exchange interface)");
}

fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 eventIndicators[], size_t nEventIndicators) {
    ENTER(fmi3GetEventIndicators);
    (void)eventIndicators, (void)nEventIndicators;
    return refuse(inst, "fmi3GetEventIndicators", "co-simulation only (no model exchange interface)");
}

fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 continuousStates[], size_t nContinuousStates) {
    ENTER(fmi3GetContinuousStates);
    (void)continuousStates, (void)nContinuousStates;
    return refuse(inst, "fmi3GetContinuousStates", "co-simulation only (no model exchange interface)");
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 nominals[], size_t nContinuousStates) {
    ENTER(fmi3GetNominalsOfContinuousStates);
    (void)nominals, (void)nContinuousStates;
    return refuse(inst, "fmi3GetNominalsOfContinuousStates", "co-simulation only (no model exchange interface)");
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *nEventIndicators) {
    ENTER(fmi3GetNumberOfEventIndicators);
    (void)nEventIndicators;
    return refuse(inst, "fmi3GetNumberOfEventIndicators", "co-simulation only (no model exchange interface)");
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *nContinuousStates) {
    ENTER(fmi3GetNumberOfContinuousStates);
    (void)nContinuousStates;
    return refuse(inst, "fmi3GetNumberOfContinuousStates", "co-simulation only (no model exchange interface)");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 orders[],
                                   fmi3Float64 values[], size_t nValues) {
    ENTER(fmi3GetOutputDerivatives);
    (void)vr, (void)nvr, (void)orders, (void)values, (void)nValues;
    return refuse(inst, "fmi3GetOutputDerivatives", "maxOutputDerivativeOrder is 0");
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clockReference, fmi3Float64 activationTime) {
    ENTER(fmi3ActivateModelPartition);
    (void)clockReference, (void)activationTime;
    return refuse(inst, "fmi3ActivateModelPartition", "scheduled execution is not supported");
}
