#!/usr/bin/env bash
# One shard of a sweep per array task:
#
#   sbatch --array=1-8 examples/slurm/sweep.sbatch SCENARIO STARTS OUT [sweep flags…]
#
# Task i of N runs `fovservo sweep SCENARIO --starts STARTS --shard i/N` into
# OUT/shard-i; `fovservo merge OUT/shard-*` afterwards gives, bit for bit,
# the unsharded sweep. N is the array's size (any --array=A-B works: the
# task numbers are counted from A). FOVSERVO names the binary (default:
# `fovservo` on the PATH).
#SBATCH --job-name=fovservo-sweep
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=1
#SBATCH --output=slurm-%A_%a.out
set -euo pipefail
scenario=${1:?usage: sbatch --array=1-N sweep.sbatch SCENARIO STARTS OUT [sweep flags]}
starts=${2:?starts, e.g. random:10000}
out=${3:?output folder}
shift 3
n=${SLURM_ARRAY_TASK_COUNT:?run me with sbatch --array}
i=$((SLURM_ARRAY_TASK_ID - SLURM_ARRAY_TASK_MIN + 1))
exec "${FOVSERVO:-fovservo}" sweep "$scenario" --starts "$starts" --shard "$i/$n" \
    --out "$out/shard-$i" --quiet --no-plots "$@"
