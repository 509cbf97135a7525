"""Frozen, versioned task splits. A task is a seed of the env's task distribution; never edit a
released split: add a new version instead (its hash goes into every results file)."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Split:
    env: str
    name: str
    version: int
    task_seeds: tuple[int, ...]
    env_kwargs: tuple[tuple[str, Any], ...] = ()

    @property
    def sha256(self) -> str:
        return seeds_sha256(self.task_seeds)


def seeds_sha256(seeds: tuple[int, ...] | list[int]) -> str:
    return hashlib.sha256(json.dumps(list(seeds)).encode()).hexdigest()


SPLITS: dict[str, dict[str, Split]] = {
    "obstacle2d": {
        "train": Split("obstacle2d", "train", 1, tuple(range(0, 10))),
        "test": Split("obstacle2d", "test", 1, tuple(range(10_000, 10_010))),
    }
}


def get_split(env: str, name: str) -> Split:
    if env not in SPLITS:
        raise KeyError(f"no splits for env {env!r}; envs with splits: {sorted(SPLITS)}")
    if name not in SPLITS[env]:
        raise KeyError(f"unknown split {name!r} for {env}; valid splits: {sorted(SPLITS[env])}")
    return SPLITS[env][name]
