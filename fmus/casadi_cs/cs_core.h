/* The FMI-version-agnostic core of the casadi_cs wrappers (fmi2Functions.c, fmi3Functions.c).
 *
 * It holds every policy once: the call-sequence phases and their check, value access with range checks,
 * stepping with the time representability rule, FMU states and their serialization, forward and adjoint
 * derivatives. A wrapper maps its API onto these calls and supplies a CsApi (its phase names, its logger and
 * whether value references name scalars or whole arrays). Statuses use the numbering fmi2Status and
 * fmi3Status share (OK 0, Warning 1, Discard 2, Error 3, Fatal 4).
 */
#ifndef CASADI_CS_CORE_H
#define CASADI_CS_CORE_H

#include <stddef.h>

#include "config.h"
#include "model.h"

#define NX MODEL_DIM(MODEL_NX)
#define NU MODEL_DIM(MODEL_NU)
#define NP MODEL_DIM(MODEL_NP)
#define NY MODEL_DIM(MODEL_NY)

/* The core's functions are private to the FMU's binary even where the build does not hide symbols by default. */
#if defined(__GNUC__) && !defined(_WIN32)
#pragma GCC visibility push(hidden)
#endif

typedef enum { CS_OK = 0, CS_WARNING = 1, CS_DISCARD = 2, CS_ERROR = 3, CS_FATAL = 4 } CsStatus;

typedef enum {
    PH_INSTANTIATED = 1 << 0,
    PH_INIT = 1 << 1,
    PH_STEP = 1 << 2,
    PH_STEP_FAILED = 1 << 3,
    PH_TERMINATED = 1 << 4,
    PH_ERROR = 1 << 5
} Phase;

#define PH_COUNT 6
#define PH_ANY (PH_INSTANTIATED | PH_INIT | PH_STEP | PH_STEP_FAILED | PH_TERMINATED | PH_ERROR)
#define PH_INITIALIZED (PH_STEP | PH_STEP_FAILED | PH_TERMINATED | PH_ERROR)

#define MASK_SetDebugLogging PH_ANY
#define MASK_EnterInitializationMode PH_INSTANTIATED
#define MASK_ExitInitializationMode PH_INIT
#define MASK_Terminate (PH_STEP | PH_STEP_FAILED)
#define MASK_Reset PH_ANY
#define MASK_Get (PH_INIT | PH_INITIALIZED)
#define MASK_Set (PH_INSTANTIATED | PH_INIT | PH_STEP)
#define MASK_FMUstate PH_ANY
#define MASK_Derivative (PH_INIT | PH_STEP | PH_STEP_FAILED | PH_TERMINATED)
#define MASK_DoStep PH_STEP
#define MASK_Status (PH_STEP | PH_STEP_FAILED | PH_TERMINATED)

/* Everything that defines where a simulation is: copied by get/set FMU state and serialized. */
typedef struct {
    int phase;
    int dirty; /* outputs must be recomputed from x_prev, u, p */
    double t_start, time;
    long long n_steps; /* substeps run since initialization */
    double x[NX], x_prev[NX], u[NU], p[NP], y[NY];
} SimState;

/* How the values of one get/set call are stored: double, int (fmi2Integer, fmi2Boolean, fmi3Int32) or bool
 * (fmi3Boolean). */
typedef enum { REP_DOUBLE = 0, REP_INT = 1, REP_BOOL = 2 } CsRep;

typedef struct CsCore CsCore;

/* What a wrapper tells the core about its FMI version. */
typedef struct {
    const char *phase_names[PH_COUNT]; /* by bit of Phase */
    const char *bad_value;             /* why a state holding a value the setters refuse is invalid */
    int arrays;                        /* 0: a value reference names a scalar (vr = MODEL_VARIABLES index);
                                          1: vr 0 is time, vr k names MODEL_ARRAYS[k - 1] */
    void (*emit)(const CsCore *core, CsStatus status, const char *category, const char *message);
} CsApi;

struct CsCore {
    const CsApi *api;
    void *host; /* the wrapper's instance */
    void *(*alloc)(size_t n, size_t size);
    void (*release)(void *ptr);
    int logging_on, log_calls;
    SimState s;
    ModelWork work;
};

/* Set up a new instance in the Instantiated phase with the start values. */
void cs_init(CsCore *core, const CsApi *api, void *host, void *(*alloc)(size_t, size_t), void (*release)(void *),
             int logging_on);
/* Errors and discards are always logged; other messages only with debug logging and logCalls on. */
void cs_log(const CsCore *core, CsStatus status, const char *fmt, ...);
/* Whether fname may be called in the current phase (logs the refusal, or the call with logCalls on). */
int cs_allowed(const CsCore *core, const char *fname, int mask);

CsStatus cs_set_debug_logging(CsCore *core, const char *fname, int on, size_t n, const char *const categories[]);
/* Check and store the experiment (startTime, stopTime, tolerance); does not change the phase. */
CsStatus cs_setup(CsCore *core, const char *fname, int tolerance_defined, double tolerance, double start_time,
                  int stop_time_defined, double stop_time);
CsStatus cs_enter_initialization(CsCore *core);
CsStatus cs_exit_initialization(CsCore *core, const char *fname);
CsStatus cs_terminate(CsCore *core);
CsStatus cs_reset(CsCore *core);

/* Values of variables of one type; nvalues is the total number of values (nvr for scalar value references). */
CsStatus cs_set(CsCore *core, const char *fname, const unsigned int vr[], size_t nvr, const void *values,
                size_t nvalues, VariableType type, CsRep rep);
CsStatus cs_get(CsCore *core, const char *fname, const unsigned int vr[], size_t nvr, void *values, size_t nvalues,
                VariableType type, CsRep rep);

CsStatus cs_do_step(CsCore *core, const char *fname, double t, double h);
double cs_time(const CsCore *core);

CsStatus cs_get_state(CsCore *core, const char *fname, void **state);
CsStatus cs_set_state(CsCore *core, const char *fname, const void *state);
CsStatus cs_free_state(CsCore *core, const char *fname, void **state);
CsStatus cs_serialized_size(CsCore *core, const char *fname, const void *state, size_t *size);
CsStatus cs_serialize(CsCore *core, const char *fname, const void *state, unsigned char *out, size_t size);
CsStatus cs_deserialize(CsCore *core, const char *fname, const unsigned char *in, size_t size, void **state);

/* J = d(unknown outputs)/d(known inputs, tunable parameters) at the outputs' point. Directional: sensitivity
 * = J seed (seed over the knowns); adjoint: sensitivity = J^T seed (seed over the unknowns). */
CsStatus cs_directional(CsCore *core, const char *fname, const unsigned int unknowns[], size_t n_unknowns,
                        const unsigned int knowns[], size_t n_knowns, const double seed[], size_t n_seed,
                        double sensitivity[], size_t n_sensitivity);
CsStatus cs_adjoint(CsCore *core, const char *fname, const unsigned int unknowns[], size_t n_unknowns,
                    const unsigned int knowns[], size_t n_knowns, const double seed[], size_t n_seed,
                    double sensitivity[], size_t n_sensitivity);

#if defined(__GNUC__) && !defined(_WIN32)
#pragma GCC visibility pop
#endif

#endif
