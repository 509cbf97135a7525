"""Results files: one record per episode plus provenance; summaries are always recomputed from records.

A results file is a leaderboard submission (``schema_version`` 1.0, models in
:mod:`slap_bench.leaderboard.schema`): :func:`make_submission` assembles it from the run's records. Files of
the earlier ``slap_bench.results/v1`` format convert with ``python -m slap_bench.leaderboard convert``.
"""

from __future__ import annotations

import base64
import datetime as dt
import hashlib
import json
import statistics
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np

from slap_bench.harness.splits import seeds_sha256
from slap_bench.leaderboard.registry import BENCHMARK_ENVS, METHOD_CARDS, MethodCard
from slap_bench.machine import hardware, package_versions
from slap_bench.planning.planner import Episode

LEGACY_SCHEMA = "slap_bench.results/v1"  # the format before leaderboard submissions (convertible)
SUBMISSION_SCHEMA_VERSION = "1.0"
_PACKAGES = (
    "slap_bench", "torch", "numpy", "gymnasium", "stable-baselines3", "pymunk", "mani-skill", "sapien",
)


def encode_actions(actions: list[np.ndarray]) -> tuple[str, str]:
    """Exact actions as base64 of little-endian float32 ``(T, action_dim)``, and their sha256."""
    array = np.asarray(actions, dtype="<f4").reshape(len(actions), -1) if actions else np.zeros((0, 0), "<f4")
    raw = array.tobytes()
    return base64.b64encode(raw).decode(), hashlib.sha256(raw).hexdigest()


def decode_actions(text: str, action_dim: int) -> np.ndarray:
    return np.frombuffer(base64.b64decode(text), dtype="<f4").reshape(-1, action_dim)


def episode_record(episode: Episode) -> dict[str, Any]:
    actions_b64, actions_sha = encode_actions(episode.actions)
    return {
        "task_seed": episode.task_seed,
        "success": episode.success,
        "plan_length": episode.plan_length,
        "executed_steps": episode.executed_steps,
        "planning_time_s": round(episode.planning_time_s, 4),
        "planning_env_steps": episode.planning_env_steps,
        "replans": episode.replans,
        "graph": {"nodes": episode.graph_nodes, "edges": episode.graph_edges,
                  "shortcut_edges": episode.shortcut_edges},
        "abstract_plan": [
            {"edge": s.label, "shortcut": s.is_shortcut, "shortcut_id": s.shortcut_id, "steps": s.steps,
             "planned_steps": s.planned_steps, "reached": s.reached}
            for s in episode.segments
        ],
        "shortcuts_used": episode.shortcuts_used,
        "failure": episode.failure,
        **({"restore_steps": list(episode.restore_steps)} if episode.restore_steps else {}),
        "actions_sha256": actions_sha,
        "actions_b64": actions_b64,
    }


def summarize(episodes: list[dict[str, Any]]) -> dict[str, Any]:
    """Success rate, plan length (mean, std, min, max) and planning time over episode records."""
    if not episodes:
        return {"episodes": 0}
    lengths = [e["plan_length"] for e in episodes]
    times = [e["planning_time_s"] for e in episodes]
    return {
        "episodes": len(episodes),
        "success_rate": sum(e["success"] for e in episodes) / len(episodes),
        "plan_length_mean": statistics.fmean(lengths),
        "plan_length_std": statistics.pstdev(lengths),
        "plan_length_min": min(lengths),
        "plan_length_max": max(lengths),
        "planning_time_s_mean": statistics.fmean(times),
        "episodes_using_shortcuts": sum(bool(e["shortcuts_used"]) for e in episodes),
    }


def git_commit(root: Path) -> tuple[str | None, bool | None]:
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True,
                                check=True)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                               capture_output=True, text=True, check=True)
        return commit.stdout.strip(), bool(dirty.stdout.strip())
    except (OSError, subprocess.CalledProcessError):
        return None, None


def code_state() -> tuple[str | None, bool | None]:
    """(commit, dirty) of the code checkout, read when a run starts (the code it runs with)."""
    return git_commit(Path(__file__).resolve().parents[2])


def provenance(
    command: list[str], started: dt.datetime, wall_clock_s: float,
    code: tuple[str | None, bool | None] | None = None,
) -> dict[str, Any]:
    commit, dirty = code if code is not None else code_state()
    return {
        "commit": commit,
        "dirty": dirty,
        "command": " ".join(command),
        "started_utc": started.strftime("%Y-%m-%dT%H:%M:%SZ"),
        "wall_clock_s": round(wall_clock_s, 2),
        "python": sys.version.split()[0],
        "versions": package_versions(_PACKAGES),
        "hardware": hardware(),
    }


def next_free_path(path: Path) -> Path:
    """``path`` if it does not exist, else ``stem.1.json``, ``stem.2.json``, ... (never overwrite)."""
    if not path.exists():
        return path
    for i in range(1, 10_000):
        candidate = path.with_name(f"{path.stem}.{i}{path.suffix}")
        if not candidate.exists():
            return candidate
    raise FileExistsError(f"too many results files next to {path}")


# ---- leaderboard submissions ------------------------------------------------------------------------------
def split_sha256(env: str, name: str, version: int, task_seeds: list[int] | tuple[int, ...],
                 env_kwargs: dict[str, Any]) -> str:
    """Hash of a split's identity: env, name, version, seeds (in order) and env kwargs."""
    payload = {"env": env, "name": name, "version": version, "task_seeds": [int(t) for t in task_seeds],
               "env_kwargs": {k: env_kwargs[k] for k in sorted(env_kwargs)}}
    return hashlib.sha256(json.dumps(payload, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def train_env_steps(report: dict[str, Any] | None) -> int:
    """Env steps of a training report (``env_steps`` is an int or a per-stage dict); 0 if none."""
    steps = (report or {}).get("env_steps", 0)
    return int(sum(steps.values())) if isinstance(steps, dict) else int(steps or 0)


def train_wall_clock_s(report: dict[str, Any] | None) -> float:
    clock = (report or {}).get("wall_clock_s", 0.0)
    return round(float(sum(clock.values())) if isinstance(clock, dict) else float(clock or 0.0), 2)


def checkpoint_sha256(manifest: Path | None) -> str | None:
    """sha256 of a run's checkpoint manifest (it lists every policy's sha256), None if there is none."""
    if manifest is None or not manifest.is_file():
        return None
    return hashlib.sha256(manifest.read_bytes()).hexdigest()


def run_record(train_seed: int | None, report: dict[str, Any] | None, records: list[dict[str, Any]],
               shortcut_counts: dict[str, int] | None, checkpoint: str | None) -> dict[str, Any]:
    return {
        "train_seed": train_seed,
        "checkpoint_sha256": checkpoint,
        "train_env_steps": train_env_steps(report),
        "train_wall_clock_s": train_wall_clock_s(report),
        "shortcut_counts": shortcut_counts,
        "train": report,
        "episodes": records,
        "summary": summarize(records),
    }


def make_submission(
    *,
    method: dict[str, Any],
    env: str,
    env_id: str,
    env_kwargs: dict[str, Any],
    max_episode_steps: int,
    split: dict[str, Any],
    train_task_seeds: list[int],
    runs: list[dict[str, Any]],
    provenance: dict[str, Any],
    episodes_per_task: int = 1,
    card: MethodCard | None = None,
) -> dict[str, Any]:
    """A leaderboard submission (schema 1.0) of one method on one env and eval split.

    ``method``: name, description, preset, preset_description, config. ``split``: name, version (None for
    custom seeds) and task_seeds. Track metadata (uses, variant, sim backend) comes from ``card`` (a method
    of your own) or :mod:`slap_bench.leaderboard.registry`; a method or env with neither gets nulls there,
    which the schema rejects, so the file is kept but is not a valid submission until they are filled in.
    """
    card = card if card is not None else METHOD_CARDS.get(method["name"])
    bench_env = BENCHMARK_ENVS.get(env)
    if card is not None and not card.uses["abstractions"]:
        # a method without abstractions has no abstract plan: its episode is one stretch of its own policy
        runs = [{**r, "episodes": [{**e, "abstract_plan": []} for e in r["episodes"]]} for r in runs]
    versions = dict(provenance.get("versions") or {})
    task_seeds = list(split["task_seeds"])
    return {
        "schema_version": SUBMISSION_SCHEMA_VERSION,
        "method": {
            "name": method["name"],
            "display_name": card.display_name if card else None,
            "description": method.get("description", ""),
            "variant": card.variant if card else "default",
            "preset": method["preset"],
            "preset_description": method.get("preset_description"),
            "code_commit": provenance.get("commit"),
            "code_dirty": provenance.get("dirty"),
            "paper_url": card.paper_url if card else None,
            "uses": dict(card.uses) if card else None,
            "config": method.get("config", {}),
        },
        "benchmark": {
            "name": "slap_bench",
            "version": versions.get("slap_bench"),
            "env": env,
            "env_id": env_id,
            "env_kwargs": dict(env_kwargs),
            "max_episode_steps": max_episode_steps,
            "sim_backend": bench_env.sim_backend if bench_env else None,
            "software": {"python": provenance.get("python"), **versions},
        },
        "protocol": {
            "eval_split": split["name"],
            "split_version": split["version"],
            "split_sha256": (split_sha256(env, split["name"], split["version"], task_seeds, env_kwargs)
                             if split["version"] is not None else None),
            "task_seeds": task_seeds,
            "task_seeds_sha256": seeds_sha256(task_seeds),
            "train_task_seeds": list(train_task_seeds),
            "episodes_per_task": episodes_per_task,
        },
        "compute": {
            "hardware": provenance.get("hardware") or {},
            "train_env_steps": sum(r["train_env_steps"] for r in runs),
            "wall_clock_s": provenance.get("wall_clock_s", 0.0),
        },
        "runs": runs,
        "summary": summarize([e for r in runs for e in r["episodes"]]),
        "provenance": provenance,
    }
