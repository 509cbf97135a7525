"""Validation of submissions: the schema first, then the semantic rules against the registries.

Every :class:`Issue` names the file, the JSON path (``runs[0].episodes[3].plan_length``) and the rule.
Submitted summaries are never read. The rules (``rule`` ids in brackets):

- files: ``.json`` only, at most 32 MB, UTF-8, no duplicate keys, no NaN/Infinity [file-*, json-*];
- schema: types, required fields, no unknown keys, no coercion [schema.*];
- benchmark: known slap_bench version [benchmark-version], known env [env-known] with its registered env id
  [env-id] and sim backend [sim-backend];
- protocol: a known evaluation split (never a training split) [split-known] and version [split-version];
  task seeds equal the split's frozen list, in order [split-seeds]; ``task_seeds_sha256`` is the hash of the
  list and of the split [task-seeds-sha256]; ``split_sha256`` matches [split-sha256]; env kwargs are the
  split's [env-kwargs]; ``max_episode_steps`` is the env's [max-episode-steps]; enough episodes per task
  [episodes-per-task]; training task seeds do not overlap the eval seeds [train-test-overlap];
- method: ``uses`` is consistent (planner needs abstractions, shortcut data needs a planner)
  [uses-consistency], a declared track equals the derived one [track], a registered method declares its
  registered ``uses`` [method-card]; shortcuts or abstract plans only with the matching ``uses`` [uses-data];
- runs: unique train seeds [train-seed-unique]; a run without a train seed is the only run, trains nothing
  and has no checkpoint [training-free-run]; ``compute.train_env_steps`` is the sum over runs [compute-total];
  every run has each task seed exactly ``episodes_per_task`` times [episode-count]; the shortcut funnel is
  monotone and ``used`` counts the distinct shortcuts used [shortcut-funnel];
- episodes: ``1 <= plan_length <= max_episode_steps`` [plan-length-range], a failure counts
  ``max_episode_steps`` [plan-length-failure]; actions decode to finite ``(T, action_dim)`` float32
  [actions-decode, actions-finite] with the recorded sha256 [actions-sha256]; ``T <= max_episode_steps`` and a
  success has ``plan_length == T`` [actions-length]; ``executed_steps == T`` [executed-steps]; the abstract
  plan's steps sum to ``T`` [abstract-plan-steps]; ``restore_steps`` ascend within ``[0, T]``
  [restore-steps]; ``shortcuts_used`` lists the plan's shortcut edges
  [shortcuts-used];
- certificate (if present): bound to this content and passed [certificate].

Warnings (do not fail validation): no code commit or a dirty tree [provenance], fewer training seeds than
needed to be ranked [ranking], no certificate [certificate].
"""

from __future__ import annotations

import base64
import binascii
import hashlib
import json
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError

from slap_bench.leaderboard.loading import LoadError, content_sha256, load_json
from slap_bench.leaderboard.registry import (
    BENCHMARK_ENVS,
    KNOWN_BENCHMARK_VERSIONS,
    METHOD_CARDS,
    MIN_SEEDS_TO_RANK,
    TRAINING_SPLITS,
    derive_track,
    uses_violations,
)
from slap_bench.leaderboard.schema import Submission

MAX_ISSUES = 200


@dataclass(frozen=True)
class Issue:
    file: str
    path: str
    rule: str
    message: str
    severity: str = "error"

    def __str__(self) -> str:
        return f"{self.file}: {self.path or '<root>'}: [{self.rule}] {self.message}"


@dataclass
class Report:
    file: str
    errors: list[Issue] = field(default_factory=list)
    warnings: list[Issue] = field(default_factory=list)
    submission: Submission | None = None
    data: dict[str, Any] | None = None
    dropped: int = 0

    @property
    def valid(self) -> bool:
        return not self.errors and self.submission is not None

    def error(self, path: str, rule: str, message: str) -> None:
        if len(self.errors) >= MAX_ISSUES:
            self.dropped += 1
            return
        self.errors.append(Issue(self.file, path, rule, message))

    def warn(self, path: str, rule: str, message: str) -> None:
        self.warnings.append(Issue(self.file, path, rule, message, "warning"))


def json_path(loc: tuple[Any, ...]) -> str:
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def decode_actions_strict(text: str) -> bytes:
    return base64.b64decode(text.encode("ascii"), validate=True)


def validate_file(path: str | Path) -> Report:
    try:
        data = load_json(path)
    except LoadError as exc:
        report = Report(str(path))
        report.error("", exc.rule, exc.message)
        return report
    return validate_data(data, str(path))


def validate_data(data: dict[str, Any], file: str = "<memory>") -> Report:
    report = Report(file, data=data)
    try:
        submission = Submission.model_validate(data)
    except ValidationError as exc:
        for e in exc.errors(include_url=False, include_input=False):
            report.error(json_path(tuple(e["loc"])), f"schema.{e['type']}", e["msg"])
        return report
    report.submission = submission
    _check(submission, data, report)
    return report


def expected_env_kwargs(env: str, split_kwargs: dict[str, Any]) -> dict[str, Any]:
    from slap_bench.harness.envs import ENVS

    defaults = dict(ENVS[env].default_kwargs) if env in ENVS else {}
    # As a submission stores them: JSON has no tuples (a split's ("toys", ("duck", ...)) reads back as a list).
    return json.loads(json.dumps({**defaults, **split_kwargs}))


def _check(sub: Submission, data: dict[str, Any], rep: Report) -> None:
    from slap_bench.harness.envs import ENVS
    from slap_bench.harness.results import split_sha256
    from slap_bench.harness.splits import SPLITS, seeds_sha256

    b, p, m = sub.benchmark, sub.protocol, sub.method
    if b.version not in KNOWN_BENCHMARK_VERSIONS:
        rep.error(
            "benchmark.version",
            "benchmark-version",
            f"unknown slap_bench version {b.version!r}; known: {list(KNOWN_BENCHMARK_VERSIONS)}",
        )
    env = BENCHMARK_ENVS.get(b.env)
    if env is None:
        rep.error(
            "benchmark.env", "env-known", f"unknown env {b.env!r}; known envs: {sorted(BENCHMARK_ENVS)}"
        )
    else:
        if b.env in ENVS and b.env_id != ENVS[b.env].env_id:
            rep.error(
                "benchmark.env_id",
                "env-id",
                f"env {b.env} is registered as {ENVS[b.env].env_id!r}, got {b.env_id!r}",
            )
        if b.sim_backend != env.sim_backend:
            rep.error(
                "benchmark.sim_backend",
                "sim-backend",
                f"{b.env} is evaluated on {env.sim_backend!r}, got {b.sim_backend!r}",
            )
        splits = SPLITS.get(b.env, {})
        eval_splits = sorted(s for s in splits if s not in TRAINING_SPLITS)
        split = splits.get(p.eval_split)
        if p.eval_split in TRAINING_SPLITS:
            rep.error(
                "protocol.eval_split",
                "split-known",
                f"{p.eval_split!r} is a training split; evaluation splits: {eval_splits}",
            )
        elif split is None:
            rep.error(
                "protocol.eval_split",
                "split-known",
                f"unknown split {p.eval_split!r} for {b.env}; evaluation splits: {eval_splits}",
            )
        else:
            split_kwargs = dict(split.env_kwargs)
            kwargs = expected_env_kwargs(b.env, split_kwargs)
            if p.split_version != split.version:
                rep.error(
                    "protocol.split_version",
                    "split-version",
                    f"split {split.name} is at version {split.version}, got {p.split_version}",
                )
            if list(p.task_seeds) != list(split.task_seeds):
                rep.error(
                    "protocol.task_seeds",
                    "split-seeds",
                    f"must equal the frozen seeds of {split.name} v{split.version} "
                    f"({_brief(split.task_seeds)}), got {_brief(p.task_seeds)}",
                )
            if p.task_seeds_sha256 != split.sha256:
                rep.error(
                    "protocol.task_seeds_sha256",
                    "task-seeds-sha256",
                    f"must be the registered hash {split.sha256} of split {split.name}",
                )
            want = split_sha256(b.env, split.name, split.version, split.task_seeds, split_kwargs)
            if p.split_sha256 != want:
                rep.error("protocol.split_sha256", "split-sha256", f"must be the registered hash {want}")
            if b.env_kwargs != kwargs:
                rep.error(
                    "benchmark.env_kwargs",
                    "env-kwargs",
                    f"split {split.name} runs the env with {kwargs}, got {b.env_kwargs}",
                )
            steps = env.expected_max_episode_steps(kwargs)
            if b.max_episode_steps != steps:
                rep.error(
                    "benchmark.max_episode_steps",
                    "max-episode-steps",
                    f"{b.env} with {kwargs} has max_episode_steps={steps}, got {b.max_episode_steps}",
                )
            need = env.min_episodes_per_task.get(split.name, 1)
            if p.episodes_per_task < need:
                rep.error(
                    "protocol.episodes_per_task",
                    "episodes-per-task",
                    f"split {split.name} needs at least {need} episodes per task, got {p.episodes_per_task}",
                )
    if p.task_seeds_sha256 != seeds_sha256(p.task_seeds):
        rep.error(
            "protocol.task_seeds_sha256", "task-seeds-sha256", "is not the sha256 of protocol.task_seeds"
        )
    dup = sorted(t for t, c in Counter(p.task_seeds).items() if c > 1)
    if dup:
        rep.error("protocol.task_seeds", "split-seeds", f"duplicate task seeds {_brief(dup)}")
    overlap = sorted(set(p.task_seeds) & set(p.train_task_seeds))
    if overlap:
        rep.error(
            "protocol.train_task_seeds",
            "train-test-overlap",
            f"training tasks {_brief(overlap)} are also evaluation tasks",
        )

    uses = m.uses.model_dump()
    for violation in uses_violations(uses):
        rep.error("method.uses", "uses-consistency", violation)
    track = derive_track(uses)
    if b.track is not None and b.track != track:
        rep.error(
            "benchmark.track",
            "track",
            f"method.uses puts this submission in track {track!r}, not {b.track!r}",
        )
    card = METHOD_CARDS.get(m.name)
    if card is not None and card.uses != uses:
        diff = sorted(k for k in uses if uses[k] != card.uses[k])
        rep.error(
            "method.uses",
            "method-card",
            f"method {m.name!r} is registered with uses {card.uses}; these differ: {diff}",
        )

    _check_runs(sub, rep, env.action_dim if env is not None else None)

    if sub.certificate is not None:
        cert = sub.certificate
        if cert.content_sha256 != content_sha256(data):
            rep.error(
                "certificate.content_sha256",
                "certificate",
                "the submission changed after it was certified (content hash differs)",
            )
        if not cert.passed:
            bad = [f"runs[{e.run_index}].episodes[{e.episode_index}]" for e in cert.episodes if not e.passed]
            rep.error(
                "certificate.passed", "certificate", f"replay failed for {', '.join(bad) or 'some episodes'}"
            )
    else:
        rep.warn("certificate", "certificate", "not certified (python -m slap_bench.leaderboard certify)")
    if m.code_commit is None:
        rep.warn("method.code_commit", "provenance", "no code commit recorded")
    elif m.code_dirty:
        rep.warn("method.code_dirty", "provenance", "produced from a work tree with uncommitted changes")
    trained = [r for r in sub.runs if r.train_seed is not None]
    if trained and len(trained) < MIN_SEEDS_TO_RANK:
        rep.warn(
            "runs", "ranking", f"{len(trained)} training seed(s); {MIN_SEEDS_TO_RANK} are needed to be ranked"
        )


def _check_runs(sub: Submission, rep: Report, action_dim: int | None) -> None:
    b, p, uses = sub.benchmark, sub.protocol, sub.method.uses
    limit = b.max_episode_steps
    runs = sub.runs
    if any(r.train_seed is None for r in runs) and len(runs) != 1:
        i = next(i for i, r in enumerate(runs) if r.train_seed is None)
        rep.error(
            f"runs[{i}].train_seed",
            "training-free-run",
            "a run without a train seed (a method that does not train) must be the only run",
        )
    seen: dict[int, int] = {}
    for i, r in enumerate(runs):
        if r.train_seed is None:
            if r.train_env_steps != 0:
                rep.error(
                    f"runs[{i}].train_env_steps",
                    "training-free-run",
                    f"a run without a train seed trains nothing, got {r.train_env_steps} env steps",
                )
            if r.checkpoint_sha256 is not None:
                rep.error(
                    f"runs[{i}].checkpoint_sha256",
                    "training-free-run",
                    "a run without a train seed has no checkpoint",
                )
        elif r.train_seed in seen:
            rep.error(
                f"runs[{i}].train_seed",
                "train-seed-unique",
                f"train seed {r.train_seed} is also the seed of runs[{seen[r.train_seed]}]",
            )
        else:
            seen[r.train_seed] = i
    total = sum(r.train_env_steps for r in runs)
    if sub.compute.train_env_steps != total:
        rep.error(
            "compute.train_env_steps",
            "compute-total",
            f"must be the sum of runs[].train_env_steps ({total}), got {sub.compute.train_env_steps}",
        )

    expected = Counter({t: p.episodes_per_task for t in p.task_seeds})
    for i, r in enumerate(runs):
        rp = f"runs[{i}]"
        counts = Counter(e.task_seed for e in r.episodes)
        want = len(p.task_seeds) * p.episodes_per_task
        if len(r.episodes) != want:
            rep.error(
                f"{rp}.episodes",
                "episode-count",
                f"{len(r.episodes)} episodes, expected {len(p.task_seeds)} tasks "
                f"x {p.episodes_per_task} = {want}",
            )
        missing = sorted(t for t in expected if counts[t] < expected[t])
        extra = sorted(t for t in counts if t not in expected)
        repeated = sorted(t for t in counts if t in expected and counts[t] > expected[t])
        if missing:
            rep.error(f"{rp}.episodes", "episode-count", f"too few episodes for task seeds {_brief(missing)}")
        if extra:
            rep.error(
                f"{rp}.episodes",
                "episode-count",
                f"task seeds {_brief(extra)} are not in protocol.task_seeds",
            )
        if repeated:
            rep.error(
                f"{rp}.episodes",
                "episode-count",
                f"task seeds {_brief(repeated)} appear more than {p.episodes_per_task} time(s)",
            )
        used_ids = {sid for e in r.episodes for sid in e.shortcuts_used}
        sc = r.shortcut_counts
        if sc is not None:
            if not (sc.candidates >= sc.pruned >= sc.learned >= sc.used):
                rep.error(
                    f"{rp}.shortcut_counts",
                    "shortcut-funnel",
                    f"must satisfy candidates >= pruned >= learned >= used, got {sc.model_dump()}",
                )
            if sc.used != len(used_ids):
                rep.error(
                    f"{rp}.shortcut_counts.used",
                    "shortcut-funnel",
                    f"{len(used_ids)} distinct shortcuts are used in the episodes, got used={sc.used}",
                )
        if (sc is not None or used_ids) and not uses.shortcut_data:
            rep.error(
                f"{rp}.shortcut_counts", "uses-data", "shortcuts are reported but uses.shortcut_data is false"
            )
        for j, e in enumerate(r.episodes):
            _check_episode(e, f"{rp}.episodes[{j}]", limit, action_dim, uses.abstractions, rep)


def _check_episode(
    e: Any, ep: str, limit: int, action_dim: int | None, abstractions: bool, rep: Report
) -> None:
    if not 1 <= e.plan_length <= limit:
        rep.error(
            f"{ep}.plan_length",
            "plan-length-range",
            f"must be in [1, max_episode_steps={limit}], got {e.plan_length}",
        )
    elif not e.success and e.plan_length != limit:
        rep.error(
            f"{ep}.plan_length",
            "plan-length-failure",
            f"a failed episode counts max_episode_steps={limit}, got {e.plan_length}",
        )
    try:
        raw = decode_actions_strict(e.actions_b64)
    except (binascii.Error, ValueError, UnicodeEncodeError) as exc:
        rep.error(f"{ep}.actions_b64", "actions-decode", f"not valid base64: {exc}")
        raw = None
    if raw is not None:
        if hashlib.sha256(raw).hexdigest() != e.actions_sha256:
            rep.error(
                f"{ep}.actions_sha256", "actions-sha256", "is not the sha256 of the decoded actions_b64"
            )
        if action_dim is not None:
            if len(raw) % (4 * action_dim):
                rep.error(
                    f"{ep}.actions_b64",
                    "actions-decode",
                    f"{len(raw)} bytes is not a whole number of float32 actions of dim {action_dim}",
                )
            else:
                actions = np.frombuffer(raw, dtype="<f4").reshape(-1, action_dim)
                n = len(actions)
                if not np.isfinite(actions).all():
                    rep.error(f"{ep}.actions_b64", "actions-finite", "actions contain NaN or infinity")
                if n > limit:
                    rep.error(
                        f"{ep}.actions_b64", "actions-length", f"{n} actions exceed max_episode_steps={limit}"
                    )
                if e.success and e.plan_length != n:
                    rep.error(
                        f"{ep}.plan_length",
                        "actions-length",
                        f"a successful episode's plan_length is its number of actions ({n}), "
                        f"got {e.plan_length}",
                    )
                if e.executed_steps is not None and e.executed_steps != n:
                    rep.error(
                        f"{ep}.executed_steps",
                        "executed-steps",
                        f"must equal the number of recorded actions ({n}), got {e.executed_steps}",
                    )
                restores = list(e.restore_steps or [])
                if restores != sorted(restores) or any(r > n for r in restores):
                    rep.error(
                        f"{ep}.restore_steps",
                        "restore-steps",
                        f"must ascend within [0, {n}] (the number of recorded actions), got {_brief(restores)}",
                    )
                if e.abstract_plan and sum(s.steps for s in e.abstract_plan) != n:
                    rep.error(
                        f"{ep}.abstract_plan",
                        "abstract-plan-steps",
                        f"steps sum to {sum(s.steps for s in e.abstract_plan)}, "
                        f"but {n} actions were recorded",
                    )
    shortcut_ids = [s.shortcut_id for s in e.abstract_plan if s.shortcut and s.shortcut_id is not None]
    if list(e.shortcuts_used) != shortcut_ids:
        rep.error(
            f"{ep}.shortcuts_used",
            "shortcuts-used",
            f"must list the abstract plan's shortcut edges {shortcut_ids}, got {list(e.shortcuts_used)}",
        )
    if e.abstract_plan and not abstractions:
        rep.error(
            f"{ep}.abstract_plan", "uses-data", "an abstract plan is reported but uses.abstractions is false"
        )


def _brief(values: Any, limit: int = 8) -> str:
    values = list(values)
    shown = ", ".join(str(v) for v in values[:limit])
    return (
        f"[{shown}{', ...' if len(values) > limit else ''}] ({len(values)})"
        if len(values) > limit
        else f"[{shown}]"
    )
