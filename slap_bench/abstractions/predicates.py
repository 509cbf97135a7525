"""Predicates as batched classifiers, and the table that turns states into abstract states.

A predicate's classifier evaluates *every* grounding at once: for argument types ``(t1, ..., tk)`` it
returns a bool tensor of shape ``(B, n_t1, ..., n_tk)``. The :class:`AtomTable` concatenates all
predicates into one ``(B, n_atoms)`` mask, so perceiving a batch of states is a handful of tensor ops.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import torch

from slap_bench.abstractions.structs import AbstractState, GroundAtom, Object, ObjectCentricState

Classifier = Callable[[ObjectCentricState], torch.Tensor]


@dataclass(frozen=True)
class Predicate:
    """A named, typed relation with a batched classifier (see the module docstring for shapes)."""

    name: str
    types: tuple[str, ...]
    classifier: Classifier = field(compare=False, hash=False, repr=False)


class AtomTable:
    """Fixed enumeration of all ground atoms of a task, and batched evaluation of them.

    Atom ``i`` of the table is ``atoms[i]``; :meth:`evaluate` returns masks whose column ``i`` is its truth.
    """

    def __init__(self, predicates: Sequence[Predicate], objects: Sequence[Object]) -> None:
        self.predicates = tuple(predicates)
        self.objects = tuple(objects)
        by_type: dict[str, list[Object]] = {}
        for obj in self.objects:
            by_type.setdefault(obj.type, []).append(obj)
        self._shapes: list[tuple[int, ...]] = []
        atoms: list[GroundAtom] = []
        for pred in self.predicates:
            groups = [by_type.get(t, []) for t in pred.types]
            self._shapes.append(tuple(len(g) for g in groups))
            atoms.extend(GroundAtom(pred.name, combo) for combo in itertools.product(*groups))
        self.atoms: tuple[GroundAtom, ...] = tuple(atoms)
        self.index: dict[GroundAtom, int] = {a: i for i, a in enumerate(self.atoms)}

    def __len__(self) -> int:
        return len(self.atoms)

    def evaluate(self, state: ObjectCentricState) -> torch.Tensor:
        """Truth of every ground atom, bool tensor of shape ``(B, n_atoms)``."""
        batch = state.batch_size
        columns = []
        for pred, shape in zip(self.predicates, self._shapes, strict=True):
            value = pred.classifier(state)
            if tuple(value.shape) != (batch, *shape):
                raise ValueError(
                    f"predicate {pred.name} returned shape {tuple(value.shape)}, expected {(batch, *shape)}"
                )
            columns.append(value.reshape(batch, -1).to(torch.bool))
        return torch.cat(columns, dim=1)

    def to_set(self, mask: torch.Tensor) -> AbstractState:
        """Abstract state of one mask row, shape ``(n_atoms,)``."""
        idx = torch.nonzero(mask, as_tuple=False).flatten().tolist()
        return frozenset(self.atoms[i] for i in idx)

    def to_sets(self, masks: torch.Tensor) -> list[AbstractState]:
        return [self.to_set(row) for row in masks]

    def to_mask(self, atoms: AbstractState) -> torch.Tensor:
        """Inverse of :meth:`to_set`; raises ``KeyError`` for atoms outside the table."""
        mask = torch.zeros(len(self.atoms), dtype=torch.bool)
        for atom in atoms:
            mask[self.index[atom]] = True
        return mask

    def abstract(self, state: ObjectCentricState) -> list[AbstractState]:
        """Abstract state of every env in the batch."""
        return self.to_sets(self.evaluate(state))
