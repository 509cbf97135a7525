"""Random-rollout pruning: keep a shortcut only if random actions reach its target often enough.

For each source abstract state, ``n_rollout`` rollouts are split over its start states
(``max(1, n_rollout // n_states)`` each, as in the reference). Every rollout takes up to ``t_rollout``
uniformly random actions; a candidate scores one hit per rollout whose abstract state *equals* its
target at some step (the rollout goes on after a hit, and stops when the env reports termination).
Candidates with at least ``k_rollout`` hits survive. Rollouts run batched, ``batch_size`` envs at once,
and the hit test is one tensor comparison per step against all the source's targets.

The random actions are those a shortcut policy could take: with ``actions`` another of the system's
action maps (``System.policy_action_kinds``, e.g. the Panda tasks' ``tool_plane``), uniform draws in that
map's ``[-1, 1]^d`` go through it. ``noise="ou"`` replaces the i.i.d. draws by an Ornstein-Uhlenbeck
process (``x <- 0.9 x + 0.45 N(0, 1)``, clipped to the box), which keeps moving one way for tens of steps.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import asdict, dataclass

import numpy as np

from slap_bench.abstractions.system import System
from slap_bench.shortcuts.candidates import ShortcutCandidate
from slap_bench.shortcuts.mdp import scale_action, shortcut_actions

NOISE_KINDS = ("iid", "ou")


@dataclass(frozen=True)
class PruningConfig:
    """``keep_grip``: random actions hold the start state's grip command, as the shortcut policies will.
    ``actions``: the policies' action map (``joint`` or one of the system's ``policy_action_kinds``);
    ``noise``: ``iid`` uniform draws (the paper's) or ``ou`` (see the module docstring)."""

    n_rollout: int
    t_rollout: int
    k_rollout: int
    batch_size: int = 100
    keep_grip: bool = False
    actions: str = "joint"
    noise: str = "iid"

    def __post_init__(self) -> None:
        if self.noise not in NOISE_KINDS:
            raise ValueError(f"unknown pruning noise {self.noise!r}; valid: {', '.join(NOISE_KINDS)}")

    def fingerprint_fields(self) -> dict[str, object]:
        """The fields that shape the rollouts; ``actions`` and ``noise`` only when not the defaults, so
        candidate data made before they existed still matches."""
        fields = asdict(self)
        for name, default in (("actions", "joint"), ("noise", "iid")):
            if fields[name] == default:
                del fields[name]
        return fields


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
    action_map = None if config.actions == "joint" else shortcut_actions(system, config.actions)
    dim = low.shape[0] if action_map is None else action_map.dim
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
            state = system.perceive(env)
            grip = _grip_commands(system, state) if config.keep_grip and action_map is None else None
            if action_map is not None:
                action_map.reset(state)
            hit = np.zeros((len(idx), len(group)), dtype=bool)
            alive = np.ones(len(idx), dtype=bool)
            ou = np.zeros((len(idx), dim))
            for _ in range(config.t_rollout):
                if action_map is None and config.noise == "iid":  # the paper's draw, in the env's own box
                    actions = rng.uniform(low, high, size=(len(idx), dim)).astype(np.float32)
                else:
                    if config.noise == "iid":
                        normalized = rng.uniform(-1.0, 1.0, size=(len(idx), dim))
                    else:
                        ou = 0.9 * ou + 0.45 * rng.normal(size=ou.shape)
                        normalized = np.clip(ou, -1.0, 1.0)
                    actions = scale_action(system, normalized) if action_map is None else action_map(state, normalized)
                if grip is not None:
                    actions[:, -1] = grip
                _, _, terminated, _, _ = env.step(actions)
                env_steps += int(alive.sum())
                state = system.perceive(env)
                masks = system.atom_masks(state)  # (B, n_atoms)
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
