# Sourced by the study scripts: sweep_out DEFAULT ARGS... prints the folder `quadturn sweep` will write, the
# value of the last --out / --out=... among ARGS, else DEFAULT.
sweep_out() {
  local out=$1
  shift
  while (($#)); do
    case $1 in
      --out) out=${2-}; shift ;;
      --out=*) out=${1#--out=} ;;
    esac
    shift
  done
  printf '%s\n' "$out"
}
# study DEFAULT_SWEEP REPORT ARGS...: a robot study script. ARGS: [--sweep FILE] then --read OUT (print the tables
# of a sweep folder already written) or [OUT] [SWEEP ARGS...] (run or resume the sweep into OUT, default
# reports/sweeps/<sweep name>; a --out among the sweep arguments wins), then print
# quadturn.sweep.results.REPORT(OUT).
study() {
  local sweep=$1 report=$2 out default
  shift 2
  if [ "${1:-}" = "--sweep" ]; then sweep=$2; shift 2; fi
  if [ "${1:-}" = "--read" ]; then
    out=$2
  else
    default=reports/sweeps/$(basename "$sweep" .yaml)
    if [ $# -gt 0 ] && [ "${1#-}" = "$1" ]; then default=$1; shift; fi
    out=$(sweep_out "$default" "$@")
    .venv/bin/quadturn sweep "$sweep" --out "$out" "$@"
  fi
  .venv/bin/python -c "import sys; from quadturn.sweep import results; print(results.$report(sys.argv[1]))" "$out"
}
