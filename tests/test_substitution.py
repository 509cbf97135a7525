"""Object substitution for reusing shortcuts (slap_bench.shortcuts.substitution.find_substitution)."""

from __future__ import annotations

import random

from slap_bench.abstractions.structs import GroundAtom, Object
from slap_bench.shortcuts.substitution import find_substitution, match_node_pairs

ROBOT = Object("robot", "robot")
B1, B2, B3 = Object("block1", "block"), Object("block2", "block"), Object("block3", "block")
TABLE, REGION = Object("table", "surface"), Object("region", "surface")


def on(b: Object, s: Object) -> GroundAtom:
    return GroundAtom("On", (b, s))


def holding(b: Object) -> GroundAtom:
    return GroundAtom("Holding", (ROBOT, b))


EMPTY = GroundAtom("GripperEmpty", (ROBOT,))


def clear(s: Object) -> GroundAtom:
    return GroundAtom("Clear", (s,))


def is_valid(sigma, t_add, t_del, e_add, e_del) -> bool:
    objs = {o for a in [*t_add, *t_del] for o in a.objects}
    return (
        set(sigma) == objs
        and len(set(sigma.values())) == len(sigma)
        and all(k.type == v.type for k, v in sigma.items())
        and {a.substitute(sigma) for a in t_add} <= set(e_add)
        and {a.substitute(sigma) for a in t_del} <= set(e_del)
    )


def test_exact_match_is_identity():
    add, delete = [holding(B1)], [EMPTY, on(B1, TABLE)]
    assert find_substitution(add, delete, add, delete) == {ROBOT: ROBOT, B1: B1, TABLE: TABLE}


def test_superset_on_eval_side():
    t_add, t_del = [holding(B1)], [on(B1, TABLE)]
    e_add, e_del = [holding(B1), clear(REGION)], [on(B1, TABLE), EMPTY, on(B2, REGION)]
    sigma = find_substitution(t_add, t_del, e_add, e_del)
    assert sigma == {ROBOT: ROBOT, B1: B1, TABLE: TABLE}


def test_renaming_block1_to_block2():
    t_add, t_del = [holding(B1)], [EMPTY, on(B1, TABLE)]
    e_add, e_del = [holding(B2)], [EMPTY, on(B2, TABLE)]
    assert find_substitution(t_add, t_del, e_add, e_del) == {ROBOT: ROBOT, B1: B2, TABLE: TABLE}


def test_renaming_several_objects_at_once():
    t_add, t_del = [on(B1, REGION)], [on(B1, TABLE), clear(REGION)]
    e_add, e_del = [on(B3, TABLE)], [on(B3, REGION), clear(TABLE)]
    sigma = find_substitution(t_add, t_del, e_add, e_del)
    assert sigma == {B1: B3, REGION: TABLE, TABLE: REGION}  # a swap of the two surfaces is fine


def test_multiple_solutions_returns_a_valid_one():
    t_add, t_del = [on(B1, REGION)], []
    e_add, e_del = [on(B2, REGION), on(B3, REGION)], []
    sigma = find_substitution(t_add, t_del, e_add, e_del)
    assert sigma is not None and is_valid(sigma, t_add, t_del, e_add, e_del)
    assert sigma[B1] in (B2, B3)


def test_identity_preferred_when_valid():
    t_add, t_del = [on(B2, REGION)], [on(B2, TABLE)]
    # block1, block2 and block3 all fit; block2 -> block2 must win even though block1 sorts first.
    e_add = [on(B1, REGION), on(B2, REGION), on(B3, REGION)]
    e_del = [on(B1, TABLE), on(B2, TABLE), on(B3, TABLE)]
    assert find_substitution(t_add, t_del, e_add, e_del) == {B2: B2, REGION: REGION, TABLE: TABLE}
    # Without block2 on the eval side the search falls back to another valid image.
    sigma = find_substitution(t_add, t_del, [on(B1, REGION), on(B3, REGION)], [on(B1, TABLE), on(B3, TABLE)])
    assert sigma is not None and sigma[B2] in (B1, B3)


def test_backtracks_past_identity_when_identity_fails_later():
    # block1 -> block1 satisfies On(block1, region) but then Holding(block1) has no image: must backtrack.
    t_add, t_del = [on(B1, REGION)], [holding(B1)]
    e_add, e_del = [on(B1, REGION), on(B2, REGION)], [holding(B2)]
    assert find_substitution(t_add, t_del, e_add, e_del) == {B1: B2, REGION: REGION, ROBOT: ROBOT}


def test_missing_predicate_returns_none():
    assert find_substitution([holding(B1)], [EMPTY], [holding(B1)], [on(B1, TABLE)]) is None
    assert find_substitution([holding(B1), clear(TABLE)], [], [holding(B1)], []) is None


def test_too_few_objects_returns_none():
    # Two distinct train blocks, one eval block: the counts per predicate already rule it out ...
    assert find_substitution([on(B1, REGION), on(B2, REGION)], [], [on(B3, REGION)], []) is None
    # ... and with equal atom counts the object pool is too small.
    t_add = [on(B1, REGION), on(B2, TABLE)]
    e_add = [on(B3, REGION), on(B3, TABLE)]
    assert find_substitution(t_add, [], e_add, []) is None


def test_swapped_roles_conflict_returns_none():
    # Train: block1 goes to the region and block2 leaves it; eval: the roles of the blocks are swapped
    # in a way that forces block1's image to both arrive and leave.
    t_add, t_del = [on(B1, REGION)], [on(B2, REGION)]
    e_add, e_del = [on(B3, REGION)], [on(B3, REGION)]
    assert find_substitution(t_add, t_del, e_add, e_del) is None
    # The surface must map to the region in the add effects and to the table in the delete effects.
    t_add, t_del = [on(B1, REGION)], [clear(REGION)]
    e_add, e_del = [on(B2, REGION)], [clear(TABLE)]
    assert find_substitution(t_add, t_del, e_add, e_del) is None


def test_swapped_roles_without_conflict_is_found():
    t_add, t_del = [on(B1, REGION)], [on(B2, REGION)]
    e_add, e_del = [on(B2, REGION)], [on(B1, REGION)]
    assert find_substitution(t_add, t_del, e_add, e_del) == {B1: B2, B2: B1, REGION: REGION}


def test_type_mismatch_returns_none():
    other = Object("block1", "cup")  # same name, other type
    assert find_substitution([holding(B1)], [], [GroundAtom("Holding", (ROBOT, other))], []) is None
    # A surface cannot stand in for a block even where the predicate name matches.
    assert find_substitution([GroundAtom("Clear", (B1,))], [], [clear(TABLE)], []) is None


def test_injective():
    # Two train blocks each need an image; the only eval block cannot serve both.
    t_add, t_del = [holding(B1)], [on(B2, TABLE)]
    e_add, e_del = [holding(B3)], [on(B3, TABLE)]
    assert find_substitution(t_add, t_del, e_add, e_del) is None
    # With a second eval block the map exists and is injective.
    sigma = find_substitution(t_add, t_del, e_add, [on(B3, TABLE), on(B1, TABLE)])
    assert sigma == {B1: B3, B2: B1, ROBOT: ROBOT, TABLE: TABLE}


def test_empty_train_effects_map_nothing():
    assert find_substitution([], [], [holding(B1)], [EMPTY]) == {}


def test_result_is_always_valid_on_a_small_exhaustive_family():
    blocks, surfaces = [B1, B2, B3], [TABLE, REGION]
    e_add = [on(B2, REGION), holding(B3)]
    e_del = [on(B3, TABLE), on(B2, TABLE), EMPTY]
    found = 0
    for b in blocks:
        for c in blocks:
            for s in surfaces:
                t_add, t_del = [on(b, s), holding(c)], [on(c, TABLE)]
                sigma = find_substitution(t_add, t_del, e_add, e_del)
                # On and Holding need different blocks; the table must stay the table (delete side), so
                # On(b, table) has no image On(block2, region).
                if b == c or s == TABLE:
                    assert sigma is None
                else:
                    assert sigma is not None and is_valid(sigma, t_add, t_del, e_add, e_del)
                    assert sigma[c] == B3 and sigma[b] == B2 and sigma[REGION] == REGION
                    found += 1
    assert found == 6


def test_indexed_matching_equals_matching_every_pair():
    """match_node_pairs gives each allowed pair the first shortcut that fits and find_substitution's map."""
    rng = random.Random(0)
    blocks = [B1, B2, B3, Object("block4", "block")]
    universe = [EMPTY, GroundAtom("Done", ()), *(holding(b) for b in blocks), *(clear(s) for s in (TABLE, REGION)),
                *(on(b, s) for b in blocks for s in (TABLE, REGION))]
    checked = matched = 0
    for _ in range(30):
        nodes = [frozenset(rng.sample(universe, rng.randint(2, 7))) for _ in range(12)]
        effects = []
        for _ in range(rng.randint(1, 4)):
            src, tgt = (frozenset(rng.sample(universe, rng.randint(1, 4))) for _ in range(2))
            effects.append((tgt - src, src - tgt))
        allowed = [sum(1 << t for t in range(s + 1, len(nodes)) if rng.random() < 0.8) for s in range(len(nodes))]
        found = match_node_pairs(effects, nodes, allowed)
        expected = {}
        for s in range(len(nodes)):
            for t in range(s + 1, len(nodes)):
                if not allowed[s] >> t & 1:
                    continue
                for k, (add, delete) in enumerate(effects):
                    sigma = find_substitution(add, delete, nodes[t] - nodes[s], nodes[s] - nodes[t])
                    if sigma is not None:
                        expected[(s, t)] = (k, sigma)
                        break
                checked += 1
        assert found == expected
        matched += len(expected)
    assert checked > 1000 and 100 < matched < checked  # both outcomes occur often
