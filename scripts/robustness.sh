#!/usr/bin/env bash
# The robustness table (docs/background/robustness.md): success rate, |radius error| p50/p90 and roll RMS per controller mode and bump
# height over seeded random terrains (scenarios/sweeps/robustness.yaml, 1200 runs of 60 s in full).
# Extra arguments go to `quadturn sweep`, e.g. a reduced study:
#   scripts/robustness.sh --set duration=20 --limit 120 --out reports/sweeps/robustness-20s-120
# Rerunning the same command resumes an interrupted study (runs already in the folder are skipped).
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/sweep_out.sh
out=$(sweep_out reports/sweeps/robustness "$@")
.venv/bin/quadturn sweep scenarios/sweeps/robustness.yaml --out "$out" --summary-md "$out/robustness_table.md" "$@"
echo
cat "$out/robustness_table.md"
