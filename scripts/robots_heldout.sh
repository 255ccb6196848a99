#!/usr/bin/env bash
# The held-out evaluation of the scaling rules (issue 28; docs/background/envelope.md "Per robot"): writes the
# held-out robots (quadturn.variants.HELDOUT: hunter_half, longleg) to reports/robots/ with the installed package's
# code (scripts/heldout_robots.py), then runs scenarios/sweeps/robots_heldout.yaml (96 runs of 60 s: flat and random
# boxes up to 4 % of the stance height, the compensation on; `--limit 32`: flat ground, both robots) and prints per
# robot the envelope table of scripts/robots_envelope.sh and issue 28's held-out goal check (every run completed,
# |radius error| p50 <= 2 %, p90 <= 5 %; quadturn.sweep.results.HELDOUT_GOAL), each cell that misses it named.
#   scripts/robots_heldout.sh [OUT] [SWEEP ARGS...]   write the URDFs, run (or resume) the sweep into OUT, print
#   scripts/robots_heldout.sh --read OUT               print the tables of a sweep folder already written
# Writes robots_heldout_<robot>.md per robot into OUT (default reports/sweeps/robots_heldout).
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/sweep_out.sh
if [ "${1:-}" != "--read" ]; then
  .venv/bin/python scripts/heldout_robots.py reports/robots
fi
study scenarios/sweeps/robots_heldout.yaml heldout_envelope_report "$@"
