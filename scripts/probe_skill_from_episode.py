"""Run a given skill from a state that a recorded episode reached, and trace the arm.

    python scripts/probe_skill_from_episode.py leaderboards/cleanup_table/hrl_masked-default-test.json \
        --task 10001 --after 40 --skill "Reach(robot, robot_toy)" --steps 400

Replays the first ``--after`` actions of one episode of a results file or leaderboard entry from the task's
reset (seed + actions replay exactly on the CPU), then runs the skill of the named ground operator for at
most ``--steps`` env steps. Prints JSON lines: the start state's joints, every ``--every`` steps the
robot's features (joints, TCP), and at the end whether the operator's target abstract state was reached
and which atoms differ from it (exit code 0 only if it was). Works for every env of the harness.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from slap_bench.baselines.common import replayed_env
from slap_bench.baselines.hierarchy import run_skill
from slap_bench.harness.envs import ENVS
from slap_bench.harness.results import decode_actions


def _robot(state) -> list[float]:
    """The first robot's features in env 0 (numpy on Obstacle 2D, torch on the ManiSkill envs)."""
    features = state.features["robot"][0, 0]
    if hasattr(features, "detach"):
        features = features.detach().cpu().numpy()
    return [round(float(v), 3) for v in features]


def probe(path: str, task: int, after: int, skill: str, steps: int, every: int) -> int:
    record = json.loads(Path(path).read_text())
    env_name = record["benchmark"]["env"]
    episodes = [e for run in record["runs"] for e in run["episodes"] if e["task_seed"] == task]
    if not episodes:
        seeds = sorted({e["task_seed"] for run in record["runs"] for e in run["episodes"]})
        sys.exit(f"task {task} is not in {path}; its task seeds: {seeds}")
    system = ENVS[env_name].system_factory()()
    ops = {str(o): o for o in system.ground_operators}
    if skill not in ops:
        sys.exit(f"no ground operator {skill!r} on {env_name}; for example: {sorted(ops)[:8]}")
    actions = decode_actions(episodes[0]["actions_b64"], int(system.action_space.shape[0]))
    if not 0 <= after <= len(actions):
        sys.exit(f"--after {after} is outside the episode's 0..{len(actions)} actions")
    env = replayed_env(system, task, actions[:after])
    state = system.perceive(env)
    op = ops[skill]
    applicable = bool(op.applicable(system.abstract(state)[0]))
    print(json.dumps({"start_robot": _robot(state), "applicable": applicable}))
    if not applicable:
        return 1
    taken = 0

    def step(action: np.ndarray, label: str):  # what hrl's skills step through, plus a trace
        nonlocal taken
        env.step(np.asarray(action, dtype=np.float32)[None])
        taken += 1
        now = system.perceive(env)
        if taken % every == 0:
            print(json.dumps({"step": taken, "robot": _robot(now)}))
        return now, False, False

    target = set(op.apply(system.abstract(state)[0]))
    outcome = run_skill(system, op, state, step, steps)  # ends on exactly the target abstract state, as in hrl
    now = set(system.abstract(outcome.state)[0])
    print(json.dumps({"steps": outcome.steps, "reached": outcome.reached, "missing": sorted(map(str, target - now)),
                      "extra": sorted(map(str, now - target))}))
    return 0 if outcome.reached else 1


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
