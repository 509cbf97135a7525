#!/usr/bin/env bash
# Reproduces the committed Cleanup Table leaderboard entries: SLAP (five training seeds, default preset: 26-40 min
# of training each on 2 CPU cores) and Pure Planning on the test split, then the five libraries with fewer toys, seed
# 0's with all five toys (SLAP's planning took 15-27 min per five-toy task on this CPU), and a video of the SLAP
# episode on test task 10003 where the learned fast drop, carrying the wiper, sweeps two toys into the bin.
# About 9 h on 2 CPU cores. Usage: bash scripts/benchmark_cleanup_table.sh [OUT]
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/bench_setup.sh"
env=cleanup_table
$py -m slap_bench.run --method slap pure_planning --env $env --preset default --seed 0 1 2 3 4 --workers 2 --out "$out"
# Two toys instead of three (duck and dinosaur), the trained libraries reused without retraining.
$py -m slap_bench.run --method slap pure_planning --env $env --preset default --seed 0 1 2 3 4 --workers 2 \
  --split test_fewer_toys --out "$out"
# Five toys instead of three (two spare meshes added), again without retraining.
$py -m slap_bench.run --method slap pure_planning --env $env --preset default --seed 0 --workers 2 \
  --split test_more_toys --out "$out"
library="$out/$env/slap/default/seed0/shortcuts"
mkdir -p "$out/video/$env/slap/default/seed0" && cp -r "$library" "$out/video/$env/slap/default/seed0/"
$py -m slap_bench.run --method slap --env $env --preset default --task-seeds 10003 --video 1 --workers 1 \
  --out "$out/video"
mkdir -p leaderboards/$env/videos
cp "$out/video/$env/slap/default/seed0/videos/slap_task10003.mp4" \
  leaderboards/$env/videos/slap_seed0_task10003_wiper_sweep.mp4
bash scripts/certify_results.sh "$out" $env
