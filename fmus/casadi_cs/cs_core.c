/* The FMI-version-agnostic core of the casadi_cs wrappers: see cs_core.h and README.md.
 *
 * Semantics (the same through fmi2Functions.c and fmi3Functions.c):
 * - Exit of initialization: x = init(p); outputs y = step(x, u, p).y, x_next not committed.
 * - doStep(t, h): the model samples at t0 + k*MODEL_DT. The step runs every pending substep so that after it
 *   floor((t + h - t0) / MODEL_DT + 1e-6) substeps have run in total; a step that is not a whole multiple of
 *   MODEL_DT carries its remainder into the next one (time stays exact, no drift), a step shorter than
 *   MODEL_DT may run no substep and hold the outputs.
 * - Outputs are always step(x_prev, u, p).y where x_prev is the state before the last substep (x0 after
 *   initialisation) and u, p the current values: setting an input or a tunable parameter recomputes them
 *   lazily. Directional and adjoint derivatives differentiate exactly this function at exactly this point.
 * - NaN, inf or out-of-[min, max] values: Discard, logged, instance unchanged (the whole call is rejected).
 *   Illegal call sequences, unknown value references, type mismatches, wrong value counts, setting an output
 *   or a fixed parameter after initialisation: Error, logged, instance unchanged.
 * - Times are compared to TIME_TOL = STEP_SLACK * MODEL_DT. A time (start, stop, end of a step) is usable
 *   only while doubles near it are at most TIME_TOL / 4 apart, so that the few roundings of the master's
 *   and the FMU's time arithmetic cannot change a substep count; otherwise the call is refused (Error,
 *   logged, instance unchanged). This also keeps every substep count below 2^53 * STEP_SLACK / 4.
 * - FMU states belong to the instance that made them (serialization moves them between instances). A
 *   serialized state carries a header (magic, version, body size, GUID or instantiation token), the SimState
 *   and an FNV-1a 64 checksum of all that; deserializing and setting accept only a state that this FMU could
 *   have reached (see state_problem), and leave the instance unchanged otherwise.
 */
#include <math.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "cs_core.h"

#define SNAPSHOT_MAGIC 0x51544653u /* "QTFS" */
#define SNAPSHOT_VERSION 2u        /* 2: FNV-1a 64 checksum after the body */
#define STEP_SLACK 1e-6            /* fraction of MODEL_DT tolerated when counting substeps and comparing times */
#define TIME_TOL (STEP_SLACK * MODEL_DT)
#define MAX_SUBSTEPS ((long long)(0x1p53 * STEP_SLACK / 4) + 1) /* bound implied by time_resolved */
#define TIME_VR (-1)                                            /* resolve(): the FMI 3 independent variable */

/* SimState has no padding, so its bytes (and a serialized state) are fully determined by its fields. */
#define SIMSTATE_FIELD_BYTES \
    (2 * sizeof(int) + 2 * sizeof(double) + sizeof(long long) + sizeof(double) * (2 * NX + NU + NP + NY))
typedef char SimState_has_no_padding[sizeof(SimState) == SIMSTATE_FIELD_BYTES ? 1 : -1];

typedef struct {
    unsigned int magic;
    const CsCore *owner;
    SimState s;
} Snapshot;

typedef struct {
    uint32_t magic, version, size;
    char guid[64];
} SerialHeader;

/* Serialized state: SerialHeader, SimState, FNV-1a 64 of both. */
#define SERIAL_SIZE (sizeof(SerialHeader) + sizeof(SimState) + sizeof(uint64_t))

#define REQUIRE(ptr, fname)                                                     \
    do {                                                                        \
        if (!(ptr)) {                                                           \
            cs_log(core, CS_ERROR, "%s: argument %s is NULL.", fname, #ptr);    \
            return CS_ERROR;                                                    \
        }                                                                       \
    } while (0)

/* ---------------------------------------------------------------- logging and state machine */

static const char *phase_name(const CsCore *core, int phase) {
    int i;
    for (i = 0; i < PH_COUNT; i++)
        if (phase == 1 << i) return core->api->phase_names[i];
    return "Unknown";
}

void cs_log(const CsCore *core, CsStatus status, const char *fmt, ...) {
    char buf[512];
    const char *category;
    size_t i;
    va_list ap;
    if (!core || !core->api->emit) return;
    if (status == CS_OK && !(core->logging_on && core->log_calls)) return;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    for (i = 0; buf[i]; i++)
        if (buf[i] == '%') buf[i] = '#'; /* the message is used as a format string by some importers */
    category = status == CS_ERROR ? "logStatusError" : status == CS_DISCARD ? "logStatusDiscard" : "logCalls";
    core->api->emit(core, status, category, buf);
}

int cs_allowed(const CsCore *core, const char *fname, int mask) {
    if (!core) return 0;
    if (!(core->s.phase & mask)) {
        cs_log(core, CS_ERROR, "%s: not allowed in state %s.", fname, phase_name(core, core->s.phase));
        return 0;
    }
    cs_log(core, CS_OK, "%s", fname);
    return 1;
}

/* ---------------------------------------------------------------- checks */

static int all_finite(const double *v, int n) {
    int i;
    for (i = 0; i < n; i++)
        if (!isfinite(v[i])) return 0;
    return 1;
}

/* A value the setters accept for v: finite, in [min, max], integral for an Integer, 0 or 1 for a Boolean. */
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
static int time_usable(const CsCore *core, const char *fname, const char *what, double t) {
    if (!isfinite(t)) cs_log(core, CS_ERROR, "%s: %s = %g is not finite.", fname, what, t);
    else if (!time_resolved(t))
        cs_log(core, CS_ERROR,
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
static const char *state_problem(const CsCore *core, const SimState *s) {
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
        if (v->kind != VK_OUTPUT && val != v->start && !value_ok(v, val)) return core->api->bad_value;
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

/* Bring the outputs up to date: in initialization mode also x = x_prev = init(p). Commits only on success. */
static CsStatus refresh(CsCore *core, const char *fname) {
    double x[NX], x_next[NX], y[NY];
    SimState *s = &core->s;
    if (!s->dirty || !(s->phase & (PH_INIT | PH_STEP))) return CS_OK;
    memcpy(x, s->phase == PH_INIT ? s->x : s->x_prev, sizeof x);
    if (s->phase == PH_INIT && (model_init(&core->work, s->p, x) != 0 || !all_finite(x, MODEL_NX))) {
        cs_log(core, CS_ERROR, "%s: the init function failed or gave a non-finite state.", fname);
        return CS_ERROR;
    }
    if (model_step(&core->work, x, s->u, s->p, x_next, y) != 0 || !all_finite(y, MODEL_NY)) {
        cs_log(core, CS_ERROR, "%s: the step function failed or gave non-finite outputs.", fname);
        return CS_ERROR;
    }
    if (s->phase == PH_INIT) {
        memcpy(s->x, x, sizeof x);
        memcpy(s->x_prev, x, sizeof x);
    }
    memcpy(s->y, y, sizeof y);
    s->dirty = 0;
    return CS_OK;
}

/* ---------------------------------------------------------------- life cycle */

void cs_init(CsCore *core, const CsApi *api, void *host, void *(*alloc)(size_t, size_t), void (*release)(void *),
             int logging_on) {
    memset(core, 0, sizeof *core);
    core->api = api;
    core->host = host;
    core->alloc = alloc;
    core->release = release;
    core->logging_on = logging_on ? 1 : 0;
    core->log_calls = core->logging_on;
    load_start_values(&core->s);
    core->s.phase = PH_INSTANTIATED;
}

CsStatus cs_set_debug_logging(CsCore *core, const char *fname, int on, size_t n, const char *const categories[]) {
    size_t i;
    if (n > 0) REQUIRE(categories, fname);
    for (i = 0; i < n; i++) {
        const char *cat = categories[i];
        if (!cat || (strcmp(cat, "logCalls") != 0 && strcmp(cat, "logStatusError") != 0 &&
                     strcmp(cat, "logStatusDiscard") != 0)) {
            cs_log(core, CS_ERROR, "%s: unknown log category %s.", fname, cat ? cat : "(null)");
            return CS_ERROR;
        }
    }
    core->logging_on = on ? 1 : 0;
    if (n == 0) core->log_calls = core->logging_on;
    for (i = 0; i < n; i++)
        if (strcmp(categories[i], "logCalls") == 0) core->log_calls = core->logging_on;
    return CS_OK;
}

CsStatus cs_setup(CsCore *core, const char *fname, int tolerance_defined, double tolerance, double start_time,
                  int stop_time_defined, double stop_time) {
    if (tolerance_defined && !(tolerance > 0.0 && isfinite(tolerance))) {
        cs_log(core, CS_ERROR, "%s: invalid tolerance %g (must be finite and > 0).", fname, tolerance);
        return CS_ERROR;
    }
    if (!time_usable(core, fname, "startTime", start_time)) return CS_ERROR;
    if (stop_time_defined) {
        if (!time_usable(core, fname, "stopTime", stop_time) ||
            !time_usable(core, fname, "stopTime - startTime", stop_time - start_time))
            return CS_ERROR;
        if (!(stop_time >= start_time)) {
            cs_log(core, CS_ERROR, "%s: stopTime %.17g is before startTime %.17g.", fname, stop_time, start_time);
            return CS_ERROR;
        }
    }
    core->s.t_start = start_time;
    core->s.time = start_time;
    return CS_OK;
}

CsStatus cs_enter_initialization(CsCore *core) {
    core->s.phase = PH_INIT;
    core->s.dirty = 1;
    return CS_OK;
}

CsStatus cs_exit_initialization(CsCore *core, const char *fname) {
    CsStatus status;
    core->s.dirty = 1;
    status = refresh(core, fname);
    if (status != CS_OK) return status;
    core->s.n_steps = 0;
    core->s.phase = PH_STEP;
    return CS_OK;
}

CsStatus cs_terminate(CsCore *core) {
    core->s.phase = PH_TERMINATED;
    return CS_OK;
}

CsStatus cs_reset(CsCore *core) {
    load_start_values(&core->s);
    core->s.phase = PH_INSTANTIATED;
    return CS_OK;
}

double cs_time(const CsCore *core) { return core->s.time; }

/* ---------------------------------------------------------------- variable access */

/* The first variable and the count of value reference vr, unchecked: resolve() checks it first, and the calls that
 * validate every reference (resolve_all) and then commit look each one up again through this alone. */
static void resolved(const CsCore *core, unsigned int vr, int *first, int *count) {
    if (!core->api->arrays) {
        *first = (int)vr;
        *count = 1;
    } else if (vr == 0) {
        *first = TIME_VR;
        *count = 1;
    } else {
        *first = (int)MODEL_ARRAYS[vr - 1].first;
        *count = MODEL_ARRAYS[vr - 1].size;
    }
}

/* The scalars a value reference names: MODEL_VARIABLES[*first ...] (count of them), or *first = TIME_VR. */
static int resolve(const CsCore *core, const char *fname, unsigned int vr, VariableType type, int *first,
                   int *count) {
    static const char *type_names[2][3] = {{"Real", "Integer", "Boolean"}, {"Float64", "Int32", "Boolean"}};
    const int arrays = core->api->arrays;
    const ModelVariable *v;
    if (arrays && vr == 0) {
        if (type != VT_REAL) {
            cs_log(core, CS_ERROR, "%s: variable time (vr 0) is of type Float64, not %s.", fname,
                   type_names[1][type]);
            return 0;
        }
        resolved(core, vr, first, count);
        return 1;
    }
    if (arrays ? vr > (unsigned int)MODEL_N_ARRAYS : vr >= (unsigned int)MODEL_N_VARS) {
        cs_log(core, CS_ERROR, "%s: unknown value reference %u.", fname, vr);
        return 0;
    }
    resolved(core, vr, first, count);
    v = &MODEL_VARIABLES[*first];
    if (v->type != type) {
        cs_log(core, CS_ERROR, "%s: variable %s (vr %u) is of type %s, not %s.", fname,
               arrays ? MODEL_ARRAYS[vr - 1].name : v->name, vr, type_names[arrays][v->type],
               type_names[arrays][type]);
        return 0;
    }
    return 1;
}

/* Resolve every value reference and check that they hold nvalues values in total. */
static int resolve_all(const CsCore *core, const char *fname, const unsigned int vr[], size_t nvr, VariableType type,
                       size_t nvalues, const char *what) {
    size_t i, total = 0;
    int first, count;
    for (i = 0; i < nvr; i++) {
        if (!resolve(core, fname, vr[i], type, &first, &count)) return 0;
        total += (size_t)count;
    }
    if (total != nvalues) {
        cs_log(core, CS_ERROR, "%s: %s has %lu values, the variables have %lu.", fname, what,
               (unsigned long)nvalues, (unsigned long)total);
        return 0;
    }
    return 1;
}

static double *slot(SimState *s, const ModelVariable *v) {
    return v->kind == VK_INPUT ? &s->u[v->index] : v->kind == VK_PARAMETER ? &s->p[v->index] : &s->y[v->index];
}

static double value_at(VariableType type, CsRep rep, const void *values, size_t i) {
    double raw = rep == REP_DOUBLE ? ((const double *)values)[i]
                 : rep == REP_INT  ? (double)((const int *)values)[i]
                                   : (double)((const bool *)values)[i];
    return type == VT_BOOLEAN ? (raw != 0.0 ? 1.0 : 0.0) : raw;
}

static void store_value(VariableType type, CsRep rep, void *values, size_t i, double val) {
    if (rep == REP_DOUBLE) ((double *)values)[i] = val;
    else if (rep == REP_INT) ((int *)values)[i] = type == VT_BOOLEAN ? (val != 0.0) : (int)lround(val);
    else ((bool *)values)[i] = val != 0.0;
}

/* Validate the whole call first, then commit: a rejected call leaves the instance unchanged. */
CsStatus cs_set(CsCore *core, const char *fname, const unsigned int vr[], size_t nvr, const void *values,
                size_t nvalues, VariableType type, CsRep rep) {
    size_t i, k;
    int j, first, count;
    CsStatus status = CS_OK;
    if (nvr == 0 && nvalues == 0) return CS_OK;
    REQUIRE(vr, fname);
    REQUIRE(values, fname);
    if (!resolve_all(core, fname, vr, nvr, type, nvalues, "values")) return CS_ERROR;
    for (i = 0, k = 0; i < nvr; i++) {
        resolved(core, vr[i], &first, &count);
        if (first == TIME_VR) {
            cs_log(core, CS_ERROR, "%s: time is the independent variable and cannot be set.", fname);
            return CS_ERROR;
        }
        for (j = 0; j < count; j++, k++) {
            const ModelVariable *v = &MODEL_VARIABLES[first + j];
            double val;
            if (v->kind == VK_OUTPUT) {
                cs_log(core, CS_ERROR, "%s: %s is an output and cannot be set.", fname, v->name);
                return CS_ERROR;
            }
            if (core->s.phase == PH_STEP && v->kind == VK_PARAMETER && !v->tunable) {
                cs_log(core, CS_ERROR, "%s: %s is a fixed parameter; it cannot be set after initialization.",
                       fname, v->name);
                return CS_ERROR;
            }
            val = value_at(type, rep, values, k);
            if (!value_ok(v, val)) {
                cs_log(core, CS_DISCARD, "%s: rejected %s = %.17g (must be finite and in [%.17g, %.17g]).", fname,
                       v->name, val, v->min, v->max);
                status = CS_DISCARD;
            }
        }
    }
    if (status != CS_OK) return status;
    for (i = 0, k = 0; i < nvr; i++) {
        resolved(core, vr[i], &first, &count);
        for (j = 0; j < count; j++, k++)
            *slot(&core->s, &MODEL_VARIABLES[first + j]) = value_at(type, rep, values, k);
    }
    core->s.dirty = 1;
    return CS_OK;
}

CsStatus cs_get(CsCore *core, const char *fname, const unsigned int vr[], size_t nvr, void *values, size_t nvalues,
                VariableType type, CsRep rep) {
    size_t i, k;
    int j, first, count;
    CsStatus status;
    if (nvr == 0 && nvalues == 0) return CS_OK;
    REQUIRE(vr, fname);
    REQUIRE(values, fname);
    if (!resolve_all(core, fname, vr, nvr, type, nvalues, "values")) return CS_ERROR;
    status = refresh(core, fname);
    if (status != CS_OK) return status;
    for (i = 0, k = 0; i < nvr; i++) {
        resolved(core, vr[i], &first, &count);
        if (first == TIME_VR) {
            store_value(type, rep, values, k++, core->s.time);
            continue;
        }
        for (j = 0; j < count; j++, k++)
            store_value(type, rep, values, k, *slot(&core->s, &MODEL_VARIABLES[first + j]));
    }
    return CS_OK;
}

/* ---------------------------------------------------------------- stepping */

CsStatus cs_do_step(CsCore *core, const char *fname, double t, double h) {
    SimState *s = &core->s;
    double end, x_next[NX], y_next[NY];
    long long target;
    if (!(h > 0.0) || !isfinite(h) || !isfinite(t)) {
        cs_log(core, CS_ERROR, "%s: invalid communication step size %g at t = %g.", fname, h, t);
        return CS_ERROR;
    }
    if (fabs(t - s->time) > TIME_TOL) {
        cs_log(core, CS_ERROR, "%s: currentCommunicationPoint %.17g differs from the FMU time %.17g by more than %g.",
               fname, t, s->time, TIME_TOL);
        return CS_ERROR;
    }
    end = t + h;
    if (!time_usable(core, fname, "t + h", end) ||
        !time_usable(core, fname, "t + h - startTime", end - s->t_start))
        return CS_ERROR;
    if (!(end > s->time)) { /* also makes the substep count monotonic, as state_problem expects */
        cs_log(core, CS_ERROR, "%s: step size %g does not advance the FMU time %.17g (doubles there are %g apart).",
               fname, h, s->time, spacing(s->time));
        return CS_ERROR;
    }
    target = substeps_until(s, end);
    while (s->n_steps < target) {
        if (model_step(&core->work, s->x, s->u, s->p, x_next, y_next) != 0 || !all_finite(x_next, MODEL_NX) ||
            !all_finite(y_next, MODEL_NY)) {
            cs_log(core, CS_ERROR, "%s: the step function failed or gave non-finite values at substep %lld.", fname,
                   s->n_steps);
            s->phase = PH_ERROR;
            return CS_ERROR;
        }
        memcpy(s->x_prev, s->x, sizeof s->x);
        memcpy(s->x, x_next, sizeof s->x);
        memcpy(s->y, y_next, sizeof s->y);
        s->n_steps++;
        s->dirty = 0;
    }
    s->time = end;
    return CS_OK;
}

/* ---------------------------------------------------------------- FMU state */

/* Whether snap is a state made by this instance (reads only the Snapshot prefix shared by all FMUs built from
 * this wrapper, so a state of another such FMU is refused safely). */
static int own_state(const CsCore *core, const char *fname, const Snapshot *snap) {
    if (snap->magic == SNAPSHOT_MAGIC && snap->owner == core) return 1;
    cs_log(core, CS_ERROR, "%s: not a state of this instance (states move between instances through serialization).",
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

/* Store s in *state: a new FMU state if it is NULL, else the state of this instance it points to. */
static CsStatus store_state(CsCore *core, const char *fname, void **state, const SimState *s) {
    Snapshot *snap = (Snapshot *)*state;
    if (!snap) {
        snap = (Snapshot *)core->alloc(1, sizeof(Snapshot));
        if (!snap) {
            cs_log(core, CS_ERROR, "%s: out of memory.", fname);
            return CS_ERROR;
        }
    } else if (!own_state(core, fname, snap)) return CS_ERROR;
    snap->magic = SNAPSHOT_MAGIC;
    snap->owner = core;
    snap->s = *s;
    *state = snap;
    return CS_OK;
}

CsStatus cs_get_state(CsCore *core, const char *fname, void **state) {
    REQUIRE(state, fname);
    return store_state(core, fname, state, &core->s);
}

CsStatus cs_set_state(CsCore *core, const char *fname, const void *state) {
    const Snapshot *snap = (const Snapshot *)state;
    const char *problem;
    REQUIRE(snap, fname);
    if (!own_state(core, fname, snap)) return CS_ERROR;
    problem = state_problem(core, &snap->s);
    if (problem) {
        cs_log(core, CS_ERROR, "%s: invalid state (%s).", fname, problem);
        return CS_ERROR;
    }
    core->s = snap->s;
    return CS_OK;
}

CsStatus cs_free_state(CsCore *core, const char *fname, void **state) {
    Snapshot *snap;
    REQUIRE(state, fname);
    snap = (Snapshot *)*state;
    if (!snap) return CS_OK;
    if (!own_state(core, fname, snap)) return CS_ERROR;
    snap->magic = 0;
    core->release(snap);
    *state = NULL;
    return CS_OK;
}

CsStatus cs_serialized_size(CsCore *core, const char *fname, const void *state, size_t *size) {
    REQUIRE(state, fname);
    REQUIRE(size, fname);
    if (!own_state(core, fname, (const Snapshot *)state)) return CS_ERROR;
    *size = SERIAL_SIZE;
    return CS_OK;
}

CsStatus cs_serialize(CsCore *core, const char *fname, const void *state, unsigned char *out, size_t size) {
    SerialHeader h;
    uint64_t sum;
    const Snapshot *snap = (const Snapshot *)state;
    REQUIRE(snap, fname);
    REQUIRE(out, fname);
    if (!own_state(core, fname, snap)) return CS_ERROR;
    if (size < SERIAL_SIZE) {
        cs_log(core, CS_ERROR, "%s: buffer of %lu bytes, %lu needed.", fname, (unsigned long)size,
               (unsigned long)SERIAL_SIZE);
        return CS_ERROR;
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
    return CS_OK;
}

/* Everything is checked before anything is stored: header, checksum, then the state itself. Like getting a
 * state, a non-NULL *state of this instance is reused. */
CsStatus cs_deserialize(CsCore *core, const char *fname, const unsigned char *in, size_t size, void **state) {
    SerialHeader h;
    SimState s;
    uint64_t sum;
    const char *problem;
    REQUIRE(in, fname);
    REQUIRE(state, fname);
    if (size != SERIAL_SIZE) {
        cs_log(core, CS_ERROR, "%s: %lu bytes, expected %lu.", fname, (unsigned long)size,
               (unsigned long)SERIAL_SIZE);
        return CS_ERROR;
    }
    memcpy(&h, in, sizeof h);
    if (h.magic != SNAPSHOT_MAGIC || h.version != SNAPSHOT_VERSION || h.size != sizeof(SimState) ||
        strncmp(h.guid, MODEL_GUID, sizeof h.guid) != 0) {
        cs_log(core, CS_ERROR, "%s: not a serialized state of this FMU (magic, version, size or GUID).", fname);
        return CS_ERROR;
    }
    memcpy(&sum, in + sizeof h + sizeof(SimState), sizeof sum);
    if (sum != checksum(in, sizeof h + sizeof(SimState))) {
        cs_log(core, CS_ERROR, "%s: checksum mismatch, the serialized state is corrupted.", fname);
        return CS_ERROR;
    }
    memcpy(&s, in + sizeof h, sizeof s);
    problem = state_problem(core, &s);
    if (problem) {
        cs_log(core, CS_ERROR, "%s: invalid state (%s).", fname, problem);
        return CS_ERROR;
    }
    return store_state(core, fname, state, &s);
}

/* ---------------------------------------------------------------- derivatives */

/* Check unknowns (Real outputs) and knowns (Real inputs or tunable parameters) and their value counts. */
static int derivative_args(CsCore *core, const char *fname, const unsigned int unknowns[], size_t n_unknowns,
                           size_t n_unknown_values, const unsigned int knowns[], size_t n_knowns,
                           size_t n_known_values) {
    size_t i;
    int j, first, count;
    if (!resolve_all(core, fname, unknowns, n_unknowns, VT_REAL, n_unknown_values, "the unknowns' vector") ||
        !resolve_all(core, fname, knowns, n_knowns, VT_REAL, n_known_values, "the knowns' vector"))
        return 0;
    for (i = 0; i < n_unknowns; i++) {
        resolved(core, unknowns[i], &first, &count);
        if (first == TIME_VR || MODEL_VARIABLES[first].kind != VK_OUTPUT) {
            cs_log(core, CS_ERROR, "%s: unknown %s is not an output.", fname,
                   first == TIME_VR ? "time" : MODEL_VARIABLES[first].name);
            return 0;
        }
    }
    for (i = 0; i < n_knowns; i++) {
        resolved(core, knowns[i], &first, &count);
        for (j = 0; j < count; j++) {
            const ModelVariable *v = first == TIME_VR ? NULL : &MODEL_VARIABLES[first + j];
            if (!v || !(v->kind == VK_INPUT || (v->kind == VK_PARAMETER && v->tunable))) {
                cs_log(core, CS_ERROR, "%s: known %s is neither an input nor a tunable parameter.", fname,
                       v ? v->name : "time");
                return 0;
            }
        }
    }
    return 1;
}

static int seeds_finite(const CsCore *core, const char *fname, const double seed[], size_t n) {
    size_t i;
    for (i = 0; i < n; i++)
        if (!isfinite(seed[i])) {
            cs_log(core, CS_ERROR, "%s: seed %g (element %lu) is not finite.", fname, seed[i], (unsigned long)i);
            return 0;
        }
    return 1;
}

CsStatus cs_directional(CsCore *core, const char *fname, const unsigned int unknowns[], size_t n_unknowns,
                        const unsigned int knowns[], size_t n_knowns, const double seed[], size_t n_seed,
                        double sensitivity[], size_t n_sensitivity) {
    double du[NU], dp[NP], dy[NY];
    size_t i, k;
    int j, first, count;
    CsStatus status;
    if (n_unknowns == 0) return CS_OK;
    REQUIRE(unknowns, fname);
    REQUIRE(sensitivity, fname);
    if (n_knowns > 0) {
        REQUIRE(knowns, fname);
        REQUIRE(seed, fname);
    }
    if (!derivative_args(core, fname, unknowns, n_unknowns, n_sensitivity, knowns, n_knowns, n_seed) ||
        !seeds_finite(core, fname, seed, n_seed))
        return CS_ERROR;
    memset(du, 0, sizeof du);
    memset(dp, 0, sizeof dp);
    for (i = 0, k = 0; i < n_knowns; i++) {
        resolved(core, knowns[i], &first, &count);
        for (j = 0; j < count; j++, k++) {
            const ModelVariable *v = &MODEL_VARIABLES[first + j];
            if (v->kind == VK_INPUT) du[v->index] += seed[k];
            else dp[v->index] += seed[k];
        }
    }
    status = refresh(core, fname);
    if (status != CS_OK) return status;
    if (model_fwd(&core->work, core->s.x_prev, core->s.u, core->s.p, du, dp, dy) != 0 || !all_finite(dy, MODEL_NY)) {
        cs_log(core, CS_ERROR, "%s: the derivative function failed or gave non-finite values.", fname);
        return CS_ERROR;
    }
    for (i = 0, k = 0; i < n_unknowns; i++) {
        resolved(core, unknowns[i], &first, &count);
        for (j = 0; j < count; j++, k++) sensitivity[k] = dy[MODEL_VARIABLES[first + j].index];
    }
    return CS_OK;
}

CsStatus cs_adjoint(CsCore *core, const char *fname, const unsigned int unknowns[], size_t n_unknowns,
                    const unsigned int knowns[], size_t n_knowns, const double seed[], size_t n_seed,
                    double sensitivity[], size_t n_sensitivity) {
    double ybar[NY], ubar[NU], pbar[NP];
    size_t i, k;
    int j, first, count;
    CsStatus status;
    if (n_knowns == 0) return CS_OK;
    REQUIRE(knowns, fname);
    REQUIRE(sensitivity, fname);
    if (n_unknowns > 0) {
        REQUIRE(unknowns, fname);
        REQUIRE(seed, fname);
    }
    if (!derivative_args(core, fname, unknowns, n_unknowns, n_seed, knowns, n_knowns, n_sensitivity) ||
        !seeds_finite(core, fname, seed, n_seed))
        return CS_ERROR;
    memset(ybar, 0, sizeof ybar);
    for (i = 0, k = 0; i < n_unknowns; i++) {
        resolved(core, unknowns[i], &first, &count);
        for (j = 0; j < count; j++, k++) ybar[MODEL_VARIABLES[first + j].index] += seed[k];
    }
    status = refresh(core, fname);
    if (status != CS_OK) return status;
    if (model_adj(&core->work, core->s.x_prev, core->s.u, core->s.p, ybar, ubar, pbar) != 0 ||
        !all_finite(ubar, MODEL_NU) || !all_finite(pbar, MODEL_NP)) {
        cs_log(core, CS_ERROR, "%s: the adjoint function failed or gave non-finite values.", fname);
        return CS_ERROR;
    }
    for (i = 0, k = 0; i < n_knowns; i++) {
        resolved(core, knowns[i], &first, &count);
        for (j = 0; j < count; j++, k++) {
            const ModelVariable *v = &MODEL_VARIABLES[first + j];
            sensitivity[k] = v->kind == VK_INPUT ? ubar[v->index] : pbar[v->index];
        }
    }
    return CS_OK;
}
