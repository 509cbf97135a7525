"""Conversion of ``slap_bench.results/v1`` files (written before the leaderboard schema) to submissions."""

from __future__ import annotations

from typing import Any

from slap_bench.harness.results import LEGACY_SCHEMA, make_submission, run_record


class ConversionError(ValueError):
    pass


def _get(obj: Any, key: str, where: str) -> Any:
    if not isinstance(obj, dict) or key not in obj:
        raise ConversionError(f"{where}.{key} is missing")
    return obj[key]


def convert_legacy(old: dict[str, Any]) -> dict[str, Any]:
    """The submission equivalent of a legacy results file. The run's checkpoint hash is unknown (null)."""
    if old.get("schema") != LEGACY_SCHEMA:
        raise ConversionError(f"not a {LEGACY_SCHEMA} file (schema: {old.get('schema')!r})")
    method, bench, proto = _get(old, "method", ""), _get(old, "benchmark", ""), _get(old, "protocol", "")
    runs_in = _get(old, "runs", "")
    if not isinstance(runs_in, list):
        raise ConversionError("runs must be a list")
    runs = []
    for i, r in enumerate(runs_in):
        episodes = _get(r, "episodes", f"runs[{i}]")
        report = r.get("train") or None
        runs.append(run_record(r.get("train_seed"), report, episodes, r.get("shortcut_counts"), None))
    return make_submission(
        method={k: method.get(k) for k in ("name", "description", "preset", "preset_description", "config")},
        env=_get(bench, "env", "benchmark"),
        env_id=_get(bench, "env_id", "benchmark"),
        env_kwargs=bench.get("env_kwargs") or {},
        max_episode_steps=_get(bench, "max_episode_steps", "benchmark"),
        split={
            "name": _get(proto, "split", "protocol"),
            "version": proto.get("split_version"),
            "task_seeds": _get(proto, "task_seeds", "protocol"),
        },
        train_task_seeds=proto.get("train_task_seeds") or [],
        runs=runs,
        provenance=old.get("provenance") or {},
        episodes_per_task=proto.get("episodes_per_task", 1),
    )
