"""Objects, batched object-centric states and ground atoms: the vocabulary every other layer speaks."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

Array = Any  # np.ndarray (CPU-only simulators) or torch.Tensor (batched GPU simulators)


def to_numpy(x: Array) -> np.ndarray:
    """A numpy view/copy of an array or (possibly GPU) tensor."""
    if isinstance(x, torch.Tensor):
        return x.detach().cpu().numpy()
    return np.asarray(x)


@dataclass(frozen=True, order=True)
class Object:
    """A named, typed object of a task (e.g. ``Object("block0", "block")``)."""

    name: str
    type: str

    def __str__(self) -> str:
        return self.name


@dataclass(frozen=True, order=True)
class GroundAtom:
    """A predicate applied to objects, e.g. ``On(block0, table)``. An abstract state is a set of these."""

    predicate: str
    objects: tuple[Object, ...]

    def __str__(self) -> str:
        return f"{self.predicate}({', '.join(o.name for o in self.objects)})"

    def substitute(self, mapping: dict[Object, Object]) -> GroundAtom:
        """The atom with every object replaced by its image under ``mapping`` (unmapped objects kept)."""
        return GroundAtom(self.predicate, tuple(mapping.get(o, o) for o in self.objects))


AbstractState = frozenset[GroundAtom]


def format_atoms(atoms: Iterable[GroundAtom]) -> list[str]:
    """Sorted string form of a set of atoms (stable across runs, used in files and logs)."""
    return sorted(str(a) for a in atoms)


@dataclass
class ObjectCentricState:
    """A batch of object-centric states.

    ``features[type]`` has shape ``(B, n_type, F_type)``: row ``j`` belongs to ``objects_of(type)[j]``.
    Types without features (e.g. a fixed surface) have ``F_type == 0``. Features are numpy arrays for
    CPU-only simulators (tiny arrays are much cheaper in numpy) or torch tensors on one device for
    batched GPU simulators; predicates use the same library as the state they read.
    """

    objects: tuple[Object, ...]
    features: dict[str, Array]
    feature_names: dict[str, tuple[str, ...]]
    _by_type: dict[str, list[Object]] = field(init=False, repr=False)
    _row: dict[Object, int] = field(init=False, repr=False)
    _memo: dict[str, Any] = field(init=False, repr=False, default_factory=dict)

    def __post_init__(self) -> None:
        self._by_type = {}
        for obj in self.objects:
            self._by_type.setdefault(obj.type, []).append(obj)
        self._row = {o: i for objs in self._by_type.values() for i, o in enumerate(objs)}
        for type_name, objs in self._by_type.items():
            tensor = self.features[type_name]
            names = self.feature_names[type_name]
            if tensor.ndim != 3 or tensor.shape[1] != len(objs) or tensor.shape[2] != len(names):
                raise ValueError(
                    f"features[{type_name!r}] has shape {tuple(tensor.shape)}, expected "
                    f"(B, {len(objs)}, {len(names)}) for objects {[o.name for o in objs]}"
                )

    def memo(self, key: str, compute: Callable[[], Any]) -> Any:
        """Compute a value derived from this state once (predicates share intermediate tensors)."""
        if key not in self._memo:
            self._memo[key] = compute()
        return self._memo[key]

    @property
    def batch_size(self) -> int:
        return next(iter(self.features.values())).shape[0]

    def objects_of(self, type_name: str) -> list[Object]:
        return list(self._by_type.get(type_name, []))

    def row(self, obj: Object) -> int:
        """Index of ``obj`` within the rows of its type."""
        return self._row[obj]

    def vector(self, obj: Object) -> Array:
        """Features of one object, shape ``(B, F_type)``."""
        return self.features[obj.type][:, self._row[obj]]

    def get(self, obj: Object, feature: str) -> Array:
        """One named feature of one object, shape ``(B,)``."""
        return self.vector(obj)[:, self.feature_names[obj.type].index(feature)]

    def column(self, type_name: str, feature: str) -> Array:
        """One named feature of every object of a type, shape ``(B, n_type)``."""
        return self.features[type_name][:, :, self.feature_names[type_name].index(feature)]

    def object(self, name: str) -> Object:
        for obj in self.objects:
            if obj.name == name:
                return obj
        raise KeyError(f"no object named {name!r}; objects are {[o.name for o in self.objects]}")

    def projection(self, objects: Sequence[Object]) -> np.ndarray:
        """Concatenated features of ``objects`` in the given order, float32 numpy ``(B, sum F)``."""
        if not objects:
            return np.zeros((self.batch_size, 0), dtype=np.float32)
        return np.concatenate([to_numpy(self.vector(o)) for o in objects], axis=1).astype(np.float32)
