#!/usr/bin/env bash
# The paper's three modes per robot (issue 28; README "Your robot"): per robot and mode (fixed impedance, variable
# impedance, proposed) the completed runs, |radius error| p50/p90, roll RMS and progress over the evaluation
# placements of scenarios/sweeps/robots_paper.yaml (the paper's terrain scaled to the robot, r = 2.5 L; 48 runs
# of 60 s; `--limit 12`: the first placement), and whether fixed < variable < proposed holds per robot: completed
# runs non-decreasing and the mean |radius error| (a run that did not complete counting 100 %) strictly
# decreasing from mode 0 to mode 2 (quadturn.sweep.results.mode_ordering).
#   scripts/robots_paper.sh [OUT] [SWEEP ARGS...]   run (or resume) the sweep into OUT, then print the table
#   scripts/robots_paper.sh --read OUT               print the table of a sweep folder already written
#   scripts/robots_paper.sh --sweep FILE ...         another sweep of the modes over robots
# Writes robots_paper_table.md into OUT (default reports/sweeps/robots_paper).
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/sweep_out.sh
study scenarios/sweeps/robots_paper.yaml mode_ordering_report "$@"
