#!/usr/bin/env bash
# The learning baselines on Obstacle 2D, 3 training seeds each (the issue's protocol), certified into
# leaderboard entries: the `paper` preset, except SOL, whose paper budget (5e7 env steps, ~7.5 h per seed
# here) does not fit a session: it runs `paper_1e7`, the paper preset at 1e7 steps.
# Committed (leaderboards/obstacle2d/): `paper` PPO, Hierarchical RL, Abstract Subgoals, SAC+HER and
# Abstract HER (seeds 0-2) and HRL-masked (seeds 0-4); SOL `paper_1e7` (seeds 0-2; seeds 1 and 2 settled on
# no-ops: see docs/baselines.md); `default` SAC+HER (seeds 0-4), SOL and Abstract HER (seeds 0-2).
# Per seed, one seed per core of this 2-core CPU: ~50-60 min ppo and hrl, ~12 min hrl_masked, 2.0-2.3 h
# sac_her, ~2.2 h sol (5.1 h for a seed that settles on no-ops), <= 2 h abstract_subgoals,
# 2.0-2.7 h abstract_her. Every method resumes a stopped run from its checkpoint; to use both cores, run one
# seed per process (`METHOD` and `--seed S` by hand).
# Seeds run apart (another session or machine, the same commit) are certified each and then made one entry
# with `python -m slap_bench.leaderboard merge A.json B.json C.json -o ENTRY.json` (certify that too).
# Usage: bash scripts/benchmark_baselines_obstacle2d.sh [OUT] [METHOD ...]
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/bench_setup.sh"
shift $(( $# > 0 ? 1 : 0 ))
methods=("$@"); [ ${#methods[@]} -eq 0 ] && methods=(ppo hrl hrl_masked sac_her sol abstract_subgoals abstract_her)
for method in "${methods[@]}"; do
  preset=paper; [ "$method" = sol ] && preset=paper_1e7
  $py -m slap_bench.run --method "$method" --env obstacle2d --preset "$preset" --seed 0 1 2 --out "$out"
  bash scripts/certify_results.sh "$out" obstacle2d "$preset" "$method"
done
