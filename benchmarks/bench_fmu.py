"""Cost of one fmi2DoStep of the controller FMU: in C (a dlopen host loop) and through fmpy.

Run: ``.venv/bin/python benchmarks/bench_fmu.py [--fmu PATH] [--steps N]``. Each doStep is one 1 ms substep
with all inputs set and all outputs read, as a master would do.
"""

from __future__ import annotations

import argparse
import subprocess
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np

BENCH_C = r"""
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "fmi2Functions.h"

static unsigned *parse_vrs(char *s, int *n) {
    unsigned *v = calloc(strlen(s) + 1, sizeof *v);
    char *tok;
    *n = 0;
    for (tok = strtok(s, ","); tok; tok = strtok(NULL, ",")) v[(*n)++] = (unsigned)strtoul(tok, NULL, 10);
    return v;
}

static void logger(fmi2ComponentEnvironment e, fmi2String n, fmi2Status s, fmi2String c, fmi2String m, ...) {
    (void)e; (void)n; (void)s; (void)c; fprintf(stderr, "%s\n", m);
}

int main(int argc, char **argv) {
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    void *lib = dlopen(argv[1], RTLD_NOW);
    int n = atoi(argv[3]), nu, ny, k, i;
    unsigned *in_vr = parse_vrs(argv[4], &nu), *out_vr = parse_vrs(argv[5], &ny);
    double *u, *y, t0, t1, sink = 0.0, dt = atof(argv[6]);
    struct timespec a, b;
    if (!lib) return 3;
    fmi2InstantiateTYPE *inst = (fmi2InstantiateTYPE *)dlsym(lib, "fmi2Instantiate");
    fmi2SetupExperimentTYPE *setup = (fmi2SetupExperimentTYPE *)dlsym(lib, "fmi2SetupExperiment");
    fmi2EnterInitializationModeTYPE *enter =
        (fmi2EnterInitializationModeTYPE *)dlsym(lib, "fmi2EnterInitializationMode");
    fmi2ExitInitializationModeTYPE *exit_ = (fmi2ExitInitializationModeTYPE *)dlsym(lib, "fmi2ExitInitializationMode");
    fmi2DoStepTYPE *step = (fmi2DoStepTYPE *)dlsym(lib, "fmi2DoStep");
    fmi2SetRealTYPE *set = (fmi2SetRealTYPE *)dlsym(lib, "fmi2SetReal");
    fmi2GetRealTYPE *get = (fmi2GetRealTYPE *)dlsym(lib, "fmi2GetReal");
    fmi2FreeInstanceTYPE *freei = (fmi2FreeInstanceTYPE *)dlsym(lib, "fmi2FreeInstance");
    fmi2Component c = inst("bench", fmi2CoSimulation, argv[2], "", &cb, fmi2False, fmi2False);
    u = malloc(sizeof *u * (size_t)nu); y = malloc(sizeof *y * (size_t)ny);
    if (!c || setup(c, fmi2False, 0, 0, fmi2False, 0) || enter(c) || exit_(c)) return 4;
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (k = 0; k < n; k++) {
        for (i = 0; i < nu; i++) u[i] = 0.001 * (double)((k + i) % 7);
        if (set(c, in_vr, (size_t)nu, u) != fmi2OK) return 5;
        if (step(c, k * dt, dt, fmi2True) != fmi2OK) return 6;
        if (get(c, out_vr, (size_t)ny, y) != fmi2OK) return 7;
        sink += y[0];
    }
    clock_gettime(CLOCK_MONOTONIC, &b);
    t0 = (double)a.tv_sec + 1e-9 * (double)a.tv_nsec;
    t1 = (double)b.tv_sec + 1e-9 * (double)b.tv_nsec;
    printf("%.6e %g\n", (t1 - t0) / n, sink);
    freei(c);
    return 0;
}
"""


def bench_c(fmu: Path, md, steps: int) -> float:
    reals = [v for v in md.modelVariables if v.type == "Real"]
    inputs = [v.valueReference for v in reals if v.causality == "input"]
    outputs = [v.valueReference for v in reals if v.causality == "output"]
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        with zipfile.ZipFile(fmu) as zf:
            zf.extractall(work)
        (work / "bench.c").write_text(BENCH_C)
        subprocess.run(["gcc", "-std=c99", "-D_POSIX_C_SOURCE=200809L", "-O2", f"-I{work / 'sources'}", "-o",
                        str(work / "bench"), str(work / "bench.c"), "-ldl"], check=True)
        so = work / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
        res = subprocess.run([str(work / "bench"), str(so), md.guid, str(steps), ",".join(map(str, inputs)),
                              ",".join(map(str, outputs)), repr(float(md.defaultExperiment.stepSize))],
                             capture_output=True, text=True, check=True)
        return float(res.stdout.split()[0])


def bench_fmpy(fmu: Path, md, steps: int) -> float:
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave

    dt = float(md.defaultExperiment.stepSize)
    reals = [v for v in md.modelVariables if v.type == "Real"]
    inputs = [v.valueReference for v in reals if v.causality == "input"]
    outputs = [v.valueReference for v in reals if v.causality == "output"]
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu)), modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="bench")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    u = np.zeros(len(inputs))
    start = time.perf_counter()
    for k in range(steps):
        u[:] = 0.001 * ((k + np.arange(len(inputs))) % 7)
        s.setReal(inputs, list(u))
        s.doStep(k * dt, dt)
        s.getReal(outputs)
    elapsed = (time.perf_counter() - start) / steps
    s.terminate()
    s.freeInstance()
    return elapsed


def main() -> None:
    from fmpy import read_model_description

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fmu", type=Path, default=None, help="FMU to time (default: the cached quadturn_ctrl.fmu)")
    ap.add_argument("--steps", type=int, default=20000)
    args = ap.parse_args()
    if args.fmu is None:
        from quadturn.fmu.controller_fmu import controller_fmu

        args.fmu = controller_fmu()
    md = read_model_description(str(args.fmu))
    n_in = sum(v.causality == "input" for v in md.modelVariables)
    n_out = sum(v.causality == "output" for v in md.modelVariables)
    print(f"{args.fmu} ({n_in} inputs, {n_out} outputs), {args.steps} doSteps of {md.defaultExperiment.stepSize} s")
    c = bench_c(args.fmu, md, args.steps)
    print(f"C host (set all inputs + doStep + get all Real outputs): {c * 1e6:8.2f} us per doStep")
    p = bench_fmpy(args.fmu, md, args.steps // 4)
    print(f"fmpy FMU2Slave (setReal + doStep + getReal):              {p * 1e6:8.2f} us per doStep")


if __name__ == "__main__":
    main()
