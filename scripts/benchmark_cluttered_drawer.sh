#!/usr/bin/env bash
# Reproduces the committed Cluttered Drawer leaderboard entries: SLAP (one training seed, default preset:
# under 2 h on 2 CPU cores) and Pure Planning on the test split and on the clutter split (two extra blocks
# in the drawer; SLAP's shortcuts reused without retraining, through object substitution), and a video of a
# SLAP episode whose plan uses a learned wiggle shortcut (a blocker pushed aside without a grasp).
# A few hours on 2 CPU cores. Usage: bash scripts/benchmark_cluttered_drawer.sh [OUT]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$root/scripts/setup.sh"
cd "$root"
out="${1:-runs/bench}"
py=.venv/bin/python
env=cluttered_drawer
$py -m slap_bench.run --method slap pure_planning --env $env --preset default --seed 0 --workers 2 --out "$out"
$py -m slap_bench.run --method slap pure_planning --env $env --preset default --seed 0 --workers 2 \
  --split test_clutter --out "$out"
library="$out/$env/slap/default/seed0/shortcuts"
# Video of test task 10000 from a copy of the trained library (its plan pushes blockers aside).
mkdir -p "$out/video/$env/slap/default/seed0" && cp -r "$library" "$out/video/$env/slap/default/seed0/"
$py -m slap_bench.run --method slap --env $env --preset default --task-seeds 10000 --video 1 --workers 1 \
  --out "$out/video"
mkdir -p leaderboards/$env
for method in slap pure_planning; do
  for file in "$out"/$env/"$method"/default/results*.json; do
    name="$(basename "$file" .json)"            # results or results_<split>
    split="${name#results_}"; [ "$name" = results ] && split=test
    dest="leaderboards/$env/${method}-default-${split}.json"
    [ -e "$dest" ] && { echo "refusing to overwrite $dest" >&2; exit 2; }
    $py -m slap_bench.leaderboard certify "$file" --sample 0 -o "$dest"
  done
done
$py -m slap_bench.leaderboard validate leaderboards/$env/*.json
$py -m slap_bench.leaderboard render
