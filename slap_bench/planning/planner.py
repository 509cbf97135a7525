"""The abstract planner shared by SLAP and Pure Planning: plan in the graph, execute online, replan."""

from __future__ import annotations

import time
from collections.abc import Callable, Hashable
from dataclasses import dataclass, field, fields, replace
from typing import Any, get_args, get_type_hints

import numpy as np

from slap_bench.abstractions.operators import GroundOperator
from slap_bench.abstractions.skills import Controller, SkillController
from slap_bench.abstractions.system import SlapEnv, System
from slap_bench.io import OMIT_IF_DEFAULT
from slap_bench.planning.graph import Edge, PlanningGraph, build_graph
from slap_bench.planning.search import EdgeOutcome, Plan, SimulationMemo, cost_to_go, shortest_plan_or_options
from slap_bench.planning.simulation import Arrivals, EdgeSimulator, run_controller

ShortcutProvider = Callable[[PlanningGraph], list[Edge]]
StepHook = Callable[[SlapEnv, str], None]


@dataclass(frozen=True)
class PlannerConfig:
    """``t_eval``: steps before an edge counts as failed; ``max_replans``: online replans per episode.

    ``restore_before_edges``: before executing each edge, restore the real env to its own current state.
    Edges are planned by simulating them from restored states; for a simulator whose restore is repeatable
    but not an exact continuation (PhysX keeps contact caches that no state vector holds), the real run of
    a chaotic edge such as knocking a tower over can then differ from the simulated one that the plan relies
    on. Restoring first makes execution repeat the planned simulation bit for bit. The physical state is
    unchanged (the same poses, velocities and controller targets); the step indices of the restores are
    recorded in ``Episode.restore_steps`` and replayed by the leaderboard certificate.

    ``compare_options``: with a cap on expansions per node, a plan with shortcuts can be longer than the
    options' alone (``shortest_plan_or_options``); also search the options alone, bounded by that plan's
    cost, and keep the shorter. The repeated simulations are answered from a ``SimulationMemo`` (a
    deterministic simulator only). Off in the presets, so that their committed results stay reproducible."""

    max_nodes: int = 1300
    t_eval: int = 150
    max_expansions_per_node: int | None = None
    max_replans: int = 5
    restore_before_edges: bool = False
    compare_options: bool = field(default=False, metadata=OMIT_IF_DEFAULT)

    def __post_init__(self) -> None:
        for name, low in (("max_nodes", 1), ("t_eval", 1), ("max_expansions_per_node", 1), ("max_replans", 0)):
            value = getattr(self, name)
            if value is not None and value < low:
                raise ValueError(f"PlannerConfig.{name} must be at least {low}, got {value}")


def parse_planner_overrides(texts: list[str]) -> dict[str, Any]:
    """``["compare_options=true", "max_expansions_per_node=none"]`` -> ``{"compare_options": True, ...}``:
    PlannerConfig fields, each value parsed as its field's type (bool: true/false; ``none`` where the field
    may be None). Raises ValueError naming the bad text and the valid fields or values."""
    hints = get_type_hints(PlannerConfig)
    names = [f.name for f in fields(PlannerConfig)]
    out: dict[str, Any] = {}
    for text in texts:
        name, sep, raw = text.partition("=")
        if not sep or name not in hints:
            raise ValueError(f"bad planner override {text!r}: expected FIELD=VALUE with FIELD one of {', '.join(names)}")
        if name in out:
            raise ValueError(f"planner field {name!r} given twice")
        kind, value = hints[name], raw.strip().lower()
        if value == "none" and type(None) in get_args(kind):
            out[name] = None
        elif bool in (kind, *get_args(kind)):
            if value not in ("true", "false"):
                raise ValueError(f"bad value {raw!r} for planner field {name}: expected true or false")
            out[name] = value == "true"
        else:
            try:
                out[name] = int(value)
            except ValueError:
                allowed = "an integer or none" if type(None) in get_args(kind) else "an integer"
                raise ValueError(f"bad value {raw!r} for planner field {name}: expected {allowed}") from None
    replace(PlannerConfig(), **out)  # range checks (PlannerConfig.__post_init__)
    return out


@dataclass
class Segment:
    """One executed edge of an episode."""

    label: str
    is_shortcut: bool
    shortcut_id: str | None
    steps: int
    planned_steps: int
    reached: bool


@dataclass
class Episode:
    """Outcome of one evaluation episode. ``plan_length`` counts executed env steps; a failure counts
    the env's ``max_episode_steps``."""

    task_seed: int
    success: bool
    plan_length: int
    executed_steps: int
    planning_time_s: float
    planning_env_steps: int
    replans: int
    segments: list[Segment] = field(default_factory=list)
    actions: list[np.ndarray] = field(default_factory=list)
    graph_nodes: int = 0
    graph_edges: int = 0
    shortcut_edges: int = 0
    failure: str | None = None
    restore_steps: list[int] = field(default_factory=list)  # see PlannerConfig.restore_before_edges

    @property
    def shortcuts_used(self) -> list[str]:
        return [s.shortcut_id for s in self.segments if s.is_shortcut and s.shortcut_id is not None]


def option_controller_factory(system: System) -> Callable[[GroundOperator], Callable[[], Controller]]:
    def factory(op: GroundOperator) -> Callable[[], Controller]:
        return lambda: SkillController(system.skill(op.name), op)

    return factory


class AbstractPlanner:
    """Builds the abstract planning graph from the current state, adds shortcut edges from
    ``shortcuts`` (none for Pure Planning), finds the cheapest plan by path-dependent Dijkstra with
    edges simulated from restored states, and executes it online in the real env."""

    def __init__(self, system: System, config: PlannerConfig, shortcuts: ShortcutProvider | None = None) -> None:
        self.system = system
        self.config = config
        self.shortcuts = shortcuts
        self.simulator = EdgeSimulator(system, config.t_eval)

    def graph(self, atoms: frozenset) -> PlanningGraph:
        """The planning graph from abstract state ``atoms``: BFS with the options, then the shortcut edges."""
        system = self.system
        graph = build_graph(
            atoms, system.goal(), system.ground_operators, option_controller_factory(system), self.config.max_nodes
        )
        if self.shortcuts is not None:
            for edge in self.shortcuts(graph):
                graph.add_edge(edge)
        return graph

    def plan(self, state: np.ndarray, atoms: frozenset) -> tuple[PlanningGraph, Plan | None]:
        graph = self.graph(atoms)
        simulator = self.simulator
        # Edges that share a rollout (Edge.rollout_key) are decided by one run towards all their targets.
        # A stochastic simulator draws its noise in call order, so there every edge keeps its own run.
        shared: dict[tuple[int, Hashable], list[frozenset]] = {}
        deterministic = not getattr(simulator.env, "stochastic", False)
        if deterministic:
            for edge in graph.edges:
                if edge.rollout_key is not None:
                    shared.setdefault((edge.source, edge.rollout_key), []).append(graph.nodes[edge.target])
        runs: dict[tuple[bytes, Hashable], Arrivals] = {}  # (start state, rollout key) -> its shared run

        def simulate(edge: Edge, start: np.ndarray, path: tuple[int, ...], budget: int | None) -> EdgeOutcome | None:
            limit = min(n for n in (self.config.t_eval, edge.max_steps, budget) if n is not None)
            target = graph.nodes[edge.target]
            group = shared.get((edge.source, edge.rollout_key))
            if group is None or len(group) == 1:
                rollout = simulator.run(edge.make_controller(), start, target, limit)
                return EdgeOutcome(rollout.steps, rollout.end_state) if rollout.reached else None
            key = (start.tobytes(), edge.rollout_key)
            run = runs.get(key)
            if run is None or not run.decides(target, limit):
                run = simulator.run_to_targets(edge.make_controller(), start, group,
                                               limit if run is None else max(limit, run.limit))
                runs[key] = run
            hit = run.outcome(target, limit)
            return None if hit is None else EdgeOutcome(*hit)

        compare = self.config.compare_options
        search_simulate = SimulationMemo(simulate, np.ndarray.tobytes) if compare and deterministic else simulate
        # the per-step replanner looks up ways on in the simulated edge costs: keep that table complete
        plan = shortest_plan_or_options(graph, 0, state, search_simulate, self.config.max_expansions_per_node,
                                        skip_dead_arrivals=not self.system.replan_every_step, compare_options=compare)
        return graph, plan

    def solve(self, env: SlapEnv, task_seed: int, on_step: StepHook | None = None) -> Episode:
        """Run one episode on ``env`` (num_envs == 1), which is reset to ``task_seed`` here."""
        system = self.system
        system.reset(env, task_seed)
        self.simulator.restart()  # planning noise of a stochastic env does not depend on earlier episodes
        limit = system.max_episode_steps
        episode = Episode(task_seed, False, limit, 0, 0.0, 0, 0)
        sim_steps_before = self.simulator.env_steps
        for attempt in range(self.config.max_replans + 1):
            episode.replans = attempt
            state = system.get_state(env)[0]
            atoms = system.abstract_state(env)
            started = time.perf_counter()
            graph, plan = self.plan(state, atoms)
            episode.planning_time_s += time.perf_counter() - started
            if attempt == 0:
                episode.graph_nodes, episode.graph_edges = len(graph.nodes), len(graph.edges)
                episode.shortcut_edges = sum(e.is_shortcut for e in graph.edges)
            if plan is None:
                episode.failure = "no plan found"
                break
            execute = self._execute_replanning if system.replan_every_step else self._execute
            if execute(env, graph, plan, episode, on_step):
                break
            if episode.executed_steps >= limit:
                episode.failure = "episode step limit reached"
                break
        episode.planning_env_steps = self.simulator.env_steps - sim_steps_before
        episode.success = bool(np.asarray(env.evaluate()["success"]).reshape(-1)[0])
        if episode.success and episode.failure is not None:
            episode.failure = None
        episode.plan_length = episode.executed_steps if episode.success else limit
        return episode

    def _execute(
        self, env: SlapEnv, graph: PlanningGraph, plan: Plan, episode: Episode, on_step: StepHook | None
    ) -> bool:
        """Execute ``plan`` online; False when the env left the planned path (the caller replans)."""
        for edge, outcome in zip(plan.edges, plan.outcomes, strict=True):
            budget = self._begin_edge(env, edge, episode)
            if budget <= 0:
                return False
            rollout = run_controller(
                self.system, env, edge.make_controller(), graph.nodes[edge.target], budget, on_step=on_step
            )
            episode.executed_steps += rollout.steps
            episode.actions.extend(rollout.actions)
            episode.segments.append(
                Segment(edge.label, edge.is_shortcut, edge.shortcut_id, rollout.steps, outcome.cost, rollout.reached)
            )
            if not rollout.reached:
                episode.failure = f"left the planned path during {edge.label}"
                return False
        return True

    def _execute_replanning(
        self, env: SlapEnv, graph: PlanningGraph, plan: Plan, episode: Episode, on_step: StepHook | None
    ) -> bool:
        """Execute ``plan`` and replan at every step (for noisy abstractions, ``System.replan_every_step``).

        After each step the perceived abstract state is looked up in the graph. A graph node other than
        the current edge's source ends that edge and starts the cheapest way on from the node: the plan's
        next edge if the node is on the plan, else the first edge of the cheapest path known to the cached
        graph (``search.cost_to_go`` over the edge costs that the search simulated: replanning without new
        simulation, so a step costs a lookup). States that are not nodes (an option's intermediate states)
        and nodes with no known way on continue the current edge. False when an edge runs out of steps
        without reaching a usable node (the caller replans in full from the real state)."""
        system = self.system
        togo, cheapest = cost_to_go(graph, plan.edge_costs)
        on_plan = {node: i for i, node in enumerate(plan.nodes[:-1])}

        def way_on(node: int) -> tuple[Edge, int] | None:
            if node in on_plan:
                i = on_plan[node]
                return plan.edges[i], plan.outcomes[i].cost
            edge = cheapest.get(node)
            return None if edge is None else (edge, plan.edge_costs[id(edge)])

        node = plan.nodes[0]
        while node not in graph.goal_nodes:
            step = way_on(node)
            if step is None:
                episode.failure = "no known way on from the perceived state"
                return False
            edge, planned = step
            budget = self._begin_edge(env, edge, episode)
            if budget <= 0:
                return False

            def usable(atoms: frozenset, source: int = edge.source) -> bool:
                here = graph.node_ids.get(atoms)
                return here is not None and here != source and here in togo

            rollout = run_controller(system, env, edge.make_controller(), graph.nodes[edge.target], budget,
                                     on_step=on_step, arrived=usable)
            episode.actions.extend(rollout.actions)
            episode.executed_steps += rollout.steps
            arrived = graph.node_ids[rollout.end_atoms] if rollout.reached else None
            episode.segments.append(
                Segment(edge.label, edge.is_shortcut, edge.shortcut_id, rollout.steps, planned, arrived == edge.target)
            )
            if arrived is None:
                episode.failure = f"no usable abstract state reached during {edge.label}"
                return False
            node = arrived
        return True

    def _begin_edge(self, env: SlapEnv, edge: Edge, episode: Episode) -> int:
        """Steps the edge may take (its limit, ``t_eval`` and what the episode has left); when positive,
        the real env is first restored to its own state if ``restore_before_edges``."""
        budget = min(self.config.t_eval, self.system.max_episode_steps - episode.executed_steps)
        if edge.max_steps is not None:
            budget = min(budget, edge.max_steps)
        if budget > 0 and self.config.restore_before_edges:
            self.system.set_state(env, self.system.get_state(env))
            episode.restore_steps.append(episode.executed_steps)
        return budget
