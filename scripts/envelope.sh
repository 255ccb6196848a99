#!/usr/bin/env bash
# The turning envelope (docs/background/envelope.md): |radius error| p50/p90 of the proposed controller per radius, direction, terrain
# (flat, random bumps up to 2 and 3 cm) and stride, with the stepwise compensation on and off, over the evaluation
# seeds of scenarios/sweeps/envelope.yaml (616 runs of 60 s, the docs'; `--limit 280`: flat and seeds 0-1).
# Extra arguments go to `quadturn sweep`; rerunning resumes. Writes envelope_table.md (every cell),
# envelope_cells.md (radius x direction x terrain, both strides) and envelope_pooled.md (radius x terrain).
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/sweep_out.sh
out=$(sweep_out reports/sweeps/envelope "$@")
.venv/bin/quadturn sweep scenarios/sweeps/envelope.yaml --out "$out" "$@"
.venv/bin/python - "$out" <<'PY'
import sys
from pathlib import Path

import pandas as pd

from quadturn.sweep import results

out = Path(sys.argv[1])
df = pd.read_csv(out / results.RESULTS_FILE)
tables = (("envelope_table.md", results.ENVELOPE_CELL), ("envelope_cells.md", ("radius", "turn_dir", "bumps")),
          ("envelope_pooled.md", ("radius", "bumps")))
for name, by in tables:
    md = results.envelope_markdown(results.envelope(df, by))
    (out / name).write_text(md, encoding="utf-8")
    print(f"\n{name}:\n\n{md}")
PY
