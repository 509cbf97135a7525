#!/usr/bin/env bash
# Reproduces the committed Obstacle Tower leaderboard entries: SLAP (one training seed, default preset:
# under 2 h on 2 CPU cores) and Pure Planning on the test split and the generalization splits (SLAP's
# shortcuts reused without retraining, through object substitution), the plan-length-vs-RL-steps curve and
# a video of a SLAP episode. Several hours on 2 CPU cores. Usage: bash scripts/benchmark_obstacle_tower.sh [OUT]
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/bench_setup.sh"
$py -m slap_bench.run --method slap pure_planning --env obstacle_tower --preset default --seed 0 --workers 4 \
  --out "$out"
for split in test_two_obstacles test_four_obstacles test_distractors test_heavy; do
  $py -m slap_bench.run --method slap pure_planning --env obstacle_tower --preset default --seed 0 --workers 4 \
    --split "$split" --out "$out"
done
library="$out/obstacle_tower/slap/default/seed0/shortcuts"
# Video of one test task (10003: the knock-the-tower-over shortcut) from a copy of the trained library.
mkdir -p "$out/video/obstacle_tower/slap/default/seed0" && cp -r "$library" "$out/video/obstacle_tower/slap/default/seed0/"
$py -m slap_bench.run --method slap --env obstacle_tower --preset default --task-seeds 10003 --video 1 --workers 1 \
  --out "$out/video"
# Video of the paper's slap shortcut (holding T, knock the tower off the region), two-obstacle task 30007.
mkdir -p "$out/video2/obstacle_tower/slap/default/seed0" && cp -r "$library" "$out/video2/obstacle_tower/slap/default/seed0/"
$py -m slap_bench.run --method slap --env obstacle_tower --preset default --split test_two_obstacles \
  --task-seeds 30007 --video 1 --workers 1 --out "$out/video2"
$py -m slap_bench.harness.budget_curve --env obstacle_tower --library "$library" \
  --budgets 0 100000 200000 400000 --out leaderboards/obstacle_tower/plots/slap_budget_curve.csv --workers 2
$py -m slap_bench.harness.budget_curve --env obstacle_tower --library "$library" --split test_two_obstacles \
  --budgets 0 100000 200000 300000 400000 --workers 2 \
  --out leaderboards/obstacle_tower/plots/slap_budget_curve_two_obstacles.csv
bash scripts/certify_results.sh "$out" obstacle_tower
