"""Determinism certificate: re-execute a seeded sample of a submission's episodes on the CPU.

For each sampled episode: build the env from the submission's env kwargs, reset it to the task seed,
replay the recorded float32 actions (restoring the env to its own state before the steps listed in
``restore_steps``, as the planner did) and check

- ``actions-sha256``: the decoded actions hash to ``actions_sha256``;
- ``actions-decode``: they decode to whole ``(T, action_dim)`` rows;
- ``plan-length``: a success has ``plan_length == T`` (a failure ``T <= max_episode_steps``);
- ``success``: the replayed final state's ``env.evaluate()["success"]`` equals the recorded success.

The certificate (sampled episodes, pass/fail per episode and the failed checks, software versions, hardware)
is bound to the submission's content by ``content_sha256``: editing the file afterwards voids it.
"""

from __future__ import annotations

import binascii
import datetime as dt
import hashlib
import sys
from collections import Counter
from typing import Any

import numpy as np

from slap_bench.leaderboard.loading import content_sha256
from slap_bench.leaderboard.schema import Certificate, CertifiedEpisode, Hardware, Submission
from slap_bench.leaderboard.validate import decode_actions_strict
from slap_bench.machine import hardware, package_versions

DEFAULT_SAMPLE = 10
_PACKAGES = ("slap_bench", "numpy", "gymnasium", "pymunk", "torch", "mani-skill", "sapien", "pydantic")


def sample_episodes(sub: Submission, k: int, seed: int = 0) -> list[tuple[int, int]]:
    """A seeded sample of ``k`` (run index, episode index) pairs, in order; all episodes if ``k`` is 0 or
    at least their number."""
    pairs = [(i, j) for i, run in enumerate(sub.runs) for j in range(len(run.episodes))]
    if k <= 0 or k >= len(pairs):
        return pairs
    chosen = np.random.default_rng(seed).choice(len(pairs), size=k, replace=False)
    return [pairs[c] for c in sorted(chosen.tolist())]


def _software() -> dict[str, str | None]:
    return {"python": sys.version.split()[0], **package_versions(_PACKAGES)}


def replay_episode(system: Any, episode: Any, max_episode_steps: int) -> CertifiedEpisode:
    """Re-execute one episode in a fresh env of ``system`` (the caller sets the run and episode index)."""
    failed: list[str] = []
    action_dim = int(system.action_space.shape[0])
    try:
        raw = decode_actions_strict(episode.actions_b64)
    except (binascii.Error, ValueError, UnicodeEncodeError):
        raw = b"?"  # never a whole action
    if hashlib.sha256(raw).hexdigest() != episode.actions_sha256:
        failed.append("actions-sha256")
    if len(raw) % (4 * action_dim):
        failed.append("actions-decode")
        return CertifiedEpisode(
            run_index=0,
            episode_index=0,
            train_seed=None,
            task_seed=episode.task_seed,
            passed=False,
            num_actions=None,
            recorded_success=episode.success,
            replayed_success=None,
            failed_checks=failed,
        )
    actions = np.frombuffer(raw, dtype="<f4").reshape(-1, action_dim)
    n = len(actions)
    if (episode.success and episode.plan_length != n) or n > max_episode_steps:
        failed.append("plan-length")
    env = system.make_env(1)
    try:
        system.reset(env, episode.task_seed)
        restores = Counter(episode.restore_steps or [])
        for i, action in enumerate(actions[:max_episode_steps]):
            for _ in range(restores.get(i, 0)):
                system.set_state(env, system.get_state(env))
            env.step(np.array(action, dtype=np.float32)[None])
        replayed = bool(np.asarray(env.evaluate()["success"]).reshape(-1)[0])
    finally:
        close = getattr(env, "close", None)
        if close is not None:
            close()
    if replayed != episode.success:
        failed.append("success")
    return CertifiedEpisode(
        run_index=0,
        episode_index=0,
        train_seed=None,
        task_seed=episode.task_seed,
        passed=not failed,
        num_actions=n,
        recorded_success=episode.success,
        replayed_success=replayed,
        failed_checks=failed,
    )


def certify(data: dict[str, Any], sample: int = DEFAULT_SAMPLE, seed: int = 0) -> Certificate:
    """Replay a seeded sample of the submission ``data`` (a schema-valid dict) and return its certificate."""
    from slap_bench.harness.envs import ENVS

    sub = Submission.model_validate(data)
    env_name = sub.benchmark.env
    if env_name not in ENVS:
        raise KeyError(f"unknown env {env_name!r}; known envs: {sorted(ENVS)}")
    system = ENVS[env_name].system_factory(**sub.benchmark.env_kwargs)()
    limit = int(system.max_episode_steps)
    results = []
    for i, j in sample_episodes(sub, sample, seed):
        run = sub.runs[i]
        rec = replay_episode(system, run.episodes[j], limit)
        failed = list(rec.failed_checks)
        if limit != sub.benchmark.max_episode_steps:
            failed.append("max-episode-steps")
        results.append(
            rec.model_copy(
                update={
                    "run_index": i,
                    "episode_index": j,
                    "train_seed": run.train_seed,
                    "failed_checks": failed,
                    "passed": not failed,
                }
            )
        )
    from slap_bench.leaderboard.registry import BENCHMARK_ENVS

    backend = (
        BENCHMARK_ENVS[env_name].sim_backend if env_name in BENCHMARK_ENVS else sub.benchmark.sim_backend
    )
    return Certificate(
        created_utc=dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        content_sha256=content_sha256(data),
        sample_seed=seed,
        sample_size=len(results),
        population=sum(len(r.episodes) for r in sub.runs),
        passed=bool(results) and all(r.passed for r in results),
        episodes=results,
        sim_backend=backend,
        software=_software(),
        hardware=Hardware(**hardware()),
    )


def with_certificate(data: dict[str, Any], certificate: Certificate) -> dict[str, Any]:
    """``data`` with ``certificate`` set (replacing an earlier one), keys otherwise in their order."""
    out = {k: v for k, v in data.items() if k != "certificate"}
    out["certificate"] = certificate.model_dump(mode="json")
    return out
