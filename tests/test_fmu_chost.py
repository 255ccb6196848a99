"""A tiny C host (no Python) loads the FMU binary with dlopen: stepping, robustness, memory."""

import shutil
import struct
import subprocess
import zipfile

import numpy as np
import pytest
from fmu_models import TOY_DT, TOY_ID, built_toy_fmu, python_reference, toy_inputs

HOST_C = r"""
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

static int n_logged = 0;
static long n_live = 0;
static void *counting_calloc(size_t n, size_t size) { n_live++; return calloc(n, size); }
static void counting_free(void *p) { if (p) n_live--; free(p); }
static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    (void)env; (void)name; (void)category;
    n_logged++;
    if (getenv("HOST_VERBOSE")) fprintf(stderr, "[%d] %s\n", (int)status, message);
}

#define LOAD(name) name##TYPE *name = (name##TYPE *)dlsym(lib, #name); if (!name) { return 10; }

static long rss_pages(void) {
    long size = 0, resident = 0;
    FILE *f = fopen("/proc/self/statm", "r");
    if (!f) return -1;
    if (fscanf(f, "%ld %ld", &size, &resident) != 2) resident = -1;
    fclose(f);
    return resident;
}

static unsigned *parse_vrs(const char *s, int *n) {
    unsigned *v = calloc(strlen(s) + 1, sizeof *v);
    char *copy = malloc(strlen(s) + 1), *tok;
    strcpy(copy, s);
    *n = 0;
    for (tok = strtok(copy, ","); tok; tok = strtok(NULL, ",")) v[(*n)++] = (unsigned)strtoul(tok, NULL, 10);
    free(copy);
    return v;
}

int main(int argc, char **argv) {
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    void *lib;
    const char *mode;
    if (argc < 4) return 2;
    lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "%s\n", dlerror()); return 3; }
    mode = argv[3];
    LOAD(fmi2Instantiate) LOAD(fmi2SetupExperiment) LOAD(fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationMode) LOAD(fmi2DoStep) LOAD(fmi2Terminate) LOAD(fmi2FreeInstance)
    LOAD(fmi2SetReal) LOAD(fmi2GetReal) LOAD(fmi2GetFMUstate) LOAD(fmi2FreeFMUstate) LOAD(fmi2SetDebugLogging)

    if (strcmp(mode, "run") == 0) {  /* run GUID run N DT inputs.bin in_vrs outputs.bin out_vrs */
        int n = atoi(argv[4]), nu, ny, k;
        double dt = atof(argv[5]);
        unsigned *in_vr = parse_vrs(argv[7], &nu), *out_vr = parse_vrs(argv[9], &ny);
        double *u = malloc(sizeof(double) * (size_t)(nu > 0 ? nu : 1)), *y = malloc(sizeof(double) * (size_t)ny);
        FILE *fin = fopen(argv[6], "rb"), *fout = fopen(argv[8], "wb");
        fmi2Component c = fmi2Instantiate("host", fmi2CoSimulation, argv[2], "", &cb, fmi2False, fmi2False);
        if (!c || !fin || !fout) return 4;
        if (fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK) return 5;
        if (fmi2EnterInitializationMode(c) != fmi2OK || fmi2ExitInitializationMode(c) != fmi2OK) return 6;
        for (k = 0; k < n; k++) {
            if (fread(u, sizeof(double), (size_t)nu, fin) != (size_t)nu) return 7;
            if (fmi2SetReal(c, in_vr, (size_t)nu, u) != fmi2OK) return 8;
            if (fmi2DoStep(c, k * dt, dt, fmi2True) != fmi2OK) return 9;
            if (fmi2GetReal(c, out_vr, (size_t)ny, y) != fmi2OK) return 11;
            fwrite(y, sizeof(double), (size_t)ny, fout);
        }
        if (fmi2Terminate(c) != fmi2OK) return 12;
        fmi2FreeInstance(c);
        fclose(fin);
        fclose(fout);
        free(u); free(y); free(in_vr); free(out_vr);
        printf("ok\n");
    } else if (strcmp(mode, "cycles") == 0) {  /* cycles GUID N: N warm-up cycles, then N measured ones */
        int n = atoi(argv[4]), k;
        long rss_warm = 0;
        cb.allocateMemory = counting_calloc;
        cb.freeMemory = counting_free;
        rss_pages(); /* the first fopen/fscanf itself grows RSS by a few pages */
        for (k = 0; k < 2 * n; k++) {
            fmi2FMUstate s = NULL;
            fmi2Component c = fmi2Instantiate("cycle", fmi2CoSimulation, argv[2], "", &cb, fmi2False, fmi2False);
            if (!c) return 4;
            fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
            fmi2EnterInitializationMode(c);
            fmi2ExitInitializationMode(c);
            fmi2DoStep(c, 0.0, 0.05, fmi2True);
            fmi2GetFMUstate(c, &s);
            fmi2FreeFMUstate(c, &s);
            fmi2Terminate(c);
            fmi2FreeInstance(c);
            if (k == n - 1) rss_warm = rss_pages();
        }
        printf("%ld %ld %ld\n", rss_warm, rss_pages(), n_live);
    } else if (strcmp(mode, "robust") == 0) {  /* NULL pointers and illegal calls: must not crash */
        fmi2Component c;
        double v = 0.0;
        unsigned vr = 0;
        if (fmi2Instantiate("x", fmi2CoSimulation, argv[2], "", NULL, fmi2False, fmi2False) != NULL) return 20;
        if (fmi2Instantiate(NULL, fmi2CoSimulation, argv[2], "", &cb, fmi2False, fmi2False) != NULL) return 21;
        if (fmi2Instantiate("x", fmi2ModelExchange, argv[2], "", &cb, fmi2False, fmi2False) != NULL) return 22;
        if (fmi2Instantiate("x", fmi2CoSimulation, NULL, "", &cb, fmi2False, fmi2False) != NULL) return 23;
        fmi2FreeInstance(NULL);
        if (fmi2DoStep(NULL, 0.0, 0.01, fmi2True) != fmi2Error) return 24;
        if (fmi2GetReal(NULL, &vr, 1, &v) != fmi2Error) return 25;
        c = fmi2Instantiate("x", fmi2CoSimulation, argv[2], NULL, &cb, fmi2False, fmi2True);
        if (!c) return 26;
        if (fmi2SetDebugLogging(c, fmi2True, 0, NULL) != fmi2OK) return 27;
        if (fmi2DoStep(c, 0.0, 0.01, fmi2True) != fmi2Error) return 28;
        if (fmi2SetReal(c, NULL, 1, &v) != fmi2Error) return 29;
        if (fmi2SetReal(c, &vr, 1, NULL) != fmi2Error) return 30;
        if (fmi2GetFMUstate(c, NULL) != fmi2Error) return 31;
        fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
        fmi2EnterInitializationMode(c);
        fmi2ExitInitializationMode(c);
        if (fmi2GetReal(c, &vr, 1, NULL) != fmi2Error) return 32;
        if (fmi2DoStep(c, 0.0, 0.01, fmi2True) != fmi2OK) return 33;
        fmi2Terminate(c);
        fmi2FreeInstance(c);
        printf("%d\n", n_logged);
    } else if (strcmp(mode, "states") == 0) {  /* corrupted and foreign states, buffers of their exact size */
        LOAD(fmi2SerializedFMUstateSize) LOAD(fmi2SerializeFMUstate) LOAD(fmi2DeSerializeFMUstate)
        LOAD(fmi2SetFMUstate)
        fmi2Component a = fmi2Instantiate("a", fmi2CoSimulation, argv[2], "", &cb, fmi2False, fmi2False);
        fmi2Component b = fmi2Instantiate("b", fmi2CoSimulation, argv[2], "", &cb, fmi2False, fmi2False);
        fmi2FMUstate sa = NULL, sb = NULL, d = NULL;
        size_t n = 0, len, i;
        int refused = 0;
        unsigned char *blob, *bad;
        if (!a || !b) return 4;
        fmi2SetupExperiment(a, fmi2False, 0.0, 0.0, fmi2False, 0.0);
        fmi2EnterInitializationMode(a);
        fmi2ExitInitializationMode(a);
        fmi2DoStep(a, 0.0, 0.05, fmi2True);
        if (fmi2GetFMUstate(a, &sa) != fmi2OK || fmi2GetFMUstate(b, &sb) != fmi2OK) return 40;
        if (fmi2SerializedFMUstateSize(a, sa, &n) != fmi2OK) return 41;
        blob = malloc(n);
        if (fmi2SerializeFMUstate(a, sa, (fmi2Byte *)blob, n) != fmi2OK) return 42;
        for (len = 0; len <= n + 1; len++) {  /* every truncation and one extension */
            bad = malloc(len ? len : 1);
            memcpy(bad, blob, len < n ? len : n);
            if (len > n) bad[n] = 0;
            if (fmi2DeSerializeFMUstate(a, (fmi2Byte *)bad, len, &d) != fmi2OK) refused++;
            else if (len != n || fmi2FreeFMUstate(a, &d) != fmi2OK) return 43;
            free(bad);
        }
        for (i = 0; i < 8 * n; i++) {  /* every single-bit flip */
            bad = malloc(n);
            memcpy(bad, blob, n);
            bad[i / 8] ^= (unsigned char)(1u << (i % 8));
            if (fmi2DeSerializeFMUstate(a, (fmi2Byte *)bad, n, &d) != fmi2Error || d) return 44;
            refused++;
            free(bad);
        }
        if (fmi2SetFMUstate(a, sb) != fmi2Error || fmi2GetFMUstate(a, &sb) != fmi2Error) return 45;
        if (fmi2FreeFMUstate(a, &sb) != fmi2Error || !sb) return 46;
        if (fmi2SerializeFMUstate(a, sb, (fmi2Byte *)blob, n) != fmi2Error) return 47;
        if (fmi2SetFMUstate(a, sa) != fmi2OK || fmi2DoStep(a, 0.05, 0.01, fmi2True) != fmi2OK) return 48;
        fmi2FreeFMUstate(a, &sa);
        fmi2FreeFMUstate(b, &sb);
        free(blob);
        fmi2FreeInstance(a);
        fmi2FreeInstance(b);
        printf("%lu %d\n", (unsigned long)n, refused);
    }
    dlclose(lib);
    return 0;
}
"""


@pytest.fixture(scope="module")
def host(tmp_path_factory):
    """(host executable, path of the extracted .so, GUID, model description) for the toy FMU."""
    from fmpy import read_model_description

    fmu = built_toy_fmu()
    work = tmp_path_factory.mktemp("chost")
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(work / "fmu")
    (work / "host.c").write_text(HOST_C)
    exe = work / "host"
    subprocess.run(["gcc", "-std=c99", "-D_POSIX_C_SOURCE=200809L", "-O1", "-Wall",
                    "-Werror=implicit-function-declaration", f"-I{work / 'fmu' / 'sources'}", "-o", str(exe),
                    str(work / "host.c"), "-ldl"], check=True)
    md = read_model_description(str(fmu))
    return exe, work / "fmu" / "binaries" / "linux64" / f"{TOY_ID}.so", md, work


def _vrs(md, causality, types=("Real",)):
    return [v.valueReference for v in md.modelVariables if v.causality == causality and v.type in types]


def test_c_host_runs_1000_steps_and_matches_casadi(host):
    exe, so, md, work = host
    n = 1000
    u = toy_inputs(np.arange(n) * TOY_DT)
    (work / "u.bin").write_bytes(u.astype("<f8").tobytes())
    in_vr, out_vr = _vrs(md, "input"), _vrs(md, "output")
    res = subprocess.run([str(exe), str(so), md.guid, "run", str(n), repr(TOY_DT), str(work / "u.bin"),
                          ",".join(map(str, in_vr)), str(work / "y.bin"), ",".join(map(str, out_vr))],
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "ok"
    y = np.frombuffer((work / "y.bin").read_bytes(), dtype="<f8").reshape(n, len(out_vr))
    real_cols = [i for i, v in enumerate(v for v in md.modelVariables if v.causality == "output") if v.type == "Real"]
    np.testing.assert_allclose(y, python_reference(u)[:, real_cols], rtol=0, atol=1e-12)


def test_c_host_null_pointers_and_illegal_calls_do_not_crash(host):
    exe, so, md, _ = host
    res = subprocess.run([str(exe), str(so), md.guid, "robust"], capture_output=True, text=True, timeout=60,
                         env={"HOST_VERBOSE": "1"})
    assert res.returncode == 0, (res.returncode, res.stderr)
    assert int(res.stdout) >= 10  # every rejected call logged something
    assert "not allowed in state Instantiated" in res.stderr
    assert "is NULL" in res.stderr


def test_1000_instantiate_free_cycles_do_not_grow_memory(host):
    exe, so, md, _ = host
    res = subprocess.run([str(exe), str(so), md.guid, "cycles", "1000"], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    warm, end, live = map(int, res.stdout.split())
    assert live == 0  # every block the FMU took from allocateMemory went back through freeMemory
    assert warm > 0 and end - warm <= 4, (warm, end)  # pages; leaking one instance per cycle would be > 100


@pytest.mark.skipif(not shutil.which("valgrind"), reason="valgrind not installed")
@pytest.mark.parametrize("args", [["cycles", "50"], ["robust"], ["states"]])
def test_valgrind_finds_no_memory_errors_or_leaks(host, args):
    exe, so, md, _ = host
    res = subprocess.run(["valgrind", "--leak-check=full", "--errors-for-leak-kinds=definite,indirect",
                          "--error-exitcode=9", str(exe), str(so), md.guid, *args],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr[-3000:]


def test_c_host_corrupted_and_foreign_states_are_refused(host):
    """Every truncation, extension and single-bit flip of a serialized state is refused, and so are states of
    another instance (see test_fmu_robustness.py for the state left unchanged and the log lines)."""
    exe, so, md, _ = host
    res = subprocess.run([str(exe), str(so), md.guid, "states"], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, (res.returncode, res.stderr)
    n, refused = map(int, res.stdout.split())
    assert refused == (n + 1) + 8 * n  # all lengths 0..n+1 but n, every bit of n bytes


def test_serialized_state_has_a_versioned_header(host):
    """The serialized bytes: magic, version, payload size, GUID, payload, 8-byte checksum (all checked on
    deserialize, see test_fmu_robustness.py)."""
    from fmu_models import Slave

    s = Slave(built_toy_fmu())
    try:
        s.init()
        blob = s.fmu.serializeFMUstate(s.fmu.getFMUstate())
        magic, version, size = struct.unpack("<III", bytes(blob[:12]))
        assert (magic, version) == (0x51544653, 2)
        assert len(blob) == 12 + 64 + size + 8
        assert md_guid_in(blob, s.md.guid)
    finally:
        s.fmu.freeInstance()


def md_guid_in(blob, guid):
    return guid.encode() in bytes(blob)


def test_gcc_is_available():
    assert shutil.which("gcc")


def test_binary_exports_exactly_the_fmi2_api(host):
    """Every fmi2 function of the header is exported and nothing else (no clash between FMUs in one process)."""
    import re

    _, so, _, work = host
    header = (work / "fmu" / "sources" / "fmi2Functions.h").read_text()
    wanted = set(re.findall(r"FMI2_Export\s+fmi2\w+TYPE\s+(fmi2\w+)", header))
    nm = subprocess.run(["nm", "-D", "--defined-only", str(so)], capture_output=True, text=True, check=True)
    exported = {line.split()[-1] for line in nm.stdout.splitlines() if line.split()[1] in "TD"}
    assert len(wanted) == 44 and exported == wanted
