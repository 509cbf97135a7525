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
        "train": Split("obstacle2d", "train", 1, tuple(range(0, 100))),
        "test": Split("obstacle2d", "test", 1, tuple(range(10_000, 10_010))),
        # Generalization splits: the same task distribution under other env kwargs. Each split's seeds are
        # disjoint from every other split's; its env_kwargs are part of its identity (and of its hash in
        # every submission, see slap_bench.harness.results.split_sha256).
        "test_distractors": Split("obstacle2d", "test_distractors", 1, tuple(range(20_000, 20_010)),
                                  (("num_distractors", 2),)),
        "test_two_obstacles": Split("obstacle2d", "test_two_obstacles", 1, tuple(range(30_000, 30_010)),
                                    (("num_obstacles", 2),)),
        "test_heavy": Split("obstacle2d", "test_heavy", 1, tuple(range(40_000, 40_010)),
                            (("block_mass", 2.0), ("friction", 1.0))),
        # Extension point for stochastic / partially observable splits (the ManiSkill envs): put the noise or
        # observation settings in env_kwargs (e.g. ("obs_noise_std", 0.01)), and register the split's minimum
        # episodes per task in slap_bench/leaderboard/registry.py (BenchmarkEnv.min_episodes_per_task).
    },
    "obstacle_tower": {
        "train": Split("obstacle_tower", "train", 1, tuple(range(0, 100))),
        "test": Split("obstacle_tower", "test", 1, tuple(range(10_000, 10_010))),
    },
}


def get_split(env: str, name: str) -> Split:
    if env not in SPLITS:
        raise KeyError(f"no splits for env {env!r}; envs with splits: {sorted(SPLITS)}")
    if name not in SPLITS[env]:
        raise KeyError(f"unknown split {name!r} for {env}; valid splits: {sorted(SPLITS[env])}")
    return SPLITS[env][name]
