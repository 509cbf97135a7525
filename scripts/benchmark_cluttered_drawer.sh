#!/usr/bin/env bash
# Reproduces the committed Cluttered Drawer leaderboard entries: SLAP (default preset; five training seeds
# on the test split, 45 to 60 min each on 2 CPU cores with its evaluation; seed 0 on the other splits) and
# Pure Planning on the test split and on the clutter split (two extra blocks in the drawer; SLAP's shortcuts
# reused without retraining, through object substitution), on two noisy-abstraction splits with per-step
# replanning, and a video of a SLAP episode whose plan uses a learned wiggle shortcut (a blocker pushed aside
# without a grasp).
# A few hours on 2 CPU cores. Usage: bash scripts/benchmark_cluttered_drawer.sh [OUT]
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/bench_setup.sh"
env=cluttered_drawer
$py -m slap_bench.run --method slap pure_planning --env $env --preset default --seed 0 1 2 3 4 --workers 2 --out "$out"
$py -m slap_bench.run --method slap pure_planning --env $env --preset default --seed 0 --workers 2 \
  --split test_clutter --out "$out"
# Noisy abstractions (Blocking threshold drawn from [c1 w, c2 w] at every step): both planners replan at
# every step; SLAP reuses the library trained on the exact abstraction.
for split in test_noisy_0.5_1 test_noisy_1_2; do
  $py -m slap_bench.run --method slap pure_planning --env $env --preset default --seed 0 --workers 2 \
    --split "$split" --out "$out"
done
library="$out/$env/slap/default/seed0/shortcuts"
# Video of test task 10000 from a copy of the trained library: Reach D, then one learned wiggle pushes the
# front and back blockers aside at once, then Reach T, GraspFrontBack T and PlaceTarget (the committed video,
# from the seed-0 library of the entries before d3dd70e: 96 steps, its wiggle 10; with the library trained at
# d3dd70e: 103, its wiggle 13).
mkdir -p "$out/video/$env/slap/default/seed0" && cp -r "$library" "$out/video/$env/slap/default/seed0/"
$py -m slap_bench.run --method slap --env $env --preset default --task-seeds 10000 --video 1 --workers 1 \
  --out "$out/video"
mkdir -p leaderboards/$env/videos
cp "$out/video/$env/slap/default/seed0/videos/slap_task10000.mp4" \
  leaderboards/$env/videos/slap_seed0_task10000_wiggle_shortcut.mp4
bash scripts/certify_results.sh "$out" $env
