"""Object substitution: reuse a shortcut learned with some objects for a node pair with others."""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass

from slap_bench.abstractions.structs import AbstractState, GroundAtom, Object


def find_substitution(
    train_add: Iterable[GroundAtom],
    train_delete: Iterable[GroundAtom],
    eval_add: Iterable[GroundAtom],
    eval_delete: Iterable[GroundAtom],
) -> dict[Object, Object] | None:
    """A type-preserving injective map ``sigma`` from the training shortcut's relevant objects to the
    evaluation pair's, with ``sigma(train_add) ⊆ eval_add`` and ``sigma(train_delete) ⊆ eval_delete``.

    Backtracking over the training objects in a fixed order (sorted by type, then name), pruning as
    soon as an atom whose objects are all assigned has no image. Returns ``None`` when no map exists.
    """
    t_add, t_del = frozenset(train_add), frozenset(train_delete)
    e_add, e_del = frozenset(eval_add), frozenset(eval_delete)
    # Cheap necessary conditions: every predicate must occur at least as often on the eval side.
    for train, ev in ((t_add, e_add), (t_del, e_del)):
        need, have = Counter(a.predicate for a in train), Counter(a.predicate for a in ev)
        if any(have[p] < n for p, n in need.items()):
            return None
    eval_objects = sorted({o for a in e_add | e_del for o in a.objects}, key=lambda o: (o.type, o.name))
    plan = _search_plan(t_add, t_del, eval_objects)
    images = {True: e_add, False: e_del}
    if not all(plan.candidates) or not all(atom in images[is_add] for atom, is_add in plan.ground):
        return None

    def search(i: int, mapping: dict[Object, Object], used: set[Object]) -> dict[Object, Object] | None:
        if i == len(plan.objects):
            return dict(mapping)
        obj = plan.objects[i]
        for cand in plan.candidates[i]:
            if cand in used:
                continue
            mapping[obj] = cand
            if all(atom.substitute(mapping) in images[is_add] for atom, is_add in plan.checks[i]):
                used.add(cand)
                found = search(i + 1, mapping, used)
                if found is not None:
                    return found
                used.discard(cand)
            del mapping[obj]
        return None

    return search(0, {}, set())


def match_node_pairs(
    effects: Sequence[tuple[frozenset[GroundAtom], frozenset[GroundAtom]]],
    nodes: Sequence[AbstractState],
    allowed: Sequence[int],
) -> dict[tuple[int, int], tuple[int, dict[Object, Object]]]:
    """For every node pair ``(s, t)`` with bit ``t`` set in ``allowed[s]``: the first shortcut ``k`` of
    ``effects`` (its training add and delete effects) that fits the pair under a substitution, with the
    substitution ``find_substitution(*effects[k], nodes[t] - nodes[s], nodes[s] - nodes[t])`` returns.

    The same results as calling ``find_substitution`` on every pair and shortcut, without scanning the
    pairs: per source node it enumerates the substitutions whose delete effects the source holds, in the
    order ``find_substitution`` tries them, and narrows a bitset of target nodes (those holding each
    substituted add effect, and none of the substituted delete effects) as objects are assigned. A
    subtree stops as soon as no target it could still give is unclaimed, and a candidate object is never
    tried where no atom of the source (for a delete effect) or of an open target (for an add effect) has
    it in that argument slot. A valid map can only send a training object to an object of an evaluation
    atom, so trying the candidates over every object of the graph in ``find_substitution``'s order (the
    object itself first, then by type and name) finds its map.
    """
    universe = sorted({o for atoms in nodes for a in atoms for o in a.objects}, key=lambda o: (o.type, o.name))
    holders: dict[GroundAtom, int] = {}  # atom -> bitset of the nodes that hold it
    for i, atoms in enumerate(nodes):
        for atom in atoms:
            holders[atom] = holders.get(atom, 0) | (1 << i)
    plans = [_search_plan(add, delete, universe) for add, delete in effects]
    add_predicates = {a.predicate for add, _ in effects for a in add}
    add_images = [(atom, held) for atom, held in holders.items() if atom.predicate in add_predicates]
    found: dict[tuple[int, int], tuple[int, dict[Object, Object]]] = {}
    for s, source in enumerate(nodes):
        open_targets = allowed[s]
        if not open_targets:
            continue
        # Which objects each argument slot can take: in the source's atoms (for delete effects) and in the
        # atoms that some open target holds and the source does not (for add effects).
        slots: dict[tuple[str, int, bool], set[Object]] = {}
        for atoms, is_add in ((source, False), ((a for a, held in add_images if held & open_targets), True)):
            for atom in atoms:
                if is_add and atom in source:
                    continue
                for position, obj in enumerate(atom.objects):
                    slots.setdefault((atom.predicate, position, is_add), set()).add(obj)
        for k, plan in enumerate(plans):
            if not open_targets:
                break
            for sigma, targets in _fits_from(plan, source, holders, open_targets, slots):
                open_targets &= ~targets
                while targets:
                    low = targets & -targets
                    found[(s, low.bit_length() - 1)] = (k, sigma)
                    targets ^= low
    return found


_Check = tuple[GroundAtom, bool]  # (training atom, is an add effect)


@dataclass(frozen=True)
class _SearchPlan:
    objects: list[Object]  # training objects in search order
    candidates: list[list[Object]]  # per training object, the same-typed objects in the order tried
    checks: list[list[_Check]]  # per position, the atoms whose last object is assigned there
    ground: list[_Check]  # atoms without objects
    roles: list[list[tuple[str, int, bool]]]  # per training object, its argument slots (predicate, position, add)


def _search_plan(add: frozenset[GroundAtom], delete: frozenset[GroundAtom], universe: list[Object]) -> _SearchPlan:
    """The search order both matchers share: training objects by type, then name; for each, the same-typed
    objects of ``universe``, itself first (the identity map is preferred when it works); each atom checked
    once, when the last of its objects is assigned (from then on its image is fixed)."""
    objects = sorted({o for a in add | delete for o in a.objects}, key=lambda o: (o.type, o.name))
    candidates = [sorted((c for c in universe if c.type == o.type), key=lambda c: c != o) for o in objects]
    order = {o: i for i, o in enumerate(objects)}
    checks: list[list[_Check]] = [[] for _ in objects]
    ground: list[_Check] = []
    roles: list[list[tuple[str, int, bool]]] = [[] for _ in objects]
    for atoms, is_add in ((add, True), (delete, False)):
        for atom in atoms:
            if atom.objects:
                checks[max(order[o] for o in atom.objects)].append((atom, is_add))
            else:
                ground.append((atom, is_add))
            for position, obj in enumerate(atom.objects):
                roles[order[obj]].append((atom.predicate, position, is_add))
    return _SearchPlan(objects, candidates, checks, ground, roles)


def _narrow(targets: int, atom: GroundAtom, is_add: bool, source: AbstractState, holders: dict[GroundAtom, int]) -> int:
    """The targets left once ``atom`` must be an add effect (held by the target, not by the source) or a
    delete effect (held by the source, not by the target) of the pair."""
    if (atom in source) == is_add:
        return 0
    held = holders.get(atom, 0)
    return targets & held if is_add else targets & ~held


def _fits_from(
    plan: _SearchPlan,
    source: AbstractState,
    holders: dict[GroundAtom, int],
    open_targets: int,
    slots: dict[tuple[str, int, bool], set[Object]],
) -> Iterator[tuple[dict[Object, Object], int]]:
    """Substitutions in search order, each with the still open targets it is the first to fit. A candidate
    that no slot of its training object admits is never tried (that leaves the order of the rest)."""
    targets = open_targets
    for atom, is_add in plan.ground:
        targets = _narrow(targets, atom, is_add, source, holders)
    if not targets:
        return
    empty: set[Object] = set()
    candidates = [[c for c in cands if all(c in slots.get(role, empty) for role in roles)]
                  for cands, roles in zip(plan.candidates, plan.roles, strict=True)]
    if not all(candidates):
        return
    mapping: dict[Object, Object] = {}
    used: set[Object] = set()
    remaining = open_targets  # open targets not yet given to an earlier substitution

    def search(i: int, targets: int) -> Iterator[tuple[dict[Object, Object], int]]:
        nonlocal remaining
        if i == len(plan.objects):
            new = targets & remaining
            remaining &= ~new
            yield dict(mapping), new
            return
        obj = plan.objects[i]
        for cand in candidates[i]:
            if cand in used:
                continue
            mapping[obj] = cand
            narrowed = targets
            for atom, is_add in plan.checks[i]:
                narrowed = _narrow(narrowed, atom.substitute(mapping), is_add, source, holders)
                if not narrowed:
                    break
            if narrowed & remaining:
                used.add(cand)
                yield from search(i + 1, narrowed)
                used.discard(cand)
            del mapping[obj]

    yield from search(0, targets)
