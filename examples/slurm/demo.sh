#!/usr/bin/env bash
# The whole round trip on a one-node cluster of this machine: bring Slurm up
# in a temporary folder, sweep SCENARIO as a 4-task array, merge the shards,
# check that the merge is bit for bit the unsharded sweep (starts.csv
# identical, summary.json identical but for timings), bring Slurm down.
#
#   FOVSERVO=target/release/fovservo examples/slurm/demo.sh [SCENARIO] [STARTS]
#
# Exit code 0: identical; 1: a difference or a failed step; 77: Slurm
# cannot run here (the message says why).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
fovservo=$(command -v "${FOVSERVO:-fovservo}") || { echo "demo: no fovservo binary (set FOVSERVO)" >&2; exit 1; }
scenario=${1:-paper-case2}
starts=${2:-random:400}
work=$(mktemp -d)
# The munge daemon runs as its own user and must reach its socket here.
chmod 755 "$work"
cluster="$work/cluster"
cleanup() { "$here/local-cluster.sh" down "$cluster" >/dev/null 2>&1 || true; rm -rf "$work"; }
trap cleanup EXIT
status=0
conf=$("$here/local-cluster.sh" up "$cluster") || status=$?
[ "$status" = 0 ] || exit "$status"
eval "$conf"
mkdir -p "$work/out"
# The job's files (its log included) go to the job's working folder.
cd "$work"
FOVSERVO="$fovservo" sbatch --wait --quiet --array=1-4 --export=ALL \
    "$here/sweep.sbatch" "$scenario" "$starts" "$work/out" --seed 7 \
    || { echo "demo: the array job failed:" >&2; cat "$work"/slurm-*.out >&2 || true; exit 1; }
"$fovservo" merge "$work"/out/shard-{1,2,3,4} --out "$work/merged" --quiet --no-plots
"$fovservo" sweep "$scenario" --starts "$starts" --seed 7 --out "$work/whole" --quiet --no-plots
cmp "$work/merged/starts.csv" "$work/whole/starts.csv" || { echo "demo: starts.csv differ" >&2; exit 1; }
# summary.json: everything but the timings (and the commas they leave).
strip() { grep -v -E '"(elapsed_s|starts_per_second)"' "$1" | sed -E 's/,$//'; }
diff <(strip "$work/merged/summary.json") <(strip "$work/whole/summary.json") \
    || { echo "demo: summary.json differ" >&2; exit 1; }
rows=$(($(wc -l <"$work/merged/starts.csv") - 1))
echo "demo: 4 Slurm array tasks merged into $rows starts, identical to the unsharded sweep"
