"""Static leaderboard metadata: the environments that can be submitted, the methods the harness knows
(and which inputs they use), the tracks, and the ranking thresholds.

Adding an environment is one :data:`BENCHMARK_ENVS` entry here, next to its ``ENVS`` entry
(``slap_bench/harness/envs.py``) and its frozen splits (``slap_bench/harness/splits.py``).

This module is a leaf: it imports nothing from slap_bench at module level, so the harness may import it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

#: released slap_bench versions whose results the leaderboard accepts
KNOWN_BENCHMARK_VERSIONS: tuple[str, ...] = ("0.1.0",)
#: the reference method for relative path length (paired by task seed)
REFERENCE_METHOD = "pure_planning"
#: a method that trains needs at least this many training seeds (runs) to be ranked
MIN_SEEDS_TO_RANK = 5
#: the splits that are never evaluation splits
TRAINING_SPLITS = frozenset({"train"})

USES_FLAGS = (
    "predefined_skills",
    "abstractions",
    "planner",
    "shortcut_data",
    "simulator_resets",
    "demonstrations",
)


@dataclass(frozen=True)
class BenchmarkEnv:
    """What the leaderboard must know about an env without building it.

    ``max_episode_steps`` is the env's default; a submission's ``env_kwargs["max_episode_steps"]``, when a
    split sets it, overrides it. ``min_episodes_per_task`` maps split name -> the minimum number of
    episodes per task (extension point for stochastic splits; deterministic splits need 1).
    """

    name: str
    display_name: str
    sim_backend: str
    action_dim: int
    max_episode_steps: int
    min_episodes_per_task: dict[str, int] = field(default_factory=dict)

    def expected_max_episode_steps(self, env_kwargs: dict[str, Any]) -> int:
        return int(env_kwargs.get("max_episode_steps", self.max_episode_steps))


BENCHMARK_ENVS: dict[str, BenchmarkEnv] = {
    "obstacle2d": BenchmarkEnv(
        "obstacle2d", "Obstacle 2D", sim_backend="pymunk", action_dim=3, max_episode_steps=100
    ),
    "obstacle_tower": BenchmarkEnv(
        "obstacle_tower", "Obstacle Tower", sim_backend="physx_cpu", action_dim=8, max_episode_steps=500
    ),
}
BENCHMARK_ENVS["cluttered_drawer"] = BenchmarkEnv(
    "cluttered_drawer", "Cluttered Drawer", sim_backend="physx_cpu", action_dim=8, max_episode_steps=500
)
BENCHMARK_ENVS["cleanup_table"] = BenchmarkEnv(
    "cleanup_table", "Cleanup Table", sim_backend="physx_cpu", action_dim=8, max_episode_steps=500
)


@dataclass(frozen=True)
class MethodCard:
    """A method the harness runs: its display name, variant and the inputs it uses (track eligibility)."""

    name: str
    display_name: str
    variant: str
    uses: dict[str, bool]
    paper_url: str | None = None


def _uses(**flags: bool) -> dict[str, bool]:
    assert set(flags) == set(USES_FLAGS), sorted(set(USES_FLAGS) ^ set(flags))
    return {k: flags[k] for k in USES_FLAGS}


METHOD_CARDS: dict[str, MethodCard] = {
    "slap": MethodCard(
        "slap",
        "SLAP",
        "ppo-shortcuts",
        _uses(
            predefined_skills=True,
            abstractions=True,
            planner=True,
            shortcut_data=True,
            simulator_resets=True,
            demonstrations=False,
        ),
        paper_url="https://arxiv.org/abs/2511.01107",
    ),
    "pure_planning": MethodCard(
        "pure_planning",
        "Pure Planning",
        "dijkstra",
        _uses(
            predefined_skills=True,
            abstractions=True,
            planner=True,
            shortcut_data=False,
            simulator_resets=True,
            demonstrations=False,
        ),
    ),
    "ppo": MethodCard("ppo", "PPO", "flat", _uses(
        predefined_skills=False, abstractions=False, planner=False, shortcut_data=False, simulator_resets=False,
        demonstrations=False)),
    "sac_her": MethodCard("sac_her", "SAC+HER", "future", _uses(
        predefined_skills=False, abstractions=False, planner=False, shortcut_data=False, simulator_resets=False,
        demonstrations=False)),
    # Both HRL variants run given skills until their operators' target atoms (and the masked one checks
    # preconditions), so they use the abstractions, but no planner.
    "hrl": MethodCard("hrl", "Hierarchical RL", "activations", _uses(
        predefined_skills=True, abstractions=True, planner=False, shortcut_data=False, simulator_resets=False,
        demonstrations=False)),
    "hrl_masked": MethodCard("hrl_masked", "Hierarchical RL (masked)", "masked-categorical", _uses(
        predefined_skills=True, abstractions=True, planner=False, shortcut_data=False, simulator_resets=False,
        demonstrations=False)),
    "sol": MethodCard("sol", "SOL", "shortcut-options", _uses(
        predefined_skills=True, abstractions=True, planner=True, shortcut_data=True, simulator_resets=True,
        demonstrations=False)),
    "abstract_subgoals": MethodCard("abstract_subgoals", "Abstract Subgoals", "shared-ppo", _uses(
        predefined_skills=True, abstractions=True, planner=True, shortcut_data=True, simulator_resets=True,
        demonstrations=False)),
    "abstract_her": MethodCard("abstract_her", "Abstract HER", "node-her-sac", _uses(
        predefined_skills=True, abstractions=True, planner=True, shortcut_data=True, simulator_resets=True,
        demonstrations=False)),
}


@dataclass(frozen=True)
class Track:
    """A leaderboard track: submissions are compared only within a track. ``requires`` and ``forbids``
    are ``uses`` flags that must be true / false."""

    name: str
    description: str
    requires: frozenset[str] = frozenset()
    forbids: frozenset[str] = frozenset()

    def admits(self, uses: dict[str, bool]) -> bool:
        return all(uses[f] for f in self.requires) and not any(uses[f] for f in self.forbids)


#: in order; a submission belongs to the first track that admits its ``uses``
TRACKS: tuple[Track, ...] = (
    Track(
        "demonstrations",
        "methods that learn from demonstrations (any other inputs)",
        requires=frozenset({"demonstrations"}),
    ),
    Track(
        "planning-with-skills",
        "oracle abstractions + the given skills + an abstract planner (SLAP, Pure Planning)",
        requires=frozenset({"abstractions", "predefined_skills", "planner"}),
        forbids=frozenset({"demonstrations"}),
    ),
    Track(
        "abstractions-rl",
        "oracle abstractions (as subgoals, rewards or a planner over learned policies) without "
        "planning over the given skills",
        requires=frozenset({"abstractions"}),
        forbids=frozenset({"demonstrations"}),
    ),
    Track(
        "skills-no-abstractions",
        "the given skills as actions, no abstractions and no planner (hierarchical RL)",
        requires=frozenset({"predefined_skills"}),
        forbids=frozenset({"abstractions", "planner", "shortcut_data", "demonstrations"}),
    ),
    Track(
        "no-abstractions",
        "low-level actions only: no skills, abstractions, planner or demonstrations (pure RL)",
        forbids=frozenset(
            {"predefined_skills", "abstractions", "planner", "shortcut_data", "demonstrations"}
        ),
    ),
)

#: flag -> flags it implies (a method that does not use abstractions cannot use the planner, ...)
USES_IMPLIES: dict[str, tuple[str, ...]] = {
    "planner": ("abstractions",),
    "shortcut_data": ("abstractions", "planner"),
}


def uses_violations(uses: dict[str, bool]) -> list[str]:
    """Human-readable violations of :data:`USES_IMPLIES`."""
    return [
        f"uses.{flag} requires uses.{needed}"
        for flag, needs in USES_IMPLIES.items()
        if uses.get(flag)
        for needed in needs
        if not uses.get(needed)
    ]


def derive_track(uses: dict[str, bool]) -> str | None:
    """The track of a consistent ``uses``; None if no track admits it."""
    for track in TRACKS:
        if track.admits(uses):
            return track.name
    return None


def env_id(env: str) -> str:
    from slap_bench.harness.envs import ENVS

    return ENVS[env].env_id
