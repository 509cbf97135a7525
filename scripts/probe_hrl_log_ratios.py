"""How far one PPO update moves Hierarchical RL's log-probability ratios, per env and skill set.

    python scripts/probe_hrl_log_ratios.py --env cluttered_drawer --skills all --activations unit     # 6,336 dims
    python scripts/probe_hrl_log_ratios.py --env cluttered_drawer --skills static --activations unit  # 141
    python scripts/probe_hrl_log_ratios.py --env obstacle_tower --skills all --activations unit       # 224

The paper's HRL action has one Gaussian dimension per grounded skill, and a PPO ratio is the exponential
of a sum over all of them, so a small change per dimension adds up. This trains SB3 PPO with the env's
``hrl`` ``default`` preset (on the 3-D envs: rollouts of 100 decisions, batch 16, 10 epochs, lr 3e-4) on one
env, from the first 10 train-split tasks, and after each update
prints the largest and smallest log-ratio ``log pi_new(a|s) - log pi_old(a|s)`` over that update's rollout.
``exp`` overflows float32 above 88.7: past that PPO's loss turns NaN. One JSON line per update.
"""

from __future__ import annotations

import argparse
import functools
import json

import torch

from slap_bench.baselines.hrl import HRL_ACTIVATION_BOXES, HRL_SKILL_SETS, HRLEnv
from slap_bench.baselines.presets import baseline_presets
from slap_bench.baselines.sb3_utils import ppo_model
from slap_bench.harness.envs import ENVS
from slap_bench.harness.splits import get_split


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", default="obstacle2d", choices=sorted(ENVS))
    parser.add_argument("--skills", default="all", choices=HRL_SKILL_SETS)
    parser.add_argument("--activations", choices=HRL_ACTIVATION_BOXES,
                        help="the activations' box (default: the preset's; the docs' figures used unit)")
    parser.add_argument("--updates", type=int, default=3, help="PPO updates to run (>= 1)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    if args.updates < 1:
        parser.error(f"--updates must be >= 1, got {args.updates}")
    from stable_baselines3.common.vec_env import DummyVecEnv

    cfg = baseline_presets("hrl", args.env)["default"].config
    tasks = get_split(args.env, "train").task_seeds[:10]
    make = functools.partial(HRLEnv, ENVS[args.env].system_factory(), list(tasks), cfg.skill_max_steps,
                             cfg.threshold, None, cfg.noop_keeps_grip, args.skills, args.activations or cfg.activations)
    vec = DummyVecEnv([make])
    model = ppo_model(vec, cfg.ppo, args.seed)  # one env: the preset's rollout length per update
    update = model.train

    def train_and_report() -> None:
        update()
        with torch.no_grad():
            ratios = [model.policy.evaluate_actions(b.observations, b.actions)[1] - b.old_log_prob
                      for b in model.rollout_buffer.get(None)]
        log_ratio = torch.cat(ratios)
        print(json.dumps({"env": args.env, "skills": args.skills, "activations": args.activations or cfg.activations,
                          "action_dims": int(vec.action_space.shape[0]),
                          "decisions": int(log_ratio.numel()), "log_ratio_max": round(float(log_ratio.max()), 3),
                          "log_ratio_min": round(float(log_ratio.min()), 3)}), flush=True)

    model.train = train_and_report
    model.learn(total_timesteps=args.updates * cfg.ppo.n_steps)


if __name__ == "__main__":
    main()
