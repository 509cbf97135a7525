"""Compare two leaderboard entries of one env and split, training seed by training seed.

    python scripts/compare_entries.py OLD.json NEW.json [--out measurements/F.json]

For each training seed of either entry: the mean plan length (over all episodes, as the leaderboard counts it),
successes, episodes using a shortcut, shortcut counts, training env steps and wall clock, the abstract routes
(edge names without their arguments, and ``shortcut`` for every learned edge) with how many test tasks take
each, and each task's plan length. For a seed in both entries, also whether its learned policies are the same
(each shortcut's ``policy_sha256`` in the training report; the run's ``checkpoint_sha256`` hashes a manifest
that also records training wall clock, so it differs between two trainings of the same weights) and how many
of its episodes have the same actions (``actions_sha256``) and the same plan length in both. Both entries are
read as untrusted JSON (nothing is unpickled) and must be of the same env and test tasks. Prints the
comparison as JSON, or writes it to ``--out`` (a new file; never overwritten).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from pathlib import Path
from typing import Any

from slap_bench.harness.results import summarize
from slap_bench.io import atomic_write_json
from slap_bench.leaderboard.loading import LoadError, load_json


def route(episode: dict[str, Any]) -> str:
    """``'Reach -> shortcut -> PlaceTarget'``: the abstract plan's edges without their arguments."""
    return " -> ".join("shortcut" if s["shortcut"] else s["edge"].split("(")[0] for s in episode["abstract_plan"])


def seed_summary(run: dict[str, Any]) -> dict[str, Any]:
    """One training seed's figures, from one ``runs[i]`` of an entry."""
    episodes = run["episodes"]
    summary = summarize(episodes)  # the harness's own figures, recomputed (an entry's run summary is ignored)
    return {
        "train_seed": run["train_seed"],
        "mean_plan_length": round(summary["plan_length_mean"], 2) if episodes else None,
        "successes": sum(bool(e["success"]) for e in episodes),
        "episodes": summary["episodes"],
        "episodes_using_shortcuts": summary.get("episodes_using_shortcuts", 0),
        "shortcut_counts": run.get("shortcut_counts"),
        "train_env_steps": run.get("train_env_steps"),
        "train_wall_clock_s": run.get("train_wall_clock_s"),
        "routes": dict(Counter(route(e) for e in episodes).most_common()),
        "plan_lengths": {str(e["task_seed"]): e["plan_length"] for e in episodes},
    }


def policy_sha256s(run: dict[str, Any]) -> dict[str, str]:
    """``{shortcut id: policy sha256}`` from a run's training report; empty for a method without policies."""
    shortcuts = (run.get("train") or {}).get("shortcuts") or []
    return {s["id"]: s["policy_sha256"] for s in shortcuts if s.get("policy_sha256")}


def _entry_header(entry: dict[str, Any]) -> dict[str, Any]:
    prov = entry.get("provenance", {})
    return {"method": entry["method"]["name"], "preset": entry["method"].get("preset"),
            "commit": prov.get("commit"), "dirty": prov.get("dirty"), "command": prov.get("command"),
            "mean_plan_length": entry.get("summary", {}).get("plan_length_mean")}


def compare(old: dict[str, Any], new: dict[str, Any]) -> dict[str, Any]:
    """The comparison of two entries; raises ``ValueError`` when they are not of one env and task list."""
    for key, get in (("env", lambda e: e["benchmark"]["env"]), ("test tasks", lambda e: e["protocol"]["task_seeds"])):
        if get(old) != get(new):
            raise ValueError(f"the entries differ in {key}: {get(old)!r} against {get(new)!r}")
    old_runs = {r["train_seed"]: r for r in old["runs"]}
    new_runs = {r["train_seed"]: r for r in new["runs"]}
    per_seed = []
    # Methods that do not train (Pure Planning) have one run with train_seed None.
    for seed in sorted(old_runs.keys() | new_runs.keys(), key=lambda s: -1 if s is None else s):
        row: dict[str, Any] = {"train_seed": seed}
        for side, runs in (("old", old_runs), ("new", new_runs)):
            if seed in runs:
                row[side] = {k: v for k, v in seed_summary(runs[seed]).items() if k != "train_seed"}
        if seed in old_runs and seed in new_runs:
            before = {e["task_seed"]: e for e in old_runs[seed]["episodes"]}
            pairs = [(before[e["task_seed"]], e) for e in new_runs[seed]["episodes"] if e["task_seed"] in before]
            policies = policy_sha256s(old_runs[seed]), policy_sha256s(new_runs[seed])
            row["same_policies"] = policies[0] == policies[1] if any(policies) else None
            row["same_actions"] = sum(a["actions_sha256"] == b["actions_sha256"] for a, b in pairs)
            row["same_plan_length"] = sum(a["plan_length"] == b["plan_length"] for a, b in pairs)
        per_seed.append(row)
    return {"env": new["benchmark"]["env"], "split": new["protocol"]["eval_split"],
            "hardware": new.get("provenance", {}).get("hardware"),
            "old": _entry_header(old), "new": _entry_header(new), "per_seed": per_seed}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("old", type=Path, help="the earlier entry (or results file)")
    parser.add_argument("new", type=Path, help="the later entry (or results file)")
    parser.add_argument("--out", type=Path, help="write the comparison here (a new file) instead of printing it")
    args = parser.parse_args(argv)
    if args.out is not None and args.out.exists():
        sys.exit(f"{args.out} exists; not overwriting it (choose another name)")
    entries = []
    for path in (args.old, args.new):
        try:
            entries.append(load_json(path))
        except (OSError, LoadError) as err:
            sys.exit(f"cannot read entry {str(path)!r}: {err}")
    try:
        result = compare(*entries)
    except (KeyError, TypeError) as err:
        sys.exit(f"not a leaderboard entry or results file (missing {err})")
    except ValueError as err:
        sys.exit(str(err))
    if args.out is None:
        print(json.dumps(result, indent=1))
    else:
        atomic_write_json(args.out, result)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
