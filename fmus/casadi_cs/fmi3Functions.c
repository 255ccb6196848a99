/* Generic FMI 3.0 Co-Simulation wrapper around a CasADi-generated discrete-time step function.
 *
 * Everything model-specific comes from config.h and model.c (generated from a variables table); every policy
 * (call sequence, range checks, stepping, FMU states, derivatives) lives in cs_core.c, shared with the
 * FMI 2.0 wrapper. This file maps the fmi3 API onto it: value reference 0 is the independent variable time,
 * value reference k names the whole table variable MODEL_ARRAYS[k - 1] (an array of its size), Integer
 * variables are Int32, Boolean variables bool; fmi3EnterInitializationMode carries the experiment; the
 * instantiation token is MODEL_GUID. There is no Event Mode, no clock and no Model Exchange or Scheduled
 * Execution: those functions are exported and refused (fmi3Error, logged). fmi3GetAdjointDerivative is the
 * CasADi reverse mode. All data live in one heap-allocated instance; there are no mutable globals. (Unused
 * parameters of refused functions are left unnamed in use: -Wall does not warn about them.)
 */
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "cs_core.h"

typedef struct {
    CsCore core; /* first: an fmi3Instance is also a CsCore * */
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
    char *name;
} Instance;

static void emit(const CsCore *core, CsStatus status, const char *category, const char *message) {
    const Instance *I = (const Instance *)core->host;
    if (I->log) I->log(I->env, (fmi3Status)status, category, message);
}

static const CsApi API = {
    {"Instantiated", "InitializationMode", "StepMode", "StepFailed", "Terminated", "Error"},
    "an input or parameter with a value fmi3Set* would refuse",
    1,
    emit,
};

#define BEGIN(fname, mask)                                     \
    Instance *I = (Instance *)instance;                        \
    if (!I || !cs_allowed(&I->core, fname, mask)) return fmi3Error

#define CORE (&I->core)

#define REFUSE(fname, mask, why)                                      \
    BEGIN(fname, mask);                                               \
    cs_log(CORE, CS_ERROR, "%s: %s", fname, why);                     \
    return fmi3Error

#define NO_EVENT_MODE "this FMU has no Event Mode (hasEventMode is false)."
#define NO_CLOCKS "this FMU has no clocks."
#define CS_ONLY "this FMU supports Co-Simulation only."

typedef char fmi3_int32_is_int[sizeof(fmi3Int32) == sizeof(int) ? 1 : -1];

/* ---------------------------------------------------------------- common functions */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    BEGIN("fmi3SetDebugLogging", MASK_SetDebugLogging);
    return (fmi3Status)cs_set_debug_logging(CORE, "fmi3SetDebugLogging", loggingOn, nCategories, categories);
}

/* A temporary instance that only logs, for refusals before an instance exists. */
static void log_only(Instance *tmp, fmi3String name, fmi3InstanceEnvironment env, fmi3LogMessageCallback log) {
    memset(tmp, 0, sizeof *tmp);
    tmp->env = env;
    tmp->log = log;
    tmp->name = (char *)(name ? name : "?");
    cs_init(&tmp->core, &API, tmp, calloc, free, 0);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    Instance tmp, *I;
    size_t n;
    log_only(&tmp, instanceName, instanceEnvironment, logMessage);
    if (!instanceName || !instanceName[0]) {
        cs_log(&tmp.core, CS_ERROR, "fmi3InstantiateCoSimulation: missing instance name.");
        return NULL;
    }
    if (!instantiationToken || strcmp(instantiationToken, MODEL_GUID) != 0) {
        cs_log(&tmp.core, CS_ERROR, "fmi3InstantiateCoSimulation: instantiation token %s does not match %s.",
               instantiationToken ? instantiationToken : "(null)", MODEL_GUID);
        return NULL;
    }
    if (eventModeUsed) {
        cs_log(&tmp.core, CS_ERROR, "fmi3InstantiateCoSimulation: eventModeUsed is true, but %s", NO_EVENT_MODE);
        return NULL;
    }
    if (nRequiredIntermediateVariables > 0) {
        cs_log(&tmp.core, CS_ERROR,
               "fmi3InstantiateCoSimulation: required intermediate variables given, but this FMU provides no "
               "intermediate update.");
        return NULL;
    }
    I = (Instance *)calloc(1, sizeof(Instance));
    n = strlen(instanceName) + 1;
    if (I) I->name = (char *)calloc(n, 1);
    if (!I || !I->name) {
        free(I);
        cs_log(&tmp.core, CS_ERROR, "fmi3InstantiateCoSimulation: out of memory.");
        return NULL;
    }
    memcpy(I->name, instanceName, n);
    I->env = instanceEnvironment;
    I->log = logMessage;
    cs_init(CORE, &API, I, calloc, free, loggingOn);
    cs_log(CORE, CS_OK, "fmi3InstantiateCoSimulation: %s (%s)", MODEL_IDENTIFIER_STR, MODEL_GUID);
    return I;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    Instance tmp;
    log_only(&tmp, instanceName, instanceEnvironment, logMessage);
    cs_log(&tmp.core, CS_ERROR, "fmi3InstantiateModelExchange: %s", CS_ONLY);
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    Instance tmp;
    log_only(&tmp, instanceName, instanceEnvironment, logMessage);
    cs_log(&tmp.core, CS_ERROR, "fmi3InstantiateScheduledExecution: %s", CS_ONLY);
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) {
    Instance *I = (Instance *)instance;
    if (!I) return;
    cs_log(CORE, CS_OK, "fmi3FreeInstance");
    free(I->name);
    free(I);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    static const char *fname = "fmi3EnterInitializationMode";
    CsStatus status;
    BEGIN("fmi3EnterInitializationMode", MASK_EnterInitializationMode);
    status = cs_setup(CORE, fname, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime);
    if (status != CS_OK) return (fmi3Status)status;
    return (fmi3Status)cs_enter_initialization(CORE);
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    BEGIN("fmi3ExitInitializationMode", MASK_ExitInitializationMode);
    return (fmi3Status)cs_exit_initialization(CORE, "fmi3ExitInitializationMode");
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) { REFUSE("fmi3EnterEventMode", PH_ANY, NO_EVENT_MODE); }

fmi3Status fmi3Terminate(fmi3Instance instance) {
    BEGIN("fmi3Terminate", MASK_Terminate);
    return (fmi3Status)cs_terminate(CORE);
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    BEGIN("fmi3Reset", MASK_Reset);
    return (fmi3Status)cs_reset(CORE);
}

/* ---------------------------------------------------------------- variable access */

#define GETTER(fname, ctype, type, rep)                                                                       \
    fmi3Status fname(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, \
                     ctype values[], size_t nValues) {                                                         \
        BEGIN(#fname, MASK_Get);                                                                               \
        return (fmi3Status)cs_get(CORE, #fname, valueReferences, nValueReferences, values, nValues, type, rep); \
    }

#define SETTER(fname, ctype, type, rep)                                                                       \
    fmi3Status fname(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, \
                     const ctype values[], size_t nValues) {                                                   \
        BEGIN(#fname, MASK_Set);                                                                               \
        return (fmi3Status)cs_set(CORE, #fname, valueReferences, nValueReferences, values, nValues, type, rep); \
    }

/* Types the variables table never uses: an empty call succeeds, any value reference is unknown. */
#define NO_TYPE(fname, mask, args)                                                                   \
    fmi3Status fname args {                                                                          \
        BEGIN(#fname, mask);                                                                         \
        if (nValueReferences == 0) return fmi3OK;                                                    \
        cs_log(CORE, CS_ERROR, "%s: unknown value reference %u (this FMU has no variables of this type).", \
               #fname, valueReferences ? (unsigned)valueReferences[0] : 0u);                          \
        return fmi3Error;                                                                            \
    }

#define NO_GET(fname, ctype)                                                                              \
    NO_TYPE(fname, MASK_Get, (fmi3Instance instance, const fmi3ValueReference valueReferences[],            \
                              size_t nValueReferences, ctype values[], size_t nValues))
#define NO_SET(fname, ctype)                                                                              \
    NO_TYPE(fname, MASK_Set, (fmi3Instance instance, const fmi3ValueReference valueReferences[],            \
                              size_t nValueReferences, const ctype values[], size_t nValues))

GETTER(fmi3GetFloat64, fmi3Float64, VT_REAL, REP_DOUBLE)
GETTER(fmi3GetInt32, fmi3Int32, VT_INTEGER, REP_INT)
GETTER(fmi3GetBoolean, fmi3Boolean, VT_BOOLEAN, REP_BOOL)
SETTER(fmi3SetFloat64, fmi3Float64, VT_REAL, REP_DOUBLE)
SETTER(fmi3SetInt32, fmi3Int32, VT_INTEGER, REP_INT)
SETTER(fmi3SetBoolean, fmi3Boolean, VT_BOOLEAN, REP_BOOL)

NO_GET(fmi3GetFloat32, fmi3Float32)
NO_GET(fmi3GetInt8, fmi3Int8)
NO_GET(fmi3GetUInt8, fmi3UInt8)
NO_GET(fmi3GetInt16, fmi3Int16)
NO_GET(fmi3GetUInt16, fmi3UInt16)
NO_GET(fmi3GetUInt32, fmi3UInt32)
NO_GET(fmi3GetInt64, fmi3Int64)
NO_GET(fmi3GetUInt64, fmi3UInt64)
NO_GET(fmi3GetString, fmi3String)
NO_SET(fmi3SetFloat32, fmi3Float32)
NO_SET(fmi3SetInt8, fmi3Int8)
NO_SET(fmi3SetUInt8, fmi3UInt8)
NO_SET(fmi3SetInt16, fmi3Int16)
NO_SET(fmi3SetUInt16, fmi3UInt16)
NO_SET(fmi3SetUInt32, fmi3UInt32)
NO_SET(fmi3SetInt64, fmi3Int64)
NO_SET(fmi3SetUInt64, fmi3UInt64)
NO_SET(fmi3SetString, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    BEGIN("fmi3GetBinary", MASK_Get);
    if (nValueReferences == 0) return fmi3OK;
    cs_log(CORE, CS_ERROR, "fmi3GetBinary: unknown value reference %u (this FMU has no Binary variables).",
           valueReferences ? (unsigned)valueReferences[0] : 0u);
    return fmi3Error;
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    BEGIN("fmi3SetBinary", MASK_Set);
    if (nValueReferences == 0) return fmi3OK;
    cs_log(CORE, CS_ERROR, "fmi3SetBinary: unknown value reference %u (this FMU has no Binary variables).",
           valueReferences ? (unsigned)valueReferences[0] : 0u);
    return fmi3Error;
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Clock values[]) {
    REFUSE("fmi3GetClock", PH_ANY, NO_CLOCKS);
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Clock values[]) {
    REFUSE("fmi3SetClock", PH_ANY, NO_CLOCKS);
}

/* ---------------------------------------------------------------- variable dependencies */

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    REFUSE("fmi3GetNumberOfVariableDependencies", PH_ANY,
               "providesPerElementDependencies is false (the dependencies are in modelDescription.xml).");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    REFUSE("fmi3GetVariableDependencies", PH_ANY,
               "providesPerElementDependencies is false (the dependencies are in modelDescription.xml).");
}

/* ---------------------------------------------------------------- FMU state */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    BEGIN("fmi3GetFMUState", MASK_FMUstate);
    return (fmi3Status)cs_get_state(CORE, "fmi3GetFMUState", FMUState);
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    BEGIN("fmi3SetFMUState", MASK_FMUstate);
    return (fmi3Status)cs_set_state(CORE, "fmi3SetFMUState", FMUState);
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    BEGIN("fmi3FreeFMUState", MASK_FMUstate);
    return (fmi3Status)cs_free_state(CORE, "fmi3FreeFMUState", FMUState);
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    BEGIN("fmi3SerializedFMUStateSize", MASK_FMUstate);
    return (fmi3Status)cs_serialized_size(CORE, "fmi3SerializedFMUStateSize", FMUState, size);
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size) {
    BEGIN("fmi3SerializeFMUState", MASK_FMUstate);
    return (fmi3Status)cs_serialize(CORE, "fmi3SerializeFMUState", FMUState, serializedState, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState) {
    BEGIN("fmi3DeserializeFMUState", MASK_FMUstate);
    return (fmi3Status)cs_deserialize(CORE, "fmi3DeserializeFMUState", serializedState, size, FMUState);
}

/* ---------------------------------------------------------------- derivatives */

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
                                        const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                        size_t nSensitivity) {
    BEGIN("fmi3GetDirectionalDerivative", MASK_Derivative);
    return (fmi3Status)cs_directional(CORE, "fmi3GetDirectionalDerivative", unknowns, nUnknowns, knowns, nKnowns,
                                      seed, nSeed, sensitivity, nSensitivity);
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    BEGIN("fmi3GetAdjointDerivative", MASK_Derivative);
    return (fmi3Status)cs_adjoint(CORE, "fmi3GetAdjointDerivative", unknowns, nUnknowns, knowns, nKnowns, seed,
                                  nSeed, sensitivity, nSensitivity);
}

/* ---------------------------------------------------------------- configuration, clocks, events (none) */

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    REFUSE("fmi3EnterConfigurationMode", PH_ANY, "this FMU has no structural parameters.");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    REFUSE("fmi3ExitConfigurationMode", PH_ANY, "this FMU has no structural parameters.");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[]) {
    REFUSE("fmi3GetIntervalDecimal", PH_ANY, NO_CLOCKS);
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    REFUSE("fmi3GetIntervalFraction", PH_ANY, NO_CLOCKS);
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Float64 shifts[]) {
    REFUSE("fmi3GetShiftDecimal", PH_ANY, NO_CLOCKS);
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    REFUSE("fmi3GetShiftFraction", PH_ANY, NO_CLOCKS);
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3Float64 intervals[]) {
    REFUSE("fmi3SetIntervalDecimal", PH_ANY, NO_CLOCKS);
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[]) {
    REFUSE("fmi3SetIntervalFraction", PH_ANY, NO_CLOCKS);
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Float64 shifts[]) {
    REFUSE("fmi3SetShiftDecimal", PH_ANY, NO_CLOCKS);
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const fmi3UInt64 counters[],
                                const fmi3UInt64 resolutions[]) {
    REFUSE("fmi3SetShiftFraction", PH_ANY, NO_CLOCKS);
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    REFUSE("fmi3EvaluateDiscreteStates", PH_ANY, NO_EVENT_MODE);
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    REFUSE("fmi3UpdateDiscreteStates", PH_ANY, NO_EVENT_MODE);
}

/* ---------------------------------------------------------------- model exchange (not supported) */

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    REFUSE("fmi3EnterContinuousTimeMode", PH_ANY, CS_ONLY);
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    REFUSE("fmi3CompletedIntegratorStep", PH_ANY, CS_ONLY);
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    REFUSE("fmi3SetTime", PH_ANY, CS_ONLY);
}

#define NOT_ME_VECTOR(fname, qualifier)                                                   \
    fmi3Status fname(fmi3Instance instance, qualifier fmi3Float64 v[], size_t n) {        \
        REFUSE(#fname, PH_ANY, CS_ONLY); \
    }

NOT_ME_VECTOR(fmi3SetContinuousStates, const)
NOT_ME_VECTOR(fmi3GetContinuousStateDerivatives, )
NOT_ME_VECTOR(fmi3GetEventIndicators, )
NOT_ME_VECTOR(fmi3GetContinuousStates, )
NOT_ME_VECTOR(fmi3GetNominalsOfContinuousStates, )

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    REFUSE("fmi3GetNumberOfEventIndicators", PH_ANY, CS_ONLY);
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
    REFUSE("fmi3GetNumberOfContinuousStates", PH_ANY, CS_ONLY);
}

/* ---------------------------------------------------------------- co-simulation */

fmi3Status fmi3EnterStepMode(fmi3Instance instance) { REFUSE("fmi3EnterStepMode", PH_ANY, NO_EVENT_MODE); }

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues) {
    REFUSE("fmi3GetOutputDerivatives", PH_ANY, "maxOutputDerivativeOrder is 0.");
}

/* Never returns early and never asks for event handling or termination; lastSuccessfulTime is the FMU time
 * after the call (unchanged when the step is refused). */
fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime) {
    CsStatus status;
    BEGIN("fmi3DoStep", MASK_DoStep);
    if (!eventHandlingNeeded || !terminateSimulation || !earlyReturn || !lastSuccessfulTime) {
        cs_log(CORE, CS_ERROR, "fmi3DoStep: an output argument (eventHandlingNeeded, terminateSimulation, "
                               "earlyReturn, lastSuccessfulTime) is NULL.");
        return fmi3Error;
    }
    status = cs_do_step(CORE, "fmi3DoStep", currentCommunicationPoint, communicationStepSize);
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = cs_time(CORE);
    return (fmi3Status)status;
}

/* ---------------------------------------------------------------- scheduled execution (not supported) */

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    REFUSE("fmi3ActivateModelPartition", PH_ANY, CS_ONLY);
}
