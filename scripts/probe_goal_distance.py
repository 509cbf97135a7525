"""How close a goal-conditioned baseline's test episodes came to their goal.

    python scripts/probe_goal_distance.py leaderboards/obstacle_tower/sac_her-default-test.json

Replays every episode of a results file or leaderboard entry from its task's reset (seed + actions replay
exactly on the CPU) and measures, after every step, the distance of the goal features from their desired
values: the SAC+HER goal that each run recorded in its training report (``runs[i].train.goal``). Prints
one JSON line per episode (the distance at the reset, its minimum over the episode and the step of it, the
distance at the end, and how far the goal features ever moved from their values at the reset) and a last
line with the minimum distance over all episodes, against the success radius. ``--zero-actions`` replays as
many zero actions instead, a control for how far the objects drift on their own.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from slap_bench.abstractions.system import System
from slap_bench.baselines.common import replay_steps
from slap_bench.baselines.sac_her import GoalSpec, goal_distance
from slap_bench.harness.envs import ENVS
from slap_bench.harness.results import decode_actions


def achieved_goals(system: System, goal: GoalSpec, task_seed: int, actions: np.ndarray) -> np.ndarray:
    """The goal features at the reset and after each action, float ``(T + 1, G)``."""
    return np.asarray([goal.achieved(system.perceive(env)) for env in replay_steps(system, task_seed, actions)],
                      np.float64)


def probe(path: str, zero_actions: bool = False) -> int:
    try:
        record = json.loads(Path(path).read_text())
    except (OSError, ValueError) as err:
        sys.exit(f"cannot read results file {path!r}: {err}")
    env_name = record.get("benchmark", {}).get("env")
    if env_name not in ENVS:
        sys.exit(f"{path}: unknown env {env_name!r}; valid: {', '.join(sorted(ENVS))}")
    if not record.get("runs"):
        sys.exit(f"{path}: no runs to replay")
    system = ENVS[env_name].system_factory()()
    act_dim = int(system.action_space.shape[0])
    best = np.inf
    for run in record["runs"]:
        goal_record = (run.get("train") or {}).get("goal")
        if goal_record is None:
            sys.exit(f"{path}: run of training seed {run['train_seed']} records no goal (train.goal); "
                     "only goal-conditioned baselines (sac_her) record one")
        goal = GoalSpec.from_record(goal_record)
        for episode in run["episodes"]:
            actions = decode_actions(episode["actions_b64"], act_dim)
            if zero_actions:
                actions = np.zeros_like(actions)
            achieved = achieved_goals(system, goal, episode["task_seed"], actions)
            d = goal_distance(achieved, goal.desired)
            moved = goal_distance(achieved, achieved[0]).max()  # did the policy touch the objects at all?
            best = min(best, float(d.min()))
            print(json.dumps({"train_seed": run["train_seed"], "task_seed": episode["task_seed"],
                              "success": episode["success"], "start": round(float(d[0]), 4),
                              "min": round(float(d.min()), 4), "min_step": int(d.argmin()),
                              "end": round(float(d[-1]), 4),
                              "max_moved": round(float(moved), 4)}), flush=True)
    print(json.dumps({"min_over_episodes": round(best, 4), "tolerance": goal.tolerance}))
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("results", help="a results file or leaderboard entry of a sac_her run")
    parser.add_argument("--zero-actions", action="store_true",
                        help="replay zero actions of the same lengths instead of the recorded ones (a control)")
    args = parser.parse_args()
    return probe(args.results, args.zero_actions)


if __name__ == "__main__":
    sys.exit(main())
