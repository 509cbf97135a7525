#!/usr/bin/env bash
# The Obstacle 2D leaderboard entries (the committed ones are its commands' output at 94fba4d): SLAP (5
# training seeds, default preset) and Pure Planning on the test split and the generalization splits (SLAP's
# shortcuts are reused there without retraining, through object substitution), certified by replay, then the
# leaderboard is rendered. About 35 minutes on 2 CPU cores (at 94fba4d: 29 min for the training and the test
# split, about 1 min per other split). Usage: bash scripts/benchmark_obstacle2d.sh [OUT]
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/bench_setup.sh"
$py -m slap_bench.run --method slap pure_planning --env obstacle2d --preset default --seed 0 1 2 3 4 --out "$out"
for split in test_distractors test_two_obstacles test_heavy test_stochastic test_occluded test_new_goal; do
  $py -m slap_bench.run --method slap pure_planning --env obstacle2d --preset default --seed 0 1 2 3 4 \
    --split "$split" --out "$out"
done
bash scripts/certify_results.sh "$out" obstacle2d
