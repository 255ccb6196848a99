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
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from installed import INSTALLED, add_option
from installed import commands as installed_commands


def wall(argv: list[str]) -> float:
    """Wall time of one run of ``argv`` (its output discarded); exits when the command fails."""
    t0 = time.perf_counter()
    res = subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    dt = time.perf_counter() - t0
    if res.returncode != 0:
        sys.exit(f"bench_cli: {' '.join(argv)} exited {res.returncode}: {res.stderr.strip()[-500:]}")
    return dt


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
            wall(argv["run 1 s"])
        times: dict[tuple[Path, str], list[float]] = {}
        for _ in range(args.repeat):  # interleaved, so that the machine's load falls on every command alike
            for c, argvs in table.items():
                for name, argv in argvs.items():
                    times.setdefault((c, name), []).append(wall(argv))
    print(f"quadturn CLI wall time, {args.repeat} calls each (median, best), scenario {args.scenario}:")
    for c in commands:
        print(f"  {c}")
        for name in table[c]:
            t = times[(c, name)]
            print(f"    {name:10s} median {statistics.median(t):.3f} s  best {min(t):.3f} s")
    base = statistics.median(times[(INSTALLED, "run 1 s")])
    print(f"1 s run: median {base:.3f} s (goal < 0.6 s)")
    for c in commands[1:]:
        other = statistics.median(times[(c, "run 1 s")])
        print(f"  {c}: {other:.3f} s, the installed command takes {base / other:.2f}x its time")


if __name__ == "__main__":
    main()
