"""How often the paper's Hierarchical RL action space reaches the goal by chance.

    python scripts/probe_hrl_exploration.py                       # Obstacle 2D, paper preset, 200 episodes
    python scripts/probe_hrl_exploration.py --env obstacle_tower --episodes 20

Runs ``hrl``'s training env (:class:`~slap_bench.baselines.hrl.HRLEnv`: a low-level action plus one
activation per grounded skill) under the policy PPO starts from: a standard normal action clipped to the
action box. Prints one JSON line: the goal rate, the share of decisions that pick a skill whose
preconditions hold, and which feasible skills ran. With a sparse reward, PPO learns nothing until it sees
a success, so a goal rate of 0 explains a 0 % baseline without any bug in the learner.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter

import numpy as np

from slap_bench.baselines.hierarchy import decode_hrl_action
from slap_bench.baselines.hrl import HRLEnv
from slap_bench.baselines.presets import baseline_presets
from slap_bench.harness.envs import ENVS
from slap_bench.harness.splits import get_split


def probe(env_name: str, preset_name: str, episodes: int, seed: int) -> dict[str, object]:
    presets = baseline_presets("hrl", env_name)
    if preset_name not in presets:
        raise SystemExit(f"unknown preset {preset_name!r} for hrl on {env_name}; valid presets: {sorted(presets)}")
    preset = presets[preset_name]
    train_seeds = list(get_split(env_name, "train").task_seeds[: preset.num_train_tasks])
    cfg = preset.config
    env = HRLEnv(ENVS[env_name].system_factory(), train_seeds, cfg.skill_max_steps, cfg.threshold,
                 cfg.train_episode_steps, cfg.noop_keeps_grip)
    rng = np.random.default_rng(seed)
    choices: Counter[str] = Counter()
    feasible_runs: Counter[str] = Counter()
    successes = decisions = 0
    for _ in range(episodes):
        env.reset()
        done = False
        while not done:
            action = np.clip(rng.standard_normal(env.action_space.shape), env.action_space.low, env.action_space.high)
            kind, arg = decode_hrl_action(action, env.low_dim, env.threshold)
            if kind == "skill":
                op = env.ops[int(arg)]
                feasible = op.applicable(env.system.abstract(env.state)[0])
                choices["feasible skill" if feasible else "infeasible skill (no-op)"] += 1
                if feasible:
                    feasible_runs[op.name] += 1
            else:
                choices["low-level action"] += 1
            _, _, terminated, truncated, _ = env.step(action)
            decisions += 1
            done = terminated or truncated
        successes += int(terminated)
    return {"env": env_name, "preset": preset_name, "episodes": episodes, "grounded_skills": len(env.ops),
            "goal_rate": successes / episodes, "decisions_per_episode": decisions / episodes,
            "decision_shares": {k: round(v / decisions, 4) for k, v in sorted(choices.items())},
            "feasible_skill_runs": dict(sorted(feasible_runs.items()))}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", default="obstacle2d", choices=sorted(ENVS))
    parser.add_argument("--preset", default="paper")
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error(f"--episodes must be at least 1, got {args.episodes}")
    print(json.dumps(probe(args.env, args.preset, args.episodes, args.seed)))


if __name__ == "__main__":
    main()
