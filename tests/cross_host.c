/* A portable FMI 2.0 Co-Simulation host for tests/test_fmu_platforms.py: built natively with gcc, for Windows
 * with mingw-w64 (run under wine) and for aarch64 (run under qemu-user), it loads one platform's binary and
 * replays recorded inputs, writing everything that must be bit-identical across platforms to one file:
 *
 *   host LIB GUID N DT INPUTS.bin IN_VRS OUT_VRS EVERY RESULT.bin
 *
 * INPUTS.bin: N rows of len(IN_VRS) little-endian doubles. Per step k: fmi2SetReal(inputs row k),
 * fmi2DoStep(k*DT, DT), fmi2GetReal(OUT_VRS) -> len(OUT_VRS) doubles. After every EVERY-th step also: the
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

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    (void)env; (void)name; (void)category;
    fprintf(stderr, "[%d] %s\n", (int)status, message);
}

static unsigned *parse_vrs(const char *s, size_t *n) {
    unsigned *v = calloc(strlen(s) + 1, sizeof *v);
    const char *p = s;
    char *end;
    *n = 0;
    while (*p) {
        v[(*n)++] = (unsigned)strtoul(p, &end, 10);
        p = *end == ',' ? end + 1 : end;
        if (end == p && *p) return NULL;
    }
    return v;
}

#define LOAD(name) name##TYPE *name = (name##TYPE *)lib_sym(lib, #name); if (!name) { fprintf(stderr, #name "\n"); return 10; }

int main(int argc, char **argv) {
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    Lib lib;
    size_t nu, ny, i, j;
    long n, every, k, half;
    double dt;
    unsigned *in_vr, *out_vr;
    double *u, *y, *seed, *dy, *y_half;
    FILE *fin, *fout;
    fmi2Component c;
    fmi2FMUstate st = NULL, mid = NULL;
    unsigned char *blob = NULL, *mid_blob = NULL;
    size_t size = 0, mid_size = 0;
    int replay_ok = 1;
    if (argc != 10) { fprintf(stderr, "usage: host LIB GUID N DT INPUTS IN_VRS OUT_VRS EVERY RESULT\n"); return 2; }
    lib = lib_open(argv[1]);
    if (!lib) { fprintf(stderr, "cannot load %s\n", argv[1]); return 3; }
    LOAD(fmi2Instantiate) LOAD(fmi2SetupExperiment) LOAD(fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationMode) LOAD(fmi2DoStep) LOAD(fmi2Terminate) LOAD(fmi2FreeInstance)
    LOAD(fmi2SetReal) LOAD(fmi2GetReal) LOAD(fmi2GetFMUstate) LOAD(fmi2SetFMUstate) LOAD(fmi2FreeFMUstate)
    LOAD(fmi2SerializedFMUstateSize) LOAD(fmi2SerializeFMUstate) LOAD(fmi2DeSerializeFMUstate)
    LOAD(fmi2GetDirectionalDerivative)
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
    c = fmi2Instantiate("cross", fmi2CoSimulation, argv[2], "", &cb, fmi2False, fmi2False);
    if (!c) return 5;
    if (fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK) return 6;
    if (fmi2EnterInitializationMode(c) != fmi2OK || fmi2ExitInitializationMode(c) != fmi2OK) return 6;
    for (k = 0; k < n; k++) {
        if (k == half) {  /* keep a serialized state to replay the second half from */
            if (fmi2GetFMUstate(c, &mid) != fmi2OK || fmi2SerializedFMUstateSize(c, mid, &mid_size) != fmi2OK) return 7;
            mid_blob = malloc(mid_size);
            if (fmi2SerializeFMUstate(c, mid, (fmi2Byte *)mid_blob, mid_size) != fmi2OK) return 7;
            fmi2FreeFMUstate(c, &mid);
        }
        if (fmi2SetReal(c, in_vr, nu, u + nu * (size_t)k) != fmi2OK) return 8;
        if (fmi2DoStep(c, k * dt, dt, fmi2True) != fmi2OK) return 9;
        if (fmi2GetReal(c, out_vr, ny, y) != fmi2OK) return 11;
        fwrite(y, sizeof(double), ny, fout);
        if (k >= half) memcpy(y_half + ny * (size_t)(k - half), y, sizeof(double) * ny);
        if ((k + 1) % every == 0) {
            unsigned long long s64;
            if (fmi2GetFMUstate(c, &st) != fmi2OK || fmi2SerializedFMUstateSize(c, st, &size) != fmi2OK) return 12;
            blob = realloc(blob, size);
            if (fmi2SerializeFMUstate(c, st, (fmi2Byte *)blob, size) != fmi2OK) return 12;
            s64 = size;
            fwrite(&s64, sizeof s64, 1, fout);
            fwrite(blob, 1, size, fout);
            for (i = 0; i < nu; i++) {
                seed[i] = 1.0;
                if (fmi2GetDirectionalDerivative(c, out_vr, ny, in_vr, nu, seed, dy) != fmi2OK) return 13;
                seed[i] = 0.0;
                fwrite(dy, sizeof(double), ny, fout);
            }
        }
    }
    /* the second half again, from the serialized state of step N/2 */
    if (fmi2DeSerializeFMUstate(c, (fmi2Byte *)mid_blob, mid_size, &mid) != fmi2OK) return 14;
    if (fmi2SetFMUstate(c, mid) != fmi2OK) return 14;
    for (k = half; k < n; k++) {
        if (fmi2SetReal(c, in_vr, nu, u + nu * (size_t)k) != fmi2OK) return 15;
        if (fmi2DoStep(c, k * dt, dt, fmi2True) != fmi2OK) return 15;
        if (fmi2GetReal(c, out_vr, ny, y) != fmi2OK) return 15;
        for (j = 0; j < ny; j++)
            if (memcmp(&y[j], &y_half[ny * (size_t)(k - half) + j], sizeof(double)) != 0) replay_ok = 0;
    }
    fmi2FreeFMUstate(c, &mid);
    fmi2FreeFMUstate(c, &st);
    if (fmi2Terminate(c) != fmi2OK) return 16;
    fmi2FreeInstance(c);
    fclose(fin);
    fclose(fout);
    free(u); free(y); free(y_half); free(seed); free(dy); free(blob); free(mid_blob); free(in_vr); free(out_vr);
    lib_close(lib);
    printf(replay_ok ? "replay ok\n" : "replay differs\n");
    return 0;
}
