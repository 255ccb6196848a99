/* The fixed-step Gauss-Seidel algorithm of execution.py in C, per step k: the recorder's row at t_k when one is
 * due (every signal as it stands at t_k: the plant's state, each FMU's values after the doStep that ended at t_k),
 * the FMUs in order, then the plant.
 *
 * It knows FMI 2.0 (fmi2SetReal, fmi2DoStep, fmi2Get{Real,Integer,Boolean} through the FMUs' own function
 * pointers) and a plant only as two functions (set_input, step) over an opaque pointer. Every input and every
 * recorded column is read through a pointer to its source value (a plant output, an FMU's output buffer, a
 * recorder buffer), so a connection costs one load. The Python master applies events and reports progress
 * between calls; qt_steps runs the stretches in between. Bit-identical to the Python loop in execution.py and
 * Recorder.record in observer.py (tests/test_native.py). The replay's frames (observer.FrameRecorder) are recorded
 * the same way, with a second recorder that reads no FMU, so that they end no stretch. */
#include <math.h>
#include <stddef.h>

typedef int (*fmi2_real_fn)(void *c, const unsigned *vr, size_t n, double *v);
typedef int (*fmi2_int_fn)(void *c, const unsigned *vr, size_t n, int *v);
typedef int (*fmi2_do_step_fn)(void *c, double t, double h, int no_set_fmu_state_prior);

/* Sensor models on an FMU's inputs (sensing.py, the reference): per sensed input index[j], a delay of delay[j]
 * steps through the ring at roff[j], the additive term add[(k - *k0) n + j] of the current block, quantisation
 * to quant[j] when > 0. */
typedef struct {
    size_t n;
    const long *index, *delay, *roff;
    double *ring;
    const double *quant, *add;
    const long *k0;
    long rows;
    int *primed;
} qt_sense;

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
    qt_sense *sense;            /* NULL: exact signals */
} qt_fmu;

/* What the recorder reads from one FMU on a record step (observer.Recorder.reads): its Real, Integer and Boolean
 * variables, each scattered into `merged` at `order`. */
typedef struct {
    void *c;
    fmi2_real_fn get_real;
    fmi2_int_fn get_int[2]; /* fmi2GetInteger, fmi2GetBoolean */
    const unsigned *rvr;
    size_t nr;
    double *rval;
    const long *rorder;
    const unsigned *ivr[2];
    size_t ni[2];
    int *ival[2];
    const long *iorder[2];
    double *merged;
} qt_read;

typedef struct {
    long next, every;   /* the next record step, and the steps between records */
    long rows, max_rows;
    double *data;       /* rows x (1 + ncols), row-major: time, then the columns */
    size_t ncols;
    const double *const *src;
    long n_reads;
    qt_read *reads;
    long read_index, read_call, read_status; /* a failed read: which FMU, 0 Real / 1 Integer / 2 Boolean */
} qt_recorder;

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
    qt_recorder rec;
    qt_recorder frames;     /* the 3D replay's frames: no reads (next -1: none) */
    /* why the last call stopped */
    long k;
    long fmu_index, fmu_call, fmu_status; /* fmu_call: 0 fmi2SetReal, 1 fmi2DoStep, 2 fmi2GetReal */
    int plant_code;
} qt_algorithm;

enum { RUN_DONE = 0, RUN_PLANT = 1, RUN_INPUT = 2, RUN_FMU = 3, RUN_RECORD = 4, RUN_SENSE = 5 };

/* FmuSensing.apply on the gathered inputs of step k. */
static void sense(qt_sense *s, double *ival, long k)
{
    const double *add = s->add + (size_t)(k - *s->k0) * s->n;
    if (!*s->primed) {
        for (size_t j = 0; j < s->n; ++j)
            for (long m = 0; s->delay[j] && m <= s->delay[j]; ++m) s->ring[s->roff[j] + m] = ival[s->index[j]];
        *s->primed = 1;
    }
    for (size_t j = 0; j < s->n; ++j) {
        double v = ival[s->index[j]];
        long d = s->delay[j];
        if (d) {
            double *r = s->ring + s->roff[j];
            r[k % (d + 1)] = v;
            v = r[(k + 1) % (d + 1)];
        }
        v = v + add[j];
        double q = s->quant[j];
        if (q > 0.0) v = floor(v / q + 0.5) * q;
        ival[s->index[j]] = v;
    }
}

static int fmu_fail(qt_algorithm *a, long i, long call, int status)
{
    a->fmu_index = i;
    a->fmu_call = call;
    a->fmu_status = status;
    return RUN_FMU;
}

/* The FMU phase of step k (t = k h). */
static int qt_fmus(qt_algorithm *a, long k)
{
    double t = (double)k * a->h;
    for (long i = 0; i < a->n_fmus; ++i) {
        const qt_sense *s = a->fmus[i].sense;
        if (s && (k < *s->k0 || k >= *s->k0 + s->rows)) {
            a->fmu_index = i; /* its next block of noise, from Python */
            return RUN_SENSE;
        }
    }
    for (long i = 0; i < a->n_fmus; ++i) {
        qt_fmu *f = a->fmus + i;
        int st;
        if (f->ni) {
            for (size_t j = 0; j < f->ni; ++j) f->ival[j] = *f->isrc[j];
            if (f->sense) sense(f->sense, f->ival, k);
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
static int qt_plant(qt_algorithm *a)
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

static int read_fail(qt_recorder *r, long i, long call, int status)
{
    r->read_index = i;
    r->read_call = call;
    r->read_status = status;
    return RUN_RECORD;
}

/* Recorder.record (FrameRecorder.record): one row at t when k is a record step (and the table has room); fmi2Error
 * or worse fails. */
static int record(qt_recorder *r, double h, long k)
{
    if (k != r->next || r->rows >= r->max_rows) return RUN_DONE;
    for (long i = 0; i < r->n_reads; ++i) {
        qt_read *d = r->reads + i;
        if (d->nr) {
            int st = d->get_real(d->c, d->rvr, d->nr, d->rval);
            if (st >= 3) return read_fail(r, i, 0, st);
            for (size_t j = 0; j < d->nr; ++j) d->merged[d->rorder[j]] = d->rval[j];
        }
        for (int m = 0; m < 2; ++m) {
            if (!d->ni[m]) continue;
            int st = d->get_int[m](d->c, d->ivr[m], d->ni[m], d->ival[m]);
            if (st >= 3) return read_fail(r, i, 1 + m, st);
            for (size_t j = 0; j < d->ni[m]; ++j) d->merged[d->iorder[m][j]] = (double)d->ival[m][j];
        }
    }
    double *row = r->data + (size_t)r->rows * (1 + r->ncols);
    row[0] = (double)k * h;
    for (size_t j = 0; j < r->ncols; ++j) row[1 + j] = *r->src[j];
    r->rows += 1;
    r->next += r->every;
    return RUN_DONE;
}

int qt_record(qt_algorithm *a, long k) { return record(&a->rec, a->h, k); }

/* The replay's frame at step k when one is due (it reads no FMU: never fails). */
void qt_record_frame(qt_algorithm *a, long k) { record(&a->frames, a->h, k); }

/* Whole steps k0 .. k1-1. a->k is the next step to run: k1, or where it stopped (after the step when the plant
 * stopped, at the step when an FMU or the plant input refused or a sensor block ran out). */
int qt_steps(qt_algorithm *a, long k0, long k1)
{
    for (long k = k0; k < k1; ++k) {
        a->k = k;
        int r = qt_record(a, k);
        record(&a->frames, a->h, k);
        if (!r) r = qt_fmus(a, k);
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
size_t qt_read_sizeof(void) { return sizeof(qt_read); }
