"""Random-rollout pruning: keep a shortcut only if random actions reach its target often enough.

For each source abstract state, ``n_rollout`` rollouts are split over its start states
(``max(1, n_rollout // n_states)`` each, as in the reference). Every rollout takes up to ``t_rollout``
uniformly random actions; a candidate scores one hit per rollout whose abstract state *equals* its
target at some step (the rollout goes on after a hit, and stops when the env reports termination).
Candidates with at least ``k_rollout`` hits survive. Rollouts run batched, ``batch_size`` envs at once,
and the hit test is one tensor comparison per step against all the source's targets.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass

import numpy as np

from slap_bench.abstractions.system import System
from slap_bench.shortcuts.candidates import ShortcutCandidate


@dataclass(frozen=True)
class PruningConfig:
    """``keep_grip``: random actions hold the start state's grip command, as the shortcut policies will."""

    n_rollout: int
    t_rollout: int
    k_rollout: int
    batch_size: int = 100
    keep_grip: bool = False


def rollout_hits(
    system: System,
    candidates: list[ShortcutCandidate],
    config: PruningConfig,
    seed: int,
    progress: object | None = None,
) -> tuple[dict[str, int], int]:
    """Hits per candidate id and the env steps spent. Candidates sharing a source are rolled out together."""
    by_source: dict[frozenset, list[ShortcutCandidate]] = defaultdict(list)
    for cand in candidates:
        by_source[cand.source].append(cand)
    space = system.action_space
    low, high = space.low.astype(np.float64), space.high.astype(np.float64)
    table = system.atom_table
    hits: dict[str, int] = {c.id: 0 for c in candidates}
    env_steps = 0
    env = None
    for source in sorted(by_source, key=lambda s: min(c.id for c in by_source[s])):
        group = by_source[source]
        # One generator per source, so the counts do not depend on how sources are split over workers.
        rng = np.random.default_rng([seed, int(min(c.id for c in group), 16)])
        targets = np.stack([table.to_mask(c.target) for c in group])  # (m, n_atoms)
        starts = _pooled_starts(group)
        per_state = max(1, config.n_rollout // len(starts))
        jobs = np.repeat(np.arange(len(starts)), per_state)
        counts = np.zeros(len(group), dtype=np.int64)
        batch = max(1, min(config.batch_size, system.max_batch_envs))
        for begin in range(0, len(jobs), batch):
            idx = jobs[begin : begin + batch]
            if env is None or env.num_envs != len(idx):
                env = system.make_env(len(idx))
                system.reset(env, list(range(len(idx))))
            system.set_state(env, starts[idx])
            grip = _grip_commands(system, system.perceive(env)) if config.keep_grip else None
            hit = np.zeros((len(idx), len(group)), dtype=bool)
            alive = np.ones(len(idx), dtype=bool)
            for _ in range(config.t_rollout):
                actions = rng.uniform(low, high, size=(len(idx), low.shape[0])).astype(np.float32)
                if grip is not None:
                    actions[:, -1] = grip
                _, _, terminated, _, _ = env.step(actions)
                env_steps += int(alive.sum())
                masks = system.atom_masks(system.perceive(env))  # (B, n_atoms)
                match = (masks[:, None, :] == targets[None]).all(axis=2)  # (B, m)
                hit |= match & alive[:, None]
                alive &= ~np.asarray(terminated, dtype=bool)
                if not alive.any():
                    break
            counts += hit.sum(axis=0)
            if progress is not None:
                progress(len(idx))  # type: ignore[operator]
        for cand, count in zip(group, counts.tolist(), strict=True):
            hits[cand.id] = count
    return hits, env_steps


def _grip_commands(system: System, state: object) -> np.ndarray:
    """(B,) grip command of every env's robot (the last action dimension is the gripper)."""
    from slap_bench.abstractions.structs import to_numpy

    robot = state.objects_of(system.robot_type)[0]  # type: ignore[attr-defined]
    return to_numpy(state.get(robot, "grip")).astype(np.float32)  # type: ignore[attr-defined]


def _hits_job(args: tuple) -> tuple[dict[str, int], int]:
    system_factory, candidates, config, seed = args
    return rollout_hits(system_factory(), candidates, config, seed)


def parallel_rollout_hits(
    system_factory: object, candidates: list[ShortcutCandidate], config: PruningConfig, seed: int, workers: int
) -> tuple[dict[str, int], int]:
    """:func:`rollout_hits` with the sources spread over ``workers`` processes (same counts as serial)."""
    by_source: dict[frozenset, list[ShortcutCandidate]] = defaultdict(list)
    for cand in candidates:
        by_source[cand.source].append(cand)
    groups = sorted(by_source.values(), key=lambda g: -len(_pooled_starts(g)))
    if workers <= 1 or len(groups) <= 1:
        return rollout_hits(system_factory(), candidates, config, seed)  # type: ignore[operator]
    chunks: list[list[ShortcutCandidate]] = [[] for _ in range(min(workers, len(groups)))]
    for i, group in enumerate(groups):
        chunks[i % len(chunks)].extend(group)
    import multiprocessing as mp

    with mp.get_context("spawn").Pool(len(chunks)) as pool:
        parts = pool.map(_hits_job, [(system_factory, chunk, config, seed) for chunk in chunks])
    hits: dict[str, int] = {}
    for part, _ in parts:
        hits.update(part)
    return hits, sum(steps for _, steps in parts)


def prune(candidates: list[ShortcutCandidate], hits: dict[str, int], k_rollout: int) -> list[ShortcutCandidate]:
    """The candidates with at least ``k_rollout`` hits (their ``rollout_hits`` filled in)."""
    kept = []
    for cand in candidates:
        cand.rollout_hits = hits.get(cand.id, 0)
        if cand.rollout_hits >= k_rollout:
            kept.append(cand)
    return kept


def total_rollouts(candidates: list[ShortcutCandidate], n_rollout: int) -> int:
    groups: dict[frozenset, np.ndarray] = {}
    for cand in candidates:
        groups.setdefault(cand.source, cand.start_states)
    return sum(max(1, n_rollout // len(_unique(s))) * len(_unique(s)) for s in groups.values())


def _unique(states: np.ndarray) -> np.ndarray:
    return np.unique(states, axis=0) if len(states) else states


def _pooled_starts(group: list[ShortcutCandidate]) -> np.ndarray:
    """Start states of a source node (identical for all its candidates), in a deterministic order."""
    return _unique(np.concatenate([c.start_states for c in group], axis=0))
