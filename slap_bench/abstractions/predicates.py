"""Predicates as batched classifiers, and the table that turns states into abstract states.

A predicate's classifier evaluates *every* grounding at once: for argument types ``(t1, ..., tk)`` it
returns a bool tensor of shape ``(B, n_t1, ..., n_tk)``. The :class:`AtomTable` concatenates all
predicates into one ``(B, n_atoms)`` mask, so perceiving a batch of states is a handful of tensor ops.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import torch

from slap_bench.abstractions.structs import (
    AbstractState,
    Array,
    GroundAtom,
    Object,
    ObjectCentricState,
    to_numpy,
)

Classifier = Callable[[ObjectCentricState], Array]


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

    def evaluate(self, state: ObjectCentricState) -> Array:
        """Truth of every ground atom, bool array of shape ``(B, n_atoms)`` (numpy or torch, as the state)."""
        batch = state.batch_size
        columns = []
        for pred, shape in zip(self.predicates, self._shapes, strict=True):
            value = pred.classifier(state)
            if tuple(value.shape) != (batch, *shape):
                raise ValueError(
                    f"predicate {pred.name} returned shape {tuple(value.shape)}, expected {(batch, *shape)}"
                )
            columns.append(value.reshape(batch, -1))
        if isinstance(columns[0], torch.Tensor):
            return torch.cat([c.to(torch.bool) for c in columns], dim=1)
        return np.concatenate(columns, axis=1).astype(bool, copy=False)

    def to_set(self, mask: Array) -> AbstractState:
        """Abstract state of one mask row, shape ``(n_atoms,)``."""
        return frozenset(self.atoms[i] for i in np.flatnonzero(to_numpy(mask)))

    def to_sets(self, masks: Array) -> list[AbstractState]:
        return [self.to_set(row) for row in to_numpy(masks)]

    def to_mask(self, atoms: AbstractState) -> np.ndarray:
        """Inverse of :meth:`to_set` (numpy bool); raises ``KeyError`` for atoms outside the table."""
        mask = np.zeros(len(self.atoms), dtype=bool)
        for atom in atoms:
            mask[self.index[atom]] = True
        return mask

    def abstract(self, state: ObjectCentricState) -> list[AbstractState]:
        """Abstract state of every env in the batch."""
        return self.to_sets(self.evaluate(state))
