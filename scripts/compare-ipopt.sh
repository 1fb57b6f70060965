#!/usr/bin/env bash
# Side by side on the same scenario files: the whole `centroidal plan` process against
# CasADi + Ipopt's solve time on the true non-convex problem (tests/python/ipopt_bench.py).
#   scripts/compare-ipopt.sh [SCENARIO.yaml...] [-- ipopt_bench.py options]
# Without scenarios: every shipped one that is meant to be solvable.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
python=${CENTROIDAL_PYTHON:-$(scripts/python-env.sh)}
cargo build --release --locked --bin centroidal >&2
scenarios=()
while [ $# -gt 0 ] && [ "$1" != "--" ]; do scenarios+=("$1"); shift; done
[ "${1:-}" = "--" ] && shift
if [ ${#scenarios[@]} -eq 0 ]; then
  for f in scenarios/*.yaml; do
    case "$(basename "$f")" in infeasible*) ;; *) scenarios+=("$f") ;; esac
  done
fi
PYTHONDONTWRITEBYTECODE=1 exec "$python" tests/python/ipopt_bench.py \
  --centroidal target/release/centroidal "$@" "${scenarios[@]}"
