"""How the successful episodes of an Obstacle 2D submission reached the goal: with a grasp, or by pushing.

    python scripts/probe_obstacle2d_successes.py                  # the committed SAC+HER entry
    python scripts/probe_obstacle2d_successes.py leaderboards/obstacle2d/ppo-paper-test.json

Replays every successful episode's recorded actions from its task's reset and prints one JSON line per
episode: whether the replay ends in success, whether any ``Holding`` atom was ever true, and each block's x at the start and at the end. Then
one line per task of the split: the target block's start distance from the region's centre. Obstacle 2D is
a physical simulation, so a gripper can push the target along the floor, and the target can push the
obstacle off the region, with no grasp at all; the paper's kinematic Obstacle 2D has no pushing.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from slap_bench.abstractions.system import SlapEnv, System
from slap_bench.baselines.common import env_success
from slap_bench.harness.envs import ENVS
from slap_bench.harness.results import decode_actions
from slap_bench.leaderboard.validate import validate_file
from slap_bench.tasks.obstacle2d.env import TARGET_REGION_CENTER_X

DEFAULT = Path(__file__).resolve().parents[1] / "leaderboards" / "obstacle2d" / "sac_her-default-test.json"


def block_xs(system: System, env: SlapEnv) -> dict[str, float]:
    """Each block's x in env 0 now."""
    state = system.perceive(env)
    return {b.name: round(float(state.get(b, "x")[0]), 3) for b in state.objects_of("block")}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("submission", nargs="?", default=str(DEFAULT), help="an Obstacle 2D submission JSON")
    args = parser.parse_args(argv)
    report = validate_file(args.submission)  # a file we did not write: read only once it is a valid submission
    if not report.valid:
        parser.error("\n".join(str(issue) for issue in report.errors))
    sub = report.data
    env_name = sub["benchmark"]["env"]
    if env_name != "obstacle2d":
        parser.error(f"{args.submission} is a submission for env {env_name!r}; this probe reads 'obstacle2d' ones")
    system = ENVS[env_name].system_factory(**sub["benchmark"].get("env_kwargs", {}))()
    action_dim = system.action_space.shape[0]
    env = system.make_env(1)  # one env, reset to each task
    for run in sub["runs"]:
        for ep in run["episodes"]:
            if not ep["success"]:
                continue
            system.reset(env, ep["task_seed"])
            start, held = block_xs(system, env), False
            for action in decode_actions(ep["actions_b64"], action_dim):
                env.step(action[None])
                held |= any(atom.predicate == "Holding" for atom in system.abstract_state(env))
            print(json.dumps({"train_seed": run.get("train_seed"), "task_seed": ep["task_seed"],
                              "plan_length": ep["plan_length"], "replayed_success": env_success(env),
                              "ever_holding": held,
                              "block_x_start": start, "block_x_end": block_xs(system, env)}))
    for seed in sub["protocol"]["task_seeds"]:
        system.reset(env, seed)
        target = system.block_names[0]
        print(json.dumps({"task_seed": seed, "target_distance_to_region": round(
            abs(block_xs(system, env)[target] - TARGET_REGION_CENTER_X), 3)}))


if __name__ == "__main__":
    main()
