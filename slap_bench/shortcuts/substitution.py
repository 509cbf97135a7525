"""Object substitution: reuse a shortcut learned with some objects for a node pair with others."""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable

from slap_bench.abstractions.structs import GroundAtom, Object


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
    train_objects = sorted({o for a in t_add | t_del for o in a.objects}, key=lambda o: (o.type, o.name))
    eval_objects = sorted({o for a in e_add | e_del for o in a.objects}, key=lambda o: (o.type, o.name))
    # Same-typed candidates, the object itself first, so the identity map is preferred when it works.
    candidates = [sorted((c for c in eval_objects if c.type == o.type), key=lambda c: c != o) for o in train_objects]
    if any(not c for c in candidates):
        return None
    if not train_objects:
        return {}
    # Each atom is checked once, when the last of its objects (in search order) is assigned: from then on
    # its image is fixed. Zero-arity atoms are checked with the first object.
    order = {o: i for i, o in enumerate(train_objects)}
    checks: list[list[tuple[GroundAtom, frozenset[GroundAtom]]]] = [[] for _ in train_objects]
    for atoms, target in ((t_add, e_add), (t_del, e_del)):
        for atom in atoms:
            checks[max((order[o] for o in atom.objects), default=0)].append((atom, target))

    def search(i: int, mapping: dict[Object, Object], used: set[Object]) -> dict[Object, Object] | None:
        if i == len(train_objects):
            return dict(mapping)
        obj = train_objects[i]
        for cand in candidates[i]:
            if cand in used:
                continue
            mapping[obj] = cand
            if all(atom.substitute(mapping) in target for atom, target in checks[i]):
                used.add(cand)
                found = search(i + 1, mapping, used)
                if found is not None:
                    return found
                used.discard(cand)
            del mapping[obj]
        return None

    return search(0, {}, set())
