"""``python -m slap_bench.harness.throughput``: env steps/s with and without predicate evaluation.

Random actions from the env's action box; with ``--num-envs N`` one step advances N envs and counts N.
The ManiSkill tasks run one env per process on the CPU sim (``physx_cpu``): there only N = 1 is measured.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from slap_bench.harness.envs import ENVS


def measure(env_name: str, num_envs: int, steps: int, predicates: bool, seed: int = 0) -> float:
    """Env steps per second (summed over the batch)."""
    system = ENVS[env_name].system_factory()()
    env = system.make_env(num_envs)
    system.reset(env, list(range(num_envs)))
    rng = np.random.default_rng(seed)
    space = system.action_space
    iters = max(1, steps // num_envs)
    actions = rng.uniform(space.low, space.high, size=(iters, num_envs, space.shape[0])).astype(np.float32)
    started = time.perf_counter()
    for a in actions:
        env.step(a)
        if predicates:
            system.atom_masks(system.perceive(env))
    return iters * num_envs / (time.perf_counter() - started)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m slap_bench.harness.throughput", description=__doc__)
    parser.add_argument("--env", default="obstacle2d", choices=sorted(ENVS))
    parser.add_argument("--num-envs", nargs="+", type=int, default=None,
                        help="batch sizes (default: 1 16 for obstacle2d, 1 for the CPU-sim ManiSkill tasks)")
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--json", action="store_true", help="print one JSON line per measurement")
    args = parser.parse_args(argv)
    most = ENVS[args.env].system_factory()().max_batch_envs
    sizes = args.num_envs if args.num_envs is not None else [n for n in (1, 16) if n <= most]
    bad = [n for n in sizes if not 1 <= n <= most]
    if bad:
        parser.error(f"--num-envs {bad[0]} is not valid for {args.env}: one simulator holds 1 to {most} envs"
                     + (" (the CPU sim runs one env per process)" if most == 1 else ""))
    if args.steps < 1:
        parser.error(f"--steps must be >= 1, got {args.steps}")
    for n in sizes:
        for predicates in (False, True):
            rate = measure(args.env, n, args.steps, predicates)
            row = {"env": args.env, "num_envs": n, "predicates": predicates, "steps_per_s": round(rate, 1)}
            print(json.dumps(row) if args.json else
                  f"{args.env:<12} num_envs={n:<4} predicates={'yes' if predicates else 'no ':<4} {rate:>10.0f} steps/s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
