#!/usr/bin/env bash
# The learning baselines on Obstacle 2D, 3 training seeds each (the issue's protocol), certified into
# leaderboard entries: the `paper` preset, except SOL, whose paper budget (5e7 env steps, ~7.5 h per seed
# here) does not fit one run: it runs its `default` preset (2e6 steps).
# Committed so far (leaderboards/obstacle2d/): `paper` PPO, Hierarchical RL, HRL-masked and Abstract Subgoals,
# seeds 0-2; `default` SOL (seeds 0-2), SAC+HER (seeds 0-4) and Abstract HER (seeds 0-1), whose paper budgets
# did not fit a session here.
# Per seed on 2 CPU cores: ~50-60 min ppo and hrl, ~12 min hrl_masked, ~3.7 h sac_her, ~20 min sol,
# <= 2 h abstract_subgoals, <= 4.5 h abstract_her. Every method resumes a stopped run from its checkpoint.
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
