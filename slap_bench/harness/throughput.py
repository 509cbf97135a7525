"""``python -m slap_bench.harness.throughput``: env steps/s with and without predicate evaluation, and
(``--edges``) the time to simulate one planning-graph edge.

Random actions from the env's action box; with ``--num-envs N`` one step advances N envs and counts N.
The ManiSkill tasks run one env per process on the CPU sim (``physx_cpu``): there only N = 1 is measured.
``--edges`` times the planner's ``EdgeSimulator`` on every option edge out of the start node of task 0
(restore included, the best of ``--repeats`` runs). ``--out`` writes every figure, with provenance, to a
JSON file (never overwritten).
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from slap_bench.harness.envs import ENVS
from slap_bench.harness.presets import PRESETS
from slap_bench.harness.results import code_state, provenance
from slap_bench.io import atomic_write_json
from slap_bench.planning.planner import AbstractPlanner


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


def measure_edges(env_name: str, task_seed: int = 0, repeats: int = 5) -> list[dict[str, Any]]:
    """Per option edge out of the start node of ``task_seed``: its steps and the seconds one simulation of it
    takes, from the start state restored, with the ``default`` preset's planner (best of ``repeats``)."""
    system = ENVS[env_name].system_factory()()
    env = system.make_env(1)
    system.reset(env, task_seed)
    state, atoms = system.get_state(env)[0], system.abstract_state(env)
    env.close()
    planner = AbstractPlanner(system, PRESETS[env_name]["default"].slap.planner)
    graph = planner.graph(atoms)
    rows = []
    for edge in graph.forward_edges(0):
        target = graph.nodes[edge.target]
        planner.simulator.run(edge.make_controller(), state, target)  # warm-up (first contacts, caches)
        best = float("inf")
        for _ in range(repeats):
            started = time.perf_counter()
            rollout = planner.simulator.run(edge.make_controller(), state, target)
            best = min(best, time.perf_counter() - started)
        rows.append({"env": env_name, "task_seed": task_seed, "edge": edge.label, "reached": rollout.reached,
                     "steps": rollout.steps, "seconds": round(best, 4),
                     "ms_per_step": round(1000 * best / max(rollout.steps, 1), 3)})
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m slap_bench.harness.throughput", description=__doc__)
    parser.add_argument("--env", default="obstacle2d", choices=sorted(ENVS))
    parser.add_argument("--num-envs", nargs="+", type=int, default=None,
                        help="batch sizes (default: 1 16 for obstacle2d, 1 for the CPU-sim ManiSkill tasks)")
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--json", action="store_true", help="print one JSON line per measurement")
    parser.add_argument("--edges", action="store_true", help="also time one simulation of each start-node edge")
    parser.add_argument("--repeats", type=int, default=5, help="simulations per edge; the fastest is reported")
    parser.add_argument("--out", type=Path, help="write every figure with provenance to this JSON file")
    args = parser.parse_args(argv)
    if args.out is not None and args.out.exists():
        parser.error(f"--out {args.out} exists; pass another path")
    started, clock, code = dt.datetime.now(dt.timezone.utc), time.perf_counter(), code_state()
    most = ENVS[args.env].system_factory()().max_batch_envs
    sizes = args.num_envs if args.num_envs is not None else [n for n in (1, 16) if n <= most]
    bad = [n for n in sizes if not 1 <= n <= most]
    if bad:
        parser.error(f"--num-envs {bad[0]} is not valid for {args.env}: one simulator holds 1 to {most} envs"
                     + (" (the CPU sim runs one env per process)" if most == 1 else ""))
    if args.steps < 1:
        parser.error(f"--steps must be >= 1, got {args.steps}")
    if args.repeats < 1:
        parser.error(f"--repeats must be >= 1, got {args.repeats}")
    rates = []
    for n in sizes:
        for predicates in (False, True):
            rate = measure(args.env, n, args.steps, predicates)
            row = {"env": args.env, "num_envs": n, "predicates": predicates, "steps_per_s": round(rate, 1)}
            rates.append(row)
            print(json.dumps(row) if args.json else
                  f"{args.env:<12} num_envs={n:<4} predicates={'yes' if predicates else 'no ':<4} {rate:>10.0f} steps/s")
    edges = measure_edges(args.env, repeats=args.repeats) if args.edges else []
    for row in edges:
        print(json.dumps(row) if args.json else
              f"{args.env:<12} edge {row['edge']:<32} {row['steps']:>4} steps {1000 * row['seconds']:>8.1f} ms"
              + ("" if row["reached"] else " (target not reached)"))
    if args.out is not None:
        command = ["python", "-m", "slap_bench.harness.throughput", *(argv if argv is not None else sys.argv[1:])]
        atomic_write_json(args.out, {"throughput": rates, "edges": edges,
                                     "provenance": provenance(command, started, time.perf_counter() - clock, code)})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
