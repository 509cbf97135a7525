"""SLAP's shortcut data for the baselines that use it (SOL, Abstract Subgoals, Abstract HER).

The data is SLAP's own when a SLAP run with the same preset and seed exists in the same output folder (the
settings fingerprint must match), or another baseline's of the same preset and seed there (they make the same
data); otherwise it is made exactly as SLAP makes it (:func:`~slap_bench.shortcuts.candidates.collect_candidates` on the
training tasks with SLAP's ``max_path_simulations`` cap, then random-rollout pruning with the preset's
``PruningConfig`` from SLAP's ``prune_max_sources`` most valuable sources) and saved in SLAP's format
(``data.json`` + ``start_states.npz``) under ``<run>/shortcut_data``; a rerun with the same settings loads it.
A baseline config may instead name a SLAP run's ``shortcuts/`` folder (``slap_data``) to reuse its data.
The shortcuts a baseline learns are SLAP's training list: the pruned candidates in order of estimated value,
without the useless ones when the preset says so, at most ``max_shortcuts``.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

from slap_bench.harness.method import RunContext
from slap_bench.io import sha256_file
from slap_bench.shortcuts.candidates import ShortcutCandidate, collect_candidates
from slap_bench.shortcuts.library import load_candidates, save_candidates
from slap_bench.shortcuts.pruning import parallel_rollout_hits, prune
from slap_bench.slap import SlapConfig, shortcut_value, valuable_sources


@dataclass
class ShortcutData:
    candidates: list[ShortcutCandidate]
    kept_ids: set[str]
    selected: list[ShortcutCandidate]
    env_steps: dict[str, int] = field(default_factory=dict)
    wall_clock_s: dict[str, float] = field(default_factory=dict)
    source: str = ""
    data_sha256: str = ""

    def counts(self) -> dict[str, int]:
        return {"candidates": len(self.candidates), "pruned": len(self.kept_ids), "selected": len(self.selected)}


def select_shortcuts(candidates: list[ShortcutCandidate], kept_ids: set[str], config: SlapConfig,
                     max_shortcuts: int | None = None) -> list[ShortcutCandidate]:
    kept = [c for c in candidates if c.id in kept_ids and len(c.start_states)]
    kept.sort(key=lambda c: (-shortcut_value(c, config.pruning.n_rollout), c.id))
    if not config.train_useless:
        kept = [c for c in kept if c.max_saving > 0]
    return kept[: config.max_shortcuts if max_shortcuts is None else max_shortcuts]


def slap_run_data(ctx: RunContext) -> Path | None:
    """The shortcut folder of the SLAP run with this preset and seed in the same output folder, if any
    (``OUT/<env>/slap/<preset>/seed<S>/shortcuts``; run directories are ``OUT/<env>/<method>/<preset>/seed<S>``)."""
    root = ctx.out_dir.parent.parent.parent / "slap" / ctx.preset.name / ctx.out_dir.name / "shortcuts"
    return root if (root / "data.json").is_file() and (root / "start_states.npz").is_file() else None


def sibling_data(ctx: RunContext, fingerprint: str) -> Path | None:
    """Shortcut data with this fingerprint that SLAP or another baseline already made for the same preset and
    seed in the same output folder (SLAP's first), so that SOL and the Abstract baselines make it once."""
    env_dir = ctx.out_dir.parent.parent.parent
    found = [p for p in [slap_run_data(ctx)] if p is not None]
    found += sorted(p for p in env_dir.glob(f"*/{ctx.preset.name}/{ctx.out_dir.name}/shortcut_data")
                    if p != ctx.out_dir / "shortcut_data" and (p / "start_states.npz").is_file())
    for root in found:
        try:
            if json.loads((root / "data.json").read_text()).get("fingerprint") == fingerprint:
                return root
        except (OSError, json.JSONDecodeError):
            continue  # being written or damaged: make our own
    return None


def shortcut_data(ctx: RunContext, config: SlapConfig, max_shortcuts: int | None = None,
                  slap_data: str | None = None) -> ShortcutData:
    """Load (or make and save) the shortcut data of this run's training tasks; see the module docstring."""
    if slap_data is not None:
        root = Path(slap_data)
        if not (root / "data.json").is_file():
            raise FileNotFoundError(f"slap_data={slap_data!r} holds no data.json (expected a SLAP run's shortcuts/ folder)")
    else:
        root = ctx.out_dir / "shortcut_data"
        fingerprint = config.data_fingerprint(list(ctx.train_seeds), ctx.seed)
        shared = None if (root / "data.json").exists() else sibling_data(ctx, fingerprint)
        if shared is not None:
            root = shared  # SLAP or a sibling baseline made exactly this data in this output folder: reuse it
        data_file = root / "data.json"
        if data_file.exists() and json.loads(data_file.read_text()).get("fingerprint") != fingerprint:
            raise FileExistsError(f"{root} holds shortcut data made with other settings; use another --out or delete it")
        if not data_file.exists():
            system = ctx.system_factory()
            started = time.perf_counter()
            collected = collect_candidates(system, list(ctx.train_seeds), config.planner.t_eval, config.planner.max_nodes,
                                           config.max_path_simulations)
            wall = {"collect": time.perf_counter() - started}
            steps = {"collect": collected.env_steps}
            started = time.perf_counter()
            pruning = replace(config.pruning, keep_grip=config.keep_grip)
            to_roll = valuable_sources(collected.candidates, config.prune_max_sources)  # as SLAP prunes
            hits, steps["prune"] = parallel_rollout_hits(ctx.system_factory, to_roll, pruning, ctx.seed, ctx.workers)
            wall["prune"] = time.perf_counter() - started
            kept = {c.id for c in prune(collected.candidates, hits, config.pruning.k_rollout)}
            save_candidates(root, collected.candidates, kept,
                            {"fingerprint": fingerprint, "env_steps": steps, "wall_clock_s": wall,
                             "pure_plan_costs": {str(k): v for k, v in collected.pure_plan_costs.items()}},
                            system.objects)
    candidates, kept_ids, info = load_candidates(root)
    return ShortcutData(
        candidates, kept_ids, select_shortcuts(candidates, kept_ids, config, max_shortcuts),
        {k: int(v) for k, v in info.get("env_steps", {}).items()},
        {k: round(float(v), 3) for k, v in info.get("wall_clock_s", {}).items()},
        str(root), sha256_file(root / "data.json"),
    )
