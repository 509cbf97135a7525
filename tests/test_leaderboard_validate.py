"""Leaderboard validation on synthetic submissions built with the harness's own record functions: a valid
file passes, and each semantic rule is caught with the file, the JSON path and the rule id."""

from __future__ import annotations

import base64
import copy
import hashlib
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from slap_bench.harness.results import episode_record, make_submission, run_record
from slap_bench.harness.splits import get_split
from slap_bench.leaderboard.__main__ import main as lb_main
from slap_bench.leaderboard.loading import content_sha256
from slap_bench.leaderboard.validate import Report, json_path, validate_data, validate_file
from slap_bench.planning.planner import Episode, Segment

TEST_SEEDS = list(get_split("obstacle2d", "test").task_seeds)
PROVENANCE = {
    "commit": "a" * 40,
    "dirty": False,
    "command": "python -m slap_bench.run",
    "started_utc": "2026-01-01T00:00:00Z",
    "wall_clock_s": 12.5,
    "python": "3.11.7",
    "versions": {"slap_bench": "0.1.0", "numpy": "2.0"},
    "hardware": {"machine": "x86_64", "processor": None, "cpu_cores": 2, "system": "Linux", "gpu": None},
}


def make_episode(
    task_seed: int, n: int, success: bool = True, shortcut: str | None = None, seed: int = 0
) -> dict:
    rng = np.random.default_rng([task_seed, seed])
    actions = list(rng.uniform(-0.1, 0.1, size=(n, 3)).astype(np.float32))
    first = n // 2
    segments = [
        Segment("Pick(robot, b)", False, None, first, first, True),
        Segment(
            "SHORTCUT" if shortcut else "Place(robot, b)",
            shortcut is not None,
            shortcut,
            n - first,
            n - first,
            success,
        ),
    ]
    ep = Episode(task_seed, success, n if success else 100, n, 0.25, 40, 0, segments, actions, 8, 30, 2)
    return episode_record(ep)


def make_submission_dict(
    method: str = "slap",
    seeds: tuple[int | None, ...] = (0, 1, 2, 3, 4),
    length: Callable[[int, int], int] = lambda run, task: 30 + (task % 3),
) -> dict[str, Any]:
    runs = []
    for i, seed in enumerate(seeds):
        shortcut = "sc1" if method == "slap" else None
        records = [make_episode(t, length(i, t), shortcut=shortcut, seed=i) for t in TEST_SEEDS]
        counts = {"candidates": 20, "pruned": 7, "learned": 3, "used": 1} if method == "slap" else None
        report = {"env_steps": {"collect": 100, "prune": 1000, "train": 5000}} if seed is not None else None
        runs.append(
            run_record(
                seed,
                report,
                records,
                counts,
                hashlib.sha256(f"m{i}".encode()).hexdigest() if seed is not None else None,
            )
        )
    return make_submission(
        method={
            "name": method,
            "description": "d",
            "preset": "default",
            "preset_description": "p",
            "config": {},
        },
        env="obstacle2d",
        env_id="SlapObstacle2D-v1",
        env_kwargs={},
        max_episode_steps=100,
        split={"name": "test", "version": 1, "task_seeds": TEST_SEEDS},
        train_task_seeds=[0, 1],
        runs=runs,
        provenance=PROVENANCE,
    )


@pytest.fixture(scope="module")
def good() -> dict[str, Any]:
    return make_submission_dict()


def _rules(report: Report) -> set[tuple[str, str]]:
    return {(e.path, e.rule) for e in report.errors}


def test_synthetic_submissions_are_valid(good: dict) -> None:
    report = validate_data(good, "good.json")
    assert report.valid, [str(e) for e in report.errors]
    assert {w.rule for w in report.warnings} == {"certificate"}  # 5 seeds, clean commit: only "not certified"
    pp = validate_data(make_submission_dict("pure_planning", seeds=(None,)))
    assert pp.valid, [str(e) for e in pp.errors]


def _set(path: str, value: Any) -> Callable[[dict], None]:
    def edit(d: dict) -> None:
        *parents, last = path.replace("[", ".").replace("]", "").split(".")
        node: Any = d
        for p in parents:
            node = node[int(p)] if p.isdigit() else node[p]
        node[int(last) if last.isdigit() else last] = value

    return edit


def _retamper(path: str, n: int) -> Callable[[dict], None]:
    """Replace an episode's actions by ``n`` zero actions with a correct sha256."""

    def edit(d: dict) -> None:
        r, e = (int(x) for x in path.split(","))
        raw = np.zeros((n, 3), "<f4").tobytes()
        d["runs"][r]["episodes"][e]["actions_b64"] = base64.b64encode(raw).decode()
        d["runs"][r]["episodes"][e]["actions_sha256"] = hashlib.sha256(raw).hexdigest()

    return edit


def _drop_episode(d: dict) -> None:
    d["runs"][1]["episodes"].pop(3)


def _duplicate_episode(d: dict) -> None:
    d["runs"][1]["episodes"][3] = copy.deepcopy(d["runs"][1]["episodes"][4])


def _fail_episode(d: dict) -> None:
    e = d["runs"][0]["episodes"][2]
    e["success"] = False  # plan_length stays at the executed steps instead of the step limit


def _uses(**flags: bool) -> Callable[[dict], None]:
    def edit(d: dict) -> None:
        d["method"]["uses"].update(flags)

    return edit


def _drop_summary(d: dict) -> None:
    d["summary"] = {"success_rate": 1.0, "plan_length_mean": 1.0}  # a lie; must be ignored


CASES = [
    ("benchmark version", _set("benchmark.version", "9.9"), "benchmark.version", "benchmark-version"),
    ("unknown env", _set("benchmark.env", "mars"), "benchmark.env", "env-known"),
    ("env id", _set("benchmark.env_id", "Other-v0"), "benchmark.env_id", "env-id"),
    ("sim backend", _set("benchmark.sim_backend", "physx_cuda"), "benchmark.sim_backend", "sim-backend"),
    ("custom split", _set("protocol.eval_split", "custom"), "protocol.eval_split", "split-known"),
    ("training split", _set("protocol.eval_split", "train"), "protocol.eval_split", "split-known"),
    ("split version", _set("protocol.split_version", 2), "protocol.split_version", "split-version"),
    ("split seeds", _set("protocol.task_seeds", TEST_SEEDS[::-1]), "protocol.task_seeds", "split-seeds"),
    (
        "seeds hash",
        _set("protocol.task_seeds_sha256", "0" * 64),
        "protocol.task_seeds_sha256",
        "task-seeds-sha256",
    ),
    ("split hash", _set("protocol.split_sha256", "0" * 64), "protocol.split_sha256", "split-sha256"),
    ("env kwargs", _set("benchmark.env_kwargs", {"num_obstacles": 2}), "benchmark.env_kwargs", "env-kwargs"),
    (
        "max steps",
        _set("benchmark.max_episode_steps", 200),
        "benchmark.max_episode_steps",
        "max-episode-steps",
    ),
    (
        "train/test overlap",
        _set("protocol.train_task_seeds", [0, 10003]),
        "protocol.train_task_seeds",
        "train-test-overlap",
    ),
    ("duplicate train seed", _set("runs[3].train_seed", 1), "runs[3].train_seed", "train-seed-unique"),
    ("compute total", _set("compute.train_env_steps", 7), "compute.train_env_steps", "compute-total"),
    ("missing episode", _drop_episode, "runs[1].episodes", "episode-count"),
    ("repeated episode", _duplicate_episode, "runs[1].episodes", "episode-count"),
    (
        "plan length zero",
        _set("runs[0].episodes[3].plan_length", 0),
        "runs[0].episodes[3].plan_length",
        "plan-length-range",
    ),
    (
        "plan length > max",
        _set("runs[0].episodes[3].plan_length", 101),
        "runs[0].episodes[3].plan_length",
        "plan-length-range",
    ),
    ("failure not max", _fail_episode, "runs[0].episodes[2].plan_length", "plan-length-failure"),
    (
        "plan length edited",
        _set("runs[2].episodes[5].plan_length", 29),
        "runs[2].episodes[5].plan_length",
        "actions-length",
    ),
    (
        "actions hash",
        _set("runs[0].episodes[1].actions_sha256", "f" * 64),
        "runs[0].episodes[1].actions_sha256",
        "actions-sha256",
    ),
    (
        "actions not base64",
        _set("runs[0].episodes[1].actions_b64", "@@@"),
        "runs[0].episodes[1].actions_b64",
        "actions-decode",
    ),
    (
        "actions wrong dim",
        _set("runs[0].episodes[1].actions_b64", "AAAA"),
        "runs[0].episodes[1].actions_b64",
        "actions-decode",
    ),
    ("actions count", _retamper("0,4", 5), "runs[0].episodes[4].plan_length", "actions-length"),
    (
        "executed steps",
        _set("runs[0].episodes[6].executed_steps", 3),
        "runs[0].episodes[6].executed_steps",
        "executed-steps",
    ),
    (
        "abstract plan steps",
        _set("runs[0].episodes[6].abstract_plan[0].steps", 1),
        "runs[0].episodes[6].abstract_plan",
        "abstract-plan-steps",
    ),
    (
        "restores out of order",
        _set("runs[0].episodes[6].restore_steps", [5, 0]),
        "runs[0].episodes[6].restore_steps",
        "restore-steps",
    ),
    (
        "restore after the last action",
        _set("runs[0].episodes[6].restore_steps", [0, 10_000]),
        "runs[0].episodes[6].restore_steps",
        "restore-steps",
    ),
    (
        "shortcuts used",
        _set("runs[0].episodes[0].shortcuts_used", []),
        "runs[0].episodes[0].shortcuts_used",
        "shortcuts-used",
    ),
    (
        "funnel order",
        _set("runs[0].shortcut_counts.learned", 9),
        "runs[0].shortcut_counts",
        "shortcut-funnel",
    ),
    (
        "funnel used",
        _set("runs[0].shortcut_counts.used", 0),
        "runs[0].shortcut_counts.used",
        "shortcut-funnel",
    ),
    ("planner without abstractions", _uses(abstractions=False), "method.uses", "uses-consistency"),
    ("shortcut data without planner", _uses(planner=False), "method.uses", "uses-consistency"),
    ("registered method's uses", _uses(demonstrations=True), "method.uses", "method-card"),
    ("shortcuts without shortcut data", _uses(shortcut_data=False), "runs[0].shortcut_counts", "uses-data"),
    ("declared track", _set("benchmark.track", "no-abstractions"), "benchmark.track", "track"),
]


@pytest.mark.parametrize(("name", "edit", "path", "rule"), CASES, ids=[c[0] for c in CASES])
def test_each_rule_is_caught_with_path_and_rule(
    good: dict, name: str, edit: Callable, path: str, rule: str
) -> None:
    bad = copy.deepcopy(good)
    edit(bad)
    report = validate_data(bad, "bad.json")
    assert not report.valid
    assert (path, rule) in _rules(report), [str(e) for e in report.errors]
    assert all(str(e).startswith("bad.json: ") for e in report.errors)


def test_submitted_summaries_are_ignored(good: dict) -> None:
    bad = copy.deepcopy(good)
    _drop_summary(bad)
    bad["runs"][0]["summary"] = "anything"
    assert validate_data(bad).valid


def test_training_free_run_rules() -> None:
    pp = make_submission_dict("pure_planning", seeds=(None,))
    two = make_submission_dict("pure_planning", seeds=(None, 3))
    assert ("runs[0].train_seed", "training-free-run") in _rules(validate_data(two))
    steps = copy.deepcopy(pp)
    steps["runs"][0]["train_env_steps"] = 5
    steps["compute"]["train_env_steps"] = 5
    assert ("runs[0].train_env_steps", "training-free-run") in _rules(validate_data(steps))


def test_schema_errors_name_the_json_path(good: dict) -> None:
    bad = copy.deepcopy(good)
    bad["runs"][0]["episodes"][3]["plan_length"] = "30"  # no coercion
    bad["runs"][1]["episodes"][0]["success"] = 1
    bad["method"]["name"] = "Not A Slug"
    bad["runs"][2]["episodes"][1]["surprise"] = True
    del bad["protocol"]["task_seeds_sha256"]
    rules = _rules(validate_data(bad))
    assert ("runs[0].episodes[3].plan_length", "schema.int_type") in rules
    assert ("runs[1].episodes[0].success", "schema.bool_type") in rules
    assert ("method.name", "schema.string_pattern_mismatch") in rules
    assert ("runs[2].episodes[1].surprise", "schema.extra_forbidden") in rules
    assert ("protocol.task_seeds_sha256", "schema.missing") in rules
    assert json_path(("runs", 0, "episodes", 3, "plan_length")) == "runs[0].episodes[3].plan_length"


def test_too_few_seeds_warns_but_is_valid() -> None:
    report = validate_data(make_submission_dict(seeds=(0, 1)))
    assert report.valid and "ranking" in {w.rule for w in report.warnings}


def test_certificate_is_bound_to_the_content(good: dict) -> None:
    cert = {
        "version": 1,
        "created_utc": "2026-01-01T00:00:00Z",
        "content_sha256": content_sha256(good),
        "sample_seed": 0,
        "sample_size": 0,
        "population": 50,
        "passed": True,
        "episodes": [],
        "sim_backend": "pymunk",
        "software": {},
        "hardware": {},
    }
    certified = {**copy.deepcopy(good), "certificate": cert}
    assert validate_data(certified).valid
    certified["runs"][0]["episodes"][0]["planning_time_s"] = 0.01
    assert ("certificate.content_sha256", "certificate") in _rules(validate_data(certified))


def test_file_rules(tmp_path: Path, good: dict) -> None:
    dup = tmp_path / "dup.json"
    dup.write_text('{"a": 1, "a": 2}')
    nan = tmp_path / "nan.json"
    nan.write_text(json.dumps(good).replace('"planning_time_s": 0.25', '"planning_time_s": NaN', 1))
    pickle = tmp_path / "sub.pkl"
    pickle.write_bytes(b"\x80\x04K\x01.")
    array = tmp_path / "list.json"
    array.write_text("[]")
    for path, rule in [
        (dup, "json-duplicate-key"),
        (nan, "json-number"),
        (pickle, "file-type"),
        (array, "json-syntax"),
        (tmp_path / "none.json", "file-missing"),
    ]:
        report = validate_file(path)
        assert [e.rule for e in report.errors] == [rule], (path, report.errors)


def test_size_limit(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from slap_bench.leaderboard import loading

    path = tmp_path / "big.json"
    path.write_text('{"x": "' + "a" * 2000 + '"}')
    monkeypatch.setattr(loading, "MAX_BYTES", 1000)
    assert [e.rule for e in validate_file(path).errors] == ["file-size"]


def test_validate_cli_exit_codes(tmp_path: Path, good: dict, capsys: pytest.CaptureFixture) -> None:
    ok = tmp_path / "ok.json"
    ok.write_text(json.dumps(good))
    bad_data = copy.deepcopy(good)
    bad_data["runs"][0]["episodes"][3]["plan_length"] = 0
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(bad_data))
    assert lb_main(["validate", str(ok)]) == 0
    assert (
        "valid (slap, obstacle2d/test, 5 run(s), 50 episodes, track planning-with-skills)"
        in capsys.readouterr().out
    )
    assert lb_main(["validate", str(ok), str(bad)]) == 2
    out = capsys.readouterr().out
    assert f"{bad}: runs[0].episodes[3].plan_length: [plan-length-range]" in out
    assert f"{bad}: runs[0].episodes[3].plan_length: [actions-length]" in out
    assert f"{bad}: INVALID (2 error(s))" in out


def test_split_kwargs_compare_as_json() -> None:
    # A split may hold tuples (e.g. a toy list); a submission holds what JSON reads back: lists.
    from slap_bench.leaderboard.validate import expected_env_kwargs

    assert expected_env_kwargs("no_such_env", {"toys": ("duck", "bear"), "n": 2}) == {"toys": ["duck", "bear"], "n": 2}
