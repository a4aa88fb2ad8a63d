#!/usr/bin/env bash
# The speed-of-convergence study of docs/convergence.md: 10⁴ random starts of
# the paper's Case 1 rig, first- and second-order NF laws with the remedies.
# Usage: scripts/convergence-study.sh [N]   (needs a release build: cargo build --release)
set -euo pipefail
cd "$(dirname "$0")/.."
bin=target/release/fovservo
n=${1:-10000}
kin=(--set controller.order=1 --set controller.alpha= --set controller.damping= --set 'plant.kind="kinematic"' --set plant.mass=)
row() {
  local label=$1 vmax=$2; shift 2
  local out
  out=$(mktemp -d)
  "$bin" sweep case1-paper --starts "random:$n" --no-plots --quiet --out "$out" "$@"
  python3 - "$label" "$vmax" "$out" <<'PY'
import csv, json, math, statistics, sys
label, vmax, out = sys.argv[1], float(sys.argv[2]), sys.argv[3]
d = json.load(open(out + "/summary.json")); t = d["time_to_converge"]; f = d["fractions"]
fmt = lambda v: "–" if v is None else "%.3f" % v
ratio = "–"
if vmax > 0:
    # Time to converge over the straight-line bound |x0 − x*| / v_max.
    gx, gy = 0.1, 4.0  # the paper-case1 goal point
    r = [float(row["time_to_converge"]) * vmax / math.hypot(float(row["x1"]) - gx, float(row["x2"]) - gy)
         for row in csv.DictReader(open(out + "/starts.csv")) if row["outcome"] == "converged"]
    ratio = "%.2f" % statistics.median(r)
print("| %s | %.2f | %.2f | %s | %s | %s | %s |" % (label, 100 * f["converged"], 100 * f["left_fov"], fmt(t["p50"]), fmt(t["p95"]), fmt(t["max"]), ratio))
PY
}
echo "| law (paper-case1 rig, $n random task-space starts, t_end 60 s) | converged % | left FOV % | median [s] | 95th pct [s] | max [s] | median T / (‖x0 − x*‖/v_max) |"
echo "|---|---|---|---|---|---|---|"
row "first order, identity metric, g = 1, k = 4" 0 "${kin[@]}" --set 'controller.metric="identity"'
row "first order, identity metric, g = 100, speed limit 2 m/s, k = 4" 2 "${kin[@]}" --set 'controller.metric="identity"' --set controller.gain=100 --set controller.speed_limit=2
row "first order, image metric, g = 1, k = 4" 0 "${kin[@]}" --set 'controller.metric="image"'
row "first order, image metric, g = 20, speed limit 2 m/s, k = 4" 2 "${kin[@]}" --set 'controller.metric="image"' --set controller.gain=20 --set controller.speed_limit=2
row "first order, image metric, g = 1, k = 8" 0 "${kin[@]}" --set 'controller.metric="image"' --set nav.k=8
row "first order, image metric, g = 1, k = 16 (preset case1-kinematic)" 0 "${kin[@]}" --set 'controller.metric="image"' --set nav.k=16
row "first order, identity metric, g = 1, k = 4, barrier" 0 "${kin[@]}" --set 'controller.metric="identity"' --set controller.barrier=true
row "first order, image metric, g = 1, k = 4, barrier" 0 "${kin[@]}" --set 'controller.metric="image"' --set controller.barrier=true
row "second order, α = 100, critical damping, k = 4 (preset case1-paper, formerly paper-case1)" 0
row "second order, α = 100, critical damping, k = 8" 0 --set nav.k=8
row "second order, α = 100, critical damping, k = 16" 0 --set nav.k=16
row "second order, α = 400, critical damping, k = 16" 0 --set nav.k=16 --set controller.alpha=400
row "second order, α = 100, critical damping, k = 4, barrier" 0 --set controller.barrier=true
