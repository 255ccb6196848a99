"""The CLI's start-up: median wall time of the installed ``quadturn`` command (the venv's console script, a new
process each time, as a script or a test calls it) for ``quadturn --version``, ``quadturn list`` and a 1 s run of a
shipped scenario (``quadturn run NAME --set duration=1 --quiet --out DIR``: set-up, the run, its folder with
``report.html``).

Not a test. Goal (issue 30): the 1 s run under 0.6 s. The FMU cache is warmed by one untimed run first (the
first run of a fresh cache builds the controller FMU). ``--command`` times another install of quadturn (e.g. an
older checkout's venv) with the same options, for before/after figures measured in one run.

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
    """(wall time, CPU time: user + system) of one run of ``argv`` (its output discarded); exits when it fails."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    dt = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    err = proc.stderr.read().decode(errors="replace")
    proc.stderr.close()
    if proc.returncode != 0:
        sys.exit(f"bench_cli: {' '.join(argv)} exited {proc.returncode}: {err.strip()[-500:]}")
    return dt, usage.ru_utime + usage.ru_stime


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
    with tempfile.TemporaryDirectory() as tmp:
        table = {c: cases(c, args.scenario, Path(tmp) / f"run{i}") for i, c in enumerate(commands)}
        for argv in table.values():  # warm the FMU cache and the file cache
            timed(argv["run 1 s"])
        times: dict[tuple[Path, str], list[tuple[float, float]]] = {}
        for _ in range(args.repeat):  # interleaved, so that the machine's load falls on every command alike
            for c, argvs in table.items():
                for name, argv in argvs.items():
                    times.setdefault((c, name), []).append(timed(argv))
    print(f"quadturn CLI, {args.repeat} calls each, scenario {args.scenario}, wall time (median, best) and CPU "
          f"time (median; differs from the wall time when the machine is busy):")
    if os.environ.get("PYTHONDONTWRITEBYTECODE"):
        print("  (PYTHONDONTWRITEBYTECODE is set: every call compiles quadturn's modules from source)")
    for c in commands:
        print(f"  {c}")
        for name in table[c]:
            wall, cpu = zip(*times[(c, name)], strict=True)
            print(f"    {name:10s} median {statistics.median(wall):.3f} s  best {min(wall):.3f} s  "
                  f"CPU {statistics.median(cpu):.3f} s")
    base = statistics.median(w for w, _ in times[(INSTALLED, "run 1 s")])
    print(f"1 s run: median {base:.3f} s (goal < 0.6 s)")
    for c in commands[1:]:
        other = statistics.median(w for w, _ in times[(c, "run 1 s")])
        print(f"  {c}: {other:.3f} s, the installed command takes {base / other:.2f}x its time")


if __name__ == "__main__":
    main()
