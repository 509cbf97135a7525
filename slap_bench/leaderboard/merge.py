"""Merging submissions of the same method, preset, code and protocol that hold different training seeds.

A benchmark seed may be trained on a machine, or in a session, other than its siblings': each seed is then
its own submission, and ``python -m slap_bench.leaderboard merge`` combines them into the one entry the
leaderboard ranks. Only the runs differ: the sources must agree on everything else that the results depend
on (method and config, code commit, env, software, protocol, hardware), and each must come from a clean
commit, or the seeds of the merged entry would not be samples of one experiment. The merged file records
each source's hash, seeds and command (``provenance.merged_from``). It carries no certificate: certify it
(the replay checks every run's episodes as in any submission).
"""

from __future__ import annotations

import datetime as dt
from typing import Any

from slap_bench.harness.results import summarize
from slap_bench.leaderboard.loading import content_sha256

#: (where, key) of what every source must share; ``None`` as where means the top level
SHARED: tuple[tuple[str | None, str], ...] = (
    (None, "schema_version"), (None, "submission_id"), (None, "method"), (None, "benchmark"),
    (None, "protocol"), (None, "submitter"), ("compute", "hardware"), ("provenance", "commit"),
    ("provenance", "dirty"), ("provenance", "python"), ("provenance", "versions"), ("provenance", "hardware"),
)


class MergeError(ValueError):
    pass


def _get(data: dict[str, Any], where: str | None, key: str) -> Any:
    return (data if where is None else data.get(where) or {}).get(key)


def merge_submissions(sources: list[dict[str, Any]], names: list[str], command: str) -> dict[str, Any]:
    """One submission with the runs of all ``sources`` (valid submissions; ``names`` for messages), in
    training-seed order. Raises :class:`MergeError` naming the first field on which two sources differ."""
    if len(sources) < 2:
        raise MergeError(f"merge needs at least two submissions, got {len(sources)}")
    first, first_name = sources[0], names[0]
    method = first["method"]
    if not method.get("code_commit") or method.get("code_dirty") is not False:
        raise MergeError(f"{first_name}: method.code_commit={method.get('code_commit')!r}, "
                         f"code_dirty={method.get('code_dirty')!r}: only runs of a clean commit can be merged")
    for data, name in zip(sources[1:], names[1:], strict=True):
        for where, key in SHARED:
            if _get(data, where, key) != _get(first, where, key):
                field = key if where is None else f"{where}.{key}"
                raise MergeError(f"{name} and {first_name} differ in {field}: {_get(data, where, key)!r} "
                                 f"against {_get(first, where, key)!r}")
    runs = [run for data in sources for run in data["runs"]]
    seeds = [run["train_seed"] for run in runs]
    if None in seeds:
        raise MergeError("a run has train_seed null (a method that does not train): nothing to merge")
    repeated = sorted({s for s in seeds if seeds.count(s) > 1})
    if repeated:
        raise MergeError(f"training seeds {repeated} are in more than one source")
    runs.sort(key=lambda run: run["train_seed"])
    wall = sum(float(data["compute"]["wall_clock_s"]) for data in sources)
    merged_from = [
        {"content_sha256": content_sha256(data), "train_seeds": sorted(r["train_seed"] for r in data["runs"]),
         "command": _get(data, "provenance", "command"), "started_utc": _get(data, "provenance", "started_utc"),
         "wall_clock_s": data["compute"]["wall_clock_s"]}
        for data in sources
    ]
    merged = {k: v for k, v in first.items() if k not in ("certificate", "runs", "summary", "compute", "provenance")}
    merged["compute"] = {**first["compute"], "train_env_steps": sum(run["train_env_steps"] for run in runs),
                         "wall_clock_s": round(wall, 2)}
    merged["runs"] = runs
    merged["summary"] = summarize([e for run in runs for e in run["episodes"]])
    merged["provenance"] = {
        **(first.get("provenance") or {}),
        "command": command,
        "started_utc": dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "wall_clock_s": round(wall, 2),
        "merged_from": merged_from,
    }
    return merged
