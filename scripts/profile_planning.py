"""Where SLAP's planning spends its simulated env steps, and what the shortcut-edge settings cost.

    python scripts/profile_planning.py --env obstacle2d --split test_two_obstacles \
        --library runs/obstacle2d/slap/default/seed0/shortcuts                      # every task of the split
    python scripts/profile_planning.py --env obstacle2d --split test_two_obstacles --task-seeds 30000 \
        --library runs/obstacle2d/slap/default/seed0/shortcuts --shortcut-max-steps 10
    python scripts/profile_planning.py --env obstacle_tower --split test_four_obstacles --task-seeds 31000
                                                                  # no library: Pure Planning

Solves each task with the preset's planner (SLAP with the library's shortcuts, or Pure Planning without
``--library``) and prints one JSON line per task: plan length, success, planning env steps and time, the
graph's size, and the edge simulations split by kind (``option`` / ``shortcut``) and outcome (``ok``: the
target was reached; ``fail``: it was not within the edge's full step limit; ``*_bounded``: the search gave
the simulation fewer steps, because only a shorter edge could still beat the best plan found;
``shortcut_shared``: one run that decides the samples of a shortcut towards all of its target nodes at once,
see ``Edge.rollout_key``). Simulation counts and their env steps are reported for each. ``--shortcut-max-steps``, ``--shortcut-attempts`` and
``--shortcut-retries`` override the preset's values of the same ``SlapConfig`` fields, to measure their
trade-off between planning work and plan length; ``--planner FIELD=VALUE ...`` changes ``PlannerConfig``
fields as ``slap_bench.run --planner`` does. ``--progress-every N`` prints a running count to stderr
every N simulations (for long searches).

``--graph-only`` simulates nothing: per task it builds the planning graph with the library's shortcut edges
and prints its size (nodes, option edges, shortcut node pairs and edges, source nodes with shortcuts) and
``shortcut_step_limit_total``, the steps that simulating every shortcut edge once to its limit would take,
the planner's worst case per expansion of every source. It sizes a search before running it.
"""

from __future__ import annotations

import argparse
import collections
import datetime as dt
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

from slap_bench import slap
from slap_bench.abstractions.skills import SkillController
from slap_bench.abstractions.system import System
from slap_bench.harness.envs import ENVS
from slap_bench.harness.presets import PRESETS
from slap_bench.harness.results import code_state, provenance
from slap_bench.harness.splits import get_split
from slap_bench.io import atomic_write_json, sha256_file
from slap_bench.planning.planner import AbstractPlanner, parse_planner_overrides


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", required=True, help=f"one of: {', '.join(sorted(ENVS))}")
    p.add_argument("--split", default="test")
    p.add_argument("--task-seeds", type=int, nargs="+", help="default: every task of the split")
    p.add_argument("--preset", default="default")
    p.add_argument("--library", type=Path, help="a trained shortcut library (the seed's shortcuts/ folder)")
    p.add_argument("--shortcut-max-steps", type=int)
    p.add_argument("--shortcut-attempts", type=int)
    p.add_argument("--shortcut-retries", type=int)
    p.add_argument("--planner", nargs="+", default=[], metavar="FIELD=VALUE", help="PlannerConfig fields to change")
    p.add_argument("--progress-every", type=int, default=0)
    p.add_argument("--graph-only", action="store_true", help="count the graph's edges, simulate nothing")
    p.add_argument("--out", type=Path, help="also write the rows, with provenance, to this JSON file (never overwritten)")
    args = p.parse_args(argv)
    if args.env not in ENVS:
        p.error(f"unknown env {args.env!r}; valid: {', '.join(sorted(ENVS))}")
    if args.preset not in PRESETS[args.env]:
        p.error(f"unknown preset {args.preset!r} for {args.env}; valid: {', '.join(PRESETS[args.env])}")
    try:
        get_split(args.env, args.split)
    except KeyError as err:
        p.error(str(err.args[0]))
    if args.library is not None and not (args.library / "manifest.json").is_file():
        p.error(f"--library {args.library} holds no manifest.json (expected a trained shortcuts/ folder)")
    for name in ("shortcut_max_steps", "shortcut_attempts"):
        if getattr(args, name) is not None and getattr(args, name) < 1:
            p.error(f"--{name.replace('_', '-')} must be at least 1, got {getattr(args, name)}")
    if args.shortcut_retries is not None and args.shortcut_retries < 0:
        p.error(f"--shortcut-retries must be at least 0, got {args.shortcut_retries}")
    try:
        args.planner = parse_planner_overrides(args.planner)
    except ValueError as err:
        p.error(f"--planner: {err}")
    if args.out is not None and args.out.exists():
        p.error(f"--out {args.out} exists; pass another path")
    return args


def graph_size(planner: AbstractPlanner, system: System, task_seed: int) -> dict[str, int | float]:
    """Size of task ``task_seed``'s planning graph with the planner's shortcut edges (no simulation)."""
    env = system.make_env(1)
    system.reset(env, task_seed)
    atoms = system.abstract_state(env)
    env.close()
    started = time.perf_counter()
    graph = planner.graph(atoms)
    shortcuts = [e for e in graph.edges if e.is_shortcut]
    limit = planner.config.t_eval
    return {
        "nodes": len(graph.nodes),
        "option_edges": len(graph.edges) - len(shortcuts),
        "shortcut_pairs": len({(e.source, e.target) for e in shortcuts}),
        "shortcut_edges": len(shortcuts),
        "shortcut_sources": len({e.source for e in shortcuts}),
        "shortcut_step_limit_total": sum(limit if e.max_steps is None else min(limit, e.max_steps) for e in shortcuts),
        "build_s": round(time.perf_counter() - started, 1),
    }


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    started_utc, clock, code = dt.datetime.now(dt.timezone.utc), time.perf_counter(), code_state()
    rows: list[dict] = []

    def emit(row: dict) -> None:
        print(json.dumps(row), flush=True)
        rows.append(row)
        if args.out is not None:  # rewritten after every task, so a long run keeps what it measured
            command = ["python", "scripts/profile_planning.py", *(argv if argv is not None else sys.argv[1:])]
            library = None if args.library is None else sha256_file(args.library / "manifest.json")
            atomic_write_json(args.out, {"rows": rows, "library_manifest_sha256": library,
                                         "provenance": provenance(command, started_utc, time.perf_counter() - clock, code)})

    split = get_split(args.env, args.split)
    config = PRESETS[args.env][args.preset].slap
    overrides = {name: getattr(args, name) for name in ("shortcut_max_steps", "shortcut_attempts", "shortcut_retries")
                 if getattr(args, name) is not None}
    config = replace(config, **overrides, planner=replace(config.planner, **args.planner))
    if args.planner:  # recorded only when given, so rows stay comparable with earlier files
        overrides["planner"] = args.planner
    system = ENVS[args.env].system_factory(**dict(split.env_kwargs))()
    planner = slap.make_planner(system, config, args.library)
    if args.graph_only:
        for seed in args.task_seeds or split.task_seeds:
            emit({"task_seed": seed, **graph_size(planner, system, seed)})
        return

    sims: collections.Counter[str] = collections.Counter()
    steps: collections.Counter[str] = collections.Counter()
    run = planner.simulator.run
    full_limit = planner.config.t_eval if config.shortcut_max_steps is None else min(planner.config.t_eval,
                                                                                      config.shortcut_max_steps)

    def counted_run(controller, start, target, max_steps=None):  # type: ignore[no-untyped-def]
        rollout = run(controller, start, target, max_steps)
        shortcut = not isinstance(controller, SkillController)  # options run skills; learned edges run policies
        kind = ("shortcut" if shortcut else "option") + ("_ok" if rollout.reached else "_fail")
        limit = full_limit if shortcut else planner.config.t_eval
        if max_steps is not None and max_steps < limit:
            kind += "_bounded"
        sims[kind] += 1
        steps[kind] += rollout.steps
        if args.progress_every and sum(sims.values()) % args.progress_every == 0:
            print(f"  {sum(sims.values())} simulations, {sum(steps.values())} env steps, "
                  f"{time.perf_counter() - started:.0f} s", file=sys.stderr, flush=True)
        return rollout

    run_to_targets = planner.simulator.run_to_targets

    def counted_run_to_targets(controller, start, targets, max_steps):  # type: ignore[no-untyped-def]
        arrivals = run_to_targets(controller, start, targets, max_steps)
        sims["shortcut_shared"] += 1
        steps["shortcut_shared"] += arrivals.steps
        return arrivals

    planner.simulator.run = counted_run  # type: ignore[method-assign]
    planner.simulator.run_to_targets = counted_run_to_targets  # type: ignore[method-assign]
    for seed in args.task_seeds or split.task_seeds:
        sims.clear()
        steps.clear()
        env = system.make_env(1)
        started = time.perf_counter()
        episode = planner.solve(env, seed)
        emit({
            "task_seed": seed, "success": episode.success, "plan_length": episode.plan_length,
            "planning_env_steps": episode.planning_env_steps, "planning_time_s": round(episode.planning_time_s, 1),
            "wall_clock_s": round(time.perf_counter() - started, 1),
            "graph": {"nodes": episode.graph_nodes, "edges": episode.graph_edges, "shortcut_edges": episode.shortcut_edges},
            "overrides": overrides, "simulations": dict(sims), "simulated_steps": dict(steps),
            "plan": [s.label for s in episode.segments],
            "shortcut_steps": [s.steps for s in episode.segments if s.is_shortcut],
        })
        env.close()


if __name__ == "__main__":
    main()
