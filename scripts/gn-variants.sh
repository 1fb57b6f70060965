#!/usr/bin/env bash
# The Gauss-Newton interior point's Newton steps over variants of the shipped scenarios
# (each at several time steps), summed: a change to the interior point moves the count
# of a single L = 0 plan up or down by chance (its endgame creeps along the cones'
# boundary, and rounding decides where it stops), so a change is judged on the sum over
# many plans, and on their objectives, not on one scenario.
#   scripts/gn-variants.sh [time_step ...]      (default: 0.016 0.02 0.025)
# Environment variables of examples/gn_trace.rs (REFINE, TAU, CG, ...) pass through.
# Prints one line per plan (steps, status, objective, solve time) and the totals.
set -euo pipefail
cd "$(dirname "$0")/.."
steps=("$@")
[ ${#steps[@]} -gt 0 ] || steps=(0.016 0.02 0.025)
cargo build --release --quiet --example gn_trace
total=0 failed=0 plans=0 time=0
logsum=0
for scenario in scenarios/*.yaml; do
  case "$scenario" in *infeasible*) continue ;; esac
  for dt in "${steps[@]}"; do
    out=$(ONLY=gauss_newton target/release/examples/gn_trace "$scenario" "time_step=$dt")
    line=${out%%$'\n'*}
    status=$(awk '{print $3}' <<<"$line")
    newton=$(awk '{print $5}' <<<"$line")
    objective=$(awk '{print $11}' <<<"$line")
    ms=$(sed -E 's/.* time +([0-9.]+) ms.*/\1/' <<<"$line")
    printf '%-28s dt %-6s %-16s newton %4s objective %s time %s ms\n' "$(basename "$scenario" .yaml)" "$dt" "$status" "$newton" "$objective" "$ms"
    total=$((total + newton))
    plans=$((plans + 1))
    time=$(python3 -c "print($time + $ms)")
    [ "$status" = CONVERGED ] || failed=$((failed + 1))
    logsum=$(python3 -c "import math; print($logsum + math.log($objective))")
  done
done
python3 -c "import math; print(f'plans $plans, Newton steps $total, not converged $failed, geometric mean objective {math.exp($logsum / $plans):.6e}, solve time {$time:.0f} ms (in-process, one run each: compare side by side)')"
