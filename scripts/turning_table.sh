#!/usr/bin/env bash
# The turning table (docs/background/envelope.md): radius error and roll RMS of the proposed controller for both directions, r from
# 0.75 m to 5 m and strides up to twice the paper's (scenarios/sweeps/turning_table.yaml). Extra arguments go to
# `quadturn sweep`; rerunning resumes.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/sweep_out.sh
out=$(sweep_out reports/sweeps/turning_table "$@")
.venv/bin/quadturn sweep scenarios/sweeps/turning_table.yaml --out "$out" --summary-md "$out/turning_table.md" \
  --group-by fmus.ctrl.parameters.turn_dir --group-by fmus.ctrl.parameters.radius \
  --group-by fmus.ctrl.parameters.stride "$@"
echo
cat "$out/turning_table.md"
