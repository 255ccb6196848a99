"""The CLI's start-up: median wall time of the installed ``quadturn`` command (the venv's console script, a new
process each time, as a script or a test calls it) for ``quadturn --version``, ``quadturn list`` and a 1 s run of a
shipped scenario (``quadturn run NAME --set duration=1 --quiet --out DIR``: set-up, the run, its folder with
``report.html``).

Not a test. Goal (issue 30): the 1 s run under 0.6 s. The FMU cache is warmed by one untimed run first (the
first run of a fresh cache builds the controller FMU). ``--command`` times another install of quadturn (e.g. an
older checkout's venv) with the same options, for before/after figures measured in one run. The floor of this
design is timed in the same run: the interpreter alone (``python -c pass``) and the bare imports of the libraries
a run needs (:data:`FLOOR`, with the one OpenBLAS thread the console gives itself). The load average is printed
before and after.

    .venv/bin/python benchmarks/bench_cli.py [--repeat 7] [--scenario straight_trot] [--command PATH ...]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from installed import INSTALLED, add_option
from installed import commands as installed_commands


def timed(argv: list[str]) -> tuple[float, float]:
    """(wall time, CPU time: user + system) of one run of ``argv`` (its output discarded); exits when it fails.
    The floor's commands get the one OpenBLAS thread quadturn's console gives itself (:data:`FLOOR_ENV`)."""
    env = {**os.environ, **FLOOR_ENV} if argv[0] == sys.executable else None
    t0 = time.perf_counter()
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env)
    _, status, usage = os.wait4(proc.pid, 0)
    dt = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    err = proc.stderr.read().decode(errors="replace")
    proc.stderr.close()
    if proc.returncode != 0:
        sys.exit(f"bench_cli: {' '.join(argv)} exited {proc.returncode}: {err.strip()[-500:]}")
    return dt, usage.ru_utime + usage.ru_stime


FLOOR = ("import gc; gc.disable(); import numpy, dartpy, yaml, fmpy.fmi2, plotly.io, _plotly_utils.utils; "
         "from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, ValidationError, field_validator, "
         "model_validator; gc.freeze()")
"""What any 1 s run imports besides quadturn: numpy, DART, pydantic (what the scenario models use), PyYAML, fmpy
(the FMU), plotly (the report's figures as HTML); with the garbage collector held off and the imports frozen, as
the console does (without, the collector's passes and the interpreter's final collection add about 70 ms)."""
FLOOR_ENV = {"OPENBLAS_NUM_THREADS": "1"}


def floor_cases() -> dict[str, list[str]]:
    return {"python -c pass": [sys.executable, "-c", "pass"], "bare imports": [sys.executable, "-c", FLOOR]}


def cases(command: Path, scenario: str, out: Path) -> dict[str, list[str]]:
    return {"--version": [str(command), "--version"], "list": [str(command), "list"],
            "run 1 s": [str(command), "run", scenario, "--set", "duration=1", "--quiet", "--out", str(out)]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7, help="timed calls of each command (median and best shown)")
    ap.add_argument("--scenario", default="straight_trot", help="the shipped scenario of the 1 s run")
    add_option(ap)
    args = ap.parse_args()
    commands = installed_commands(args, "bench_cli")
    load0 = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        table = {c: cases(c, args.scenario, Path(tmp) / f"run{i}") for i, c in enumerate(commands)}
        table[Path(sys.executable)] = floor_cases()
        for c in commands:  # warm the FMU cache and the file cache
            timed(table[c]["run 1 s"])
        times: dict[tuple[Path, str], list[tuple[float, float]]] = {}
        for _ in range(args.repeat):  # interleaved, so that the machine's load falls on every command alike
            for c, argvs in table.items():
                for name, argv in argvs.items():
                    times.setdefault((c, name), []).append(timed(argv))
    load1 = os.getloadavg()
    print(f"quadturn CLI, {args.repeat} calls each, scenario {args.scenario}, wall time (median, best) and CPU "
          f"time (median; differs from the wall time when the machine is busy); {os.cpu_count()} CPUs, load "
          f"average (1 min) {load0[0]:.2f} before, {load1[0]:.2f} after:")
    if os.environ.get("PYTHONDONTWRITEBYTECODE"):
        print("  (PYTHONDONTWRITEBYTECODE is set: each call compiles the modules that have no .pyc; scripts/setup.sh "
              "byte-compiles the checkout's)")
    for c in table:
        print(f"  {c}" + ("" if c in commands else " (the floor: the interpreter, and the libraries' bare imports)"))
        for name in table[c]:
            wall, cpu = zip(*times[(c, name)], strict=True)
            print(f"    {name:10s} median {statistics.median(wall):.3f} s  best {min(wall):.3f} s  "
                  f"CPU {statistics.median(cpu):.3f} s")
    base = statistics.median(w for w, _ in times[(INSTALLED, "run 1 s")])
    base_cpu = statistics.median(u for _, u in times[(INSTALLED, "run 1 s")])
    print(f"1 s run: median {base:.3f} s (goal < 0.6 s), CPU {base_cpu:.3f} s")
    for c in commands[1:]:
        other = statistics.median(w for w, _ in times[(c, "run 1 s")])
        other_cpu = statistics.median(u for _, u in times[(c, "run 1 s")])
        print(f"  {c}: {other:.3f} s, CPU {other_cpu:.3f} s: the installed command takes {base / other:.2f}x its "
              f"wall time, {base_cpu / other_cpu:.2f}x its CPU time")


if __name__ == "__main__":
    main()
