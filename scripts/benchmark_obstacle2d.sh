#!/usr/bin/env bash
# The Obstacle 2D leaderboard entries (the committed ones came from it at 26d14f4; what the current code gives
# differs for SLAP: README, after the main table): SLAP (5 training seeds, default preset) and
# Pure Planning on the test split and the generalization splits (SLAP's shortcuts are reused there without
# retraining, through object substitution), certified by replay, then the leaderboard is rendered.
# About 15-20 minutes on 2 CPU cores. Usage: bash scripts/benchmark_obstacle2d.sh [OUT]
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/bench_setup.sh"
$py -m slap_bench.run --method slap pure_planning --env obstacle2d --preset default --seed 0 1 2 3 4 --out "$out"
for split in test_distractors test_two_obstacles test_heavy test_stochastic test_occluded test_new_goal; do
  $py -m slap_bench.run --method slap pure_planning --env obstacle2d --preset default --seed 0 1 2 3 4 \
    --split "$split" --out "$out"
done
bash scripts/certify_results.sh "$out" obstacle2d
