"""Objects, predicates, the atom table, PDDL domains and ground operators (slap_bench.abstractions)."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
import torch

from slap_bench.abstractions.operators import (
    GroundOperator,
    LiftedAtom,
    LiftedOperator,
    PlanningDomain,
    pddl_problem,
)
from slap_bench.abstractions.predicates import AtomTable, Predicate
from slap_bench.abstractions.structs import GroundAtom, Object, ObjectCentricState, format_atoms

# ---- a hand-made state: 2 types, batch 3 -----------------------------------------------------------
R0 = Object("r0", "robot")
B0, B1, B2 = Object("b0", "block"), Object("b1", "block"), Object("b2", "block")
# Interleaved on purpose: rows within a type follow the order of appearance.
OBJECTS = (B0, R0, B1, B2)
FEATURE_NAMES = {"robot": ("x",), "block": ("x", "h")}


ROBOT_X = [[[0.0]], [[1.0]], [[2.0]]]  # (3, 1, 1)
BLOCKS = [
    [[0.1, 0.9], [1.0, 0.1], [2.0, 0.7]],
    [[0.1, 0.2], [1.2, 0.8], [5.0, 0.3]],
    [[9.0, 0.6], [9.0, 0.6], [2.1, 0.0]],
]  # (3, 3, 2)


def make_state(lib: str = "numpy") -> ObjectCentricState:
    """The same batch of 3 states with numpy or torch features (both are supported)."""
    arr = np.asarray if lib == "numpy" else torch.tensor
    return ObjectCentricState(OBJECTS, {"robot": arr(ROBOT_X), "block": arr(BLOCKS)}, FEATURE_NAMES)


def zeros_bool(s: ObjectCentricState, *shape: int):
    if isinstance(s.features["block"], torch.Tensor):
        return torch.zeros(*shape, dtype=torch.bool)
    return np.zeros(shape, dtype=bool)


def near(s: ObjectCentricState):  # (B, n_robot, n_block)
    r, b = s.column("robot", "x"), s.column("block", "x")
    return abs(r[:, :, None] - b[:, None, :]) < 0.5


def tall(s: ObjectCentricState):  # (B, n_block)
    return s.column("block", "h") > 0.5


def first_and_last(s: ObjectCentricState):  # (B, n_block, n_block), true only at [0, 2]
    out = zeros_bool(s, s.batch_size, 3, 3)
    out[:, 0, 2] = True
    return out


PREDICATES = (
    Predicate("Near", ("robot", "block"), near),
    Predicate("Tall", ("block",), tall),
    Predicate("Pair", ("block", "block"), first_and_last),
)


LIBS = pytest.mark.parametrize("lib", ["numpy", "torch"])


@LIBS
def test_object_centric_state_accessors(lib):
    s = make_state(lib)
    assert s.batch_size == 3
    assert s.objects_of("block") == [B0, B1, B2]
    assert s.row(B2) == 2 and s.row(R0) == 0
    assert np.allclose(np.asarray(s.get(B1, "h")), [0.1, 0.8, 0.6])
    assert np.allclose(np.asarray(s.vector(R0)), [[0.0], [1.0], [2.0]])
    assert np.allclose(np.asarray(s.column("block", "x")), [[0.1, 1.0, 2.0], [0.1, 1.2, 5.0], [9.0, 9.0, 2.1]])
    proj = s.projection([R0, B2])
    assert isinstance(proj, np.ndarray) and proj.dtype == np.float32 and proj.shape == (3, 3)
    assert np.allclose(proj[1], [1.0, 5.0, 0.3])
    assert s.projection([]).shape == (3, 0)
    assert s.object("b1") == B1
    with pytest.raises(KeyError, match="nope"):
        s.object("nope")


def test_object_centric_state_rejects_wrong_feature_shape():
    with pytest.raises(ValueError, match="block"):
        ObjectCentricState(
            OBJECTS, {"robot": np.zeros((3, 1, 1)), "block": np.zeros((3, 2, 2))}, FEATURE_NAMES
        )


@LIBS
def test_atom_table_mask_shape_and_atom_order(lib):
    table = AtomTable(PREDICATES, OBJECTS)
    blocks = [B0, B1, B2]
    expected = (
        [GroundAtom("Near", c) for c in itertools.product([R0], blocks)]
        + [GroundAtom("Tall", c) for c in itertools.product(blocks)]
        + [GroundAtom("Pair", c) for c in itertools.product(blocks, blocks)]
    )
    assert list(table.atoms) == expected
    assert len(table) == 3 + 3 + 9
    assert table.index[GroundAtom("Pair", (B1, B0))] == 6 + 3
    mask = table.evaluate(make_state(lib))
    assert tuple(mask.shape) == (3, 15)
    assert mask.dtype == (torch.bool if lib == "torch" else np.bool_)


@LIBS
def test_atom_table_values_follow_product_order(lib):
    table = AtomTable(PREDICATES, OBJECTS)
    sets = table.abstract(make_state(lib))
    pair = {a for a in sets[0] if a.predicate == "Pair"}
    assert pair == {GroundAtom("Pair", (B0, B2))}  # a transposed reshape would give Pair(b2, b0)
    assert {a for a in sets[0] if a.predicate == "Near"} == {GroundAtom("Near", (R0, B0))}
    assert {a for a in sets[1] if a.predicate == "Near"} == {GroundAtom("Near", (R0, B1))}
    assert {a for a in sets[2] if a.predicate == "Near"} == {GroundAtom("Near", (R0, B2))}
    assert {a for a in sets[0] if a.predicate == "Tall"} == {GroundAtom("Tall", (B0,)), GroundAtom("Tall", (B2,))}
    assert {a for a in sets[1] if a.predicate == "Tall"} == {GroundAtom("Tall", (B1,))}
    assert {a for a in sets[2] if a.predicate == "Tall"} == {GroundAtom("Tall", (B0,)), GroundAtom("Tall", (B1,))}
    assert all(len(s) == len({a for a in s if a.predicate in ("Near", "Tall")}) + 1 for s in sets)


@LIBS
def test_atom_table_set_mask_round_trip(lib):
    table = AtomTable(PREDICATES, OBJECTS)
    masks = table.evaluate(make_state(lib))
    for row in masks:
        atoms = table.to_set(row)
        assert len(atoms) == int(row.sum())
        assert np.array_equal(np.asarray(table.to_mask(atoms)), np.asarray(row))
        assert table.to_set(table.to_mask(atoms)) == atoms
    assert table.to_sets(masks) == table.abstract(make_state(lib))
    assert table.to_set(table.to_mask(frozenset())) == frozenset()
    with pytest.raises(KeyError):
        table.to_mask(frozenset({GroundAtom("Tall", (R0,))}))


@LIBS
def test_atom_table_wrong_shape_classifier_raises(lib):
    bad = Predicate("Near", ("robot", "block"), lambda s: zeros_bool(s, s.batch_size, 3))
    table = AtomTable([PREDICATES[1], bad], OBJECTS)
    with pytest.raises(ValueError, match=r"predicate Near returned shape \(3, 3\), expected \(3, 1, 3\)"):
        table.evaluate(make_state(lib))


def test_format_atoms_and_substitute():
    atoms = [GroundAtom("Near", (R0, B1)), GroundAtom("Tall", (B0,))]
    assert format_atoms(atoms) == ["Near(r0, b1)", "Tall(b0)"]
    assert GroundAtom("Near", (R0, B1)).substitute({B1: B2}) == GroundAtom("Near", (R0, B2))


# ---- PDDL domains ------------------------------------------------------------------------------------
TOY = """(define (domain toy)
  (:requirements :strips :typing)
  (:types robot block)
  (:predicates (Holding ?r - robot ?b - block) (Free ?r - robot) (OnTable ?b - block))
  (:action Zpick :parameters (?r - robot ?b - block)
    :precondition (and (Free ?r) (OnTable ?b))
    :effect (and (Holding ?r ?b) (not (Free ?r)) (not (OnTable ?b))))
  (:action Aput :parameters (?r - robot ?b - block)
    :precondition (Holding ?r ?b)
    :effect (and (Free ?r) (OnTable ?b) (not (Holding ?r ?b)))))"""

R = Object("r", "robot")
X, Y = Object("x", "block"), Object("y", "block")


def test_from_pddl_parses_operators_types_and_effects():
    d = PlanningDomain.from_pddl(TOY)
    assert d.name == "toy"
    assert d.types == ("block", "robot")
    assert d.predicate_types == {"Free": ("robot",), "Holding": ("robot", "block"), "OnTable": ("block",)}
    assert [op.name for op in d.operators] == ["Aput", "Zpick"]  # sorted by name, not file order
    pick = d.operator("Zpick")
    assert pick.parameters == (("r", "robot"), ("b", "block"))
    assert pick.preconditions == {LiftedAtom("Free", ("r",)), LiftedAtom("OnTable", ("b",))}
    assert pick.add_effects == {LiftedAtom("Holding", ("r", "b"))}
    assert pick.delete_effects == {LiftedAtom("Free", ("r",)), LiftedAtom("OnTable", ("b",))}
    put = d.operator("Aput")  # a single-atom precondition (no `and`)
    assert put.preconditions == {LiftedAtom("Holding", ("r", "b"))}
    assert put.add_effects == {LiftedAtom("Free", ("r",)), LiftedAtom("OnTable", ("b",))}
    assert put.delete_effects == {LiftedAtom("Holding", ("r", "b"))}
    assert d.source == TOY
    with pytest.raises(KeyError, match="Aput"):
        d.operator("Nope")


def test_from_pddl_sorts_many_operators_independently_of_file_order():
    names = ["Op" + c for c in "FEDCBA"]
    actions = "\n".join(
        f"  (:action {n} :parameters (?x - thing) :precondition (P ?x) :effect (not (P ?x)))" for n in names
    )
    text = f"(define (domain many) (:requirements :strips :typing) (:types thing)\n" \
           f"  (:predicates (P ?x - thing))\n{actions})"
    d = PlanningDomain.from_pddl(text)
    assert [op.name for op in d.operators] == sorted(names)
    assert all(op.delete_effects == {LiftedAtom("P", ("x",))} and not op.add_effects for op in d.operators)


@pytest.mark.parametrize(
    "text, message",
    [
        (TOY.replace("(and (Free ?r) (OnTable ?b))", "(and (Free ?r) (not (OnTable ?b)))"),
         r"Zpick: only conjunctions of positive atoms.*precondition"),
        (TOY.replace("(:action Aput :parameters (?r - robot ?b - block)", "(:action Aput :parameters (?r ?b)"),
         r"Aput: every parameter needs exactly one type, got none"),
    ],
    ids=["negative-precondition", "untyped-parameter"],
)
def test_from_pddl_rejects_unsupported_domains(text: str, message: str):
    with pytest.raises(ValueError, match=message):
        PlanningDomain.from_pddl(text)


def test_from_file_wraps_parse_errors_with_the_path(tmp_path: Path):
    path = tmp_path / "broken.pddl"
    path.write_text("(define (domain")
    with pytest.raises(ValueError, match=r"cannot parse PDDL domain .*broken\.pddl"):
        PlanningDomain.from_file(path)
    good = tmp_path / "toy.pddl"
    good.write_text(TOY)
    assert [op.name for op in PlanningDomain.from_file(good).operators] == ["Aput", "Zpick"]


def test_from_pddl_garbage_raises_value_error():
    with pytest.raises(ValueError):
        PlanningDomain.from_pddl("(define (domain")


def test_check_predicates_names_the_mismatch():
    d = PlanningDomain.from_pddl(TOY)
    ok = [Predicate("Holding", ("robot", "block"), near), Predicate("Free", ("robot",), tall),
          Predicate("OnTable", ("block",), tall)]
    d.check_predicates(ok)
    with pytest.raises(ValueError, match=r"declared but not implemented \['OnTable'\]"):
        d.check_predicates(ok[:2])
    with pytest.raises(ValueError, match=r"implemented but not declared \['Extra'\]"):
        d.check_predicates([*ok, Predicate("Extra", ("block",), tall)])
    with pytest.raises(ValueError, match=r"argument types differ \['Free'\]"):
        d.check_predicates([ok[0], Predicate("Free", ("block",), tall), ok[2]])


def test_ground_operator_applicable_and_apply():
    d = PlanningDomain.from_pddl(TOY)
    pick = d.operator("Zpick").ground([R, X])
    assert isinstance(pick, GroundOperator) and str(pick) == "Zpick(r, x)"
    state = frozenset({GroundAtom("Free", (R,)), GroundAtom("OnTable", (X,)), GroundAtom("OnTable", (Y,))})
    assert pick.applicable(state)
    assert not pick.applicable(state - {GroundAtom("OnTable", (X,))})
    after = pick.apply(state)
    assert after == {GroundAtom("Holding", (R, X)), GroundAtom("OnTable", (Y,))}
    put = d.operator("Aput").ground([R, X])
    assert put.applicable(after) and put.apply(after) == state
    assert not d.operator("Zpick").ground([R, Y]).applicable(after)


def test_lifted_ground_checks_arity_and_types():
    op = PlanningDomain.from_pddl(TOY).operator("Zpick")
    with pytest.raises(ValueError, match="takes 2 objects, got 1"):
        op.ground([R])
    with pytest.raises(ValueError, match=r"\?r must be a robot, got x \(block\)"):
        op.ground([X, Y])


def test_ground_all_full_typed_product_and_cached():
    d = PlanningDomain.from_pddl(TOY)
    r2 = Object("r2", "robot")
    objects = (X, R, Y, r2)
    ground = d.ground_all(objects)
    assert [str(g) for g in ground] == [
        "Aput(r, x)", "Aput(r, y)", "Aput(r2, x)", "Aput(r2, y)",
        "Zpick(r, x)", "Zpick(r, y)", "Zpick(r2, x)", "Zpick(r2, y)",
    ]
    assert d.ground_all(list(objects)) is ground
    assert d.ground_all(objects[:3]) is not ground and len(d.ground_all(objects[:3])) == 4


def test_ground_all_is_not_confused_by_reused_object_ids():
    objs = (Object("b1", "block"),)

    def lifted(name: str) -> LiftedOperator:
        return LiftedOperator(name, (("b", "block"),), frozenset({LiftedAtom("P", ("b",))}), frozenset(), frozenset())

    types, ops_a, ops_b = {"P": ("block",)}, (lifted("OpA"),), (lifted("OpB"),)
    for _ in range(20):
        for ops in (ops_a, ops_b):
            d = PlanningDomain("d", ("block",), types, ops, "")
            assert [g.name for g in d.ground_all(objs)] == [ops[0].name]
            del d


def _predicate_atoms(formula) -> set[tuple[str, tuple[str, ...]]]:
    if hasattr(formula, "operands"):
        return {a for f in formula.operands for a in _predicate_atoms(f)}
    return {(str(formula.name), tuple(str(t.name) for t in formula.terms))}


def test_pddl_problem_reparses():
    from pddl.parser.problem import ProblemParser

    d = PlanningDomain.from_pddl(TOY)
    init = frozenset({GroundAtom("Free", (R,)), GroundAtom("OnTable", (X,)), GroundAtom("OnTable", (Y,))})
    goal = frozenset({GroundAtom("Holding", (R, X)), GroundAtom("OnTable", (Y,))})
    text = pddl_problem(d, "p1", [R, X, Y], init, goal)
    for atom in ("(Free r)", "(OnTable x)", "(OnTable y)", "(Holding r x)"):
        assert atom in text
    problem = ProblemParser()(text)
    assert str(problem.name) == "p1" and str(problem.domain_name) == "toy"
    assert {str(o.name) for o in problem.objects} == {"r", "x", "y"}
    assert _predicate_atoms(problem.goal) == {("Holding", ("r", "x")), ("OnTable", ("y",))}
    assert {a for f in problem.init for a in _predicate_atoms(f)} == {
        ("Free", ("r",)), ("OnTable", ("x",)), ("OnTable", ("y",))
    }
    types = {str(o.name): sorted(str(t) for t in o.type_tags) for o in problem.objects}
    assert types == {"r": ["robot"], "x": ["block"], "y": ["block"]}
