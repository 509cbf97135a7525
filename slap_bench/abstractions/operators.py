"""Lifted and ground STRIPS operators, parsed from a per-environment PDDL domain file."""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from pddl.logic.base import And, Not
from pddl.logic.predicates import Predicate as PddlPredicate
from pddl.parser.domain import DomainParser

from slap_bench.abstractions.predicates import Predicate
from slap_bench.abstractions.structs import AbstractState, GroundAtom, Object


@dataclass(frozen=True)
class LiftedAtom:
    """A predicate applied to operator parameters, e.g. ``On(?b, ?s)``."""

    predicate: str
    variables: tuple[str, ...]

    def ground(self, binding: dict[str, Object]) -> GroundAtom:
        return GroundAtom(self.predicate, tuple(binding[v] for v in self.variables))

    def __str__(self) -> str:
        return f"{self.predicate}({', '.join('?' + v for v in self.variables)})"


@dataclass(frozen=True)
class GroundOperator:
    """An operator with every parameter bound to an object."""

    name: str
    objects: tuple[Object, ...]
    preconditions: frozenset[GroundAtom]
    add_effects: frozenset[GroundAtom]
    delete_effects: frozenset[GroundAtom]

    def applicable(self, atoms: AbstractState) -> bool:
        return self.preconditions <= atoms

    def apply(self, atoms: AbstractState) -> AbstractState:
        return (atoms - self.delete_effects) | self.add_effects

    def __str__(self) -> str:
        return f"{self.name}({', '.join(o.name for o in self.objects)})"


@dataclass(frozen=True)
class LiftedOperator:
    """STRIPS operator with typed parameters (``(name, type)`` pairs, names without the ``?``)."""

    name: str
    parameters: tuple[tuple[str, str], ...]
    preconditions: frozenset[LiftedAtom]
    add_effects: frozenset[LiftedAtom]
    delete_effects: frozenset[LiftedAtom]

    def ground(self, objects: Sequence[Object]) -> GroundOperator:
        if len(objects) != len(self.parameters):
            raise ValueError(f"{self.name} takes {len(self.parameters)} objects, got {len(objects)}")
        for (var, type_name), obj in zip(self.parameters, objects, strict=True):
            if obj.type != type_name:
                raise ValueError(f"{self.name}: ?{var} must be a {type_name}, got {obj.name} ({obj.type})")
        binding = {var: obj for (var, _), obj in zip(self.parameters, objects, strict=True)}
        return GroundOperator(
            self.name,
            tuple(objects),
            frozenset(a.ground(binding) for a in self.preconditions),
            frozenset(a.ground(binding) for a in self.add_effects),
            frozenset(a.ground(binding) for a in self.delete_effects),
        )

    def all_groundings(self, objects: Sequence[Object]) -> list[GroundOperator]:
        """Every typed grounding (full Cartesian product over objects of each parameter's type)."""
        by_type: dict[str, list[Object]] = {}
        for obj in objects:
            by_type.setdefault(obj.type, []).append(obj)
        pools = [by_type.get(t, []) for _, t in self.parameters]
        return [self.ground(combo) for combo in itertools.product(*pools)]


@dataclass(frozen=True)
class PlanningDomain:
    """Types, predicate signatures and operators of one environment, as declared in its PDDL file."""

    name: str
    types: tuple[str, ...]
    predicate_types: dict[str, tuple[str, ...]]
    operators: tuple[LiftedOperator, ...]
    source: str

    @classmethod
    def from_pddl(cls, text: str) -> PlanningDomain:
        """Parse a STRIPS + typing domain (positive preconditions, add/delete effects)."""
        try:
            domain = DomainParser()(text)
        except Exception as exc:  # lark's syntax errors: report them as bad input
            raise ValueError(f"invalid PDDL domain: {exc}") from exc
        types = tuple(sorted(str(t) for t in domain.types))
        predicate_types = {}
        for pred in domain.predicates:
            predicate_types[str(pred.name)] = tuple(_single_type(t.type_tags, pred.name) for t in pred.terms)
        operators = []
        for action in domain.actions:
            params = tuple((str(v.name), _single_type(v.type_tags, str(action.name))) for v in action.parameters)
            pre = _positive_atoms(action.precondition, action.name, "precondition")
            add, delete = _effects(action.effect, action.name)
            operators.append(LiftedOperator(str(action.name), params, pre, add, delete))
        # The parser returns sets: sort so that grounding (and so BFS node ids) is the same in every process.
        operators.sort(key=lambda op: op.name)
        predicate_types = dict(sorted(predicate_types.items()))
        return cls(str(domain.name), types, predicate_types, tuple(operators), text)

    @classmethod
    def from_file(cls, path: str | Path) -> PlanningDomain:
        path = Path(path)
        try:
            return cls.from_pddl(path.read_text())
        except Exception as exc:  # the parser's own errors do not name the file
            raise ValueError(f"cannot parse PDDL domain {path}: {exc}") from exc

    def operator(self, name: str) -> LiftedOperator:
        for op in self.operators:
            if op.name == name:
                return op
        raise KeyError(f"no operator {name!r}; operators are {[o.name for o in self.operators]}")

    def check_predicates(self, predicates: Iterable[Predicate]) -> None:
        """Fail loudly if the Python predicates and the PDDL declarations disagree."""
        python = {p.name: p.types for p in predicates}
        if python != self.predicate_types:
            missing = sorted(set(self.predicate_types) - set(python))
            extra = sorted(set(python) - set(self.predicate_types))
            wrong = sorted(k for k in set(python) & set(self.predicate_types) if python[k] != self.predicate_types[k])
            raise ValueError(
                f"predicates of domain {self.name!r} do not match its classifiers: "
                f"declared but not implemented {missing}, implemented but not declared {extra}, "
                f"argument types differ {wrong}"
            )

    def ground_all(self, objects: Sequence[Object]) -> tuple[GroundOperator, ...]:
        """Every grounding of every operator over ``objects``, computed once per object tuple."""
        cache: dict[tuple[Object, ...], tuple[GroundOperator, ...]] = self.__dict__.setdefault("_groundings", {})
        key = tuple(objects)
        if key not in cache:
            cache[key] = tuple(g for op in self.operators for g in op.all_groundings(key))
        return cache[key]


def _single_type(tags: Iterable[object], where: str) -> str:
    tags = sorted(str(t) for t in tags)
    if len(tags) != 1:
        raise ValueError(f"{where}: every parameter needs exactly one type, got {tags or 'none'}")
    return tags[0]


def _atom(pred: PddlPredicate) -> LiftedAtom:
    return LiftedAtom(str(pred.name), tuple(str(t.name) for t in pred.terms))


def _conjuncts(formula: object) -> list[object]:
    if formula is None:
        return []
    if isinstance(formula, And):
        return list(formula.operands)
    return [formula]


def _positive_atoms(formula: object, op: str, part: str) -> frozenset[LiftedAtom]:
    atoms = []
    for term in _conjuncts(formula):
        if not isinstance(term, PddlPredicate):
            raise ValueError(f"{op}: only conjunctions of positive atoms are supported in the {part}, got {term}")
        atoms.append(_atom(term))
    return frozenset(atoms)


def _effects(formula: object, op: str) -> tuple[frozenset[LiftedAtom], frozenset[LiftedAtom]]:
    add, delete = [], []
    for term in _conjuncts(formula):
        if isinstance(term, Not) and isinstance(term.argument, PddlPredicate):
            delete.append(_atom(term.argument))
        elif isinstance(term, PddlPredicate):
            add.append(_atom(term))
        else:
            raise ValueError(f"{op}: effects must be atoms or negated atoms, got {term}")
    return frozenset(add), frozenset(delete)


def pddl_problem(
    domain: PlanningDomain, problem_name: str, objects: Sequence[Object], init: AbstractState, goal: AbstractState
) -> str:
    """Export a task as a PDDL problem for the domain (for external planners and debugging)."""

    def atom(a: GroundAtom) -> str:
        return f"({' '.join([a.predicate, *(o.name for o in a.objects)])})"

    by_type: dict[str, list[str]] = {}
    for obj in objects:
        by_type.setdefault(obj.type, []).append(obj.name)
    objs = "\n    ".join(f"{' '.join(names)} - {t}" for t, names in sorted(by_type.items()))
    init_s = "\n    ".join(atom(a) for a in sorted(init, key=str))
    goal_s = "\n      ".join(atom(a) for a in sorted(goal, key=str))
    return (
        f"(define (problem {problem_name}) (:domain {domain.name})\n"
        f"  (:objects\n    {objs})\n  (:init\n    {init_s})\n  (:goal (and\n      {goal_s})))\n"
    )


