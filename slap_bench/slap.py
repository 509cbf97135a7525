"""SLAP end to end: collect shortcut data on training tasks, prune, train policies, plan with them.

``train`` is resumable: the candidate data and every finished policy are kept on disk, so a killed run
picks up where it stopped. ``make_planner`` gives the evaluation planner: the given options plus every
learned shortcut that matches a node pair (with object substitution by default).
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing as mp
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from slap_bench.abstractions.structs import format_atoms
from slap_bench.abstractions.system import System
from slap_bench.io import atomic_write_json
from slap_bench.planning.planner import AbstractPlanner, PlannerConfig
from slap_bench.shortcuts.candidates import ShortcutCandidate, collect_candidates
from slap_bench.shortcuts.library import (
    Manifest,
    load_candidates,
    load_library,
    save_candidates,
    shortcut_provider,
)
from slap_bench.shortcuts.mdp import shortcut_actions
from slap_bench.shortcuts.pruning import PruningConfig, parallel_rollout_hits, prune
from slap_bench.shortcuts.training import PPOConfig, TrainingJob, TrainingResult, train_shortcut


@dataclass(frozen=True)
class SlapConfig:
    """All SLAP settings of one preset (recorded verbatim in results)."""

    planner: PlannerConfig
    pruning: PruningConfig
    ppo: PPOConfig
    shortcut_horizon: int
    keep_grip: bool = False
    # the shortcut policies' action map: "joint" (the env's joint-delta box) or one of the system's
    # policy_action_kinds (the Panda tasks' "tool_plane"); pruning's random actions go through it too
    shortcut_actions: str = "joint"
    stochastic_policies: bool = True  # sample (seeded per start state) instead of taking the mean
    shortcut_attempts: int = 3  # seeded samples of a stochastic shortcut tried per node pair at planning
    shortcut_retries: int = 0  # further samples per node pair, each tried only while all earlier ones failed
    shortcut_max_steps: int | None = None  # steps before a shortcut edge fails (None: the planner's t_eval)
    # Seed those samples from the start state (exact simulators) or from the edge alone (PhysX, whose
    # restores are repeatable but not exact continuations: see PolicyController)
    policy_seed_from_state: bool = True
    substitution: bool = True
    max_shortcuts: int = 150
    rl_step_budget: int | None = None  # total PPO env steps over all shortcuts (None: no cap)
    train_useless: bool = True  # False: skip shortcuts that cannot shorten any training plan (value 0)
    max_path_simulations: int | None = None  # cap on edge simulations per training graph (large graphs)
    # Pruning budget for slow simulators: roll out only from the this many most valuable source nodes
    # (ranked by the largest plan saving among their candidates; sources that can save nothing are skipped).
    prune_max_sources: int | None = None

    def data_fingerprint(self, train_seeds: list[int], seed: int) -> str:
        """What the candidate data depends on: reuse cached data only if this matches."""
        key = {"train_seeds": train_seeds, "seed": seed, "pruning": self.pruning.fingerprint_fields(),
               "keep_grip": self.keep_grip, "t_eval": self.planner.t_eval, "max_nodes": self.planner.max_nodes}
        if self.shortcut_actions != "joint":  # only when set, so earlier libraries stay valid
            key["shortcut_actions"] = self.shortcut_actions
        if self.max_path_simulations is not None:  # only when set, so earlier libraries stay valid
            key["max_path_simulations"] = self.max_path_simulations
        if self.prune_max_sources is not None:
            key["prune_max_sources"] = self.prune_max_sources
        return hashlib.sha1(json.dumps(key, sort_keys=True).encode()).hexdigest()[:16]


@dataclass
class TrainReport:
    candidates: int
    pruned: int
    learned: int
    env_steps: dict[str, int]
    wall_clock_s: dict[str, float]
    shortcuts: list[dict[str, Any]] = field(default_factory=list)
    resumed: bool = False


def shortcut_value(cand: ShortcutCandidate, n_rollout: int) -> float:
    """Estimated value: the plan steps it could save on the training tasks × its rollout hit rate."""
    return float(cand.max_saving) * cand.rollout_hits / max(1, n_rollout)


def valuable_sources(candidates: list[ShortcutCandidate], max_sources: int | None) -> list[ShortcutCandidate]:
    """The candidates of the ``max_sources`` source nodes with the largest possible plan saving (all if None).

    Whole source groups are kept, so a kept source gets the same rollouts (and hit counts) as without the cap.
    """
    if max_sources is None:
        return candidates
    best: dict[frozenset, tuple[int, str]] = {}
    for cand in candidates:
        saving, first = best.get(cand.source, (0, cand.id))
        best[cand.source] = (max(saving, cand.max_saving), min(first, cand.id))
    ranked = sorted((s for s, (saving, _) in best.items() if saving > 0), key=lambda s: (-best[s][0], best[s][1]))
    chosen = set(ranked[:max_sources])
    return [c for c in candidates if c.source in chosen]


def _train_wall_clock(report_file: Path) -> float:
    """Training wall clock recorded by an earlier (possibly killed) run; 0 if none or unreadable."""
    try:
        return float(json.loads(report_file.read_text())["wall_clock_s"].get("train", 0.0))
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return 0.0


def _seed_for(seed: int, shortcut_id: str) -> int:
    return int(hashlib.sha1(f"{seed}:{shortcut_id}".encode()).hexdigest()[:8], 16)


def train(
    system_factory: Callable[[], System],
    config: SlapConfig,
    train_seeds: list[int],
    out_dir: Path,
    seed: int,
    workers: int = 1,
    progress: Callable[[str, int, int], None] | None = None,
) -> TrainReport:
    """Collect, prune and train (skipping whatever ``out_dir`` already holds)."""
    system = system_factory()
    shortcut_actions(system, config.shortcut_actions)  # a bad kind fails here, not after collecting
    out_dir.mkdir(parents=True, exist_ok=True)
    fingerprint = config.data_fingerprint(train_seeds, seed)
    wall: dict[str, float] = {}
    steps: dict[str, int] = {}
    resumed = False
    data_file = out_dir / "data.json"
    if data_file.exists() and json.loads(data_file.read_text()).get("fingerprint") == fingerprint:
        candidates, kept_ids, info = load_candidates(out_dir)
        steps.update(info["env_steps"])
        wall.update(info["wall_clock_s"])
        resumed = True
    else:
        if data_file.exists():
            raise FileExistsError(
                f"{out_dir} holds shortcut data made with other settings (seed, training tasks or pruning); "
                f"use another --out or delete {out_dir}"
            )
        started = time.perf_counter()
        data = collect_candidates(
            system, train_seeds, config.planner.t_eval, config.planner.max_nodes, config.max_path_simulations,
            workers, system_factory,
        )
        wall["collect"] = time.perf_counter() - started
        steps["collect"] = data.env_steps
        started = time.perf_counter()
        pruning = replace(config.pruning, keep_grip=config.keep_grip, actions=config.shortcut_actions)
        to_roll = valuable_sources(data.candidates, config.prune_max_sources)
        hits, steps["prune"] = parallel_rollout_hits(system_factory, to_roll, pruning, seed, workers)
        wall["prune"] = time.perf_counter() - started
        candidates = data.candidates
        kept = prune(candidates, hits, config.pruning.k_rollout)
        kept_ids = {c.id for c in kept}
        save_candidates(
            out_dir,
            candidates,
            kept_ids,
            {"fingerprint": fingerprint, "env_steps": dict(steps), "wall_clock_s": dict(wall),
             "pure_plan_costs": {str(k): v for k, v in data.pure_plan_costs.items()}},
            system.objects,
        )
        candidates, kept_ids, _ = load_candidates(out_dir)  # the saved copy is what training uses
    kept = [c for c in candidates if c.id in kept_ids]
    kept.sort(key=lambda c: (-shortcut_value(c, config.pruning.n_rollout), c.id))
    if not config.train_useless:
        kept = [c for c in kept if c.max_saving > 0]
    kept = kept[: config.max_shortcuts]

    manifest = Manifest(out_dir)
    report_file = out_dir / "train_report.json"
    # training wall clock accumulates over resumed runs: the report is rewritten after every shortcut
    trained_before = _train_wall_clock(report_file)
    grip_index = system.action_space.shape[0] - 1
    pending = [c for c in kept if not manifest.is_done(c.id)]
    by_id = {c.id: c for c in kept}

    def budget_left(reserved: int) -> int | None:
        """RL steps still free: the budget minus what finished shortcuts used and running ones may use."""
        if config.rl_step_budget is None:
            return None
        spent = sum(int(e.get("env_steps", 0)) for e in manifest.entries.values())
        return config.rl_step_budget - spent - reserved

    def next_job(reserved: int) -> TrainingJob | None:
        left = budget_left(reserved)
        if not pending or (left is not None and left <= 0):
            return None
        cand = pending.pop(0)
        ppo = config.ppo
        if left is not None and left < ppo.total_timesteps:
            ppo = replace(ppo, total_timesteps=left)
        return TrainingJob(
            cand.id, system_factory, cand.target, cand.start_states,
            system.policy_objects(cand.relevant_objects), config.shortcut_horizon, config.keep_grip,
            grip_index, config.stochastic_policies, ppo, _seed_for(seed, cand.id), str(out_dir / cand.id),
            config.shortcut_actions,
        )

    def record(result: TrainingResult) -> None:
        cand = by_id[result.shortcut_id]
        manifest.record(
            cand.id,
            {
                "status": "done",
                "source": format_atoms(cand.source),
                "target": format_atoms(cand.target),
                "policy_objects": [o.name for o in system.policy_objects(cand.relevant_objects)],
                "policy": f"{cand.id}/policy.pt",
                "policy_sha256": result.policy_sha256,
                "actions": config.shortcut_actions,
                "env_steps": result.env_steps,
                "wall_clock_s": round(result.wall_clock_s, 3),
                "train_success": result.train_success,
                "eval_success": result.eval_success,
                "eval_mean_length": result.eval_mean_length,
                "stopped": result.stopped,
                "value": shortcut_value(cand, config.pruning.n_rollout),
                "rollout_hits": cand.rollout_hits,
                "option_cost": cand.option_cost,
                "max_saving": cand.max_saving,
            },
        )
        write_report()
        if progress is not None:
            progress("train", len([e for e in manifest.entries.values() if e["status"] == "done"]), len(kept))

    def write_report() -> None:
        wall["train"] = trained_before + time.perf_counter() - started
        steps["train"] = sum(int(e.get("env_steps", 0)) for e in manifest.entries.values())
        atomic_write_json(report_file, {"env_steps": steps, "wall_clock_s": wall})

    # Shortcuts go out in value order as workers free up, so steps saved by early stopping fund the next.
    started = time.perf_counter()
    if workers > 1 and len(pending) > 1:
        with mp.get_context("spawn").Pool(min(workers, len(pending))) as pool:
            running: dict[str, tuple[object, int]] = {}
            while True:
                while len(running) < workers:
                    job = next_job(sum(r for _, r in running.values()))
                    if job is None:
                        break
                    running[job.shortcut_id] = (pool.apply_async(train_shortcut, (job,)), job.ppo.total_timesteps)
                if not running:
                    break
                done = next((k for k, (f, _) in running.items() if f.ready()), None)  # type: ignore[attr-defined]
                if done is None:
                    time.sleep(0.05)
                    continue
                record(running.pop(done)[0].get())  # type: ignore[attr-defined]
    else:
        while (job := next_job(0)) is not None:
            record(train_shortcut(job))
    write_report()
    learned = [e for e in manifest.entries.values() if e["status"] == "done" and e["eval_success"] > 0]
    return TrainReport(
        candidates=len(candidates),
        pruned=len(kept_ids),
        learned=len(learned),
        env_steps=steps,
        wall_clock_s=wall,
        shortcuts=[{"id": k, **v} for k, v in manifest.entries.items()],
        resumed=resumed,
    )


def make_planner(
    system: System, config: SlapConfig, library_dir: Path | None, max_rl_steps: int | None = None
) -> AbstractPlanner:
    """SLAP's evaluation planner; with ``library_dir=None`` it is Pure Planning. ``max_rl_steps`` keeps only
    the shortcuts trained within that many RL steps (for plan length against training budget)."""
    if library_dir is None:
        return AbstractPlanner(system, config.planner)
    learned = load_library(library_dir, system, config.ppo.net_arch, max_rl_steps)
    provider = shortcut_provider(
        system, learned, config.substitution, config.keep_grip, system.action_space.shape[0] - 1,
        config.stochastic_policies, config.shortcut_attempts, config.policy_seed_from_state, config.shortcut_retries,
        config.shortcut_max_steps,
    )
    return AbstractPlanner(system, config.planner, provider)
