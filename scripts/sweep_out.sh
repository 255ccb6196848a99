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
