/* The fixed-step Gauss-Seidel algorithm of execution.py in C: the FMUs in order, then the plant, per step.
 *
 * It knows FMI 2.0 (fmi2SetReal, fmi2DoStep, fmi2GetReal through the FMUs' own function pointers) and a plant
 * only as two functions (set_input, step) over an opaque pointer. Every input is read through a pointer to its
 * source value (a plant output or an earlier FMU's output buffer), so connections cost one load each. The Python
 * master applies events, records and reports progress between calls; qt_steps runs the stretches in between.
 * Bit-identical to the Python loop in execution.py (tests/test_master_native.py). */
#include <stddef.h>

typedef int (*fmi2_real_fn)(void *c, const unsigned *vr, size_t n, double *v);
typedef int (*fmi2_do_step_fn)(void *c, double t, double h, int no_set_fmu_state_prior);

typedef struct {
    void *c;
    fmi2_real_fn set_real, get_real;
    fmi2_do_step_fn do_step;
    const unsigned *ivr;
    size_t ni;
    double *ival;
    const double *const *isrc;  /* ival[j] = *isrc[j] */
    const int *adj_active;      /* events: override where mask, then add bias */
    const unsigned char *adj_mask;
    const double *adj_override, *adj_bias;
    const unsigned *ovr;
    size_t no;
    double *oval;
} qt_fmu;

typedef struct {
    int (*set_input)(void *plant, const double *u); /* 0, or -(1 + i) when u[i] is refused */
    int (*step)(void *plant);                       /* 0 ok, else the plant's stop status */
    void *plant;
    size_t nu;                                      /* 0: the plant's input is never set */
    double *u;
    const double *const *usrc;
    long substeps;
    double h;
    long n_fmus;
    qt_fmu *fmus;
    /* why the last call stopped */
    long k;
    long fmu_index, fmu_call, fmu_status; /* fmu_call: 0 fmi2SetReal, 1 fmi2DoStep, 2 fmi2GetReal */
    int plant_code;
} qt_algorithm;

enum { RUN_DONE = 0, RUN_PLANT = 1, RUN_INPUT = 2, RUN_FMU = 3 };

static int fmu_fail(qt_algorithm *a, long i, long call, int status)
{
    a->fmu_index = i;
    a->fmu_call = call;
    a->fmu_status = status;
    return RUN_FMU;
}

/* The FMU phase of step k (t = k h). */
int qt_fmus(qt_algorithm *a, long k)
{
    double t = (double)k * a->h;
    for (long i = 0; i < a->n_fmus; ++i) {
        qt_fmu *f = a->fmus + i;
        int st;
        if (f->ni) {
            for (size_t j = 0; j < f->ni; ++j) f->ival[j] = *f->isrc[j];
            if (*f->adj_active)
                for (size_t j = 0; j < f->ni; ++j) {
                    if (f->adj_mask[j]) f->ival[j] = f->adj_override[j];
                    f->ival[j] = f->ival[j] + f->adj_bias[j];
                }
            st = f->set_real(f->c, f->ivr, f->ni, f->ival);
            if (st > 1) return fmu_fail(a, i, 0, st);
        }
        st = f->do_step(f->c, t, a->h, 1);
        if (st > 1) return fmu_fail(a, i, 1, st);
        if (f->no) {
            st = f->get_real(f->c, f->ovr, f->no, f->oval);
            if (st > 1) return fmu_fail(a, i, 2, st);
        }
    }
    return RUN_DONE;
}

/* The plant phase: its input from the sources, then `substeps` steps (stopping at a non-zero status). */
int qt_plant(qt_algorithm *a)
{
    if (a->nu) {
        for (size_t j = 0; j < a->nu; ++j) a->u[j] = *a->usrc[j];
        int code = a->set_input(a->plant, a->u);
        if (code) {
            a->plant_code = code;
            return RUN_INPUT;
        }
    }
    int ps = a->step(a->plant);
    for (long s = 1; s < a->substeps && !ps; ++s) ps = a->step(a->plant);
    a->plant_code = ps;
    return ps ? RUN_PLANT : RUN_DONE;
}

/* Whole steps k0 .. k1-1. a->k is the next step to run: k1, or where it stopped (after the step when the plant
 * stopped, at the step when an FMU or the plant input refused). */
int qt_steps(qt_algorithm *a, long k0, long k1)
{
    for (long k = k0; k < k1; ++k) {
        a->k = k;
        int r = qt_fmus(a, k);
        if (!r) r = qt_plant(a);
        if (r) {
            if (r == RUN_PLANT) a->k = k + 1;
            return r;
        }
    }
    a->k = k1;
    return RUN_DONE;
}

size_t qt_algorithm_sizeof(void) { return sizeof(qt_algorithm); }
size_t qt_fmu_sizeof(void) { return sizeof(qt_fmu); }
