#!/usr/bin/env bash
# Set up, then run the paper's three cases (fixed impedance, variable impedance, proposed) on its irregular terrain
# at r = 1.5 m and overlay them in one report.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/quadturn compare scenarios/paper_fixed_impedance.yaml scenarios/paper_variable_impedance.yaml \
  scenarios/paper_proposed.yaml --out reports/paper "$@"
echo "report: $(pwd)/reports/paper/report.html"
