#!/usr/bin/env bash
# The learning baselines on the ManiSkill3 envs, certified into leaderboard entries: the `default` preset
# (PPO, HRL and HRL-masked 5e5 env steps; Abstract Subgoals SLAP's default shortcut data and budget), training
# seed 0, test split. The committed entries (leaderboards/{obstacle_tower,cluttered_drawer,cleanup_table}/)
# came from these commands, one run at a time or two side by side.
# Per run on 2 CPU cores, beside one or two other jobs: ~1-1.7 h ppo, hrl and hrl_masked, ~1.4-2 h
# abstract_subgoals (its shortcut data included); ~17 h for all twelve (the committed entries' wall clocks).
# Every method resumes a stopped run from its checkpoint, and an entry that already exists is refused (git rm
# it first to replace it).
# Cleanup's HRL-masked and Abstract Subgoals entries hold seeds 0 and 1: METHODS="hrl_masked abstract_subgoals"
# SEEDS="0 1" ... cleanup_table (~1.4-1.7 h per seed and method); SAC+HER's (2e5 env steps, ~45 min with two
# runs side by side, ~75 min with three) seeds 0 and 1 on all three: METHODS=sac_her SEEDS="0 1".
# Abstract HER's (SLAP's default shortcut data, 50k SAC env steps per shortcut, at most 3e5): METHODS=abstract_her
# with the OUT of the Abstract Subgoals run, whose shortcut data it then loads instead of making it again (~35 min
# of collection and pruning saved); Cleanup seeds 0 and 1 (SEEDS="0 1", ~35 and ~25 min of training), the Drawer's
# seed 0 (~90 min), each beside one other run; the Tower's seed 0 made its own data (~23 min) and trained ~90 min
# beside one to three other runs. SOL's entries (1e6 env steps): METHODS=sol with the OUT of the env's Abstract
# Subgoals or Abstract HER run, whose shortcut data it loads (~3.3 h of training on the Drawer, ~2 h on the Tower,
# ~1.7 h on Cleanup, beside other runs).
# Usage: bash scripts/benchmark_baselines_3d.sh [OUT] [ENV ...]   (METHODS="ppo hrl" picks methods, SEEDS="0 1" seeds)
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/bench_setup.sh"
shift $(( $# > 0 ? 1 : 0 ))
envs=("$@"); [ ${#envs[@]} -eq 0 ] && envs=(obstacle_tower cluttered_drawer cleanup_table)
read -r -a methods <<< "${METHODS:-ppo hrl hrl_masked abstract_subgoals}"
read -r -a seeds <<< "${SEEDS:-0}"
for env in "${envs[@]}"; do
  for method in "${methods[@]}"; do
    $py -m slap_bench.run --method "$method" --env "$env" --preset default --seed "${seeds[@]}" --out "$out"
    bash scripts/certify_results.sh "$out" "$env" default "$method"
  done
done
