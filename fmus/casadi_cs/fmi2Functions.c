/* Generic FMI 2.0 Co-Simulation wrapper around a CasADi-generated discrete-time step function.
 *
 * Everything model-specific comes from config.h and model.c (generated from a variables table); every policy
 * (call sequence, range checks, stepping, FMU states, derivatives) lives in cs_core.c, shared with the
 * FMI 3.0 wrapper. This file maps the fmi2 API onto it: scalar value references (vr = MODEL_VARIABLES
 * index), fmi2Integer/fmi2Boolean as int, the memory and logger callbacks, the GUID, fmi2SetupExperiment,
 * the status functions, and Model Exchange functions exported but refused. All data live in one
 * heap-allocated instance; there are no mutable globals, so several instances in one process are independent.
 */
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "cs_core.h"

typedef struct {
    CsCore core; /* first: an fmi2Component is also a CsCore * */
    fmi2CallbackFunctions cb;
    char *name;
} Instance;

static void emit(const CsCore *core, CsStatus status, const char *category, const char *message) {
    const Instance *I = (const Instance *)core->host;
    if (I->cb.logger) I->cb.logger(I->cb.componentEnvironment, I->name, (fmi2Status)status, category, message);
}

static const CsApi API = {
    {"Instantiated", "InitializationMode", "StepComplete", "StepFailed", "Terminated", "Error"},
    "an input or parameter with a value fmi2Set* would refuse",
    0,
    emit,
};

#define BEGIN(fname, mask)                                     \
    Instance *I = (Instance *)c;                               \
    if (!I || !cs_allowed(&I->core, fname, mask)) return fmi2Error

#define CORE (&I->core)

/* ---------------------------------------------------------------- common functions */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    BEGIN("fmi2SetDebugLogging", MASK_SetDebugLogging);
    return (fmi2Status)cs_set_debug_logging(CORE, "fmi2SetDebugLogging", loggingOn, nCategories, categories);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Instance tmp, *I;
    size_t n;
    void *(*alloc)(size_t, size_t);
    void (*release)(void *);
    (void)fmuResourceLocation;
    (void)visible;
    if (!functions) return NULL;
    alloc = functions->allocateMemory ? functions->allocateMemory : calloc;
    release = functions->freeMemory ? functions->freeMemory : free;
    memset(&tmp, 0, sizeof tmp);
    tmp.cb = *functions;
    tmp.name = (char *)(instanceName ? instanceName : "?");
    cs_init(&tmp.core, &API, &tmp, alloc, release, 0);
    if (!instanceName || !instanceName[0]) {
        cs_log(&tmp.core, CS_ERROR, "fmi2Instantiate: missing instance name.");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        cs_log(&tmp.core, CS_ERROR, "fmi2Instantiate: this FMU supports Co-Simulation only.");
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, MODEL_GUID) != 0) {
        cs_log(&tmp.core, CS_ERROR, "fmi2Instantiate: GUID %s does not match %s.", fmuGUID ? fmuGUID : "(null)",
               MODEL_GUID);
        return NULL;
    }
    I = (Instance *)alloc(1, sizeof(Instance));
    n = strlen(instanceName) + 1;
    if (I) {
        memset(I, 0, sizeof *I);
        I->name = (char *)alloc(n, 1);
    }
    if (!I || !I->name) {
        if (I) release(I);
        cs_log(&tmp.core, CS_ERROR, "fmi2Instantiate: out of memory.");
        return NULL;
    }
    memcpy(I->name, instanceName, n);
    I->cb = *functions;
    cs_init(CORE, &API, I, alloc, release, loggingOn);
    cs_log(CORE, CS_OK, "fmi2Instantiate: %s (%s)", MODEL_IDENTIFIER_STR, MODEL_GUID);
    return I;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *I = (Instance *)c;
    void (*release)(void *);
    if (!I) return;
    cs_log(CORE, CS_OK, "fmi2FreeInstance");
    release = I->core.release;
    release(I->name);
    release(I);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    BEGIN("fmi2SetupExperiment", PH_INSTANTIATED);
    return (fmi2Status)cs_setup(CORE, "fmi2SetupExperiment", toleranceDefined, tolerance, startTime, stopTimeDefined,
                                stopTime);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    BEGIN("fmi2EnterInitializationMode", MASK_EnterInitializationMode);
    return (fmi2Status)cs_enter_initialization(CORE);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    BEGIN("fmi2ExitInitializationMode", MASK_ExitInitializationMode);
    return (fmi2Status)cs_exit_initialization(CORE, "fmi2ExitInitializationMode");
}

fmi2Status fmi2Terminate(fmi2Component c) {
    BEGIN("fmi2Terminate", MASK_Terminate);
    return (fmi2Status)cs_terminate(CORE);
}

fmi2Status fmi2Reset(fmi2Component c) {
    BEGIN("fmi2Reset", MASK_Reset);
    return (fmi2Status)cs_reset(CORE);
}

/* ---------------------------------------------------------------- variable access */

#define GETTER(fname, ctype, type, rep)                                                                 \
    fmi2Status fname(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, ctype value[]) {       \
        BEGIN(#fname, MASK_Get);                                                                        \
        return (fmi2Status)cs_get(CORE, #fname, vr, nvr, value, nvr, type, rep);                        \
    }

#define SETTER(fname, ctype, type, rep)                                                                 \
    fmi2Status fname(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const ctype value[]) { \
        BEGIN(#fname, MASK_Set);                                                                        \
        return (fmi2Status)cs_set(CORE, #fname, vr, nvr, value, nvr, type, rep);                        \
    }

GETTER(fmi2GetReal, fmi2Real, VT_REAL, REP_DOUBLE)
GETTER(fmi2GetInteger, fmi2Integer, VT_INTEGER, REP_INT)
GETTER(fmi2GetBoolean, fmi2Boolean, VT_BOOLEAN, REP_INT)
SETTER(fmi2SetReal, fmi2Real, VT_REAL, REP_DOUBLE)
SETTER(fmi2SetInteger, fmi2Integer, VT_INTEGER, REP_INT)
SETTER(fmi2SetBoolean, fmi2Boolean, VT_BOOLEAN, REP_INT)

typedef char fmi2_integer_is_int[sizeof(fmi2Integer) == sizeof(int) && sizeof(fmi2Boolean) == sizeof(int) ? 1 : -1];

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    BEGIN("fmi2GetString", MASK_Get);
    (void)vr;
    (void)value;
    if (nvr == 0) return fmi2OK;
    cs_log(CORE, CS_ERROR, "fmi2GetString: this FMU has no String variables.");
    return fmi2Error;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    BEGIN("fmi2SetString", MASK_Set);
    (void)vr;
    (void)value;
    if (nvr == 0) return fmi2OK;
    cs_log(CORE, CS_ERROR, "fmi2SetString: this FMU has no String variables.");
    return fmi2Error;
}

/* ---------------------------------------------------------------- FMU state */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    BEGIN("fmi2GetFMUstate", MASK_FMUstate);
    return (fmi2Status)cs_get_state(CORE, "fmi2GetFMUstate", FMUstate);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    BEGIN("fmi2SetFMUstate", MASK_FMUstate);
    return (fmi2Status)cs_set_state(CORE, "fmi2SetFMUstate", FMUstate);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    BEGIN("fmi2FreeFMUstate", MASK_FMUstate);
    return (fmi2Status)cs_free_state(CORE, "fmi2FreeFMUstate", FMUstate);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    BEGIN("fmi2SerializedFMUstateSize", MASK_FMUstate);
    return (fmi2Status)cs_serialized_size(CORE, "fmi2SerializedFMUstateSize", FMUstate, size);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size) {
    BEGIN("fmi2SerializeFMUstate", MASK_FMUstate);
    return (fmi2Status)cs_serialize(CORE, "fmi2SerializeFMUstate", FMUstate, (unsigned char *)serializedState,
                                    size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    BEGIN("fmi2DeSerializeFMUstate", MASK_FMUstate);
    return (fmi2Status)cs_deserialize(CORE, "fmi2DeSerializeFMUstate", (const unsigned char *)serializedState, size,
                                      FMUstate);
}

/* ---------------------------------------------------------------- directional derivatives */

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    BEGIN("fmi2GetDirectionalDerivative", MASK_Derivative);
    return (fmi2Status)cs_directional(CORE, "fmi2GetDirectionalDerivative", vUnknown_ref, nUnknown, vKnown_ref,
                                      nKnown, dvKnown, nKnown, dvUnknown, nUnknown);
}

/* ---------------------------------------------------------------- co-simulation */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    BEGIN("fmi2SetRealInputDerivatives", PH_ANY);
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    cs_log(CORE, CS_ERROR, "fmi2SetRealInputDerivatives: canInterpolateInputs is false.");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    BEGIN("fmi2GetRealOutputDerivatives", PH_ANY);
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    cs_log(CORE, CS_ERROR, "fmi2GetRealOutputDerivatives: maxOutputDerivativeOrder is 0.");
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentCommunicationPoint) {
    BEGIN("fmi2DoStep", MASK_DoStep);
    (void)noSetFMUStatePriorToCurrentCommunicationPoint;
    return (fmi2Status)cs_do_step(CORE, "fmi2DoStep", currentCommunicationPoint, communicationStepSize);
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    BEGIN("fmi2CancelStep", PH_ANY);
    cs_log(CORE, CS_ERROR, "fmi2CancelStep: fmi2DoStep never runs asynchronously.");
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    BEGIN("fmi2GetStatus", MASK_Status);
    (void)s;
    (void)value;
    cs_log(CORE, CS_DISCARD, "fmi2GetStatus: no status information (fmi2DoStep never returns fmi2Pending).");
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    BEGIN("fmi2GetRealStatus", MASK_Status);
    if (!value) {
        cs_log(CORE, CS_ERROR, "fmi2GetRealStatus: argument value is NULL.");
        return fmi2Error;
    }
    if (s == fmi2LastSuccessfulTime) {
        *value = cs_time(CORE);
        return fmi2OK;
    }
    cs_log(CORE, CS_DISCARD, "fmi2GetRealStatus: only fmi2LastSuccessfulTime is available.");
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    BEGIN("fmi2GetIntegerStatus", MASK_Status);
    (void)s;
    (void)value;
    cs_log(CORE, CS_DISCARD, "fmi2GetIntegerStatus: no Integer status is defined.");
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    BEGIN("fmi2GetBooleanStatus", MASK_Status);
    if (!value) {
        cs_log(CORE, CS_ERROR, "fmi2GetBooleanStatus: argument value is NULL.");
        return fmi2Error;
    }
    if (s == fmi2Terminated) {
        *value = fmi2False;
        return fmi2OK;
    }
    cs_log(CORE, CS_DISCARD, "fmi2GetBooleanStatus: only fmi2Terminated is available.");
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    BEGIN("fmi2GetStringStatus", MASK_Status);
    (void)s;
    (void)value;
    cs_log(CORE, CS_DISCARD, "fmi2GetStringStatus: no String status is available.");
    return fmi2Discard;
}

/* ---------------------------------------------------------------- model exchange (not supported) */

#define NOT_ME(fname)                                                                \
    BEGIN(fname, PH_ANY);                                                            \
    cs_log(CORE, CS_ERROR, "%s: this FMU supports Co-Simulation only.", fname);      \
    return fmi2Error

fmi2Status fmi2EnterEventMode(fmi2Component c) { NOT_ME("fmi2EnterEventMode"); }

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *eventInfo) {
    (void)eventInfo;
    NOT_ME("fmi2NewDiscreteStates");
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { NOT_ME("fmi2EnterContinuousTimeMode"); }

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    (void)enterEventMode;
    (void)terminateSimulation;
    NOT_ME("fmi2CompletedIntegratorStep");
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    (void)time;
    NOT_ME("fmi2SetTime");
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    (void)x;
    (void)nx;
    NOT_ME("fmi2SetContinuousStates");
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    (void)derivatives;
    (void)nx;
    NOT_ME("fmi2GetDerivatives");
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    (void)eventIndicators;
    (void)ni;
    NOT_ME("fmi2GetEventIndicators");
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    (void)x;
    (void)nx;
    NOT_ME("fmi2GetContinuousStates");
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    (void)x_nominal;
    (void)nx;
    NOT_ME("fmi2GetNominalsOfContinuousStates");
}
