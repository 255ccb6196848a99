/* A portable FMI 2.0 (or, compiled with -DFMI3, FMI 3.0 with scalar variables) Co-Simulation host for
 * tests/test_fmu_platforms.py: built natively with gcc, for Windows
 * with mingw-w64 (run under wine) and for aarch64 (run under qemu-user), it loads one platform's binary and
 * replays recorded inputs, writing everything that must be bit-identical across platforms to one file:
 *
 *   host LIB GUID N DT INPUTS.bin IN_VRS OUT_VRS EVERY RESULT.bin
 *
 * INPUTS.bin: N rows of len(IN_VRS) little-endian doubles. Per step k: SetReal/SetFloat64(inputs row k),
 * DoStep(k*DT, DT), GetReal/GetFloat64(OUT_VRS) -> len(OUT_VRS) doubles. After every EVERY-th step also: the
 * serialized FMU state (its size as an 8-byte integer, then its bytes) and the directional derivatives of
 * OUT_VRS w.r.t. each input in turn (len(IN_VRS) columns of len(OUT_VRS) doubles). At the end, a state
 * serialized at step N/2 is deserialized, set and replayed to N: "replay ok" when its outputs equal the first
 * run's bit for bit. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef _WIN32
#include <windows.h>
typedef HMODULE Lib;
static Lib lib_open(const char *path) { return LoadLibraryA(path); }
static void *lib_sym(Lib lib, const char *name) { return (void *)GetProcAddress(lib, name); }
static void lib_close(Lib lib) { FreeLibrary(lib); }
#else
#include <dlfcn.h>
typedef void *Lib;
static Lib lib_open(const char *path) { return dlopen(path, RTLD_NOW | RTLD_LOCAL); }
static void *lib_sym(Lib lib, const char *name) { return dlsym(lib, name); }
static void lib_close(Lib lib) { dlclose(lib); }
#endif

#ifdef FMI3
#include "fmi3FunctionTypes.h" /* types only: the host declares its own pointers named like the functions */
typedef fmi3Instance Inst;
typedef fmi3FMUState State;
typedef fmi3ValueReference Vr;
static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message) {
    (void)env; (void)category;
    fprintf(stderr, "[%d] %s\n", (int)status, message);
}
#define API(X) X(fmi3InstantiateCoSimulation) X(fmi3EnterInitializationMode) X(fmi3ExitInitializationMode) \
    X(fmi3DoStep) X(fmi3Terminate) X(fmi3FreeInstance) X(fmi3SetFloat64) X(fmi3GetFloat64) X(fmi3GetFMUState) \
    X(fmi3SetFMUState) X(fmi3FreeFMUState) X(fmi3SerializedFMUStateSize) X(fmi3SerializeFMUState) \
    X(fmi3DeserializeFMUState) X(fmi3GetDirectionalDerivative)
#else
#include "fmi2FunctionTypes.h"
typedef fmi2Component Inst;
typedef fmi2FMUstate State;
typedef fmi2ValueReference Vr;
static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    (void)env; (void)name; (void)category;
    fprintf(stderr, "[%d] %s\n", (int)status, message);
}
static fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
#define API(X) X(fmi2Instantiate) X(fmi2SetupExperiment) X(fmi2EnterInitializationMode) \
    X(fmi2ExitInitializationMode) X(fmi2DoStep) X(fmi2Terminate) X(fmi2FreeInstance) X(fmi2SetReal) X(fmi2GetReal) \
    X(fmi2GetFMUstate) X(fmi2SetFMUstate) X(fmi2FreeFMUstate) X(fmi2SerializedFMUstateSize) \
    X(fmi2SerializeFMUstate) X(fmi2DeSerializeFMUstate) X(fmi2GetDirectionalDerivative)
#endif

#define DECLARE(name) static name##TYPE *name;
API(DECLARE)
#define LOAD(name) if (!(name = (name##TYPE *)lib_sym(lib, #name))) { fprintf(stderr, #name "\n"); return 0; }
static int load(Lib lib) { API(LOAD) return 1; }

/* The calls the host makes, each 1 on success, in either FMI version. */
#ifdef FMI3
static Inst inst_new(const char *token) {
    return fmi3InstantiateCoSimulation("cross", token, NULL, fmi3False, fmi3False, fmi3False, fmi3False, NULL, 0,
                                       NULL, logger, NULL);
}
static int inst_init(Inst c) {
    return fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0) == fmi3OK &&
           fmi3ExitInitializationMode(c) == fmi3OK;
}
static int set(Inst c, const Vr *vr, size_t n, const double *v) { return fmi3SetFloat64(c, vr, n, v, n) == fmi3OK; }
static int get(Inst c, const Vr *vr, size_t n, double *v) { return fmi3GetFloat64(c, vr, n, v, n) == fmi3OK; }
static int step(Inst c, double t, double h) {
    fmi3Boolean event, terminate, early;
    fmi3Float64 last;
    return fmi3DoStep(c, t, h, fmi3True, &event, &terminate, &early, &last) == fmi3OK;
}
static int get_state(Inst c, State *s) { return fmi3GetFMUState(c, s) == fmi3OK; }
static int set_state(Inst c, State s) { return fmi3SetFMUState(c, s) == fmi3OK; }
static void free_state(Inst c, State *s) { fmi3FreeFMUState(c, s); }
static int state_size(Inst c, State s, size_t *n) { return fmi3SerializedFMUStateSize(c, s, n) == fmi3OK; }
static int serialize(Inst c, State s, unsigned char *b, size_t n) { return fmi3SerializeFMUState(c, s, b, n) == fmi3OK; }
static int deserialize(Inst c, const unsigned char *b, size_t n, State *s) {
    return fmi3DeserializeFMUState(c, b, n, s) == fmi3OK;
}
static int derivative(Inst c, const Vr *out, size_t ny, const Vr *in, size_t nu, const double *seed, double *dy) {
    return fmi3GetDirectionalDerivative(c, out, ny, in, nu, seed, nu, dy, ny) == fmi3OK;
}
static int inst_end(Inst c) {
    int ok = fmi3Terminate(c) == fmi3OK;
    fmi3FreeInstance(c);
    return ok;
}
#else
static Inst inst_new(const char *guid) {
    return fmi2Instantiate("cross", fmi2CoSimulation, guid, "", &cb, fmi2False, fmi2False);
}
static int inst_init(Inst c) {
    return fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) == fmi2OK &&
           fmi2EnterInitializationMode(c) == fmi2OK && fmi2ExitInitializationMode(c) == fmi2OK;
}
static int set(Inst c, const Vr *vr, size_t n, const double *v) { return fmi2SetReal(c, vr, n, v) == fmi2OK; }
static int get(Inst c, const Vr *vr, size_t n, double *v) { return fmi2GetReal(c, vr, n, v) == fmi2OK; }
static int step(Inst c, double t, double h) { return fmi2DoStep(c, t, h, fmi2True) == fmi2OK; }
static int get_state(Inst c, State *s) { return fmi2GetFMUstate(c, s) == fmi2OK; }
static int set_state(Inst c, State s) { return fmi2SetFMUstate(c, s) == fmi2OK; }
static void free_state(Inst c, State *s) { fmi2FreeFMUstate(c, s); }
static int state_size(Inst c, State s, size_t *n) { return fmi2SerializedFMUstateSize(c, s, n) == fmi2OK; }
static int serialize(Inst c, State s, unsigned char *b, size_t n) {
    return fmi2SerializeFMUstate(c, s, (fmi2Byte *)b, n) == fmi2OK;
}
static int deserialize(Inst c, const unsigned char *b, size_t n, State *s) {
    return fmi2DeSerializeFMUstate(c, (const fmi2Byte *)b, n, s) == fmi2OK;
}
static int derivative(Inst c, const Vr *out, size_t ny, const Vr *in, size_t nu, const double *seed, double *dy) {
    return fmi2GetDirectionalDerivative(c, out, ny, in, nu, seed, dy) == fmi2OK;
}
static int inst_end(Inst c) {
    int ok = fmi2Terminate(c) == fmi2OK;
    fmi2FreeInstance(c);
    return ok;
}
#endif

static Vr *parse_vrs(const char *s, size_t *n) {
    Vr *v = calloc(strlen(s) + 1, sizeof *v);
    const char *p = s;
    char *end;
    *n = 0;
    while (*p) {
        v[(*n)++] = (Vr)strtoul(p, &end, 10);
        p = *end == ',' ? end + 1 : end;
        if (end == p && *p) return NULL;
    }
    return v;
}

int main(int argc, char **argv) {
    Lib lib;
    size_t nu, ny, i, j;
    long n, every, k, half;
    double dt;
    Vr *in_vr, *out_vr;
    double *u, *y, *seed, *dy, *y_half;
    FILE *fin, *fout;
    Inst c;
    State st = NULL, mid = NULL;
    unsigned char *blob = NULL, *mid_blob = NULL;
    size_t size = 0, mid_size = 0;
    int replay_ok = 1;
    if (argc != 10) { fprintf(stderr, "usage: host LIB GUID N DT INPUTS IN_VRS OUT_VRS EVERY RESULT\n"); return 2; }
    lib = lib_open(argv[1]);
    if (!lib) { fprintf(stderr, "cannot load %s\n", argv[1]); return 3; }
    if (!load(lib)) return 10;
    n = atol(argv[3]);
    dt = atof(argv[4]);
    every = atol(argv[8]);
    in_vr = parse_vrs(argv[6], &nu);
    out_vr = parse_vrs(argv[7], &ny);
    if (!in_vr || !out_vr || n < 2 || every < 1) return 2;
    half = n / 2;
    u = malloc(sizeof(double) * nu * (size_t)n);
    y = malloc(sizeof(double) * ny);
    y_half = malloc(sizeof(double) * ny * (size_t)(n - half));
    seed = calloc(nu, sizeof(double));
    dy = malloc(sizeof(double) * ny);
    fin = fopen(argv[5], "rb");
    fout = fopen(argv[9], "wb");
    if (!fin || !fout || fread(u, sizeof(double), nu * (size_t)n, fin) != nu * (size_t)n) return 4;
    c = inst_new(argv[2]);
    if (!c) return 5;
    if (!inst_init(c)) return 6;
    for (k = 0; k < n; k++) {
        if (k == half) {  /* keep a serialized state to replay the second half from */
            if (!get_state(c, &mid) || !state_size(c, mid, &mid_size)) return 7;
            mid_blob = malloc(mid_size);
            if (!serialize(c, mid, mid_blob, mid_size)) return 7;
            free_state(c, &mid);
        }
        if (!set(c, in_vr, nu, u + nu * (size_t)k)) return 8;
        if (!step(c, k * dt, dt)) return 9;
        if (!get(c, out_vr, ny, y)) return 11;
        fwrite(y, sizeof(double), ny, fout);
        if (k >= half) memcpy(y_half + ny * (size_t)(k - half), y, sizeof(double) * ny);
        if ((k + 1) % every == 0) {
            unsigned long long s64;
            if (!get_state(c, &st) || !state_size(c, st, &size)) return 12;
            blob = realloc(blob, size);
            if (!serialize(c, st, blob, size)) return 12;
            s64 = size;
            fwrite(&s64, sizeof s64, 1, fout);
            fwrite(blob, 1, size, fout);
            for (i = 0; i < nu; i++) {
                seed[i] = 1.0;
                if (!derivative(c, out_vr, ny, in_vr, nu, seed, dy)) return 13;
                seed[i] = 0.0;
                fwrite(dy, sizeof(double), ny, fout);
            }
        }
    }
    /* the second half again, from the serialized state of step N/2 */
    if (!deserialize(c, mid_blob, mid_size, &mid) || !set_state(c, mid)) return 14;
    for (k = half; k < n; k++) {
        if (!set(c, in_vr, nu, u + nu * (size_t)k) || !step(c, k * dt, dt) || !get(c, out_vr, ny, y)) return 15;
        for (j = 0; j < ny; j++)
            if (memcmp(&y[j], &y_half[ny * (size_t)(k - half) + j], sizeof(double)) != 0) replay_ok = 0;
    }
    free_state(c, &mid);
    free_state(c, &st);
    if (!inst_end(c)) return 16;
    fclose(fin);
    fclose(fout);
    free(u); free(y); free(y_half); free(seed); free(dy); free(blob); free(mid_blob); free(in_vr); free(out_vr);
    lib_close(lib);
    printf(replay_ok ? "replay ok\n" : "replay differs\n");
    return 0;
}
