#!/usr/bin/env bash
# The learning baselines on Obstacle 2D, 3 training seeds each (the issue's protocol), certified into
# leaderboard entries: the `paper` preset, except SOL, whose paper budget (5e7 env steps, ~45 h per seed
# here) does not fit: it runs its `default` preset (2e6 steps, ~2 h), the largest that does.
# Committed so far: PPO and Hierarchical RL seed 0, HRL-masked seeds 0-2.
# Per seed on 2 CPU cores: ~47 min ppo and hrl, ~12 min hrl_masked, ~3.7 h sac_her, ~2 h sol,
# <= 2 h abstract_subgoals, <= 4.5 h abstract_her. ppo and hrl resume a stopped run from their checkpoint.
# Usage: bash scripts/benchmark_baselines_obstacle2d.sh [OUT] [METHOD ...]
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/bench_setup.sh"
shift $(( $# > 0 ? 1 : 0 ))
methods=("$@"); [ ${#methods[@]} -eq 0 ] && methods=(ppo hrl hrl_masked sac_her sol abstract_subgoals abstract_her)
for method in "${methods[@]}"; do
  preset=paper; [ "$method" = sol ] && preset=default
  $py -m slap_bench.run --method "$method" --env obstacle2d --preset "$preset" --seed 0 1 2 --out "$out"
  bash scripts/certify_results.sh "$out" obstacle2d "$preset" "$method"
done
