"""Bottom level of the abstract planning graph: path-dependent edge simulation and Dijkstra.

Edge costs depend on the low-level state in which an edge starts, i.e. on the path that led to its
source node. Both searches are generic over that state (``S``) and over how an edge is simulated, so
they are tested on hand-made graphs with known answers.
"""

from __future__ import annotations

import bisect
import heapq
import itertools
from collections.abc import Callable, Hashable
from dataclasses import dataclass, field
from typing import Generic, TypeVar

from slap_bench.planning.graph import Edge, PlanningGraph

S = TypeVar("S")


@dataclass
class EdgeOutcome(Generic[S]):
    """Result of simulating one edge from one state: ``cost`` env steps ending in ``end_state``."""

    cost: int
    end_state: S
    actions: list | None = None


Simulate = Callable[[Edge, S, tuple[int, ...]], "EdgeOutcome[S] | None"]
# ... with a step budget: the edge only matters if it reaches its target within ``budget`` steps (None: any)
BudgetedSimulate = Callable[[Edge, S, tuple[int, ...], "int | None"], "EdgeOutcome[S] | None"]


@dataclass
class Plan(Generic[S]):
    """The cheapest goal path found: its edges, per-edge outcomes and the total cost."""

    cost: int
    edges: list[Edge]
    outcomes: list[EdgeOutcome[S]]
    nodes: list[int]
    expansions: int = 0
    simulations: int = 0
    # id(edge) -> the cheapest successful simulation of that edge during the search (see cost_to_go)
    edge_costs: dict[int, int] = field(default_factory=dict)


def shortest_plan(
    graph: PlanningGraph,
    start: int,
    start_state: S,
    simulate: BudgetedSimulate,
    max_expansions_per_node: int | None = None,
    skip_dead_arrivals: bool = True,
    cost_bound: int | None = None,
) -> Plan[S] | None:
    """Path-dependent Dijkstra over (node, path) labels.

    Labels are popped in cost order. Each pop simulates the forward edges of its node from the state
    that its path reached; an edge whose simulation fails is dropped for that path only. A node is
    re-expanded when another path reaches it (each path has its own low-level state, so a costlier
    arrival can still enable a cheaper continuation), at most ``max_expansions_per_node`` times if given.
    The search stops as soon as the cheapest open label cannot beat the best goal path found.
    An edge marked ``retry`` is skipped once an earlier edge of the same shortcut to the same node succeeded
    from the same path (parallel samples are compared; retries only replace failures). With a cap on
    expansions per node, the samples of one shortcut to one node push a single label, the cheapest success:
    they are one way on, and labels in the others' end states would use up the node's expansions. Without
    a cap every successful sample is a label, since a costlier sample can end in a state with a cheaper
    continuation (Obstacle 2D test task 10002, seed-0 library: 21 steps against 23 with one label).

    Once a goal path is known, an edge can only help if it ends below that path's cost: it is simulated
    with the steps left (``budget``, so that a failing edge stops there instead of running to its own
    limit) and not at all when no step is left. Every plan it could change is costlier than the best one,
    so the plan is the same as with unbounded simulation, except that a retry sample also replaces a sample
    that only succeeded too late to matter.

    With a cap k on expansions, an arrival at a node is dead once k labels there cost no more than it:
    those pop first (ties in push order) and use up the node's expansions. With
    ``skip_dead_arrivals`` an edge into a node that has k known labels is simulated only with the steps
    that would still beat the k-th cheapest (not at all when none are left), for the same reason and with
    the same retry exception as the goal bound. The plan is unchanged; the simulations saved are those of
    edges into nodes already reached more cheaply (diamonds of the abstract graph: the same objects moved
    in another order). ``Plan.edge_costs`` then lacks the skipped edges (turn it off where a complete
    table matters: the per-step replanner).

    ``cost_bound``: only a plan costing less is of use (a plan already known elsewhere); the search is
    bounded by it from the start, as by a goal path it found itself, and returns None if nothing beats it.
    """
    tie = itertools.count()
    queue: list[tuple[int, int, int, tuple[int, ...], list[Edge], list[EdgeOutcome[S]], S]] = [
        (0, next(tie), start, (), [], [], start_state)
    ]
    expansions_at: dict[int, int] = {}
    arrivals: dict[int, list[int]] = {start: [0]}  # sorted costs of the labels pushed at each node
    cap = max_expansions_per_node if skip_dead_arrivals else None
    one_label_per_shortcut = max_expansions_per_node is not None
    best: Plan[S] | None = None
    bound = cost_bound  # the cost a goal path must beat: the best one found so far, else cost_bound
    expansions = simulations = 0
    edge_costs: dict[int, int] = {}
    if start in graph.goal_nodes:
        return Plan(0, [], [], [start]) if cost_bound is None or cost_bound > 0 else None
    pushes: list[tuple[int, Edge, EdgeOutcome[S]]] = []  # the labels that the current expansion makes

    def push(total: int, edge: Edge, outcome: EdgeOutcome[S]) -> None:
        pushes.append((total, edge, outcome))
        bisect.insort(arrivals.setdefault(edge.target, []), total)

    while queue:
        cost, _, node, path, edges, outcomes, state = heapq.heappop(queue)
        if bound is not None and cost >= bound:
            break
        if max_expansions_per_node is not None and expansions_at.get(node, 0) >= max_expansions_per_node:
            continue
        expansions_at[node] = expansions_at.get(node, 0) + 1
        expansions += 1
        here = (*path, node)
        # (target, shortcut) -> the cheapest successful sample of that shortcut from this label
        samples: dict[tuple[int, str | None], tuple[int, Edge, EdgeOutcome[S]]] = {}
        pushes.clear()
        for edge in graph.forward_edges(node):
            if edge.retry and (edge.target, edge.shortcut_id) in samples:
                continue
            budget = None if bound is None else bound - cost - 1  # steps that still beat the best path
            if budget is not None and budget < 1:
                break
            known = arrivals.get(edge.target, ())  # goal nodes are never pushed, so never capped here
            if cap is not None and len(known) >= cap:
                alive = known[cap - 1] - cost - 1  # steps within which this arrival still gets expanded
                if alive < 1:
                    continue
                budget = alive if budget is None else min(budget, alive)
            outcome = simulate(edge, state, here, budget)
            simulations += 1
            if outcome is None:
                continue
            edge_costs[id(edge)] = min(outcome.cost, edge_costs.get(id(edge), outcome.cost))
            total = cost + outcome.cost
            if edge.is_shortcut:
                key = (edge.target, edge.shortcut_id)
                if key not in samples or total < samples[key][0]:
                    samples[key] = (total, edge, outcome)
            if bound is not None and total >= bound:
                continue
            if edge.target in graph.goal_nodes:
                best = Plan(total, [*edges, edge], [*outcomes, outcome], [*here, edge.target])
                bound = total
            elif not (edge.is_shortcut and one_label_per_shortcut):
                push(total, edge, outcome)
        if one_label_per_shortcut:  # the cheapest sample of each shortcut is its one label (see the docstring)
            for total, edge, outcome in samples.values():
                if edge.target not in graph.goal_nodes and (bound is None or total < bound):
                    push(total, edge, outcome)
        for total, edge, outcome in pushes:
            heapq.heappush(queue, (total, next(tie), edge.target, here, [*edges, edge], [*outcomes, outcome],
                                   outcome.end_state))
    if best is not None:
        best.expansions, best.simulations, best.edge_costs = expansions, simulations, edge_costs
    return best


def shortest_plan_or_options(
    graph: PlanningGraph,
    start: int,
    start_state: S,
    simulate: BudgetedSimulate,
    max_expansions_per_node: int | None = None,
    skip_dead_arrivals: bool = True,
    compare_options: bool = False,
) -> Plan[S] | None:
    """``shortest_plan``, and if it finds nothing on a graph with shortcuts, two fallbacks. With a cap on
    expansions per node, the first path to reach a node is the one expanded there; a shortcut can get there
    first in a low-level state from which the options fail (a blocker pushed where no grasp fits) and so
    cut off every goal path behind it. The first fallback searches again with twice the cap, so a second,
    costlier arrival at each node is expanded too and the shortcuts elsewhere on the path still count; the
    second searches the given options alone, which keeps SLAP's success at least Pure Planning's.

    The same cut-off can make a plan with shortcuts longer than the options' alone (their cheaper
    continuation was behind a node that a shortcut reached first). ``compare_options`` (meaningful with a
    cap; without one the search is exact) then also searches the options alone, bounded by the cost of the
    plan found (by either search with shortcuts), and returns that plan if it is strictly shorter: the plan
    is never longer than Pure Planning's. The searches simulate the same option edges from the same states
    at first; wrap ``simulate`` in a ``SimulationMemo`` so that the later ones do not repeat them."""
    plan = shortest_plan(graph, start, start_state, simulate, max_expansions_per_node, skip_dead_arrivals)
    if not any(e.is_shortcut for e in graph.edges):
        return plan
    if plan is None and max_expansions_per_node is not None:
        plan = shortest_plan(graph, start, start_state, simulate, 2 * max_expansions_per_node, skip_dead_arrivals)
    if plan is not None and not compare_options:
        return plan
    options = shortest_plan(graph.without_shortcuts(), start, start_state, simulate, max_expansions_per_node,
                            skip_dead_arrivals, cost_bound=None if plan is None else plan.cost)
    if plan is None or options is None:
        return plan or options
    options.expansions += plan.expansions
    options.simulations += plan.simulations
    costs = dict(plan.edge_costs)  # the per-step replanner's table: both searches' cheapest runs
    for edge_id, cost in options.edge_costs.items():
        costs[edge_id] = min(cost, costs.get(edge_id, cost))
    options.edge_costs = costs
    return options


class SimulationMemo(Generic[S]):
    """A deterministic ``simulate`` that remembers its runs: (edge, start state) -> outcome and budget.

    A repeated call is answered from memory when the earlier run decides it: a success in ``c`` steps is a
    success for any budget of at least ``c`` and a failure for less; a failure within budget ``b`` (None:
    none) is a failure for any budget up to ``b``. ``key`` maps a state to something hashable (NumPy
    states: ``ndarray.tobytes``). Only for simulators that repeat a run exactly from a restored state (not
    one whose noise is drawn in call order)."""

    def __init__(self, simulate: BudgetedSimulate, key: Callable[[S], Hashable]) -> None:
        self.simulate, self.key = simulate, key
        self.runs: dict[tuple[int, Hashable], tuple[EdgeOutcome[S] | None, int | None]] = {}
        self.hits = 0

    def __call__(self, edge: Edge, state: S, path: tuple[int, ...], budget: int | None) -> EdgeOutcome[S] | None:
        key = (id(edge), self.key(state))
        if key in self.runs:
            outcome, ran = self.runs[key]
            if outcome is not None:
                self.hits += 1
                return outcome if budget is None or outcome.cost <= budget else None
            if ran is None or (budget is not None and budget <= ran):
                self.hits += 1
                return None
        outcome = self.simulate(edge, state, path, budget)
        self.runs[key] = (outcome, budget)
        return outcome


def cost_to_go(graph: PlanningGraph, edge_costs: dict[int, int]) -> tuple[dict[int, int], dict[int, Edge]]:
    """Cheapest known cost from every node to a goal, and the edge that starts it, over the forward DAG.

    ``edge_costs`` maps ``id(edge)`` to the cheapest cost that any simulation of the edge reached its target
    in (edges never simulated successfully are absent). Costs are path-dependent, so this mixes costs seen
    from different paths: it is the cached model an online replanner consults at every step, not a plan.
    Nodes with no known path to a goal are absent from both maps."""
    togo: dict[int, int] = {node: 0 for node in graph.goal_nodes}
    first: dict[int, Edge] = {}
    for node in sorted(graph.out_edges, reverse=True):  # forward edges go to higher ids
        if node in togo:
            continue
        for edge in graph.forward_edges(node):
            cost = edge_costs.get(id(edge))
            if cost is None or edge.target not in togo:
                continue
            if node not in togo or cost + togo[edge.target] < togo[node]:
                togo[node], first[node] = cost + togo[edge.target], edge
    return togo, first


@dataclass
class Exploration(Generic[S]):
    """Every path of the graph simulated from the initial state (training-time data collection)."""

    observed_states: dict[int, list[S]] = field(default_factory=dict)
    edge_costs: dict[tuple[tuple[int, ...], int, int], int] = field(default_factory=dict)
    simulations: int = 0
    truncated: bool = False


def explore_paths(
    graph: PlanningGraph,
    start: int,
    start_state: S,
    simulate: Simulate,
    state_key: Callable[[S], Hashable],
    max_simulations: int | None = None,
) -> Exploration[S]:
    """BFS over (node, path) pairs along forward edges, simulating every edge from every path's state.

    Records, per node, every distinct low-level state reached by its incoming paths (the shortcut start
    states) and the path-dependent cost of every feasible edge. ``max_simulations`` bounds the work on
    large graphs (``truncated`` tells whether it was hit).
    """
    result: Exploration[S] = Exploration()
    seen: dict[int, set[Hashable]] = {start: {state_key(start_state)}}
    result.observed_states[start] = [start_state]
    frontier: list[tuple[int, tuple[int, ...], S]] = [(start, (), start_state)]
    while frontier:
        next_frontier = []
        for node, path, state in frontier:
            here = (*path, node)
            for edge in graph.forward_edges(node):
                if max_simulations is not None and result.simulations >= max_simulations:
                    result.truncated = True
                    return result
                outcome = simulate(edge, state, here)
                result.simulations += 1
                if outcome is None:
                    continue
                result.edge_costs[(here, edge.source, edge.target)] = outcome.cost
                key = state_key(outcome.end_state)
                if key in seen.setdefault(edge.target, set()):
                    continue  # an identical state continues identically: nothing new down this path
                seen[edge.target].add(key)
                result.observed_states.setdefault(edge.target, []).append(outcome.end_state)
                next_frontier.append((edge.target, here, outcome.end_state))
        frontier = next_frontier
    return result
