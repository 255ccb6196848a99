"""Memory against duration: peak RSS of the installed ``quadturn`` command (the venv's console script) for a 60 s
and a 600 s run of a shipped scenario (``quadturn run NAME --set duration=D --quiet --out DIR``: the run, its
folder and ``report.html``), and their ratio. Each child's own peak (``os.wait4``), not the benchmark's.

Not a test. Goal (issue 30): the 600 s run within 1.2x of the 60 s run. A 600 s run takes about 30 s of CPU.
``--command`` measures another install of quadturn (e.g. an older checkout's) with the same options, in the same
run.

    .venv/bin/python benchmarks/bench_memory.py [--scenario flat_turn] [--short 60] [--long 600]
        [--no-report] [--command PATH ...]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from installed import add_option
from installed import commands as installed_commands


def peak_rss_mb(argv: list[str]) -> float:
    """Peak resident set size of the process running ``argv`` (MB); exits when it fails."""
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    err = proc.stderr.read().decode(errors="replace")
    proc.stderr.close()
    if proc.returncode != 0:
        sys.exit(f"bench_memory: {' '.join(argv)} exited {proc.returncode}: {err.strip()[-500:]}")
    return usage.ru_maxrss / 1024  # kB on Linux


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="flat_turn", help="the shipped scenario run (it must not fall before --long)")
    ap.add_argument("--short", type=float, default=60.0, help="duration of the short run (s)")
    ap.add_argument("--long", type=float, default=600.0, help="duration of the long run (s)")
    ap.add_argument("--no-report", action="store_true", help="runs without report.html (the run and its files)")
    add_option(ap)
    args = ap.parse_args()
    commands = installed_commands(args, "bench_memory")
    extra = ["--no-report"] if args.no_report else []
    print(f"peak RSS of `quadturn run {args.scenario}{' --no-report' if extra else ''}` for {args.short:g} s and "
          f"{args.long:g} s:")
    with tempfile.TemporaryDirectory() as tmp:
        for i, c in enumerate(commands):
            mb = {}
            for d in (args.short, args.long):
                out = Path(tmp) / f"run{i}-{d:g}"
                mb[d] = peak_rss_mb([str(c), "run", args.scenario, "--set", f"duration={d!r}", "--quiet",
                                     "--out", str(out), *extra])
                sim = json.loads((out / "summary.json").read_text())["sim_time_s"]
                if sim < d - 1e-6:
                    print(f"  warning: {c}: the {d:g} s run ended at {sim:g} s (choose a scenario that lasts)")
            print(f"  {c}: {mb[args.short]:.0f} MB / {mb[args.long]:.0f} MB, ratio "
                  f"{mb[args.long] / mb[args.short]:.2f}x (goal <= 1.2x)")


if __name__ == "__main__":
    main()
