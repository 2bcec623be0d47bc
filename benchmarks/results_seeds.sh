#!/usr/bin/env bash
# One seed of the Table 1 and Table 2 sweeps (docs/results.md), half of it: run part A and
# part B side by side, one per core; the halves take about the same time (~45 min each).
#
#   benchmarks/results_seeds.sh SEED A|B [table1|fingers]    # default: both sweeps
#
# CODE=<checkout> runs another checkout's code, e.g. a `git worktree add` of the commit the
# other seeds ran with, while tracking into this repository's MLflow store and multirun/.
set -euo pipefail
usage="usage: benchmarks/results_seeds.sh SEED A|B [table1|fingers]"
seed=${1:-} part=${2:-} only=${3:-both}
[[ $seed =~ ^[0-9]+$ ]] || { echo "SEED must be a non-negative integer, got '$seed'; $usage" >&2; exit 2; }
[[ $part == A || $part == B ]] || { echo "the part must be A or B, got '$part'; $usage" >&2; exit 2; }
[[ $only =~ ^(both|table1|fingers)$ ]] || { echo "the sweep must be table1 or fingers, got '$only'; $usage" >&2; exit 2; }
repo=$(cd "$(dirname "$0")/.." && pwd)
code=${CODE:-$repo}
stamp=$(date +%Y-%m-%d)/seed$seed-$part
common=(seed="$seed" budget=24 executor=serial "tracking.uri=sqlite:///$repo/mlflow.db")
if [ "$part" = A ]; then methods=labo,bo fingers=6,3; else methods=uniform,cmaes fingers=5,4,2; fi
cd "$code"
export PYTHONPATH="$code/src"
if [ "$only" != fingers ]; then
  "$repo/.venv/bin/python" -m codesign -m experiment=table1 method=$methods "${common[@]}" \
    "hydra.sweep.dir=$repo/multirun/$stamp-table1"
fi
if [ "$only" != table1 ]; then
  "$repo/.venv/bin/python" -m codesign -m experiment=fingers fingers=$fingers "${common[@]}" \
    "hydra.sweep.dir=$repo/multirun/$stamp-fingers"
fi
