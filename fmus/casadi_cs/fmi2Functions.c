/* Generic FMI 2.0 Co-Simulation wrapper around a CasADi-generated discrete-time step function.
 *
 * Everything model-specific comes from config.h and model.c (generated from a variables table); this file
 * holds only FMI plumbing: a call-sequence state machine, value access with range checks, stepping,
 * FMU state handling and directional derivatives. All data live in one heap-allocated instance; there are
 * no mutable globals, so several instances in one process are independent.
 *
 * Semantics (see also modules/quadturn/fmu/build.py):
 * - fmi2ExitInitializationMode: x = init(p); outputs y = step(x, u, p).y, x_next not committed.
 * - fmi2DoStep(t, h): the model samples at t0 + k*MODEL_DT. The step runs every pending substep so that
 *   after it floor((t + h - t0) / MODEL_DT + 1e-6) substeps have run in total; a step that is not a whole
 *   multiple of MODEL_DT carries its remainder into the next one (time stays exact, no drift), a step
 *   shorter than MODEL_DT may run no substep and hold the outputs.
 * - Outputs are always step(x_prev, u, p).y where x_prev is the state before the last substep (x0 after
 *   initialisation) and u, p the current values: setting an input or a tunable parameter recomputes them
 *   lazily. fmi2GetDirectionalDerivative differentiates exactly this function at exactly this point.
 * - NaN, inf or out-of-[min, max] values: fmi2Discard, logged, instance unchanged (the whole call is
 *   rejected). Illegal call sequences, unknown value references, type mismatches, setting an output or a
 *   fixed parameter after initialisation: fmi2Error, logged, instance unchanged.
 * - Times are compared to TIME_TOL = STEP_SLACK * MODEL_DT. A time (start, stop, end of a step) is usable
 *   only while doubles near it are at most TIME_TOL / 4 apart, so that the few roundings of the master's
 *   and the FMU's time arithmetic cannot change a substep count; otherwise the call is refused (fmi2Error,
 *   logged, instance unchanged). This also keeps every substep count below 2^53 * STEP_SLACK / 4.
 * - FMU states belong to the instance that made them (fmi2SerializeFMUstate moves them between
 *   instances). A serialized state carries a header (magic, version, body size, GUID), the SimState and an
 *   FNV-1a 64 checksum of all that; fmi2DeSerializeFMUstate and fmi2SetFMUstate accept only a state that
 *   this FMU could have reached (see state_problem), and leave the instance unchanged otherwise.
 */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "config.h"
#include "model.h"

#define NX MODEL_DIM(MODEL_NX)
#define NU MODEL_DIM(MODEL_NU)
#define NP MODEL_DIM(MODEL_NP)
#define NY MODEL_DIM(MODEL_NY)

typedef enum {
    PH_INSTANTIATED = 1 << 0,
    PH_INIT = 1 << 1,
    PH_STEP = 1 << 2,
    PH_STEP_FAILED = 1 << 3,
    PH_TERMINATED = 1 << 4,
    PH_ERROR = 1 << 5
} Phase;

#define PH_ANY (PH_INSTANTIATED | PH_INIT | PH_STEP | PH_STEP_FAILED | PH_TERMINATED | PH_ERROR)
#define PH_INITIALIZED (PH_STEP | PH_STEP_FAILED | PH_TERMINATED | PH_ERROR)

#define MASK_SetDebugLogging PH_ANY
#define MASK_SetupExperiment PH_INSTANTIATED
#define MASK_EnterInitializationMode PH_INSTANTIATED
#define MASK_ExitInitializationMode PH_INIT
#define MASK_Terminate (PH_STEP | PH_STEP_FAILED)
#define MASK_Reset PH_ANY
#define MASK_Get (PH_INIT | PH_INITIALIZED)
#define MASK_Set (PH_INSTANTIATED | PH_INIT | PH_STEP)
#define MASK_FMUstate PH_ANY
#define MASK_DirectionalDerivative (PH_INIT | PH_STEP | PH_STEP_FAILED | PH_TERMINATED)
#define MASK_DoStep PH_STEP
#define MASK_Status (PH_STEP | PH_STEP_FAILED | PH_TERMINATED)

#define SNAPSHOT_MAGIC 0x51544653u /* "QTFS" */
#define SNAPSHOT_VERSION 2u        /* 2: FNV-1a 64 checksum after the body */
#define STEP_SLACK 1e-6            /* fraction of MODEL_DT tolerated when counting substeps and comparing times */
#define TIME_TOL (STEP_SLACK * MODEL_DT)
#define MAX_SUBSTEPS ((long long)(0x1p53 * STEP_SLACK / 4) + 1) /* bound implied by time_resolved */

/* Everything that defines where a simulation is: copied by get/set FMU state and serialized. */
typedef struct {
    int phase;
    int dirty; /* outputs must be recomputed from x_prev, u, p */
    double t_start, time;
    long long n_steps; /* substeps run since initialization */
    double x[NX], x_prev[NX], u[NU], p[NP], y[NY];
} SimState;

/* SimState has no padding, so its bytes (and a serialized state) are fully determined by its fields. */
#define SIMSTATE_FIELD_BYTES \
    (2 * sizeof(int) + 2 * sizeof(double) + sizeof(long long) + sizeof(double) * (2 * NX + NU + NP + NY))
typedef char SimState_has_no_padding[sizeof(SimState) == SIMSTATE_FIELD_BYTES ? 1 : -1];

typedef struct Instance Instance;

typedef struct {
    unsigned int magic;
    const Instance *owner;
    SimState s;
} Snapshot;

typedef struct {
    uint32_t magic, version, size;
    char guid[64];
} SerialHeader;

/* Serialized state: SerialHeader, SimState, FNV-1a 64 of both. */
#define SERIAL_SIZE (sizeof(SerialHeader) + sizeof(SimState) + sizeof(uint64_t))

struct Instance {
    fmi2CallbackFunctions cb;
    char *name;
    int logging_on;
    int log_calls;
    SimState s;
    ModelWork work;
};

/* ---------------------------------------------------------------- logging and state machine */

static const char *phase_name(int phase) {
    switch (phase) {
    case PH_INSTANTIATED: return "Instantiated";
    case PH_INIT: return "InitializationMode";
    case PH_STEP: return "StepComplete";
    case PH_STEP_FAILED: return "StepFailed";
    case PH_TERMINATED: return "Terminated";
    case PH_ERROR: return "Error";
    default: return "Unknown";
    }
}

/* Errors and discards are always logged; other messages only with debug logging and logCalls on. */
static void log_msg(const Instance *I, fmi2Status status, const char *fmt, ...) {
    char buf[512];
    const char *category;
    size_t i;
    va_list ap;
    if (!I || !I->cb.logger) return;
    if (status == fmi2OK && !(I->logging_on && I->log_calls)) return;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    for (i = 0; buf[i]; i++)
        if (buf[i] == '%') buf[i] = '#'; /* the message is used as a format string by some importers */
    category = status == fmi2Error ? "logStatusError" : status == fmi2Discard ? "logStatusDiscard" : "logCalls";
    I->cb.logger(I->cb.componentEnvironment, I->name, status, category, buf);
}

static int allowed(const Instance *I, const char *fname, int mask) {
    if (!I) return 0;
    if (!(I->s.phase & mask)) {
        log_msg(I, fmi2Error, "%s: not allowed in state %s.", fname, phase_name(I->s.phase));
        return 0;
    }
    log_msg(I, fmi2OK, "%s", fname);
    return 1;
}

#define BEGIN(fname, mask)                                  \
    Instance *I = (Instance *)c;                            \
    if (!allowed(I, fname, mask)) return fmi2Error

#define REQUIRE(ptr, fname)                                                 \
    do {                                                                    \
        if (!(ptr)) {                                                       \
            log_msg(I, fmi2Error, "%s: argument %s is NULL.", fname, #ptr); \
            return fmi2Error;                                               \
        }                                                                   \
    } while (0)

static void *mem_alloc(const Instance *I, const fmi2CallbackFunctions *cb, size_t n, size_t size) {
    (void)I;
    return cb->allocateMemory ? cb->allocateMemory(n, size) : calloc(n, size);
}

static void mem_free(const fmi2CallbackFunctions *cb, void *ptr) {
    if (!ptr) return;
    if (cb->freeMemory) cb->freeMemory(ptr);
    else free(ptr);
}

/* ---------------------------------------------------------------- model evaluation */

static int all_finite(const double *v, int n) {
    int i;
    for (i = 0; i < n; i++)
        if (!isfinite(v[i])) return 0;
    return 1;
}

/* A value fmi2Set* accepts for v: finite, in [min, max], integral for an Integer, 0 or 1 for a Boolean. */
static int value_ok(const ModelVariable *v, double val) {
    if (!isfinite(val) || val < v->min || val > v->max) return 0;
    if (v->type == VT_INTEGER) return val == floor(val);
    if (v->type == VT_BOOLEAN) return val == 0.0 || val == 1.0;
    return 1;
}

/* Distance from |t| to the next larger double (NaN or inf for a non-finite t). */
static double spacing(double t) {
    double a = fabs(t);
    return nextafter(a, INFINITY) - a;
}

/* Doubles are at most TIME_TOL / 4 apart (see the header comment) exactly below this limit, since those in
 * [2^e, 2^(e+1)) are 2^(e-52) apart. It is at most 2^53 * TIME_TOL / 4, hence MAX_SUBSTEPS. */
static double time_limit(void) { return ldexp(1.0, ilogb(TIME_TOL / 4) + 53); }

/* Whether times near t are resolved well enough to count substeps; false for NaN and inf. */
static int time_resolved(double t) { return fabs(t) < time_limit(); }

/* time_resolved with a log line naming the refused time. */
static int time_usable(const Instance *I, const char *fname, const char *what, double t) {
    if (!isfinite(t)) log_msg(I, fmi2Error, "%s: %s = %g is not finite.", fname, what, t);
    else if (!time_resolved(t))
        log_msg(I, fmi2Error,
                "%s: %s = %.17g cannot be represented: doubles there are %g apart, more than a quarter of the time "
                "tolerance %g (%g * the sample time %g); usable times are below %.17g in magnitude.",
                fname, what, t, spacing(t), TIME_TOL, STEP_SLACK, MODEL_DT, time_limit());
    else return 1;
    return 0;
}

/* Substeps that have run in total once the FMU time is t (t and t - t_start must be time_resolved). */
static long long substeps_until(const SimState *s, double t) {
    return (long long)floor((t - s->t_start) / MODEL_DT + STEP_SLACK);
}

static int known_phase(int phase) { return phase > 0 && (phase & PH_ANY) == phase && !(phase & (phase - 1)); }

/* Why s is not a state this FMU can reach, or NULL if it is one. */
static const char *state_problem(const SimState *s) {
    int i;
    if (!known_phase(s->phase)) return "unknown phase";
    if (s->dirty != 0 && s->dirty != 1) return "invalid output flag";
    if (!time_resolved(s->t_start) || !time_resolved(s->time) || !time_resolved(s->time - s->t_start))
        return "start time or time not finite or not representable";
    if (s->phase & (PH_INSTANTIATED | PH_INIT)) {
        if (s->n_steps != 0 || s->time != s->t_start) return "time or substep count set before initialization";
    } else if (!(s->time >= s->t_start)) return "time before the start time";
    else if (s->phase == PH_ERROR) {
        if (s->n_steps < substeps_until(s, s->time) || s->n_steps > MAX_SUBSTEPS)
            return "substep count inconsistent with the time";
    } else if (s->n_steps != substeps_until(s, s->time)) return "substep count inconsistent with the time";
    if (!all_finite(s->x, NX) || !all_finite(s->x_prev, NX) || !all_finite(s->y, NY))
        return "non-finite state or outputs";
    for (i = 0; i < MODEL_N_VARS; i++) {
        const ModelVariable *v = &MODEL_VARIABLES[i];
        const double val = v->kind == VK_INPUT ? s->u[v->index] : v->kind == VK_PARAMETER ? s->p[v->index] : 0.0;
        if (v->kind != VK_OUTPUT && val != v->start && !value_ok(v, val))
            return "an input or parameter with a value fmi2Set* would refuse";
    }
    return NULL;
}

static void load_start_values(SimState *s) {
    int i;
    memset(s, 0, sizeof *s);
    for (i = 0; i < MODEL_N_VARS; i++) {
        const ModelVariable *v = &MODEL_VARIABLES[i];
        if (v->kind == VK_INPUT) s->u[v->index] = v->start;
        else if (v->kind == VK_PARAMETER) s->p[v->index] = v->start;
    }
}

/* Bring the outputs up to date: in initialization mode also x = x_prev = init(p). */
static fmi2Status refresh(Instance *I, const char *fname) {
    double x_next[NX];
    SimState *s = &I->s;
    if (!s->dirty || !(s->phase & (PH_INIT | PH_STEP))) return fmi2OK;
    if (s->phase == PH_INIT) {
        if (model_init(&I->work, s->p, s->x) != 0 || !all_finite(s->x, MODEL_NX)) {
            log_msg(I, fmi2Error, "%s: the init function failed or gave a non-finite state.", fname);
            return fmi2Error;
        }
        memcpy(s->x_prev, s->x, sizeof s->x);
    }
    if (model_step(&I->work, s->x_prev, s->u, s->p, x_next, s->y) != 0 || !all_finite(s->y, MODEL_NY)) {
        log_msg(I, fmi2Error, "%s: the step function failed or gave non-finite outputs.", fname);
        return fmi2Error;
    }
    s->dirty = 0;
    return fmi2OK;
}

/* ---------------------------------------------------------------- variable access */

static const ModelVariable *lookup(const Instance *I, const char *fname, fmi2ValueReference vr, VariableType type) {
    static const char *type_names[] = {"Real", "Integer", "Boolean"};
    const ModelVariable *v;
    if (vr >= (fmi2ValueReference)MODEL_N_VARS) {
        log_msg(I, fmi2Error, "%s: unknown value reference %u.", fname, (unsigned)vr);
        return NULL;
    }
    v = &MODEL_VARIABLES[vr];
    if (v->type != type) {
        log_msg(I, fmi2Error, "%s: variable %s (vr %u) is of type %s, not %s.", fname, v->name, (unsigned)vr,
                type_names[v->type], type_names[type]);
        return NULL;
    }
    return v;
}

static double *slot(SimState *s, const ModelVariable *v) {
    return v->kind == VK_INPUT ? &s->u[v->index] : v->kind == VK_PARAMETER ? &s->p[v->index] : &s->y[v->index];
}

static double value_at(VariableType type, const void *values, size_t i) {
    if (type == VT_REAL) return ((const fmi2Real *)values)[i];
    if (type == VT_INTEGER) return (double)((const fmi2Integer *)values)[i];
    return ((const fmi2Boolean *)values)[i] ? 1.0 : 0.0;
}

/* Validate the whole call first, then commit: a rejected call leaves the instance unchanged. */
static fmi2Status set_values(Instance *I, const char *fname, const fmi2ValueReference vr[], size_t nvr,
                             const void *values, VariableType type) {
    size_t i;
    fmi2Status status = fmi2OK;
    if (nvr == 0) return fmi2OK;
    REQUIRE(vr, fname);
    REQUIRE(values, fname);
    for (i = 0; i < nvr; i++) {
        const ModelVariable *v = lookup(I, fname, vr[i], type);
        double val;
        if (!v) return fmi2Error;
        if (v->kind == VK_OUTPUT) {
            log_msg(I, fmi2Error, "%s: %s is an output and cannot be set.", fname, v->name);
            return fmi2Error;
        }
        if (I->s.phase == PH_STEP && v->kind == VK_PARAMETER && !v->tunable) {
            log_msg(I, fmi2Error, "%s: %s is a fixed parameter; it cannot be set after initialization.", fname,
                    v->name);
            return fmi2Error;
        }
        val = value_at(type, values, i);
        if (!value_ok(v, val)) {
            log_msg(I, fmi2Discard, "%s: rejected %s = %.17g (must be finite and in [%.17g, %.17g]).", fname,
                    v->name, val, v->min, v->max);
            status = fmi2Discard;
        }
    }
    if (status != fmi2OK) return status;
    for (i = 0; i < nvr; i++) *slot(&I->s, &MODEL_VARIABLES[vr[i]]) = value_at(type, values, i);
    I->s.dirty = 1;
    return fmi2OK;
}

static fmi2Status get_values(Instance *I, const char *fname, const fmi2ValueReference vr[], size_t nvr,
                             void *values, VariableType type) {
    size_t i;
    fmi2Status status;
    if (nvr == 0) return fmi2OK;
    REQUIRE(vr, fname);
    REQUIRE(values, fname);
    for (i = 0; i < nvr; i++)
        if (!lookup(I, fname, vr[i], type)) return fmi2Error;
    status = refresh(I, fname);
    if (status != fmi2OK) return status;
    for (i = 0; i < nvr; i++) {
        double val = *slot(&I->s, &MODEL_VARIABLES[vr[i]]);
        if (type == VT_REAL) ((fmi2Real *)values)[i] = val;
        else if (type == VT_INTEGER) ((fmi2Integer *)values)[i] = (fmi2Integer)lround(val);
        else ((fmi2Boolean *)values)[i] = val != 0.0 ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

/* ---------------------------------------------------------------- common functions */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    size_t i;
    BEGIN("fmi2SetDebugLogging", MASK_SetDebugLogging);
    if (nCategories > 0) REQUIRE(categories, "fmi2SetDebugLogging");
    I->logging_on = loggingOn ? 1 : 0;
    if (nCategories == 0) {
        I->log_calls = I->logging_on;
        return fmi2OK;
    }
    for (i = 0; i < nCategories; i++) {
        const char *cat = categories[i];
        if (cat && strcmp(cat, "logCalls") == 0) I->log_calls = I->logging_on;
        else if (!cat || (strcmp(cat, "logStatusError") != 0 && strcmp(cat, "logStatusDiscard") != 0)) {
            log_msg(I, fmi2Error, "fmi2SetDebugLogging: unknown log category %s.", cat ? cat : "(null)");
            return fmi2Error;
        }
    }
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Instance tmp, *I;
    size_t n;
    (void)fmuResourceLocation;
    (void)visible;
    if (!functions) return NULL;
    memset(&tmp, 0, sizeof tmp);
    tmp.cb = *functions;
    tmp.name = (char *)(instanceName ? instanceName : "?");
    if (!instanceName || !instanceName[0]) {
        log_msg(&tmp, fmi2Error, "fmi2Instantiate: missing instance name.");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        log_msg(&tmp, fmi2Error, "fmi2Instantiate: this FMU supports Co-Simulation only.");
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, MODEL_GUID) != 0) {
        log_msg(&tmp, fmi2Error, "fmi2Instantiate: GUID %s does not match %s.", fmuGUID ? fmuGUID : "(null)",
                MODEL_GUID);
        return NULL;
    }
    I = (Instance *)mem_alloc(NULL, functions, 1, sizeof(Instance));
    n = strlen(instanceName) + 1;
    if (I) {
        memset(I, 0, sizeof *I);
        I->name = (char *)mem_alloc(NULL, functions, n, 1);
    }
    if (!I || !I->name) {
        if (I) mem_free(functions, I);
        log_msg(&tmp, fmi2Error, "fmi2Instantiate: out of memory.");
        return NULL;
    }
    memcpy(I->name, instanceName, n);
    I->cb = *functions;
    I->logging_on = loggingOn ? 1 : 0;
    I->log_calls = I->logging_on;
    load_start_values(&I->s);
    I->s.phase = PH_INSTANTIATED;
    log_msg(I, fmi2OK, "fmi2Instantiate: %s (%s)", MODEL_IDENTIFIER_STR, MODEL_GUID);
    return I;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *I = (Instance *)c;
    fmi2CallbackFunctions cb;
    if (!I) return;
    log_msg(I, fmi2OK, "fmi2FreeInstance");
    cb = I->cb;
    mem_free(&cb, I->name);
    mem_free(&cb, I);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    static const char *fname = "fmi2SetupExperiment";
    BEGIN("fmi2SetupExperiment", MASK_SetupExperiment);
    if (toleranceDefined && !(tolerance > 0.0 && isfinite(tolerance))) {
        log_msg(I, fmi2Error, "%s: invalid tolerance %g (must be finite and > 0).", fname, tolerance);
        return fmi2Error;
    }
    if (!time_usable(I, fname, "startTime", startTime)) return fmi2Error;
    if (stopTimeDefined) {
        if (!time_usable(I, fname, "stopTime", stopTime) ||
            !time_usable(I, fname, "stopTime - startTime", stopTime - startTime))
            return fmi2Error;
        if (!(stopTime >= startTime)) {
            log_msg(I, fmi2Error, "%s: stopTime %.17g is before startTime %.17g.", fname, stopTime, startTime);
            return fmi2Error;
        }
    }
    I->s.t_start = startTime;
    I->s.time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    BEGIN("fmi2EnterInitializationMode", MASK_EnterInitializationMode);
    I->s.phase = PH_INIT;
    I->s.dirty = 1;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    fmi2Status status;
    BEGIN("fmi2ExitInitializationMode", MASK_ExitInitializationMode);
    I->s.dirty = 1;
    status = refresh(I, "fmi2ExitInitializationMode");
    if (status != fmi2OK) return status;
    I->s.n_steps = 0;
    I->s.phase = PH_STEP;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    BEGIN("fmi2Terminate", MASK_Terminate);
    I->s.phase = PH_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    BEGIN("fmi2Reset", MASK_Reset);
    load_start_values(&I->s);
    I->s.phase = PH_INSTANTIATED;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    BEGIN("fmi2GetReal", MASK_Get);
    return get_values(I, "fmi2GetReal", vr, nvr, value, VT_REAL);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    BEGIN("fmi2GetInteger", MASK_Get);
    return get_values(I, "fmi2GetInteger", vr, nvr, value, VT_INTEGER);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    BEGIN("fmi2GetBoolean", MASK_Get);
    return get_values(I, "fmi2GetBoolean", vr, nvr, value, VT_BOOLEAN);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    BEGIN("fmi2GetString", MASK_Get);
    (void)vr;
    (void)value;
    if (nvr == 0) return fmi2OK;
    log_msg(I, fmi2Error, "fmi2GetString: this FMU has no String variables.");
    return fmi2Error;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    BEGIN("fmi2SetReal", MASK_Set);
    return set_values(I, "fmi2SetReal", vr, nvr, value, VT_REAL);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    BEGIN("fmi2SetInteger", MASK_Set);
    return set_values(I, "fmi2SetInteger", vr, nvr, value, VT_INTEGER);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    BEGIN("fmi2SetBoolean", MASK_Set);
    return set_values(I, "fmi2SetBoolean", vr, nvr, value, VT_BOOLEAN);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    BEGIN("fmi2SetString", MASK_Set);
    (void)vr;
    (void)value;
    if (nvr == 0) return fmi2OK;
    log_msg(I, fmi2Error, "fmi2SetString: this FMU has no String variables.");
    return fmi2Error;
}

/* ---------------------------------------------------------------- FMU state */

/* Whether snap is a state made by this instance (reads only the Snapshot prefix shared by all FMUs built from
 * this wrapper, so a state of another such FMU is refused safely). */
static int own_state(const Instance *I, const char *fname, const Snapshot *snap) {
    if (snap->magic == SNAPSHOT_MAGIC && snap->owner == I) return 1;
    log_msg(I, fmi2Error,
            "%s: not a state of this instance (states move between instances through fmi2SerializeFMUstate).",
            fname);
    return 0;
}

/* FNV-1a 64 */
static uint64_t checksum(const unsigned char *data, size_t n) {
    uint64_t hash = 14695981039346656037u;
    size_t i;
    for (i = 0; i < n; i++) {
        hash ^= data[i];
        hash *= 1099511628211u;
    }
    return hash;
}

/* Store s in *FMUstate: a new FMU state if it is NULL, else the state of this instance it points to. */
static fmi2Status store_state(Instance *I, const char *fname, fmi2FMUstate *FMUstate, const SimState *s) {
    Snapshot *snap = (Snapshot *)*FMUstate;
    if (!snap) {
        snap = (Snapshot *)mem_alloc(I, &I->cb, 1, sizeof(Snapshot));
        if (!snap) {
            log_msg(I, fmi2Error, "%s: out of memory.", fname);
            return fmi2Error;
        }
    } else if (!own_state(I, fname, snap)) return fmi2Error;
    snap->magic = SNAPSHOT_MAGIC;
    snap->owner = I;
    snap->s = *s;
    *FMUstate = snap;
    return fmi2OK;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    BEGIN("fmi2GetFMUstate", MASK_FMUstate);
    REQUIRE(FMUstate, "fmi2GetFMUstate");
    return store_state(I, "fmi2GetFMUstate", FMUstate, &I->s);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    const Snapshot *snap = (const Snapshot *)FMUstate;
    const char *problem;
    BEGIN("fmi2SetFMUstate", MASK_FMUstate);
    REQUIRE(snap, "fmi2SetFMUstate");
    if (!own_state(I, "fmi2SetFMUstate", snap)) return fmi2Error;
    problem = state_problem(&snap->s);
    if (problem) {
        log_msg(I, fmi2Error, "fmi2SetFMUstate: invalid state (%s).", problem);
        return fmi2Error;
    }
    I->s = snap->s;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    Snapshot *snap;
    BEGIN("fmi2FreeFMUstate", MASK_FMUstate);
    REQUIRE(FMUstate, "fmi2FreeFMUstate");
    snap = (Snapshot *)*FMUstate;
    if (!snap) return fmi2OK;
    if (!own_state(I, "fmi2FreeFMUstate", snap)) return fmi2Error;
    snap->magic = 0;
    mem_free(&I->cb, snap);
    *FMUstate = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    BEGIN("fmi2SerializedFMUstateSize", MASK_FMUstate);
    REQUIRE(FMUstate, "fmi2SerializedFMUstateSize");
    REQUIRE(size, "fmi2SerializedFMUstateSize");
    if (!own_state(I, "fmi2SerializedFMUstateSize", (const Snapshot *)FMUstate)) return fmi2Error;
    *size = SERIAL_SIZE;
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size) {
    SerialHeader h;
    uint64_t sum;
    const Snapshot *snap = (const Snapshot *)FMUstate;
    unsigned char *out = (unsigned char *)serializedState;
    BEGIN("fmi2SerializeFMUstate", MASK_FMUstate);
    REQUIRE(snap, "fmi2SerializeFMUstate");
    REQUIRE(serializedState, "fmi2SerializeFMUstate");
    if (!own_state(I, "fmi2SerializeFMUstate", snap)) return fmi2Error;
    if (size < SERIAL_SIZE) {
        log_msg(I, fmi2Error, "fmi2SerializeFMUstate: buffer of %lu bytes, %lu needed.", (unsigned long)size,
                (unsigned long)SERIAL_SIZE);
        return fmi2Error;
    }
    memset(&h, 0, sizeof h);
    h.magic = SNAPSHOT_MAGIC;
    h.version = SNAPSHOT_VERSION;
    h.size = (uint32_t)sizeof(SimState);
    strncpy(h.guid, MODEL_GUID, sizeof h.guid - 1);
    memcpy(out, &h, sizeof h);
    memcpy(out + sizeof h, &snap->s, sizeof(SimState));
    sum = checksum(out, sizeof h + sizeof(SimState));
    memcpy(out + sizeof h + sizeof(SimState), &sum, sizeof sum);
    return fmi2OK;
}

/* Everything is checked before anything is stored: header, checksum, then the state itself. Like
 * fmi2GetFMUstate, a non-NULL *FMUstate of this instance is reused. */
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    static const char *fname = "fmi2DeSerializeFMUstate";
    SerialHeader h;
    SimState s;
    uint64_t sum;
    const char *problem;
    const unsigned char *in = (const unsigned char *)serializedState;
    BEGIN("fmi2DeSerializeFMUstate", MASK_FMUstate);
    REQUIRE(serializedState, fname);
    REQUIRE(FMUstate, fname);
    if (size != SERIAL_SIZE) {
        log_msg(I, fmi2Error, "%s: %lu bytes, expected %lu.", fname, (unsigned long)size,
                (unsigned long)SERIAL_SIZE);
        return fmi2Error;
    }
    memcpy(&h, in, sizeof h);
    if (h.magic != SNAPSHOT_MAGIC || h.version != SNAPSHOT_VERSION || h.size != sizeof(SimState) ||
        strncmp(h.guid, MODEL_GUID, sizeof h.guid) != 0) {
        log_msg(I, fmi2Error, "%s: not a serialized state of this FMU (magic, version, size or GUID).", fname);
        return fmi2Error;
    }
    memcpy(&sum, in + sizeof h + sizeof(SimState), sizeof sum);
    if (sum != checksum(in, sizeof h + sizeof(SimState))) {
        log_msg(I, fmi2Error, "%s: checksum mismatch, the serialized state is corrupted.", fname);
        return fmi2Error;
    }
    memcpy(&s, in + sizeof h, sizeof s);
    problem = state_problem(&s);
    if (problem) {
        log_msg(I, fmi2Error, "%s: invalid state (%s).", fname, problem);
        return fmi2Error;
    }
    return store_state(I, fname, FMUstate, &s);
}

/* ---------------------------------------------------------------- directional derivatives */

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    static const char *fname = "fmi2GetDirectionalDerivative";
    double du[NU], dp[NP], dy[NY];
    size_t i;
    fmi2Status status;
    BEGIN("fmi2GetDirectionalDerivative", MASK_DirectionalDerivative);
    if (nUnknown == 0) return fmi2OK;
    REQUIRE(vUnknown_ref, fname);
    REQUIRE(dvUnknown, fname);
    if (nKnown > 0) {
        REQUIRE(vKnown_ref, fname);
        REQUIRE(dvKnown, fname);
    }
    memset(du, 0, sizeof du);
    memset(dp, 0, sizeof dp);
    for (i = 0; i < nUnknown; i++) {
        const ModelVariable *v = lookup(I, fname, vUnknown_ref[i], VT_REAL);
        if (!v) return fmi2Error;
        if (v->kind != VK_OUTPUT) {
            log_msg(I, fmi2Error, "%s: unknown %s is not an output.", fname, v->name);
            return fmi2Error;
        }
    }
    for (i = 0; i < nKnown; i++) {
        const ModelVariable *v = lookup(I, fname, vKnown_ref[i], VT_REAL);
        if (!v) return fmi2Error;
        if (!isfinite(dvKnown[i])) {
            log_msg(I, fmi2Error, "%s: seed %g of %s is not finite.", fname, dvKnown[i], v->name);
            return fmi2Error;
        }
        if (v->kind == VK_INPUT) du[v->index] += dvKnown[i];
        else if (v->kind == VK_PARAMETER && v->tunable) dp[v->index] += dvKnown[i];
        else {
            log_msg(I, fmi2Error, "%s: known %s is neither an input nor a tunable parameter.", fname, v->name);
            return fmi2Error;
        }
    }
    status = refresh(I, fname);
    if (status != fmi2OK) return status;
    if (model_fwd(&I->work, I->s.x_prev, I->s.u, I->s.p, du, dp, dy) != 0 || !all_finite(dy, MODEL_NY)) {
        log_msg(I, fmi2Error, "%s: the derivative function failed or gave non-finite values.", fname);
        return fmi2Error;
    }
    for (i = 0; i < nUnknown; i++) dvUnknown[i] = dy[MODEL_VARIABLES[vUnknown_ref[i]].index];
    return fmi2OK;
}

/* ---------------------------------------------------------------- co-simulation */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    BEGIN("fmi2SetRealInputDerivatives", PH_ANY);
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    log_msg(I, fmi2Error, "fmi2SetRealInputDerivatives: canInterpolateInputs is false.");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    BEGIN("fmi2GetRealOutputDerivatives", PH_ANY);
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    log_msg(I, fmi2Error, "fmi2GetRealOutputDerivatives: maxOutputDerivativeOrder is 0.");
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentCommunicationPoint) {
    static const char *fname = "fmi2DoStep";
    SimState *s;
    double t = currentCommunicationPoint, h = communicationStepSize, end, x_next[NX], y_next[NY];
    long long target;
    BEGIN("fmi2DoStep", MASK_DoStep);
    (void)noSetFMUStatePriorToCurrentCommunicationPoint;
    s = &I->s;
    if (!(h > 0.0) || !isfinite(h) || !isfinite(t)) {
        log_msg(I, fmi2Error, "%s: invalid communication step size %g at t = %g.", fname, h, t);
        return fmi2Error;
    }
    if (fabs(t - s->time) > TIME_TOL) {
        log_msg(I, fmi2Error, "%s: currentCommunicationPoint %.17g differs from the FMU time %.17g by more than %g.",
                fname, t, s->time, TIME_TOL);
        return fmi2Error;
    }
    end = t + h;
    if (!time_usable(I, fname, "t + h", end) || !time_usable(I, fname, "t + h - startTime", end - s->t_start))
        return fmi2Error;
    if (!(end > s->time)) { /* also makes the substep count monotonic, as state_problem expects */
        log_msg(I, fmi2Error, "%s: step size %g does not advance the FMU time %.17g (doubles there are %g apart).",
                fname, h, s->time, spacing(s->time));
        return fmi2Error;
    }
    target = substeps_until(s, end);
    while (s->n_steps < target) {
        if (model_step(&I->work, s->x, s->u, s->p, x_next, y_next) != 0 || !all_finite(x_next, MODEL_NX) ||
            !all_finite(y_next, MODEL_NY)) {
            log_msg(I, fmi2Error, "%s: the step function failed or gave non-finite values at substep %lld.", fname,
                    s->n_steps);
            s->phase = PH_ERROR;
            return fmi2Error;
        }
        memcpy(s->x_prev, s->x, sizeof s->x);
        memcpy(s->x, x_next, sizeof s->x);
        memcpy(s->y, y_next, sizeof s->y);
        s->n_steps++;
        s->dirty = 0;
    }
    s->time = end;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    BEGIN("fmi2CancelStep", PH_ANY);
    log_msg(I, fmi2Error, "fmi2CancelStep: fmi2DoStep never runs asynchronously.");
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    BEGIN("fmi2GetStatus", MASK_Status);
    (void)s;
    (void)value;
    log_msg(I, fmi2Discard, "fmi2GetStatus: no status information (fmi2DoStep never returns fmi2Pending).");
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    BEGIN("fmi2GetRealStatus", MASK_Status);
    REQUIRE(value, "fmi2GetRealStatus");
    if (s == fmi2LastSuccessfulTime) {
        *value = I->s.time;
        return fmi2OK;
    }
    log_msg(I, fmi2Discard, "fmi2GetRealStatus: only fmi2LastSuccessfulTime is available.");
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    BEGIN("fmi2GetIntegerStatus", MASK_Status);
    (void)s;
    (void)value;
    log_msg(I, fmi2Discard, "fmi2GetIntegerStatus: no Integer status is defined.");
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    BEGIN("fmi2GetBooleanStatus", MASK_Status);
    REQUIRE(value, "fmi2GetBooleanStatus");
    if (s == fmi2Terminated) {
        *value = fmi2False;
        return fmi2OK;
    }
    log_msg(I, fmi2Discard, "fmi2GetBooleanStatus: only fmi2Terminated is available.");
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    BEGIN("fmi2GetStringStatus", MASK_Status);
    (void)s;
    (void)value;
    log_msg(I, fmi2Discard, "fmi2GetStringStatus: no String status is available.");
    return fmi2Discard;
}

/* ---------------------------------------------------------------- model exchange (not supported) */

#define NOT_ME(fname)                                                     \
    BEGIN(fname, PH_ANY);                                                 \
    log_msg(I, fmi2Error, "%s: this FMU supports Co-Simulation only.", fname); \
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
