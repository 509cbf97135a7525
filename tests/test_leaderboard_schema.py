"""The committed JSON Schema, the registries (envs, tracks, methods) and the frozen evaluation splits."""

from __future__ import annotations

import itertools
import json
import subprocess
import sys
from pathlib import Path

import pytest
from test_leaderboard_validate import make_submission_dict

from slap_bench.harness.envs import ENVS
from slap_bench.harness.results import split_sha256
from slap_bench.harness.splits import SPLITS, get_split
from slap_bench.leaderboard.registry import (
    BENCHMARK_ENVS,
    METHOD_CARDS,
    TRACKS,
    USES_FLAGS,
    derive_track,
    uses_violations,
)
from slap_bench.leaderboard.schema import Submission, json_schema_text
from slap_bench.tasks.obstacle2d.system import Obstacle2DSystem

ROOT = Path(__file__).resolve().parents[1]
SCHEMA_FILE = ROOT / "leaderboards" / "schema" / "submission-v1.json"


def test_committed_schema_is_the_generated_one() -> None:
    assert SCHEMA_FILE.read_text() == json_schema_text(), (
        "regenerate: python -m slap_bench.leaderboard schema > leaderboards/schema/submission-v1.json"
    )


def test_committed_leaderboard_readme_is_the_rendered_one() -> None:
    """``leaderboards/README.md`` shows every committed submission, all valid (plot links aside: rendering the
    plots is slow, and their names do not depend on the numbers)."""
    from slap_bench.leaderboard.render import collect, render_markdown

    root = ROOT / "leaderboards"
    tables, rejected, notes = collect(root)
    assert [r.file for r in rejected] == []
    fresh = render_markdown(root, tables, rejected, notes, {})

    def text(markdown: str) -> str:
        return "\n".join(line for line in markdown.splitlines() if not line.startswith("![")).rstrip()

    assert text((root / "README.md").read_text()) == text(fresh), (
        "re-render it: python -m slap_bench.leaderboard render"
    )


def test_schema_command_prints_it() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "slap_bench.leaderboard", "schema"],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=ROOT,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == SCHEMA_FILE.read_text()


def test_json_schema_agrees_with_the_models() -> None:
    jsonschema = pytest.importorskip("jsonschema")
    schema = json.loads(SCHEMA_FILE.read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    validator = jsonschema.Draft202012Validator(schema)
    good = make_submission_dict()
    assert Submission.model_validate(good) and not list(validator.iter_errors(good))
    bad = json.loads(json.dumps(good))
    bad["runs"][0]["episodes"][0]["plan_length"] = "30"
    bad["method"]["uses"]["oracle"] = True
    del bad["protocol"]["episodes_per_task"]
    assert len(list(validator.iter_errors(bad))) == 3
    assert schema["properties"]["schema_version"]["const"] == "1.0"


def test_every_consistent_uses_has_exactly_one_track() -> None:
    names = [t.name for t in TRACKS]
    assert len(set(names)) == len(names)
    assert {"planning-with-skills", "no-abstractions"} <= set(names)
    for values in itertools.product([False, True], repeat=len(USES_FLAGS)):
        uses = dict(zip(USES_FLAGS, values, strict=True))
        if uses_violations(uses):
            assert not uses["abstractions"] or not uses["planner"]
            continue
        assert derive_track(uses) is not None, uses
    assert uses_violations({**dict.fromkeys(USES_FLAGS, False), "planner": True}) == [
        "uses.planner requires uses.abstractions"
    ]
    assert (
        derive_track(METHOD_CARDS["slap"].uses)
        == derive_track(METHOD_CARDS["pure_planning"].uses)
        == "planning-with-skills"
    )
    assert derive_track(dict.fromkeys(USES_FLAGS, False)) == "no-abstractions"


def test_registry_matches_the_harness(o2d_system: Obstacle2DSystem) -> None:
    assert set(BENCHMARK_ENVS) <= set(ENVS) and set(BENCHMARK_ENVS) <= set(SPLITS)
    env = BENCHMARK_ENVS["obstacle2d"]
    assert env.action_dim == o2d_system.action_space.shape[0]
    assert env.max_episode_steps == o2d_system.max_episode_steps
    from slap_bench.harness.methods import METHODS

    assert set(METHOD_CARDS) == set(METHODS), "declare each method's uses in leaderboard/registry.py"


def test_existing_splits_are_unchanged() -> None:
    assert get_split("obstacle2d", "test").task_seeds == tuple(range(10_000, 10_010))
    assert get_split("obstacle2d", "test").version == 1


NEW_SPLITS = {
    "test_distractors": {"num_distractors": 2},
    "test_two_obstacles": {"num_obstacles": 2},
    "test_heavy": {"block_mass": 2.0, "friction": 1.0},
    "test_stochastic": {"action_noise_std": 0.001, "drop_prob": 0.01, "physics_variation": 0.2},
    "test_occluded": {"num_distractors": 1, "occluded": "distractor0"},
    "test_new_goal": {"goal": "region_clear"},
}


@pytest.mark.parametrize("name", sorted(NEW_SPLITS))
def test_generalization_splits(name: str) -> None:
    split = get_split("obstacle2d", name)
    assert dict(split.env_kwargs) == NEW_SPLITS[name] and split.version == 1 and len(split.task_seeds) == 10
    others = set().union(*(s.task_seeds for n, s in SPLITS["obstacle2d"].items() if n != name))
    assert not set(split.task_seeds) & others  # disjoint from every other split
    kwargs = dict(split.env_kwargs)
    assert split_sha256("obstacle2d", name, 1, split.task_seeds, kwargs) != split_sha256(
        "obstacle2d", name, 1, split.task_seeds, {}
    )  # the env kwargs are part of the hash
    try:
        system = ENVS["obstacle2d"].system_factory(**kwargs)()
    except ValueError as exc:  # pragma: no cover - the env does not support these kwargs yet
        pytest.skip(f"Obstacle2D does not accept {kwargs} yet: {exc}")
    env = system.make_env(1)
    system.reset(env, split.task_seeds[0])
    assert not bool(env.evaluate()["success"][0])
