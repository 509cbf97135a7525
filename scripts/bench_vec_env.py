"""Env steps per second of the RL baselines' vector envs on one env: ``batched`` (one simulator holding all
envs, ``baselines/vec_env.py``) against ``DummyVecEnv`` and ``SubprocVecEnv`` of one ``TaskEnv`` per env, under
random actions; then SB3 PPO with the paper settings (rollout 100 per env, batch 16, 10 epochs) on ``batched``
and ``SubprocVecEnv``, updates included.

    python scripts/bench_vec_env.py                                  # Obstacle 2D, 4 and 16 envs
    python scripts/bench_vec_env.py --num-envs 4 --out leaderboards/obstacle2d/measurements/vec_env.json

A ManiSkill task on ``physx_cpu`` holds one env per simulator, so only Obstacle 2D batches on the CPU. ``--out``
writes every figure with provenance (never over an existing file).
"""

from __future__ import annotations

import argparse
import datetime as dt
import functools
import json
import sys
import time
from pathlib import Path

import numpy as np

KINDS = ("batched", "dummy", "subproc")


def make_vec(kind: str, env: str, num_envs: int):
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    from slap_bench.baselines.common import TaskEnv
    from slap_bench.baselines.vec_env import BatchedTaskVecEnv
    from slap_bench.harness.envs import ENVS
    from slap_bench.harness.splits import get_split

    factory = ENVS[env].system_factory()
    tasks = list(get_split(env, "train").task_seeds)
    if kind == "batched":
        return BatchedTaskVecEnv(factory(), tasks, num_envs)
    envs = [functools.partial(TaskEnv, factory, tasks)] * num_envs
    return DummyVecEnv(envs) if kind == "dummy" else SubprocVecEnv(envs, start_method="spawn")


def random_steps_per_s(kind: str, env: str, num_envs: int, steps: int) -> float:
    vec = make_vec(kind, env, num_envs)
    try:
        vec.seed(0)
        vec.reset()
        rng = np.random.default_rng(0)
        actions = rng.uniform(-1, 1, size=(max(1, steps // num_envs), num_envs, vec.action_space.shape[0]))
        started = time.perf_counter()
        for action in actions.astype(np.float32):
            vec.step(action)
        return len(actions) * num_envs / (time.perf_counter() - started)
    finally:
        vec.close()


def ppo_steps_per_s(kind: str, env: str, num_envs: int, steps: int) -> float:
    from slap_bench.baselines.common import seed_everything
    from slap_bench.baselines.sb3_utils import SB3PPOConfig, ppo_model

    vec = make_vec(kind, env, num_envs)
    try:
        seed_everything(0)
        model = ppo_model(vec, SB3PPOConfig(steps, n_envs=num_envs), seed=0)
        started = time.perf_counter()
        model.learn(total_timesteps=steps)
        return model.num_timesteps / (time.perf_counter() - started)
    finally:
        vec.close()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="obstacle2d", help="an env whose simulator batches on this machine")
    parser.add_argument("--num-envs", nargs="+", type=int, default=[4, 16])
    parser.add_argument("--steps", type=int, default=4000, help="env steps per random-action measurement")
    parser.add_argument("--ppo-steps", type=int, default=8000, help="env steps per PPO measurement (0: none)")
    parser.add_argument("--out", type=Path, help="write every figure with provenance to this JSON file")
    args = parser.parse_args(argv)

    from slap_bench.harness.envs import ENVS
    from slap_bench.harness.results import code_state, provenance
    from slap_bench.io import atomic_write_json

    if args.env not in ENVS:
        parser.error(f"--env {args.env!r} is not one of {sorted(ENVS)}")
    most = ENVS[args.env].system_factory()().max_batch_envs
    bad = [n for n in args.num_envs if not 1 <= n <= most]
    if bad:
        parser.error(f"--num-envs {bad[0]} is not valid for {args.env}: one simulator holds 1 to {most} envs")
    if args.steps < 1 or args.ppo_steps < 0:
        parser.error(f"--steps must be >= 1 and --ppo-steps >= 0, got {args.steps} and {args.ppo_steps}")
    if args.out is not None and args.out.exists():
        parser.error(f"--out {args.out} exists; pass another path")
    started, clock, code = dt.datetime.now(dt.timezone.utc), time.perf_counter(), code_state()
    rows = []
    for n in args.num_envs:
        for kind in KINDS:
            rows.append({"env": args.env, "num_envs": n, "vec_env": kind, "workload": "random actions",
                         "env_steps_per_s": round(random_steps_per_s(kind, args.env, n, args.steps), 1)})
            print(json.dumps(rows[-1]), flush=True)
        for kind in ("batched", "subproc") if args.ppo_steps else ():
            rows.append({"env": args.env, "num_envs": n, "vec_env": kind, "workload": "SB3 PPO, paper settings",
                         "env_steps_per_s": round(ppo_steps_per_s(kind, args.env, n, args.ppo_steps), 1)})
            print(json.dumps(rows[-1]), flush=True)
    if args.out is not None:
        command = ["python", "scripts/bench_vec_env.py", *(argv if argv is not None else sys.argv[1:])]
        atomic_write_json(args.out, {"measurements": rows,
                                     "provenance": provenance(command, started, time.perf_counter() - clock, code)})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
