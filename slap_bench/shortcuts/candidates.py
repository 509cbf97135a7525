"""Shortcut candidates: forward node pairs with no direct option edge, pooled over training tasks."""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from slap_bench.abstractions.structs import AbstractState, GroundAtom, Object, format_atoms
from slap_bench.abstractions.system import System
from slap_bench.planning.graph import Edge, PlanningGraph, build_graph
from slap_bench.planning.planner import option_controller_factory
from slap_bench.planning.search import EdgeOutcome, Exploration, explore_paths
from slap_bench.planning.simulation import EdgeSimulator


def shortcut_id(source: AbstractState, target: AbstractState) -> str:
    """Stable id of an abstract (source, target) pair: independent of node numbering and of process."""
    text = "|".join(format_atoms(source)) + "=>" + "|".join(format_atoms(target))
    return hashlib.sha1(text.encode()).hexdigest()[:12]


@dataclass
class ShortcutCandidate:
    """A candidate shortcut between two abstract states, with the low-level states it may start from.

    ``start_states`` are all distinct simulator states reached at the source node over the training
    tasks (``(n, state_dim)``); ``option_cost`` is the cheapest cost of the given options between the two
    nodes seen in training, ``None`` when the options never connect them forward. ``max_saving`` is the
    most plan steps the shortcut could save on a training task: the task's Pure Planning cost minus the
    option cost of reaching its source and of going on from its target to the goal (0 if it cannot help).
    """

    id: str
    source: AbstractState
    target: AbstractState
    start_states: np.ndarray
    task_seeds: list[int] = field(default_factory=list)
    option_cost: int | None = None
    rollout_hits: int = 0
    max_saving: int = 0

    @property
    def add_effects(self) -> frozenset[GroundAtom]:
        return self.target - self.source

    @property
    def delete_effects(self) -> frozenset[GroundAtom]:
        return self.source - self.target

    @property
    def relevant_objects(self) -> set[Object]:
        return {o for a in self.add_effects | self.delete_effects for o in a.objects}


@dataclass
class CollectedData:
    """Training-task graphs and the candidates pooled from them."""

    candidates: list[ShortcutCandidate]
    graphs: dict[int, PlanningGraph]
    env_steps: int
    pure_plan_costs: dict[int, int]


def collect_candidates(
    system: System,
    task_seeds: list[int],
    t_eval: int,
    max_nodes: int = 1300,
    max_simulations: int | None = None,
    workers: int = 1,
    system_factory: Callable[[], System] | None = None,
) -> CollectedData:
    """Build the abstract planning graph of every training task, simulate all of its paths (at most
    ``max_simulations`` edge simulations per task, breadth-first, when given), and pool the forward
    non-adjacent node pairs by their abstract (source, target) states.

    With ``workers > 1`` and a picklable ``system_factory`` the tasks are explored in that many processes;
    simulations restore their start states, so the data are the same as in one process."""
    if workers > 1 and system_factory is not None and len(task_seeds) > 1:
        import multiprocessing as mp

        chunks = [task_seeds[i::workers] for i in range(min(workers, len(task_seeds)))]
        with mp.get_context("spawn").Pool(len(chunks)) as pool:
            parts = pool.map(_explore_job, [(system_factory, c, t_eval, max_nodes, max_simulations) for c in chunks])
        explored = {seed: result for part, _ in parts for seed, result in part.items()}
        env_steps = sum(steps for _, steps in parts)
    else:
        explored, env_steps = _explore_tasks(system, task_seeds, t_eval, max_nodes, max_simulations)
    pooled: dict[str, ShortcutCandidate] = {}
    graphs: dict[int, PlanningGraph] = {}
    pure_costs: dict[int, int] = {}
    for seed in task_seeds:
        atoms0, exploration = explored[seed]
        graph = graphs[seed] = _task_graph(system, atoms0, max_nodes)
        best_from = _option_costs(graph, exploration.edge_costs)
        goal_costs = [best_from.get((0, g)) for g in graph.goal_nodes]
        finite = [c for c in goal_costs if c is not None]
        if finite:
            pure_costs[seed] = min(finite)
        for s, t in graph.shortcut_pairs():
            states = exploration.observed_states.get(s)
            if not states:
                continue
            source, target = graph.nodes[s], graph.nodes[t]
            sid = shortcut_id(source, target)
            cand = pooled.get(sid)
            if cand is None:
                cand = pooled[sid] = ShortcutCandidate(sid, source, target, np.zeros((0, states[0].shape[0])))
            known = {row.tobytes() for row in cand.start_states}
            new = [x for x in states if x.tobytes() not in known]
            if new:
                cand.start_states = np.concatenate([cand.start_states, np.stack(new)], axis=0)
            cand.task_seeds.append(seed)
            cost = best_from.get((s, t))
            if cost is not None and (cand.option_cost is None or cost < cand.option_cost):
                cand.option_cost = cost
            if seed in pure_costs:
                to_source = 0 if s == 0 else best_from.get((0, s))
                to_goal = [0 if t == g else best_from.get((t, g)) for g in graph.goal_nodes]
                to_goal = [c for c in to_goal if c is not None]
                if to_source is not None and to_goal:
                    cand.max_saving = max(cand.max_saving, pure_costs[seed] - to_source - min(to_goal))
    candidates = sorted(pooled.values(), key=lambda c: c.id)
    return CollectedData(candidates, graphs, env_steps, pure_costs)


def _task_graph(system: System, atoms0: AbstractState, max_nodes: int) -> PlanningGraph:
    return build_graph(atoms0, system.goal(), system.ground_operators, option_controller_factory(system), max_nodes)


def _explore_tasks(
    system: System, task_seeds: list[int], t_eval: int, max_nodes: int, max_simulations: int | None
) -> tuple[dict[int, tuple[AbstractState, Exploration]], int]:
    """Per task seed: its initial abstract state and the exploration of its graph; and the env steps."""
    simulator = EdgeSimulator(system, t_eval)
    env = system.make_env(1)
    explored = {}
    for seed in task_seeds:
        system.reset(env, seed)
        state0 = system.get_state(env)[0]
        atoms0 = system.abstract_state(env)
        graph = _task_graph(system, atoms0, max_nodes)

        def simulate(edge: Edge, start: np.ndarray, path: tuple[int, ...], graph: PlanningGraph = graph):
            rollout = simulator.run(edge.make_controller(), start, graph.nodes[edge.target])
            return EdgeOutcome(rollout.steps, rollout.end_state) if rollout.reached else None

        explored[seed] = atoms0, explore_paths(
            graph, 0, state0, simulate, state_key=lambda x: x.tobytes(), max_simulations=max_simulations
        )
    return explored, simulator.env_steps


def _explore_job(job: tuple) -> tuple[dict[int, tuple[AbstractState, Exploration]], int]:
    system_factory, seeds, t_eval, max_nodes, max_simulations = job
    return _explore_tasks(system_factory(), seeds, t_eval, max_nodes, max_simulations)


def _option_costs(graph: PlanningGraph, edge_costs: dict[tuple[tuple[int, ...], int, int], int]) -> dict:
    """Cheapest option cost between every ordered node pair, from the per-path edge costs seen."""
    best_edge: dict[tuple[int, int], int] = {}
    for (_, s, t), c in edge_costs.items():
        best_edge[(s, t)] = min(c, best_edge.get((s, t), c))
    n = len(graph.nodes)
    dist: dict[tuple[int, int], int] = {}
    for s in range(n):
        reach = {s: 0}
        for u in range(s, n):  # node ids are a topological order of forward edges
            if u not in reach:
                continue
            for (a, b), c in best_edge.items():
                if a == u and b > u and reach[u] + c < reach.get(b, 1 << 30):
                    reach[b] = reach[u] + c
        for t, c in reach.items():
            if t != s:
                dist[(s, t)] = c
    return dist
