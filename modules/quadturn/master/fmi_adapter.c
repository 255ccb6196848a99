/* FMUs whose variables are not all Real behind the one call shape the master uses (slave.py, execution.py,
 * observer.py, algorithm.c): Set/GetReal(c, s[], n, double values[]) on scalar indices s and DoStep(c, t, h,
 * flag), where c points to a qt_adapter below. FMI 3.0 FMUs always go through it; FMI 2.0 ones when they have an
 * Integer, Boolean or Enumeration input or output.
 *
 * The scalars are the FMU's numeric variables with arrays flattened element by element, in modelDescription
 * order, each with its type. A call is turned into one fmi3Set/Get<Type> (fmi2Set/Get{Real,Integer,Boolean})
 * per type it touches, on the variables it touches; values are exchanged as doubles (integers above 2^53 are
 * rounded; a double set to an integer variable is rounded to the nearest integer). fmi3 sets whole arrays only,
 * so the elements a call does not name are taken from `mirror`, the last values set (the start values at first):
 * the FMU sees exactly the values of an element-wise FMI 2.0 call. The mirror is updated only when the FMU
 * accepted the call (OK or Warning), so a refused call leaves both unchanged. */
#include <math.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

enum { T_F64, T_F32, T_I8, T_U8, T_I16, T_U16, T_I32, T_U32, T_I64, T_U64, T_BOOL, N_TYPES };
#define FMI_DISCARD 2
#define FMI_ERROR 3

typedef int (*f2_access)(void *, const unsigned *, size_t, void *);
typedef int (*f3_access)(void *, const unsigned *, size_t, void *, size_t);
typedef int (*f2_do_step)(void *, double, double, int);
typedef int (*f3_do_step)(void *, double, double, bool, bool *, bool *, bool *, double *);

typedef struct {
    long version;          /* 2 or 3 */
    void *inst;
    void *set[N_TYPES];    /* per type code: fmi3Set<Type>, or for FMI 2.0 fmi2SetReal (F64), fmi2SetInteger (I32),
                              fmi2SetBoolean (BOOL) */
    void *get[N_TYPES];
    void *do_step;
    size_t n;              /* scalars */
    const unsigned *vr;    /* per scalar: the value reference of its variable */
    const unsigned *first; /* per scalar: the scalar index of its variable's first element */
    const unsigned *size;  /* per scalar: its variable's number of elements */
    const unsigned char *type; /* per scalar: its type code */
    double *mirror;        /* per scalar: the last value set */
    /* scratch of n entries each (buf: 8 bytes each) */
    unsigned *vrs;
    unsigned *offset; /* per first scalar of a touched variable: its position in vals, + 1 (0: untouched) */
    unsigned *touched;
    double *vals;
    void *buf;
} qt_adapter;

/* The variables of type t that the n scalars svr[] belong to, in first-touch order, into a->vrs (*nvr of them,
 * *nval values), with a->vals holding the mirror of their elements. */
static void collect(qt_adapter *a, const unsigned *svr, size_t n, int t, size_t *nvr, size_t *nval)
{
    size_t i, k = 0, m = 0;
    for (i = 0; i < n; ++i) {
        unsigned s = svr[i], f;
        if (a->type[s] != t) continue;
        f = a->first[s];
        if (a->offset[f]) continue;
        a->offset[f] = (unsigned)m + 1;
        a->touched[k] = f;
        a->vrs[k++] = a->vr[s];
        for (unsigned j = 0; j < a->size[s]; ++j) a->vals[m++] = a->mirror[f + j];
    }
    *nvr = k;
    *nval = m;
}

static void release(qt_adapter *a, size_t nvr)
{
    for (size_t k = 0; k < nvr; ++k) a->offset[a->touched[k]] = 0;
}

static size_t position(const qt_adapter *a, unsigned s) { return a->offset[a->first[s]] - 1 + (s - a->first[s]); }

/* vals[0..m) into buf as type t, or back. */
static void pack(qt_adapter *a, int t, size_t m)
{
    size_t i;
    const double *v = a->vals;
    for (i = 0; i < m; ++i) switch (t) {
        case T_F64: ((double *)a->buf)[i] = v[i]; break;
        case T_F32: ((float *)a->buf)[i] = (float)v[i]; break;
        case T_I8: ((int8_t *)a->buf)[i] = (int8_t)llround(v[i]); break;
        case T_U8: ((uint8_t *)a->buf)[i] = (uint8_t)llround(v[i]); break;
        case T_I16: ((int16_t *)a->buf)[i] = (int16_t)llround(v[i]); break;
        case T_U16: ((uint16_t *)a->buf)[i] = (uint16_t)llround(v[i]); break;
        case T_I32: ((int32_t *)a->buf)[i] = (int32_t)llround(v[i]); break;
        case T_U32: ((uint32_t *)a->buf)[i] = (uint32_t)llround(v[i]); break;
        case T_I64: ((int64_t *)a->buf)[i] = (int64_t)llround(v[i]); break;
        case T_U64: ((uint64_t *)a->buf)[i] = v[i] <= 0.0 ? 0u : (uint64_t)nearbyint(v[i]); break;
        default:
            if (a->version == 2) ((int *)a->buf)[i] = v[i] != 0.0;
            else ((bool *)a->buf)[i] = v[i] != 0.0;
        }
}

static void unpack(qt_adapter *a, int t, size_t m)
{
    size_t i;
    double *v = a->vals;
    for (i = 0; i < m; ++i) switch (t) {
        case T_F64: v[i] = ((double *)a->buf)[i]; break;
        case T_F32: v[i] = ((float *)a->buf)[i]; break;
        case T_I8: v[i] = ((int8_t *)a->buf)[i]; break;
        case T_U8: v[i] = ((uint8_t *)a->buf)[i]; break;
        case T_I16: v[i] = ((int16_t *)a->buf)[i]; break;
        case T_U16: v[i] = ((uint16_t *)a->buf)[i]; break;
        case T_I32: v[i] = ((int32_t *)a->buf)[i]; break;
        case T_U32: v[i] = ((uint32_t *)a->buf)[i]; break;
        case T_I64: v[i] = (double)((int64_t *)a->buf)[i]; break;
        case T_U64: v[i] = (double)((uint64_t *)a->buf)[i]; break;
        default: v[i] = a->version == 2 ? (((int *)a->buf)[i] != 0) : ((bool *)a->buf)[i];
        }
}

static int call(qt_adapter *a, void *fn, size_t nvr, size_t nval)
{
    if (a->version == 2) return ((f2_access)fn)(a->inst, a->vrs, nvr, a->buf);
    return ((f3_access)fn)(a->inst, a->vrs, nvr, a->buf, nval);
}

/* The types the n scalars svr[] have, as a bit mask; -1 for an index out of range. */
static long types(const qt_adapter *a, const unsigned *svr, size_t n)
{
    long mask = 0;
    for (size_t i = 0; i < n; ++i) {
        if (svr[i] >= a->n) return -1;
        mask |= 1L << a->type[svr[i]];
    }
    return mask;
}

int qt_set_real(void *c, const unsigned *svr, size_t n, const double *values)
{
    qt_adapter *a = c;
    long mask = types(a, svr, n);
    int worst = 0;
    if (mask < 0) return FMI_ERROR;
    for (int t = 0; t < N_TYPES; ++t) {
        size_t nvr, nval, i;
        int st;
        if (!(mask & (1L << t))) continue;
        collect(a, svr, n, t, &nvr, &nval);
        for (i = 0; i < n; ++i)
            if (a->type[svr[i]] == t) a->vals[position(a, svr[i])] = values[i];
        pack(a, t, nval);
        st = call(a, a->set[t], nvr, nval);
        if (st <= 1) { /* the value the FMU got: rounded as its type holds it */
            unpack(a, t, nval);
            for (i = 0; i < n; ++i)
                if (a->type[svr[i]] == t) a->mirror[svr[i]] = a->vals[position(a, svr[i])];
        }
        release(a, nvr);
        if (st > worst) worst = st;
        if (st > 1) break;
    }
    return worst;
}

int qt_get_real(void *c, const unsigned *svr, size_t n, double *values)
{
    qt_adapter *a = c;
    long mask = types(a, svr, n);
    int worst = 0;
    if (mask < 0) return FMI_ERROR;
    for (int t = 0; t < N_TYPES; ++t) {
        size_t nvr, nval, i;
        int st;
        if (!(mask & (1L << t))) continue;
        collect(a, svr, n, t, &nvr, &nval);
        st = call(a, a->get[t], nvr, nval);
        if (st <= FMI_DISCARD) {
            unpack(a, t, nval);
            for (i = 0; i < n; ++i)
                if (a->type[svr[i]] == t) values[i] = a->vals[position(a, svr[i])];
        }
        release(a, nvr);
        if (st > worst) worst = st;
        if (st > FMI_DISCARD) break;
    }
    return worst;
}

/* fmi2DoStep, or fmi3DoStep without the event outputs (the master has no event handling; a request to terminate
 * is ignored). The FMU is instantiated with early return not allowed: one that returns early anyway, before
 * t + h, did not take the step, and the call answers Discard. */
int qt_do_step(void *c, double t, double h, int no_set_fmu_state_prior)
{
    qt_adapter *a = c;
    bool event = false, terminate = false, early = false;
    double last = t + h;
    int st;
    if (a->version == 2) return ((f2_do_step)a->do_step)(a->inst, t, h, no_set_fmu_state_prior);
    st = ((f3_do_step)a->do_step)(a->inst, t, h, no_set_fmu_state_prior != 0, &event, &terminate, &early, &last);
    if (st <= 1 && early && last < t + h) return FMI_DISCARD;
    return st;
}

size_t qt_adapter_sizeof(void) { return sizeof(qt_adapter); }
