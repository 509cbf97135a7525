"""Typed models of a leaderboard submission (schema version 1.0). The committed JSON Schema
(``leaderboards/schema/submission-v1.json``) is generated from them by
``python -m slap_bench.leaderboard schema``.

The models check types and shapes only (strictly: no string-to-number or int-to-bool coercion, no unknown
keys). Everything that needs the registries (splits, envs, tracks) is checked by
:mod:`slap_bench.leaderboard.validate`. A submitted ``summary`` is accepted in any form and ignored.
"""

from __future__ import annotations

import json
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from slap_bench.leaderboard import SCHEMA_VERSION

SCHEMA_ID = "urn:slap-bench:leaderboard:submission:1.0"

Sha256 = Annotated[str, Field(pattern=r"^[0-9a-f]{64}$", description="lower-case hex sha256")]
Commit = Annotated[str, Field(pattern=r"^[0-9a-f]{40}$", description="full git commit hash")]
#: names of methods, variants, presets and envs
SLUG_PATTERN = r"^[a-z0-9][a-z0-9_\-]{0,63}$"
Slug = Annotated[str, Field(pattern=SLUG_PATTERN)]
Count = Annotated[int, Field(ge=0)]
Seconds = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]


class _Model(BaseModel):
    model_config = ConfigDict(strict=True, extra="forbid")


class Uses(_Model):
    """What the method is given or uses; the track is derived from these flags."""

    predefined_skills: bool = Field(description="the env's hand-written skills (options)")
    abstractions: bool = Field(description="the oracle predicates / abstract states")
    planner: bool = Field(description="an abstract planner over the operators")
    shortcut_data: bool = Field(description="shortcut candidates and start states from the planning graph")
    simulator_resets: bool = Field(description="resets of the simulator to arbitrary saved states")
    demonstrations: bool = Field(description="demonstrations of any kind")


class MethodInfo(_Model):
    name: Slug = Field(description="method slug, e.g. slap or pure_planning")
    display_name: str | None = None
    description: str = ""
    variant: Slug = Field(description="variant of the method, e.g. ppo-shortcuts")
    preset: Slug = Field(description="named hyperparameter preset")
    preset_description: str | None = None
    code_commit: Commit | None = Field(description="commit of the code that produced the results")
    code_dirty: bool | None = Field(default=None, description="the work tree had uncommitted changes")
    code_url: str | None = None
    paper_url: str | None = None
    uses: Uses
    config: dict[str, Any] = Field(default_factory=dict, description="hyperparameters, verbatim")


class BenchmarkInfo(_Model):
    name: Literal["slap_bench"] = "slap_bench"
    version: str = Field(description="slap_bench version")
    env: Slug = Field(description="harness env name, e.g. obstacle2d")
    env_id: str = Field(description="registered gymnasium id, e.g. SlapObstacle2D-v1")
    env_kwargs: dict[str, Any] = Field(description="kwargs of the env (those of the eval split)")
    max_episode_steps: int = Field(ge=1)
    sim_backend: str = Field(description="simulator backend, e.g. pymunk or physx_cpu")
    software: dict[str, str | None] = Field(description="python and package versions")
    track: str | None = Field(default=None, description="optional; derived from method.uses and checked")


class Protocol(_Model):
    eval_split: str = Field(
        description="name of a frozen split, e.g. test (or custom, which is never ranked)"
    )
    split_version: int | None = Field(ge=1)
    split_sha256: Sha256 | None = Field(
        description="hash of the split (env, name, version, seeds, env_kwargs)"
    )
    task_seeds: list[Annotated[int, Field(ge=0)]] = Field(min_length=1)
    task_seeds_sha256: Sha256
    train_task_seeds: list[Annotated[int, Field(ge=0)]] = Field(default_factory=list)
    episodes_per_task: int = Field(ge=1)


class Hardware(_Model):
    machine: str | None = None
    processor: str | None = None
    cpu_cores: int | None = Field(default=None, ge=1)
    system: str | None = None
    gpu: str | None = None
    cpu_capability: str | None = Field(
        default=None,
        description="torch's CPU kernel set (DEFAULT, AVX2, AVX512, ...); CPU float results can differ between "
                    "processors, so bit-for-bit retraining is expected on the same processor and kernel set",
    )


class Compute(_Model):
    hardware: Hardware
    train_env_steps: Count = Field(description="env steps of training, summed over runs")
    wall_clock_s: Seconds = Field(
        description="wall clock of the whole command (train + eval, all runs); merged: summed over the sources"
    )


class ShortcutCounts(_Model):
    candidates: Count
    pruned: Count
    learned: Count
    used: Count


class AbstractStep(_Model):
    edge: str = Field(description="operator or shortcut label")
    shortcut: bool
    shortcut_id: str | None = None
    steps: Count = Field(description="env steps this edge took online")
    planned_steps: Count | None = None
    reached: bool


class GraphSize(_Model):
    nodes: Count
    edges: Count
    shortcut_edges: Count


class EpisodeRecord(_Model):
    task_seed: int = Field(ge=0)
    success: bool
    plan_length: int = Field(description="executed env steps; max_episode_steps on failure")
    planning_time_s: Seconds
    shortcuts_used: list[str]
    abstract_plan: list[AbstractStep]
    actions_sha256: Sha256 = Field(description="sha256 of the raw little-endian float32 actions")
    actions_b64: str = Field(description="base64 of the little-endian float32 actions, shape (T, action_dim)")
    executed_steps: Count | None = None
    planning_env_steps: Count | None = None
    replans: Count | None = None
    graph: GraphSize | None = None
    failure: str | None = None
    restore_steps: list[Count] | None = Field(
        default=None,
        description="step indices (ascending) before which the env was restored to its own state; replayed",
    )


class Run(_Model):
    train_seed: int | None = Field(ge=0, description="null for a method that does not train")
    checkpoint_sha256: Sha256 | None = Field(
        description="sha256 of the run's shortcut manifest (or checkpoint)"
    )
    train_env_steps: Count
    train_wall_clock_s: Seconds = 0.0
    shortcut_counts: ShortcutCounts | None = None
    train: dict[str, Any] | None = Field(default=None, description="the method's training report, verbatim")
    episodes: list[EpisodeRecord] = Field(min_length=1)
    summary: Any = Field(default=None, description="ignored; recomputed from episodes")


class MergedSource(_Model):
    """A submission that ``python -m slap_bench.leaderboard merge`` combined into this one."""

    content_sha256: Sha256 = Field(description="sha256 of the source's canonical JSON without certificate")
    train_seeds: list[Annotated[int, Field(ge=0)]] = Field(min_length=1)
    command: str | None = None
    started_utc: str | None = None
    wall_clock_s: Seconds | None = None


class Provenance(_Model):
    """What the harness recorded about the command (informational)."""

    command: str | None = None
    started_utc: str | None = None
    wall_clock_s: Seconds | None = Field(default=None, description="of the command; merged: summed over the sources")
    commit: Commit | None = None
    dirty: bool | None = None
    python: str | None = None
    versions: dict[str, str | None] = Field(default_factory=dict)
    hardware: Hardware | None = None
    merged_from: list[MergedSource] | None = Field(
        default=None, description="the submissions whose runs this one merges (training seeds made apart)"
    )


class Submitter(_Model):
    name: str | None = None
    contact: str | None = None
    affiliation: str | None = None


class CertifiedEpisode(_Model):
    run_index: Count
    episode_index: Count
    train_seed: int | None
    task_seed: int
    passed: bool
    num_actions: Count | None
    recorded_success: bool
    replayed_success: bool | None
    failed_checks: list[str]


class Certificate(_Model):
    """Result of re-executing a seeded sample of episodes (``python -m slap_bench.leaderboard certify``)."""

    version: Literal[1] = 1
    created_utc: str
    content_sha256: Sha256 = Field(
        description="sha256 of the canonical JSON of the submission without certificate"
    )
    sample_seed: int
    sample_size: Count
    population: Count
    passed: bool
    episodes: list[CertifiedEpisode]
    sim_backend: str
    software: dict[str, str | None]
    hardware: Hardware


class Submission(_Model):
    """One method on one env and one eval split: every episode of every training seed."""

    model_config = ConfigDict(strict=True, extra="forbid", title="slap_bench leaderboard submission v1")

    schema_version: Literal["1.0"] = SCHEMA_VERSION
    submission_id: str | None = None
    method: MethodInfo
    benchmark: BenchmarkInfo
    protocol: Protocol
    compute: Compute
    runs: list[Run] = Field(min_length=1)
    submitter: Submitter | None = None
    summary: Any = Field(default=None, description="ignored; the leaderboard recomputes every summary")
    provenance: Provenance | None = None
    certificate: Certificate | None = None


def json_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of :class:`Submission`."""
    schema = Submission.model_json_schema()
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "$id": SCHEMA_ID, **schema}


def json_schema_text() -> str:
    return json.dumps(json_schema(), indent=2, ensure_ascii=False) + "\n"
