#!/usr/bin/env bash
# Instruction counts of the controller steps (crates/fovservo/benches/step_counts.rs,
# callgrind through gungraun) against the checked-in baseline.
#
#   scripts/bench-counts.sh            run, compare, fail when a count rose by more than 2 %
#   scripts/bench-counts.sh --update   run and rewrite the baseline
#
# Needs valgrind and gungraun-runner of the dev-dependency's version:
#   cargo install gungraun-runner --version 0.20.0 --locked
# TOLERANCE_PERCENT overrides the 2 %. Counts depend on the compiler and the
# target features, not on the machine's load: rebaseline after a toolchain
# change (the baseline records the rustc version it came from).
set -euo pipefail
cd "$(dirname "$0")/.."
baseline=crates/fovservo/benches/step_counts.baseline
tolerance=${TOLERANCE_PERCENT:-2}
update=0
case "${1:-}" in
  --update) update=1 ;;
  "") ;;
  *) echo "usage: $0 [--update]" >&2; exit 2 ;;
esac

log=$(mktemp)
counts=$(mktemp)
trap 'rm -f "$log" "$counts"' EXIT
cargo bench -p fovservo --bench step_counts 2>&1 | tee "$log" >&2

# gungraun prints a header line per benchmark ("step_counts::group::function id:(setup())")
# and, indented below it, "Instructions: <new>|<old> (<change>)".
awk '
  /^[^ \t].*::.*::/ { case_id = $2; sub(/:.*/, "", case_id); id = $1 " " case_id; next }
  /^[ \t]+Instructions:/ && id != "" {
    n = $2; sub(/\|.*/, "", n); gsub(/,/, "", n)
    print id "\t" n; id = ""
  }
' "$log" | sort > "$counts"
if [[ ! -s "$counts" ]]; then
  echo "no instruction counts found in the bench output" >&2
  exit 1
fi

if [[ $update == 1 ]]; then
  {
    echo "# Instructions per controller step (callgrind, one call each), from scripts/bench-counts.sh --update"
    echo "# $(rustc --version)"
    echo "# benchmark<TAB>instructions"
    cat "$counts"
  } > "$baseline"
  echo "wrote $baseline"
  exit 0
fi

awk -F'\t' -v tol="$tolerance" '
  NR == FNR { if ($0 !~ /^#/ && NF == 2) { order[++n] = $1; base[$1] = $2 } next }
  { now[$1] = $2 }
  END {
    status = 0
    printf "%-70s %9s %9s %8s\n", "benchmark", "baseline", "now", "change"
    for (i = 1; i <= n; i++) {
      id = order[i]
      if (!(id in now)) { printf "%-70s %9d %9s %8s  MISSING\n", id, base[id], "-", "-"; status = 1; continue }
      change = 100 * (now[id] - base[id]) / base[id]
      flag = ""
      if (change > tol) { flag = "  REGRESSION"; status = 1 }
      printf "%-70s %9d %9d %+7.2f%%%s\n", id, base[id], now[id], change, flag
    }
    for (id in now) if (!(id in base)) printf "%-70s %9s %9d %8s  new (not in the baseline)\n", id, "-", now[id], "-"
    if (status) printf "instruction counts rose by more than %s %% (or a benchmark is missing)\n", tol
    else printf "all counts within %s %% of the baseline\n", tol
    exit status
  }
' "$baseline" "$counts"
