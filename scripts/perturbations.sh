#!/usr/bin/env bash
# The perturbation check (docs/background/dart.md): paper_proposed with each tuned controller default scaled by
# 0.95 and 1.05, one at a time (20 runs of 60 s), and with the compensation off; prints the radius error and status of
# each. Extra arguments go to every `quadturn run` (e.g. --set duration=20). Writes reports/perturbations/<run>/.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${PERTURBATIONS_OUT:-reports/perturbations}
TUNED="foot_x foot_x_slope imp_K imp_vsz geo_gain pitch_gain comp_gain comp_threshold kp kd"
.venv/bin/python - "$out" $TUNED <<'PY' > "$out.list"
import json
import sys

from quadturn.controller.variables import PARAMETERS

out, names = sys.argv[1], sys.argv[2:]
start = {p.name: p.start for p in PARAMETERS}
print(f"{out}/comp_off --set fmus.ctrl.parameters.comp_enable=0")
for name in names:
    for f in (0.95, 1.05):
        v = start[name]
        v = [round(x * f, 12) for x in v] if isinstance(v, (tuple, list)) else round(v * f, 12)
        print(f"{out}/{name}_x{f:g} --set fmus.ctrl.parameters.{name}={json.dumps(v, separators=(',', ':'))}")
PY
mkdir -p "$out"
xargs -P "${JOBS:-2}" -L 1 .venv/bin/quadturn run paper_proposed -q "$@" --out < "$out.list"
.venv/bin/python - "$out" <<'PY'
import json
import sys
from pathlib import Path

for d in sorted(Path(sys.argv[1]).iterdir()):
    s = json.loads((d / "summary.json").read_text())
    err = s.get("turn_radius_error_pct")
    print(f"{d.name:24s} {s['status']:10s} {'n/a' if err is None else f'{err:+.2f} %'}")
PY
