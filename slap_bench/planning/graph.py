"""Top level of the abstract planning graph: BFS over abstract states with the given operators."""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass, field

from slap_bench.abstractions.operators import GroundOperator
from slap_bench.abstractions.skills import Controller
from slap_bench.abstractions.structs import AbstractState


@dataclass(eq=False)
class Edge:
    """A directed edge: a given option (``operator``) or a learned shortcut between two nodes.

    ``make_controller`` builds a fresh controller that drives the env from the source node's states
    towards the target node's abstract state.
    """

    source: int
    target: int
    label: str
    make_controller: Callable[[], Controller] = field(repr=False)
    operator: GroundOperator | None = None
    is_shortcut: bool = False
    shortcut_id: str | None = None
    # A further sample of a stochastic shortcut between the same nodes: simulated from a path only if every
    # earlier sample of that shortcut from that path failed (sampling until success, see shortest_plan).
    retry: bool = False
    max_steps: int | None = None  # steps before the edge counts as failed (None: the planner's t_eval)
    # Edges out of one node with equal keys run controllers that act alike whatever their target (one
    # shortcut sample under one substitution): from one start state they follow one trajectory, so the
    # planner decides all of them with a single simulation (None: simulated on its own).
    rollout_key: Hashable | None = None


@dataclass
class PlanningGraph:
    """Nodes are abstract states with ids in BFS order; edges are options and shortcuts."""

    nodes: list[AbstractState] = field(default_factory=list)
    node_ids: dict[AbstractState, int] = field(default_factory=dict)
    edges: list[Edge] = field(default_factory=list)
    out_edges: dict[int, list[Edge]] = field(default_factory=dict)
    goal_nodes: set[int] = field(default_factory=set)

    def add_node(self, atoms: AbstractState) -> int:
        if atoms not in self.node_ids:
            self.node_ids[atoms] = len(self.nodes)
            self.nodes.append(atoms)
            self.out_edges[self.node_ids[atoms]] = []
        return self.node_ids[atoms]

    def add_edge(self, edge: Edge) -> None:
        self.edges.append(edge)
        self.out_edges[edge.source].append(edge)

    def forward_edges(self, node: int) -> list[Edge]:
        """Outgoing edges to higher node ids: the graph searched is an id-ordered DAG."""
        return [e for e in self.out_edges[node] if e.target > node]

    def without_shortcuts(self) -> PlanningGraph:
        """The same nodes and goals with the given options only (the Pure Planning graph)."""
        graph = PlanningGraph(self.nodes, self.node_ids, goal_nodes=set(self.goal_nodes))
        graph.out_edges = {node: [] for node in self.out_edges}
        for edge in self.edges:
            if not edge.is_shortcut:
                graph.add_edge(edge)
        return graph

    def has_option_edge(self, source: int, target: int) -> bool:
        return any(e.target == target and not e.is_shortcut for e in self.out_edges[source])

    def shortcut_targets(self) -> list[int]:
        """Per node ``s``, a bitset (bit ``t``) of the nodes ``t > s`` that no given option out of ``s``
        reaches directly: the shortcut pairs out of ``s``."""
        everything = (1 << len(self.nodes)) - 1
        targets = []
        for s in range(len(self.nodes)):
            reached = sum({1 << e.target for e in self.out_edges[s] if not e.is_shortcut})
            targets.append(everything & ~((1 << (s + 1)) - 1) & ~reached)
        return targets

    def shortcut_pairs(self) -> list[tuple[int, int]]:
        """Forward node pairs that no given option connects directly (candidate shortcuts)."""
        return [(s, t) for s, targets in enumerate(self.shortcut_targets())
                for t in range(s + 1, len(self.nodes)) if targets >> t & 1]


def build_graph(
    init_atoms: AbstractState,
    goal: AbstractState,
    ground_operators: Sequence[GroundOperator],
    make_controller: Callable[[GroundOperator], Callable[[], Controller]],
    max_nodes: int = 1300,
) -> PlanningGraph:
    """Breadth-first search from ``init_atoms`` until the first goal node is popped (or ``max_nodes``
    nodes have been expanded). Every applicable ground operator adds an edge, also to older nodes."""
    graph = PlanningGraph()
    start = graph.add_node(init_atoms)
    queue = deque([start])
    expanded = 0
    while queue and expanded < max_nodes:
        node = queue.popleft()
        atoms = graph.nodes[node]
        if goal <= atoms:
            graph.goal_nodes.add(node)
            break
        expanded += 1
        for op in ground_operators:
            if not op.applicable(atoms):
                continue
            nxt = op.apply(atoms)
            is_new = nxt not in graph.node_ids
            target = graph.add_node(nxt)
            if is_new:
                queue.append(target)
            graph.add_edge(Edge(node, target, str(op), make_controller(op), operator=op))
    graph.goal_nodes |= {i for i, atoms in enumerate(graph.nodes) if goal <= atoms}
    return graph
