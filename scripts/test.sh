#!/usr/bin/env bash
# Set up, lint, then run the test suite on every core (pytest-xdist): without the tests marked slow by default,
# everything with --all (what .ci/run does). Other arguments go to pytest. Prints the wall time at the end.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh --test-tools
.venv/bin/ruff check modules tests benchmarks scripts
select=(-m "not slow")
if [ "${1:-}" = "--all" ]; then
  select=()
  shift
fi
start=$SECONDS
status=0
.venv/bin/python -m pytest -q -n auto "${select[@]}" "$@" || status=$?
echo "scripts/test.sh: wall time $((SECONDS - start)) s for the tests (${select[*]:-all tests})"
exit $status
