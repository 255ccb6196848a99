/* FMI 3.0 Co-Simulation FMUs behind the fmi2-shaped calls the master uses (slave.py, execution.py, observer.py,
 * algorithm.c): Set/Get{Real,Integer,Boolean}(c, vr[], n, values[]) on scalar value references and
 * DoStep(c, t, h, flag), where c points to a qt3 below.
 *
 * The scalars are the FMU's variables with arrays flattened element by element, in modelDescription order; a
 * call is turned into one fmi3Set/Get{Float64,Int32,Boolean} on the arrays it touches. fmi3 sets whole arrays
 * only, so the elements a call does not name are taken from `mirror`, the last values set (the start values at
 * first): the FMU sees exactly the values an FMI 2.0 FMU would. The mirror is updated only when the FMU
 * accepted the call (OK or Warning), so a refused call leaves both unchanged. */
#include <stdbool.h>
#include <stddef.h>

typedef int (*f3_set_f64)(void *, const unsigned *, size_t, const double *, size_t);
typedef int (*f3_get_f64)(void *, const unsigned *, size_t, double *, size_t);
typedef int (*f3_set_i32)(void *, const unsigned *, size_t, const int *, size_t);
typedef int (*f3_get_i32)(void *, const unsigned *, size_t, int *, size_t);
typedef int (*f3_set_bool)(void *, const unsigned *, size_t, const bool *, size_t);
typedef int (*f3_get_bool)(void *, const unsigned *, size_t, bool *, size_t);
typedef int (*f3_do_step)(void *, double, double, bool, bool *, bool *, bool *, double *);

enum { T_REAL = 0, T_INT = 1, T_BOOL = 2 };
#define FMI_ERROR 3

typedef struct {
    void *inst;
    f3_set_f64 set_f64;
    f3_get_f64 get_f64;
    f3_set_i32 set_i32;
    f3_get_i32 get_i32;
    f3_set_bool set_bool;
    f3_get_bool get_bool;
    f3_do_step do_step;
    size_t n;              /* scalars */
    const unsigned *vr3;   /* per scalar: the FMI 3.0 value reference of its variable */
    const unsigned *first; /* per scalar: the scalar index of its variable's first element */
    const unsigned *size;  /* per scalar: its variable's number of elements */
    double *mirror;        /* per scalar: the last value set */
    /* scratch of n entries each */
    unsigned *vrs;
    unsigned *offset; /* per first scalar of a touched variable: its position in vals, + 1 (0: untouched) */
    unsigned *touched;
    double *vals;
    int *ivals;
    bool *bvals;
} qt3;

/* The variables the n scalars svr[] belong to, in first-touch order, into a->vrs (*nvr of them, *nval values),
 * with a->vals holding the mirror of their elements. 0, or FMI_ERROR for an unknown value reference. */
static int collect(qt3 *a, const unsigned *svr, size_t n, size_t *nvr, size_t *nval)
{
    size_t i, k = 0, m = 0;
    for (i = 0; i < n; ++i) {
        unsigned s = svr[i], f;
        if (s >= a->n) {
            while (k) a->offset[a->touched[--k]] = 0;
            return FMI_ERROR;
        }
        f = a->first[s];
        if (a->offset[f]) continue;
        a->offset[f] = (unsigned)m + 1;
        a->touched[k] = f;
        a->vrs[k++] = a->vr3[s];
        for (unsigned j = 0; j < a->size[s]; ++j) a->vals[m++] = a->mirror[f + j];
    }
    *nvr = k;
    *nval = m;
    return 0;
}

static void release(qt3 *a, size_t nvr)
{
    for (size_t k = 0; k < nvr; ++k) a->offset[a->touched[k]] = 0;
}

static size_t position(const qt3 *a, unsigned s) { return a->offset[a->first[s]] - 1 + (s - a->first[s]); }

static int set_values(qt3 *a, const unsigned *svr, size_t n, const void *values, int type)
{
    size_t nvr, nval, i;
    int st = collect(a, svr, n, &nvr, &nval);
    if (st) return st;
    for (i = 0; i < n; ++i)
        a->vals[position(a, svr[i])] = type == T_REAL ? ((const double *)values)[i] : (double)((const int *)values)[i];
    if (type == T_REAL) st = a->set_f64(a->inst, a->vrs, nvr, a->vals, nval);
    else if (type == T_INT) {
        for (i = 0; i < nval; ++i) a->ivals[i] = (int)a->vals[i];
        st = a->set_i32(a->inst, a->vrs, nvr, a->ivals, nval);
    } else {
        for (i = 0; i < nval; ++i) a->bvals[i] = a->vals[i] != 0.0;
        st = a->set_bool(a->inst, a->vrs, nvr, a->bvals, nval);
    }
    if (st <= 1)
        for (i = 0; i < n; ++i) a->mirror[svr[i]] = a->vals[position(a, svr[i])];
    release(a, nvr);
    return st;
}

static int get_values(qt3 *a, const unsigned *svr, size_t n, void *values, int type)
{
    size_t nvr, nval, i;
    int st = collect(a, svr, n, &nvr, &nval);
    if (st) return st;
    if (type == T_REAL) st = a->get_f64(a->inst, a->vrs, nvr, a->vals, nval);
    else if (type == T_INT) st = a->get_i32(a->inst, a->vrs, nvr, a->ivals, nval);
    else st = a->get_bool(a->inst, a->vrs, nvr, a->bvals, nval);
    if (st <= 2)
        for (i = 0; i < n; ++i) {
            size_t p = position(a, svr[i]);
            if (type == T_REAL) ((double *)values)[i] = a->vals[p];
            else ((int *)values)[i] = type == T_INT ? a->ivals[p] : (int)a->bvals[p];
        }
    release(a, nvr);
    return st;
}

int qt3_set_real(void *c, const unsigned *vr, size_t n, const double *v) { return set_values(c, vr, n, v, T_REAL); }
int qt3_get_real(void *c, const unsigned *vr, size_t n, double *v) { return get_values(c, vr, n, v, T_REAL); }
int qt3_set_integer(void *c, const unsigned *vr, size_t n, const int *v) { return set_values(c, vr, n, v, T_INT); }
int qt3_get_integer(void *c, const unsigned *vr, size_t n, int *v) { return get_values(c, vr, n, v, T_INT); }
int qt3_set_boolean(void *c, const unsigned *vr, size_t n, const int *v) { return set_values(c, vr, n, v, T_BOOL); }
int qt3_get_boolean(void *c, const unsigned *vr, size_t n, int *v) { return get_values(c, vr, n, v, T_BOOL); }

/* fmi3DoStep without the event outputs (the master has no event handling; a request to terminate is ignored). */
int qt3_do_step(void *c, double t, double h, int no_set_fmu_state_prior)
{
    qt3 *a = c;
    bool event = false, terminate = false, early = false;
    double last = 0.0;
    return a->do_step(a->inst, t, h, no_set_fmu_state_prior != 0, &event, &terminate, &early, &last);
}

size_t qt3_sizeof(void) { return sizeof(qt3); }
