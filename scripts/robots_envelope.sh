#!/usr/bin/env bash
# The turning envelope per robot (issue 28; README "Your robot"): per cell (r in body lengths L, direction, terrain
# class in % of the stance height, stride as a multiple of the robot's default) completed runs, |radius error|
# p50/p90 with the stepwise compensation on and off, the median and the worst of on - off, and issue 28's goal
# check per robot (every run completed, p50 <= 1 %, p90 <= 3 %, no run with the compensation more than 0.5 point
# worse than without it), over scenarios/sweeps/robots_envelope.yaml (640 runs of 60 s; `--limit 128`: flat
# ground, every robot). The tables are those of scripts/envelope.sh (quadturn.sweep.results.envelope).
#   scripts/robots_envelope.sh [OUT] [SWEEP ARGS...]   run (or resume) the sweep into OUT, then print the tables
#   scripts/robots_envelope.sh --read OUT               print the tables of a sweep folder already written
#   scripts/robots_envelope.sh --sweep FILE ...         another sweep over robots (robots_tuning.yaml)
# Writes robots_envelope_<robot>.md per robot into OUT (default reports/sweeps/<sweep name>).
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/sweep_out.sh
study scenarios/sweeps/robots_envelope.yaml robot_envelope_report "$@"
