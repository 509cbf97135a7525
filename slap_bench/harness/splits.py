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
        # Stochastic dynamics: action noise (1 % of MAX_DELTA), 1 % per-step drops of a held block, +-20 %
        # per-task block mass and friction; all seeded from the task seed (see the env docstring), so one
        # episode per task is reproducible and the registry's min_episodes_per_task default (1) applies.
        "test_stochastic": Split("obstacle2d", "test_stochastic", 1, tuple(range(50_000, 50_010)),
                                 (("action_noise_std", 0.001), ("drop_prob", 0.01), ("physics_variation", 0.2))),
        # Partial observability: distractor0 is simulated but missing from the planner's state.
        "test_occluded": Split("obstacle2d", "test_occluded", 1, tuple(range(60_000, 60_010)),
                               (("num_distractors", 1), ("occluded", "distractor0"))),
        # A new goal: clear the target region (and end with the gripper empty).
        "test_new_goal": Split("obstacle2d", "test_new_goal", 1, tuple(range(70_000, 70_010)),
                               (("goal", "region_clear"),)),
        # Extension point for stochastic / partially observable splits (the ManiSkill envs): put the noise or
        # observation settings in env_kwargs (e.g. ("obs_noise_std", 0.01)), and register the split's minimum
        # episodes per task in slap_bench/leaderboard/registry.py (BenchmarkEnv.min_episodes_per_task).
    },
    "obstacle_tower": {
        "train": Split("obstacle_tower", "train", 1, tuple(range(0, 100))),
        "test": Split("obstacle_tower", "test", 1, tuple(range(10_000, 10_010))),
        # Generalization without retraining (paper Fig. 5): other tower heights, distractors, doubled mass
        # and friction (defaults: 3 obstacles, 0 distractors, 0.5 kg, friction 0.9).
        "test_two_obstacles": Split("obstacle_tower", "test_two_obstacles", 1, tuple(range(30_000, 30_010)),
                                    (("num_obstacles", 2),)),
        "test_four_obstacles": Split("obstacle_tower", "test_four_obstacles", 1, tuple(range(31_000, 31_010)),
                                     (("num_obstacles", 4),)),
        "test_distractors": Split("obstacle_tower", "test_distractors", 1, tuple(range(20_000, 20_010)),
                                  (("num_distractors", 2),)),
        "test_heavy": Split("obstacle_tower", "test_heavy", 1, tuple(range(40_000, 40_010)),
                            (("block_mass", 1.0), ("block_friction", 1.8))),
    },
}


SPLITS["cluttered_drawer"] = {
    "train": Split("cluttered_drawer", "train", 1, tuple(range(0, 100))),
    "test": Split("cluttered_drawer", "test", 1, tuple(range(10_000, 10_010))),
    # More objects (paper Fig. 5): clutter blocks scattered in the drawer, away from T (default 0).
    "test_clutter": Split("cluttered_drawer", "test_clutter", 1, tuple(range(20_000, 20_010)),
                          (("num_clutter", 2),)),
    # Suboptimal abstractions (paper appendix, its four ranges): the Blocking gap threshold drawn from
    # [c1 w, c2 w] at every perception (a hash of the state: one draw per step, reproducible); nominal is w.
    # On these splits every planner (SLAP and Pure Planning) replans at every step, as in the paper
    # (System.replan_every_step; AbstractPlanner._execute_replanning).
    "test_noisy_0.5_1": Split("cluttered_drawer", "test_noisy_0.5_1", 1, tuple(range(80_000, 80_010)),
                              (("noise_low", 0.5), ("noise_high", 1.0))),
    "test_noisy_0.75_1": Split("cluttered_drawer", "test_noisy_0.75_1", 1, tuple(range(81_000, 81_010)),
                               (("noise_low", 0.75), ("noise_high", 1.0))),
    "test_noisy_1_1.5": Split("cluttered_drawer", "test_noisy_1_1.5", 1, tuple(range(82_000, 82_010)),
                              (("noise_low", 1.0), ("noise_high", 1.5))),
    "test_noisy_1_2": Split("cluttered_drawer", "test_noisy_1_2", 1, tuple(range(83_000, 83_010)),
                            (("noise_low", 1.0), ("noise_high", 2.0))),
}


SPLITS["cleanup_table"] = {
    "train": Split("cleanup_table", "train", 1, tuple(range(0, 100))),
    "test": Split("cleanup_table", "test", 1, tuple(range(10_000, 10_010))),
    # Fewer or more toys (paper Fig. 5); the extra toys are the spare meshes (car, bear) never trained on.
    "test_fewer_toys": Split("cleanup_table", "test_fewer_toys", 1, tuple(range(20_000, 20_010)),
                             (("num_toys", 2),)),
    "test_more_toys": Split("cleanup_table", "test_more_toys", 1, tuple(range(30_000, 30_010)),
                            (("toys", ("duck", "dinosaur", "robot_toy", "car", "bear")),)),
}


def get_split(env: str, name: str) -> Split:
    if env not in SPLITS:
        raise KeyError(f"no splits for env {env!r}; envs with splits: {sorted(SPLITS)}")
    if name not in SPLITS[env]:
        raise KeyError(f"unknown split {name!r} for {env}; valid splits: {sorted(SPLITS[env])}")
    return SPLITS[env][name]
