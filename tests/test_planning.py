"""The abstract planning graph (BFS) and the path-dependent searches over it, on hand-made graphs."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from slap_bench.abstractions.operators import PlanningDomain
from slap_bench.abstractions.structs import GroundAtom, Object
from slap_bench.planning.graph import Edge, PlanningGraph, build_graph
from slap_bench.planning.search import (
    EdgeOutcome,
    Plan,
    SimulationMemo,
    cost_to_go,
    explore_paths,
    shortest_plan,
    shortest_plan_or_options,
)

# ---- build_graph on a hand-made domain ----------------------------------------------------------------
FLIP = """(define (domain flip)
  (:requirements :strips :typing)
  (:types thing)
  (:predicates (P ?x - thing) (Q ?x - thing) (Never ?x - thing))
  (:action MakeQ :parameters (?x - thing) :precondition (P ?x) :effect (and (Q ?x) (not (P ?x))))
  (:action MakeP :parameters (?x - thing) :precondition (Q ?x) :effect (and (P ?x) (not (Q ?x)))))"""

A, B, C = Object("a", "thing"), Object("b", "thing"), Object("c", "thing")


def atoms(*pairs: tuple[str, Object]) -> frozenset[GroundAtom]:
    return frozenset(GroundAtom(p, (o,)) for p, o in pairs)


def factory_recording(made: list):
    def factory(op):
        made.append(op)
        return lambda: ("controller", str(op))

    return factory


def test_build_graph_bfs_ids_edges_and_goal():
    domain = PlanningDomain.from_pddl(FLIP)
    ops = domain.ground_all((A, B))  # MakeP(a), MakeP(b), MakeQ(a), MakeQ(b)
    made: list = []
    init = atoms(("P", A), ("P", B))
    goal = atoms(("Q", A), ("Q", B))
    g = build_graph(init, goal, ops, factory_recording(made))
    assert g.nodes == [
        init,
        atoms(("Q", A), ("P", B)),
        atoms(("P", A), ("Q", B)),
        goal,
    ]
    assert g.node_ids == {n: i for i, n in enumerate(g.nodes)}
    assert [(e.source, e.target, e.label) for e in g.edges] == [
        (0, 1, "MakeQ(a)"),
        (0, 2, "MakeQ(b)"),
        (1, 0, "MakeP(a)"),  # edges back to older nodes are kept
        (1, 3, "MakeQ(b)"),
        (2, 0, "MakeP(b)"),
        (2, 3, "MakeQ(a)"),
    ]
    assert g.goal_nodes == {3}
    assert all(not e.is_shortcut and e.operator is not None and e.label == str(e.operator) for e in g.edges)
    assert [str(op) for op in made] == [e.label for e in g.edges]
    assert g.edges[3].make_controller() == ("controller", "MakeQ(b)")
    assert [e.target for e in g.forward_edges(1)] == [3]
    assert g.out_edges[1] == [g.edges[2], g.edges[3]]
    assert g.has_option_edge(0, 1) and g.has_option_edge(1, 0) and not g.has_option_edge(0, 3)
    assert g.shortcut_pairs() == [(0, 3), (1, 2)]
    assert g.shortcut_targets() == [1 << 3, 1 << 2, 0, 0]


def test_build_graph_stops_at_first_goal_node_popped():
    ops = PlanningDomain.from_pddl(FLIP).ground_all((A, B, C))
    init = atoms(("P", A), ("P", B), ("P", C))
    g = build_graph(init, atoms(("Q", A)), ops, factory_recording([]))
    # Node 0 is expanded (three children); node 1 = Q(a) is the first goal popped, nothing else expands.
    assert len(g.nodes) == 4
    assert g.nodes[1] == atoms(("Q", A), ("P", B), ("P", C))
    assert g.goal_nodes == {1}
    assert [(e.source, e.target) for e in g.edges] == [(0, 1), (0, 2), (0, 3)]


def test_build_graph_full_space_and_max_nodes():
    ops = PlanningDomain.from_pddl(FLIP).ground_all((A, B, C))
    init = atoms(("P", A), ("P", B), ("P", C))
    unreachable = atoms(("Never", A))
    full = build_graph(init, unreachable, ops, factory_recording([]))
    assert len(full.nodes) == 8 and full.goal_nodes == set()
    assert len(full.edges) == 8 * 3  # every state has one applicable flip per object
    assert len(full.shortcut_pairs()) == 8 * 7 // 2 - 12  # 12 undirected option pairs in a 3-cube
    limited = build_graph(init, unreachable, ops, factory_recording([]), max_nodes=2)
    assert len(limited.nodes) == 1 + 3 + 2  # node 0 and node 1 expanded, node 1 adds two new states
    assert {e.source for e in limited.edges} == {0, 1}
    # A goal reached but never popped still counts as a goal node.
    g = build_graph(init, atoms(("Q", B)), ops, factory_recording([]), max_nodes=1)
    assert g.goal_nodes == {2}


def test_build_graph_start_is_goal():
    ops = PlanningDomain.from_pddl(FLIP).ground_all((A,))
    g = build_graph(atoms(("Q", A)), atoms(("Q", A)), ops, factory_recording([]))
    assert len(g.nodes) == 1 and g.edges == [] and g.goal_nodes == {0}


# ---- hand-made graphs for the searches ----------------------------------------------------------------
def make_graph(n: int, edges: list[tuple[int, int, str]], goals: set[int]) -> PlanningGraph:
    g = PlanningGraph()
    for i in range(n):
        g.add_node(frozenset({GroundAtom("N", (Object(f"n{i}", "node"),))}))
    for s, t, label in edges:
        g.add_edge(Edge(s, t, label, lambda: None))
    g.goal_nodes = set(goals)
    return g


Sim = Callable[[Edge, object, tuple[int, ...], int | None], EdgeOutcome | None]


def recording(fn: Sim, log: list) -> Sim:
    def simulate(edge, state, path, budget=None):
        log.append((edge.label, path, state))
        return fn(edge, state, path, budget)

    return simulate


def fixed_costs(costs: dict[str, int | None]) -> Sim:
    """Edge costs by label; like a simulator, an edge that needs more steps than its budget fails."""

    def simulate(edge, state, path, budget=None):
        c = costs[edge.label]
        if c is None or (budget is not None and c > budget):
            return None
        return EdgeOutcome(c, (*state, edge.label))

    return simulate


def test_shortest_plan_finds_cheapest_path():
    g = make_graph(4, [(0, 1, "a"), (1, 3, "b"), (0, 2, "c"), (2, 3, "d"), (0, 3, "e")], {3})
    log: list = []
    plan = shortest_plan(g, 0, (), recording(fixed_costs({"a": 1, "b": 10, "c": 2, "d": 2, "e": 5}), log))
    assert plan is not None
    assert plan.cost == 4
    assert plan.nodes == [0, 2, 3]
    assert [e.label for e in plan.edges] == ["c", "d"]
    assert [o.cost for o in plan.outcomes] == [2, 2]
    assert plan.outcomes[-1].end_state == ("c", "d")  # each edge starts from the state its path reached
    assert plan.simulations == len(log)
    assert ("d", (0, 2), ("c",)) in log


def test_shortest_plan_failure_drops_edge_for_that_path_only():
    # 2->3 fails when the path went through node 1, succeeds when it came straight from 0.
    g = make_graph(4, [(0, 1, "a"), (0, 2, "b"), (1, 2, "c"), (2, 3, "d")], {3})

    def simulate(edge, state, path, budget=None):
        if edge.label == "d" and 1 in path:
            return None
        return EdgeOutcome({"a": 1, "b": 3, "c": 1, "d": 1}[edge.label], (*state, edge.label))

    log: list = []
    plan = shortest_plan(g, 0, (), recording(simulate, log))
    assert plan is not None
    assert plan.nodes == [0, 2, 3] and plan.cost == 4
    tried = [(label, path) for label, path, _ in log if label == "d"]
    assert tried == [("d", (0, 1, 2)), ("d", (0, 2))]  # the cheaper arrival failed first, then 0->2 worked


def test_shortest_plan_retries_a_shortcut_only_while_its_samples_fail():
    g = make_graph(3, [(0, 1, "opt"), (1, 2, "opt2")], {2})
    for label, retry in [("s", False), ("s#1", False), ("s#2", True), ("s#3", True), ("s#4", True)]:
        g.add_edge(Edge(0, 2, label, lambda: None, is_shortcut=True, shortcut_id="s", retry=retry))
    costs = {"opt": 10, "opt2": 10, "s": None, "s#1": None, "s#2": None, "s#3": 7, "s#4": 3}
    log: list = []
    plan = shortest_plan(g, 0, (), recording(fixed_costs(costs), log))
    assert plan is not None and [e.label for e in plan.edges] == ["s#3"]  # s#4 is never tried: s#3 worked
    assert [label for label, _, _ in log if label.startswith("s")] == ["s", "s#1", "s#2", "s#3"]
    # parallel samples (not retries) are all simulated and the cheapest is kept
    costs.update({"s": 9, "s#1": 4})
    log.clear()
    plan = shortest_plan(g, 0, (), recording(fixed_costs(costs), log))
    assert plan is not None and [e.label for e in plan.edges] == ["s#1"]
    assert [label for label, _, _ in log if label.startswith("s")] == ["s", "s#1"]


def test_shortest_plan_reexpansion_finds_costlier_arrival_with_cheaper_continuation():
    # Two ways into node 2: directly (cost 1, arrives "slow") or via node 1 (cost 3, arrives "fast");
    # 2->3 costs 100 from a slow arrival and 1 from a fast one.
    g = make_graph(4, [(0, 2, "a"), (0, 1, "b"), (1, 2, "c"), (2, 3, "d")], {3})

    def simulate(edge, state, path, budget=None):
        if edge.label == "d":
            return EdgeOutcome(1 if state == "fast" else 100, "done")
        return EdgeOutcome({"a": 1, "b": 1, "c": 2}[edge.label], "fast" if edge.label == "c" else "slow")

    best = shortest_plan(g, 0, "start", simulate)
    assert best is not None
    assert best.cost == 1 + 2 + 1 and best.nodes == [0, 1, 2, 3]
    assert [e.label for e in best.edges] == ["b", "c", "d"]
    assert best.expansions == 4  # node 2 is expanded once per arrival
    greedy = shortest_plan(g, 0, "start", simulate, max_expansions_per_node=1)
    assert greedy is not None
    assert greedy.cost == 1 + 100 and greedy.nodes == [0, 2, 3]
    assert greedy.expansions == 3


def test_shortest_plan_expansion_limit_counts_per_node():
    # Three arrivals at node 3 (costs 1, 2, 3 via a, b+c, d+e), only the third continues cheaply.
    g = make_graph(5, [(0, 3, "a"), (0, 1, "b"), (1, 3, "c"), (0, 2, "d"), (2, 3, "e"), (3, 4, "f")], {4})
    cost = {"a": 1, "b": 1, "c": 1, "d": 1, "e": 2}

    def simulate(edge, state, path, budget=None):
        if edge.label == "f":
            return EdgeOutcome(1 if state == "e" else 50, "goal")
        return EdgeOutcome(cost[edge.label], edge.label)

    results = {k: shortest_plan(g, 0, "", simulate, max_expansions_per_node=k) for k in (1, 2, 3, None)}
    assert {k: p.cost for k, p in results.items()} == {1: 51, 2: 51, 3: 4, None: 4}
    assert [e.label for e in results[3].edges] == ["d", "e", "f"]


def test_dead_arrivals_are_not_simulated_and_the_plan_is_unchanged():
    # Node 3 is reached by a, by b+c and by d+e. With one expansion per node only its cheapest label is
    # expanded, so an edge into it is simulated only with the steps that could still beat the cheapest
    # known label there, and not at all when none are left.
    edges = [(0, 3, "a"), (0, 1, "b"), (1, 3, "c"), (0, 2, "d"), (2, 3, "e"), (3, 4, "f"), (4, 5, "g")]
    g = make_graph(6, edges, {5})

    def search(cost: dict[str, int], skip: bool, cap: int | None = 1) -> tuple[Plan, list[tuple[str, int | None]]]:
        calls: list[tuple[str, int | None]] = []

        def simulate(edge, state, path, budget=None):
            calls.append((edge.label, budget))
            steps = cost[edge.label]
            return EdgeOutcome(steps, edge.label) if budget is None or steps <= budget else None

        plan = shortest_plan(g, 0, "", simulate, max_expansions_per_node=cap, skip_dead_arrivals=skip)
        assert plan is not None
        return plan, calls

    # a reaches 3 at cost 1: e (from 2 at cost 0) and c (from 1 at cost 1) can only arrive later
    cost = {"a": 1, "b": 1, "c": 4, "d": 0, "e": 3, "f": 2, "g": 2}
    (eager, eager_calls), (lazy, lazy_calls) = search(cost, False), search(cost, True)
    assert eager.nodes == lazy.nodes == [0, 3, 4, 5] and eager.cost == lazy.cost == 5
    assert [c for c, _ in eager_calls] == ["a", "b", "d", "e", "f", "c", "g"]
    assert [c for c, _ in lazy_calls] == ["a", "b", "d", "f", "g"]
    # a costs 5: e may still beat it within 4 steps (and does), then c has 1 step to beat e's label
    cost["a"] = 5
    (eager, _), (lazy, lazy_calls) = search(cost, False), search(cost, True)
    assert eager.nodes == lazy.nodes == [0, 2, 3, 4, 5] and eager.cost == lazy.cost == 7
    assert lazy_calls == [("a", None), ("b", None), ("d", None), ("e", 4), ("c", 1), ("f", None), ("g", None)]
    # without a cap on expansions every arrival may matter: nothing is skipped
    _, calls = search(cost, True, cap=None)
    assert ("c", None) in calls


def test_shortest_plan_keeps_the_cheaper_goal_path():
    # The goal is first reached at cost 3; a later label reaches it again at cost 6, which must not win.
    g = make_graph(3, [(0, 1, "a"), (0, 2, "b"), (1, 2, "c")], {2})
    plan = shortest_plan(g, 0, (), fixed_costs({"a": 1, "b": 3, "c": 5}))
    assert plan is not None and plan.cost == 3 and plan.nodes == [0, 2]


def test_forward_edges_skip_self_loops_and_back_edges():
    g = make_graph(3, [(0, 1, "a"), (1, 1, "loop"), (1, 0, "back"), (1, 2, "b")], {2})
    assert [e.label for e in g.forward_edges(1)] == ["b"]
    assert g.has_option_edge(1, 1) and g.shortcut_pairs() == [(0, 2)]


def test_shortest_plan_stops_once_labels_cannot_beat_best_goal():
    # Best goal path 0->1->4 costs 2; node 2 is reached at cost 5 and must never be expanded.
    g = make_graph(5, [(0, 1, "a"), (1, 4, "b"), (0, 2, "c"), (2, 3, "d"), (3, 4, "e")], {4})
    log: list = []
    plan = shortest_plan(g, 0, (), recording(fixed_costs({"a": 1, "b": 1, "c": 5, "d": 1, "e": 1}), log))
    assert plan is not None and plan.cost == 2 and plan.nodes == [0, 1, 4]
    assert [label for label, _, _ in log] == ["a", "c", "b"]
    assert plan.simulations == 3 and plan.expansions == 2


def test_shortest_plan_does_not_push_labels_costlier_than_best():
    # Goal found directly at cost 3 from node 0; 0->1 costs 3 too, so node 1 is never expanded.
    g = make_graph(3, [(0, 1, "a"), (0, 2, "b"), (1, 2, "c")], {2})
    log: list = []
    plan = shortest_plan(g, 0, (), recording(fixed_costs({"a": 3, "b": 3, "c": 0}), log))
    assert plan is not None and plan.nodes == [0, 2] and plan.cost == 3
    assert "c" not in [label for label, _, _ in log]


def test_shortest_plan_bounds_simulations_by_the_best_goal_path():
    # The goal is found at cost 4 (0->3); expanding node 1 (cost 1) leaves 2 useful steps for its edges, and
    # node 2 (cost 3) has none left, so its edge is not simulated at all.
    g = make_graph(5, [(0, 3, "a"), (0, 1, "b"), (0, 2, "c"), (1, 3, "d"), (1, 4, "e"), (2, 3, "f")], {3})
    budgets: list = []

    def simulate(edge, state, path, budget=None):
        budgets.append((edge.label, budget))
        return fixed_costs({"a": 4, "b": 1, "c": 3, "d": 3, "e": 1, "f": 0})(edge, state, path, budget)

    plan = shortest_plan(g, 0, (), simulate)
    assert plan is not None and plan.cost == 4 and plan.nodes == [0, 3]  # d (1 + 3) does not beat a
    assert budgets == [("a", None), ("b", 3), ("c", 3), ("d", 2), ("e", 2)]  # f never simulated
    # The same plan as with unbounded simulation (every edge run to its end):
    unbounded = shortest_plan(g, 0, (), lambda e, s, p, b: fixed_costs({"a": 4, "b": 1, "c": 3, "d": 3, "e": 1,
                                                                         "f": 0})(e, s, p, None))
    assert unbounded is not None and (unbounded.cost, unbounded.nodes) == (plan.cost, plan.nodes)


def test_a_shortcut_that_cuts_off_every_plan_falls_back_to_the_options():
    # The shortcut s reaches node 1 first (cost 0) in a state from which b fails; with one expansion per
    # node the option path a, b is never tried, so the search alone finds nothing.
    g = make_graph(3, [(0, 1, "a"), (1, 2, "b")], {2})
    g.add_edge(Edge(0, 1, "s", lambda: None, is_shortcut=True))

    def simulate(edge, state, path, budget=None):
        if edge.label == "b" and state == "pushed":
            return None
        return EdgeOutcome({"a": 5, "b": 5, "s": 0}[edge.label], "pushed" if edge.label == "s" else "ok")

    assert shortest_plan(g, 0, "ok", simulate, max_expansions_per_node=1) is None
    plan = shortest_plan_or_options(g, 0, "ok", simulate, max_expansions_per_node=1)
    assert plan is not None and [e.label for e in plan.edges] == ["a", "b"] and plan.cost == 10
    assert [e.label for e in g.without_shortcuts().edges] == ["a", "b"] and len(g.edges) == 3  # g unchanged


def test_a_shortcut_that_cuts_off_a_node_is_searched_around_before_the_options_alone():
    # s reaches node 1 first (cost 0) in a state from which both b and the shortcut t fail; with one
    # expansion per node the option arrival a (cost 5) is dead. The search with twice the cap expands node 1
    # again from a's state, where t works: the plan keeps a shortcut (6) instead of the options alone (15).
    g = make_graph(4, [(0, 1, "a"), (1, 2, "b"), (2, 3, "c")], {3})
    g.add_edge(Edge(0, 1, "s", lambda: None, is_shortcut=True))
    g.add_edge(Edge(1, 3, "t", lambda: None, is_shortcut=True))

    def simulate(edge, state, path, budget=None):
        if edge.label in ("b", "t") and state == "pushed":
            return None
        return EdgeOutcome({"a": 5, "b": 5, "c": 5, "s": 0, "t": 1}[edge.label],
                           "pushed" if edge.label == "s" else "ok")

    assert shortest_plan(g, 0, "ok", simulate, max_expansions_per_node=1) is None
    plan = shortest_plan_or_options(g, 0, "ok", simulate, max_expansions_per_node=1)
    assert plan is not None and [e.label for e in plan.edges] == ["a", "t"] and plan.cost == 6
    compared = shortest_plan_or_options(g, 0, "ok", simulate, max_expansions_per_node=1, compare_options=True)
    assert [e.label for e in compared.edges] == ["a", "t"]  # shorter than the options' 15: kept


def cut_off_options_graph() -> tuple[PlanningGraph, Sim]:
    """0 -a-> 1 -b-> 2 -c-> 3 (goal), 5 steps each, and a shortcut s: 0 -> 2 in 1 step that leaves a block
    pushed, from where c takes 20. With one expansion per node s reaches node 2 first and the options'
    arrival there is dead: the plan is s, c (21 steps) although the options alone take 15."""
    g = make_graph(4, [(0, 1, "a"), (1, 2, "b"), (2, 3, "c")], {3})
    g.add_edge(Edge(0, 2, "s", lambda: None, is_shortcut=True))

    def simulate(edge, state, path, budget=None):
        cost = 20 if (edge.label, state) == ("c", "pushed") else {"a": 5, "b": 5, "c": 5, "s": 1}[edge.label]
        if budget is not None and cost > budget:
            return None
        return EdgeOutcome(cost, "pushed" if edge.label == "s" else state)

    return g, simulate


def test_cost_bound_returns_only_a_cheaper_plan():
    g, simulate = cut_off_options_graph()
    options = g.without_shortcuts()
    assert shortest_plan(options, 0, "ok", simulate, cost_bound=16).cost == 15
    budgets: list = []

    def budgeted(edge, state, path, budget=None):
        budgets.append((edge.label, budget))
        return simulate(edge, state, path, budget)

    assert shortest_plan(options, 0, "ok", budgeted, cost_bound=15) is None
    assert budgets == [("a", 14), ("b", 9), ("c", 4)]  # each edge gets the steps that could still beat 15
    assert shortest_plan(make_graph(1, [], {0}), 0, "ok", simulate, cost_bound=0) is None


def test_compare_options_keeps_the_options_plan_only_when_it_is_shorter():
    g, simulate = cut_off_options_graph()
    capped = shortest_plan_or_options(g, 0, "ok", simulate, max_expansions_per_node=1)
    assert [e.label for e in capped.edges] == ["s", "c"] and capped.cost == 21
    plan = shortest_plan_or_options(g, 0, "ok", simulate, max_expansions_per_node=1, compare_options=True)
    assert [e.label for e in plan.edges] == ["a", "b", "c"] and plan.cost == 15
    assert plan.simulations == capped.simulations + 3 and plan.expansions == capped.expansions + 3
    by_label = {e.label: e for e in g.edges}
    assert plan.edge_costs[id(by_label["s"])] == 1 and plan.edge_costs[id(by_label["c"])] == 5  # both tables
    # without a cap the search is exact: the comparison changes nothing
    assert shortest_plan_or_options(g, 0, "ok", simulate, compare_options=True).cost == 15
    # a tie keeps the plan with the shortcut
    g.add_edge(Edge(0, 3, "t", lambda: None, is_shortcut=True))
    tied = {"t": 15}

    def with_t(edge, state, path, budget=None):
        if edge.label in tied:
            return None if budget is not None and tied[edge.label] > budget else EdgeOutcome(15, state)
        return simulate(edge, state, path, budget)

    plan = shortest_plan_or_options(g, 0, "ok", with_t, max_expansions_per_node=1, compare_options=True)
    assert [e.label for e in plan.edges] == ["t"]


def test_simulation_memo_answers_the_runs_it_decides():
    g, simulate = cut_off_options_graph()
    calls: list = []
    memo = SimulationMemo(recording(simulate, calls), key=str)
    a = g.edges[0]
    assert memo(a, "ok", (0,), None).cost == 5
    assert memo(a, "ok", (0,), 7).cost == 5 and memo(a, "ok", (0,), 4) is None  # 5 steps: a success iff budget >= 5
    assert memo(a, "pushed", (0,), None).cost == 5 and len(calls) == 2  # another start state is another run
    c = g.edges[2]
    assert memo(c, "pushed", (2,), 10) is None  # 20 steps: fails within 10 ...
    assert memo(c, "pushed", (2,), 8) is None and len(calls) == 3  # ... and so within 8, from memory
    assert memo(c, "pushed", (2,), 30).cost == 20 and len(calls) == 4  # a longer budget is run again
    assert memo.hits == 3
    # with the memo the comparison search repeats no simulation of the first one
    calls.clear()
    memo = SimulationMemo(recording(simulate, calls), key=str)
    plan = shortest_plan_or_options(g, 0, "ok", memo, max_expansions_per_node=1, compare_options=True)
    assert plan.cost == 15 and len(calls) == 5 and memo.hits == 1  # a from the start state is reused


def test_compare_options_also_checks_the_plan_of_the_search_with_twice_the_cap():
    # As above, with t taking 12 steps and two shortcuts u1, u2 into node 2 (1 and 2 steps, leaving the block
    # pushed, from where c fails): they use up node 2's two expansions in the second search too, so its plan
    # is a, t (17), where the options alone take 15.
    g = make_graph(4, [(0, 1, "a"), (1, 2, "b"), (2, 3, "c")], {3})
    g.add_edge(Edge(0, 1, "s", lambda: None, is_shortcut=True, shortcut_id="s"))
    g.add_edge(Edge(1, 3, "t", lambda: None, is_shortcut=True, shortcut_id="t"))
    g.add_edge(Edge(0, 2, "u1", lambda: None, is_shortcut=True, shortcut_id="u1"))
    g.add_edge(Edge(0, 2, "u2", lambda: None, is_shortcut=True, shortcut_id="u2"))

    def simulate(edge, state, path, budget=None):
        if edge.label in ("b", "c", "t") and state == "pushed":
            return None
        cost = {"a": 5, "b": 5, "c": 5, "s": 0, "t": 12, "u1": 1, "u2": 2}[edge.label]
        if budget is not None and cost > budget:
            return None
        return EdgeOutcome(cost, "pushed" if edge.label in ("s", "u1", "u2") else "ok")

    assert shortest_plan(g, 0, "ok", simulate, max_expansions_per_node=1) is None
    plan = shortest_plan_or_options(g, 0, "ok", simulate, max_expansions_per_node=1)
    assert [e.label for e in plan.edges] == ["a", "t"] and plan.cost == 17
    compared = shortest_plan_or_options(g, 0, "ok", simulate, max_expansions_per_node=1, compare_options=True)
    assert [e.label for e in compared.edges] == ["a", "b", "c"] and compared.cost == 15


def test_parallel_samples_of_a_shortcut_push_one_label():
    # Two samples of shortcut s both reach node 1 before the option a, in states from which b fails. They
    # are one way on: only the cheaper is a label, so with two expansions per node a's arrival is expanded
    # (as two samples it would be dead, and no plan would be found).
    g = make_graph(3, [(0, 1, "a"), (1, 2, "b")], {2})
    g.add_edge(Edge(0, 1, "s", lambda: None, is_shortcut=True, shortcut_id="s"))
    g.add_edge(Edge(0, 1, "s#1", lambda: None, is_shortcut=True, shortcut_id="s"))

    def simulate(edge, state, path, budget=None):
        if edge.label == "b" and state == "pushed":
            return None
        return EdgeOutcome({"a": 5, "b": 5, "s": 2, "s#1": 1}[edge.label], "ok" if edge.label == "a" else "pushed")

    calls: list = []
    plan = shortest_plan(g, 0, "ok", recording(simulate, calls), max_expansions_per_node=2)
    assert plan is not None and [e.label for e in plan.edges] == ["a", "b"] and plan.cost == 10
    assert [(label, state) for label, _, state in calls if label == "b"] == [("b", "pushed"), ("b", "ok")]


def test_without_an_expansion_cap_every_successful_sample_is_a_label():
    # Sample s reaches node 1 cheaper but in a state from which b is slow; sample s#1 is costlier and leaves b
    # fast. Uncapped, both are labels and the plan continues from s#1; with one expansion per node the samples
    # are one label, the cheaper, and b runs from its state.
    g = make_graph(3, [(0, 1, "a"), (1, 2, "b")], {2})
    g.add_edge(Edge(0, 1, "s", lambda: None, is_shortcut=True, shortcut_id="s"))
    g.add_edge(Edge(0, 1, "s#1", lambda: None, is_shortcut=True, shortcut_id="s"))

    def simulate(edge, state, path, budget=None):
        cost = {"a": 10, "s": 2, "s#1": 3, "b": 100 if state == "pushed" else 1}[edge.label]
        if budget is not None and cost > budget:
            return None
        return EdgeOutcome(cost, "pushed" if edge.label == "s" else "ok")

    plan = shortest_plan(g, 0, "ok", simulate)
    assert plan is not None and [e.label for e in plan.edges] == ["s#1", "b"] and plan.cost == 4
    plan = shortest_plan(g, 0, "ok", simulate, max_expansions_per_node=1)
    assert plan is not None and [e.label for e in plan.edges] == ["s", "b"] and plan.cost == 102


def test_shortest_plan_no_goal_reachable_and_trivial_start():
    g = make_graph(3, [(0, 1, "a"), (1, 2, "b"), (0, 2, "c")], {2})
    assert shortest_plan(g, 0, (), fixed_costs({"a": 1, "b": None, "c": None})) is None
    unreachable = make_graph(3, [(0, 1, "a")], {2})
    assert shortest_plan(unreachable, 0, (), fixed_costs({"a": 1})) is None
    calls: list = []
    at_goal = shortest_plan(make_graph(2, [(0, 1, "a")], {0}), 0, "s", recording(fixed_costs({"a": 1}), calls))
    assert at_goal is not None and at_goal.cost == 0 and at_goal.nodes == [0] and at_goal.edges == []
    assert calls == []


def test_search_records_edge_costs_and_cost_to_go_uses_the_cheapest_known_ways():
    # 0 -a-> 1 -b-> 3 (goal), 0 -c-> 2 -d-> 3, 1 -e-> 2; "d" fails from every path, "e" is never simulated
    # once the plan is known (its budget is exhausted), so node 2 has no known way on.
    g = make_graph(4, [(0, 1, "a"), (1, 3, "b"), (0, 2, "c"), (2, 3, "d"), (1, 2, "e")], {3})
    costs = {"a": 2, "b": 3, "c": 1, "d": None, "e": 9}
    plan = shortest_plan(g, 0, (), fixed_costs(costs))
    assert plan is not None and [e.label for e in plan.edges] == ["a", "b"]
    by_label = {e.label: e for e in g.edges}
    assert plan.edge_costs == {id(by_label[k]): costs[k] for k in ("a", "b", "c")}
    togo, first = cost_to_go(g, plan.edge_costs)
    assert togo == {3: 0, 1: 3, 0: 5}
    assert {n: e.label for n, e in first.items()} == {1: "b", 0: "a"}
    # a node off the plan with a known edge gets the cheapest way on, mixing costs seen on other paths
    togo, first = cost_to_go(g, {**plan.edge_costs, id(by_label["d"]): 1})
    assert togo[2] == 1 and togo[0] == 2 and first[0].label == "c"


# ---- explore_paths ------------------------------------------------------------------------------------
def test_explore_paths_records_distinct_states_and_skips_duplicates():
    # Two paths into node 2 (0->2 and 0->1->2); 2->3 continues.
    g = make_graph(4, [(0, 1, "a"), (0, 2, "b"), (1, 2, "c"), (2, 3, "d")], {3})

    def distinct(edge, state, path, budget=None):
        return EdgeOutcome(len(path), f"{state}{edge.label}")

    log: list = []
    ex = explore_paths(g, 0, "", recording(distinct, log), state_key=lambda s: s)
    assert ex.observed_states == {0: [""], 1: ["a"], 2: ["b", "ac"], 3: ["bd", "acd"]}
    assert ex.simulations == len(log) == 5
    assert not ex.truncated
    assert ex.edge_costs == {
        ((0,), 0, 1): 1,
        ((0,), 0, 2): 1,
        ((0, 1), 1, 2): 2,
        ((0, 2), 2, 3): 2,
        ((0, 1, 2), 2, 3): 3,
    }

    def merging(edge, state, path, budget=None):  # every path into a node ends in the same state
        return EdgeOutcome(1, f"at{edge.target}")

    log = []
    ex = explore_paths(g, 0, "start", recording(merging, log), state_key=lambda s: s)
    assert ex.observed_states == {0: ["start"], 1: ["at1"], 2: ["at2"], 3: ["at3"]}
    # The second arrival at node 2 duplicates the first: 2->3 is simulated once, from path (0, 2) only.
    assert [(label, path) for label, path, _ in log if label == "d"] == [("d", (0, 2))]
    assert ex.simulations == 4


def test_explore_paths_failed_edges_and_truncation():
    g = make_graph(4, [(0, 1, "a"), (0, 2, "b"), (1, 2, "c"), (2, 3, "d")], {3})
    ex = explore_paths(g, 0, (), fixed_costs({"a": 1, "b": None, "c": 2, "d": 1}), state_key=lambda s: s)
    assert ex.observed_states == {0: [()], 1: [("a",)], 2: [("a", "c")], 3: [("a", "c", "d")]}
    assert ((0,), 0, 2) not in ex.edge_costs and ex.simulations == 4
    log: list = []
    cut = explore_paths(g, 0, (), recording(fixed_costs({"a": 1, "b": 1, "c": 1, "d": 1}), log),
                        state_key=lambda s: s, max_simulations=2)
    assert cut.truncated and cut.simulations == 2 and len(log) == 2
    assert set(cut.observed_states) == {0, 1, 2}


@pytest.mark.parametrize("limit", [5, 6, None])
def test_explore_paths_limit_not_hit(limit):
    g = make_graph(4, [(0, 1, "a"), (0, 2, "b"), (1, 2, "c"), (2, 3, "d")], {3})
    ex = explore_paths(g, 0, (), fixed_costs({"a": 1, "b": 1, "c": 1, "d": 1}), lambda s: s, limit)
    assert ex.simulations == 5 and not ex.truncated


def test_parallel_evaluation_gives_the_serial_episodes():
    import functools

    import numpy as np

    from slap_bench.harness.envs import ENVS
    from slap_bench.harness.method import evaluate_planner
    from slap_bench.harness.presets import PRESETS
    from slap_bench.planning.planner import AbstractPlanner

    factory = ENVS["obstacle2d"].system_factory()
    config = PRESETS["obstacle2d"]["smoke"].slap.planner
    system = factory()
    seeds = [10000, 10001, 10002]
    serial = evaluate_planner(AbstractPlanner(system, config), system, seeds, "pp", progress=False)
    parallel = evaluate_planner(AbstractPlanner(system, config), system, seeds, "pp", progress=False,
                                parallel=(functools.partial(AbstractPlanner, config=config), factory, 2))
    assert [e.task_seed for e in parallel] == seeds
    for a, b in zip(serial, parallel, strict=True):
        assert (a.success, a.plan_length) == (b.success, b.plan_length)
        assert np.array_equal(np.asarray(a.actions), np.asarray(b.actions))


def test_shortcut_provider_adds_parallel_samples_then_retries():
    from slap_bench.shortcuts.library import LearnedShortcut, shortcut_provider

    g = make_graph(2, [], {1})
    learned = [LearnedShortcut("abc", g.nodes[0], g.nodes[1], [], policy=None, eval_success=1.0)]
    edges = shortcut_provider(None, learned, attempts=2, retries=3)(g)  # type: ignore[arg-type]
    assert [(e.label, e.retry) for e in edges] == [
        ("shortcut[abc]", False), ("shortcut[abc]#1", False),
        ("shortcut[abc]#2", True), ("shortcut[abc]#3", True), ("shortcut[abc]#4", True),
    ]
    assert [e.label for e in shortcut_provider(None, learned, stochastic=False, retries=3)(g)] == ["shortcut[abc]"]


def test_the_seed0_obstacle2d_library_replans_the_leaderboard_episodes() -> None:
    """The planner reproduces the committed Obstacle 2D SLAP entry: with the seed-0 `default` library that
    training writes (its manifest, object types and learned policies are in tests/data), every test-split
    episode has the recorded plan length, the recorded abstract plan (edges and their steps) and the recorded
    actions. A change to the search that alters plans fails here (one did: a single label per shortcut
    without an expansion cap made task 10002 23 steps).

    The actions are compared to within float drift, not bit for bit: torch's CPU kernels differ between
    processors. The entry was made on an AMD EPYC (AVX2), where they are equal; there, the entry it replaced
    (26d14f4, its processor not recorded) differed by up to 0.005 (task 10004) with every plan the same."""
    import json
    from pathlib import Path

    import numpy as np

    from slap_bench import slap
    from slap_bench.harness.envs import ENVS
    from slap_bench.harness.presets import PRESETS
    from slap_bench.harness.results import decode_actions

    root = Path(__file__).resolve().parents[1]
    entry = json.loads((root / "leaderboards" / "obstacle2d" / "slap-default-test.json").read_text())
    [run] = [r for r in entry["runs"] if r["train_seed"] == 0]
    system = ENVS["obstacle2d"].system_factory()()
    planner = slap.make_planner(system, PRESETS["obstacle2d"]["default"].slap,
                                root / "tests" / "data" / "obstacle2d_default_seed0_library")
    for recorded in run["episodes"]:
        env = system.make_env(1)
        episode = planner.solve(env, recorded["task_seed"])
        assert (episode.task_seed, episode.plan_length) == (recorded["task_seed"], recorded["plan_length"])
        assert [(s.label, s.steps) for s in episode.segments] == [
            (s["edge"], s["steps"]) for s in recorded["abstract_plan"]], recorded["task_seed"]
        actions = np.asarray(episode.actions, dtype=np.float32)
        expected = np.asarray(decode_actions(recorded["actions_b64"], actions.shape[1]))
        np.testing.assert_allclose(actions, expected, rtol=0, atol=0.02, err_msg=str(recorded["task_seed"]))


def test_arrivals_decide_a_single_target_run_by_its_prefix():
    from slap_bench.planning.simulation import Arrivals

    a, b, c = frozenset({"a"}), frozenset({"b"}), frozenset({"c"})
    end = np.zeros(1)
    run = Arrivals(limit=50, steps=50, first={a: (12, end)}, complete=False)
    assert run.decides(a, 5) and run.outcome(a, 5) is None  # first reached after 12 steps: a 5-step run fails
    assert run.outcome(a, 12) == (12, end)
    assert run.decides(b, 50) and run.outcome(b, 50) is None  # never reached within the run's 50 steps
    assert not run.decides(b, 80)  # a longer run might still get there
    done = Arrivals(limit=50, steps=20, first={a: (12, end), b: (20, end)}, complete=True)
    assert done.decides(c, 80) and done.outcome(c, 80) is None  # stopped early: c is not one of its targets


def test_shared_shortcut_rollouts_give_the_same_episode_with_fewer_simulated_steps() -> None:
    """Samples of one shortcut under one substitution out of one node differ only in their target node, so
    the planner runs each once towards all its targets (Edge.rollout_key). The episode (plan, steps and
    actions) must be the one that simulating every edge on its own gives, at a fraction of the steps."""
    import dataclasses
    from pathlib import Path

    from slap_bench import slap
    from slap_bench.harness.envs import ENVS
    from slap_bench.harness.presets import PRESETS
    from slap_bench.harness.splits import get_split

    root = Path(__file__).resolve().parents[1]
    split = get_split("obstacle2d", "test_two_obstacles")
    system = ENVS["obstacle2d"].system_factory(**dict(split.env_kwargs))()
    episodes = []
    for share in (True, False):
        planner = slap.make_planner(system, PRESETS["obstacle2d"]["default"].slap,
                                    root / "tests" / "data" / "obstacle2d_default_seed0_library")
        if not share:
            provide = planner.shortcuts
            planner.shortcuts = lambda g, p=provide: [dataclasses.replace(e, rollout_key=None) for e in p(g)]
        env = system.make_env(1)
        episodes.append(planner.solve(env, 30008))
        env.close()
    shared, alone = episodes
    assert shared.success and shared.shortcuts_used
    assert [(s.label, s.steps) for s in shared.segments] == [(s.label, s.steps) for s in alone.segments]
    np.testing.assert_array_equal(np.asarray(shared.actions), np.asarray(alone.actions))
    assert shared.planning_env_steps < alone.planning_env_steps / 4  # measured: 2,149 against 17,629


def test_the_planner_compares_with_the_options_alone_from_memory() -> None:
    """``PlannerConfig.compare_options`` reaches the search, and its second search is mostly answered from
    the memo: on Obstacle 2D test task 10000 with one expansion per node (measured on an AMD EPYC: 461
    simulated steps, 474 with the comparison, 49 for the options alone) the plan is the same, and the
    comparison costs more steps than the capped search but fewer than it and Pure Planning together."""
    import dataclasses
    from pathlib import Path

    from slap_bench import slap
    from slap_bench.harness.envs import ENVS
    from slap_bench.harness.presets import PRESETS

    library = Path(__file__).resolve().parents[1] / "tests" / "data" / "obstacle2d_default_seed0_library"
    system = ENVS["obstacle2d"].system_factory()()
    config = PRESETS["obstacle2d"]["default"].slap
    capped = dataclasses.replace(config.planner, max_expansions_per_node=1)
    episodes = []
    for planner_config, shortcuts in [(capped, None), (capped, library),
                                      (dataclasses.replace(capped, compare_options=True), library)]:
        planner = slap.make_planner(system, dataclasses.replace(config, planner=planner_config), shortcuts)
        env = system.make_env(1)
        episodes.append(planner.solve(env, 10000))
        env.close()
    options, alone, compared = episodes
    assert alone.success and compared.success and alone.shortcuts_used
    assert [(s.label, s.steps) for s in compared.segments] == [(s.label, s.steps) for s in alone.segments]
    assert alone.planning_env_steps < compared.planning_env_steps < alone.planning_env_steps + options.planning_env_steps


def test_compare_options_is_left_out_of_records_while_off() -> None:
    # Baseline model fingerprints hash the planner config: the field added later must not change them.
    from slap_bench.io import plain
    from slap_bench.planning.planner import PlannerConfig

    assert "compare_options" not in plain(PlannerConfig())
    assert plain(PlannerConfig(compare_options=True))["compare_options"] is True


def test_planner_overrides_parse_typed_values_and_name_bad_ones() -> None:
    from slap_bench.planning.planner import PlannerConfig, parse_planner_overrides

    parsed = parse_planner_overrides(["compare_options=true", "max_expansions_per_node=None", "t_eval=7",
                                      "restore_before_edges=False"])
    assert parsed == {"compare_options": True, "max_expansions_per_node": None, "t_eval": 7,
                      "restore_before_edges": False}
    assert parse_planner_overrides([]) == {}
    for texts, message in [
        (["compare=true"], "bad planner override 'compare=true': expected FIELD=VALUE with FIELD one of max_nodes"),
        (["t_eval"], "bad planner override 't_eval'"),
        (["t_eval=ten"], "bad value 'ten' for planner field t_eval: expected an integer"),
        (["t_eval=none"], "bad value 'none' for planner field t_eval: expected an integer"),
        (["max_expansions_per_node=x"], "expected an integer or none"),
        (["compare_options=1"], "bad value '1' for planner field compare_options: expected true or false"),
        (["t_eval=0"], "PlannerConfig.t_eval must be at least 1, got 0"),
        (["max_replans=-1"], "PlannerConfig.max_replans must be at least 0, got -1"),
        (["t_eval=5", "t_eval=6"], "planner field 't_eval' given twice"),
    ]:
        with pytest.raises(ValueError) as info:
            parse_planner_overrides(texts)
        assert message in str(info.value)
    with pytest.raises(ValueError, match="max_expansions_per_node must be at least 1, got 0"):
        PlannerConfig(max_expansions_per_node=0)
