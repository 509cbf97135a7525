"""Results files: one record per episode plus provenance; summaries are always recomputed from records."""

from __future__ import annotations

import base64
import datetime as dt
import hashlib
import platform
import statistics
import subprocess
import sys
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from slap_bench.planning.planner import Episode

SCHEMA = "slap_bench.results/v1"
_PACKAGES = ("slap_bench", "torch", "numpy", "gymnasium", "stable-baselines3", "pymunk", "mani-skill", "sapien")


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
        "graph": {"nodes": episode.graph_nodes, "edges": episode.graph_edges, "shortcut_edges": episode.shortcut_edges},
        "abstract_plan": [
            {"edge": s.label, "shortcut": s.is_shortcut, "shortcut_id": s.shortcut_id, "steps": s.steps,
             "planned_steps": s.planned_steps, "reached": s.reached}
            for s in episode.segments
        ],
        "shortcuts_used": episode.shortcuts_used,
        "failure": episode.failure,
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
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, check=True)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                               capture_output=True, text=True, check=True)
        return commit.stdout.strip(), bool(dirty.stdout.strip())
    except (OSError, subprocess.CalledProcessError):
        return None, None


def provenance(command: list[str], started: dt.datetime, wall_clock_s: float) -> dict[str, Any]:
    root = Path(__file__).resolve().parents[2]
    commit, dirty = git_commit(root)
    versions = {}
    for name in _PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    try:
        import os

        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cores = None
    return {
        "commit": commit,
        "dirty": dirty,
        "command": " ".join(command),
        "started_utc": started.strftime("%Y-%m-%dT%H:%M:%SZ"),
        "wall_clock_s": round(wall_clock_s, 2),
        "python": sys.version.split()[0],
        "versions": versions,
        "hardware": {"machine": platform.machine(), "processor": platform.processor() or None,
                     "cpu_cores": cores, "system": platform.system(), "gpu": None},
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
