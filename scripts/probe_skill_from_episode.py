"""Run a given skill from a state that a recorded episode reached, and trace the arm.

    python scripts/probe_skill_from_episode.py leaderboards/cleanup_table/hrl_masked-default-test.json \
        --task 10001 --after 40 --skill "Reach(robot, robot_toy)" --steps 400

Replays the first ``--after`` actions of one episode of a results file or leaderboard entry from the task's
reset (seed + actions replay exactly on the CPU), then runs the skill of the named ground operator for at
most ``--steps`` env steps. Prints JSON lines: the start state's joints, every ``--every`` steps the
skill's phase, TCP and joints, and at the end whether the operator's target abstract state was reached
and which atoms differ from it (exit code 0 only if it was). Works for every env of the harness.
"""

from __future__ import annotations

import argparse
import base64
import json
import sys

import numpy as np

from slap_bench.abstractions.skills import SkillController
from slap_bench.harness.envs import ENVS


def _robot(state) -> list[float]:
    """The first robot's features in env 0 (numpy on Obstacle 2D, torch on the ManiSkill envs)."""
    features = state.features["robot"][0, 0]
    if hasattr(features, "detach"):
        features = features.detach().cpu().numpy()
    return [round(float(v), 3) for v in features]


def probe(path: str, task: int, after: int, skill: str, steps: int, every: int) -> int:
    record = json.load(open(path))
    env_name = record["benchmark"]["env"]
    episodes = [e for run in record["runs"] for e in run["episodes"] if e["task_seed"] == task]
    if not episodes:
        seeds = sorted({e["task_seed"] for run in record["runs"] for e in run["episodes"]})
        sys.exit(f"task {task} is not in {path}; its task seeds: {seeds}")
    episode = episodes[0]
    system = ENVS[env_name].system_factory()()
    ops = {str(o): o for o in system.ground_operators}
    if skill not in ops:
        sys.exit(f"no ground operator {skill!r} on {env_name}; for example: {sorted(ops)[:8]}")
    actions = np.frombuffer(base64.b64decode(episode["actions_b64"]), dtype="<f4").reshape(episode["plan_length"], -1)
    if not 0 <= after <= len(actions):
        sys.exit(f"--after {after} is outside the episode's 0..{len(actions)} actions")
    env = system.make_env(1)
    system.reset(env, task)
    for a in actions[:after]:
        env.step(a[None])
    state = system.perceive(env)
    op = ops[skill]
    atoms = system.abstract(state)[0]
    print(json.dumps({"start_robot": _robot(state), "applicable": bool(op.applicable(atoms))}))
    if not op.applicable(atoms):
        return 1
    target = op.apply(atoms)
    controller = SkillController(system.skill(op.name), op)
    controller.reset(state)
    reached = False
    for t in range(1, steps + 1):
        env.step(np.asarray(controller.act(state), dtype=np.float32)[None])
        state = system.perceive(env)
        if t % every == 0:
            print(json.dumps({"step": t, "phase": getattr(controller.skill, "phase", None), "robot": _robot(state)}))
        reached = set(system.abstract(state)[0]) == set(target)
        if reached:
            break
    now = set(system.abstract(state)[0])
    print(json.dumps({"steps": t, "reached": reached, "missing": sorted(map(str, set(target) - now)),
                      "extra": sorted(map(str, now - set(target)))}))
    return 0 if reached else 1


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("file", help="a results file or leaderboard entry (JSON)")
    parser.add_argument("--task", type=int, required=True, help="task seed of the episode")
    parser.add_argument("--after", type=int, default=0, help="recorded actions to replay first")
    parser.add_argument("--skill", required=True, help='ground operator, e.g. "Reach(robot, robot_toy)"')
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--every", type=int, default=20, help="trace every this many steps")
    args = parser.parse_args()
    sys.exit(probe(args.file, args.task, args.after, args.skill, args.steps, args.every))


if __name__ == "__main__":
    main()
