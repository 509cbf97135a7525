"""The two ablations of SLAP's shortcut learning that learn *one goal-conditioned policy for all
shortcuts* instead of one policy per shortcut (paper, appendix "Baselines Details").

Both train on SLAP's shortcut data (:mod:`slap_bench.baselines.shortcut_data`): every episode starts from
a start state of one shortcut of the training list (a shortcut drawn uniformly with the env's seeded
generator, then its start states round-robin; the authors' Abstract Subgoals never reset to them), acts in
the shared ``[-1, 1]^d`` box, pays −1 per step, terminates when the abstract state *equals* the shortcut's
target, and truncates after SLAP's ``shortcut_horizon`` steps. Goals are multi-hot encodings of the target
abstract state over ``system.atom_table.atoms``.

- **Abstract Subgoals** (``abstract_subgoals``): one SB3 PPO policy (SLAP's PPO settings) whose observation
  is every object's features followed by the multi-hot target.
- **Abstract HER** (``abstract_her``): SB3 SAC with a node-based HER buffer (:class:`NodeHerReplayBuffer`):
  relabelled goals are abstract states from the pool of the training list's targets (a future achieved
  abstract state of the episode when it is in the pool, else a pool target drawn uniformly), and a relabelled
  transition is terminal when it reaches its goal. Observation dict: ``observation`` (every object's
  features), ``achieved_goal`` (multi-hot of the current abstract state), ``desired_goal`` (multi-hot target).

At evaluation each is used like SLAP's shortcuts inside SLAP's planner: an edge for every forward node pair
with no option edge whose target abstract state is one the policy was trained on (no object substitution:
the multi-hot goal names ground atoms), simulated from restored states and executed online like any edge.
"""

from __future__ import annotations

import functools
import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from slap_bench.abstractions.structs import AbstractState, ObjectCentricState
from slap_bench.abstractions.system import System
from slap_bench.baselines.base import BaselineMethod
from slap_bench.baselines.common import (
    CurveLogger,
    ModelStore,
    feature_objects,
    goal_observation_space,
    seed_everything,
    task_observation,
)
from slap_bench.baselines.ppo import load_actor_critic, observation_dim
from slap_bench.baselines.sac_her import sac_model, sac_policy
from slap_bench.baselines.sb3_utils import (
    SB3PPOConfig,
    SB3SACConfig,
    make_vec_env,
    ppo_model,
    train,
    train_summary,
)
from slap_bench.baselines.shortcut_data import ShortcutData, shortcut_data
from slap_bench.baselines.vec_env import BatchedTaskVecEnv, batched_system
from slap_bench.harness.method import RunContext, evaluate_planner
from slap_bench.planning.graph import Edge, PlanningGraph
from slap_bench.planning.planner import AbstractPlanner, Episode
from slap_bench.shortcuts.library import format_atoms, parse_atoms
from slap_bench.shortcuts.mdp import policy_action, scale_action, state_seed


def target_id(target: AbstractState) -> str:
    return hashlib.sha1("|".join(format_atoms(target)).encode()).hexdigest()[:12]


def multi_hot(system: System, atoms: AbstractState) -> np.ndarray:
    return system.atom_table.to_mask(atoms).astype(np.float32)


class MultiShortcutEnv(gym.Env):
    """All shortcuts of a training list as one goal-conditioned MDP (see the module docstring).
    ``goal_env``: GoalEnv dict observations and ``compute_reward`` (Abstract HER); else a flat observation
    ``[features, multi-hot target]`` (Abstract Subgoals)."""

    metadata = {"render_modes": []}

    def __init__(self, system_factory: Any, shortcuts: list[tuple[list[str], np.ndarray]], object_types: dict[str, str],
                 horizon: int, goal_env: bool = False) -> None:
        self.system = system_factory()
        self.env = self.system.make_env(1)
        self.system.reset(self.env, 0)
        self.objects = feature_objects(self.system)
        self.targets = [multi_hot(self.system, parse_atoms(t, object_types)) for t, _ in shortcuts]
        self.starts = [np.asarray(s, dtype=np.float64) for _, s in shortcuts]
        self.horizon = horizon
        self.goal_env = goal_env
        n_atoms = len(self.system.atom_table.atoms)
        dim = observation_dim(self.system)
        if goal_env:
            self.observation_space = goal_observation_space(dim, n_atoms, multi_hot=True)
        else:
            self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(dim + n_atoms,), dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(self.system.action_space.shape[0],), dtype=np.float32)
        self._next = [0] * len(shortcuts)
        self._k = 0
        self._t = 0
        self.env_steps = 0

    def _obs(self, state: ObjectCentricState):
        features = task_observation(state, self.objects)
        target = self.targets[self._k]
        if self.goal_env:
            return {"observation": features, "achieved_goal": self.system.atom_masks(state)[0].astype(np.float32),
                    "desired_goal": target.copy()}
        return np.concatenate([features, target])

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self._k = int(self.np_random.integers(len(self.targets)))
        starts = self.starts[self._k]
        self.system.set_state(self.env, starts[self._next[self._k] % len(starts)])
        self._next[self._k] += 1
        self._t = 0
        return self._obs(self.system.perceive(self.env)), {}

    def step(self, action: np.ndarray):
        self.env.step(scale_action(self.system, action)[None])
        self._t += 1
        self.env_steps += 1
        state = self.system.perceive(self.env)
        reached = bool(np.array_equal(self.system.atom_masks(state)[0], self.targets[self._k] > 0.5))
        truncated = self._t >= self.horizon and not reached
        info = {"is_success": reached, "env_steps": 1, "episode_env_steps": self._t}
        return self._obs(state), 0.0 if reached else -1.0, reached, truncated, info

    def compute_reward(self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any) -> np.ndarray:
        return abstract_goal_reward(achieved_goal, desired_goal)


class BatchedMultiShortcutVecEnv(BatchedTaskVecEnv):
    """:class:`MultiShortcutEnv` with ``num_envs`` envs in one simulator (:class:`BatchedTaskVecEnv`): a
    finished env restarts from a start state of a shortcut its generator draws (start states round-robin per
    shortcut and env, as each ``MultiShortcutEnv`` does), restored into that env alone."""

    def __init__(self, system: System, shortcuts: list[tuple[list[str], np.ndarray]], object_types: dict[str, str],
                 horizon: int, num_envs: int, goal_env: bool = False) -> None:
        self.targets = np.stack([multi_hot(system, parse_atoms(t, object_types)) for t, _ in shortcuts])
        self.starts = [np.asarray(s, dtype=np.float64) for _, s in shortcuts]
        self.goal_env = goal_env
        super().__init__(system, [0], num_envs, horizon)
        self.system.reset(self.env, [0] * num_envs)
        self._next = np.zeros((num_envs, len(shortcuts)), dtype=np.int64)
        self._k = np.zeros(num_envs, dtype=np.int64)  # each env's shortcut
        self._masks_of: tuple[ObjectCentricState, np.ndarray] | None = None

    def _observation_space(self, dim: int) -> gym.spaces.Space:
        n_atoms = self.targets.shape[1]
        if not self.goal_env:
            return gym.spaces.Box(-np.inf, np.inf, shape=(dim + n_atoms,), dtype=np.float32)
        return goal_observation_space(dim, n_atoms, multi_hot=True)

    def _masks(self, state: ObjectCentricState) -> np.ndarray:
        """(N, n_atoms) truth table of ``state``, evaluated once per state."""
        if self._masks_of is None or self._masks_of[0] is not state:
            self._masks_of = (state, self.system.atom_masks(state))
        return self._masks_of[1]

    def _observe(self, state: ObjectCentricState) -> Any:
        features, target = state.projection(self.objects), self.targets[self._k]
        if self.goal_env:
            return {"observation": features, "achieved_goal": self._masks(state).astype(np.float32),
                    "desired_goal": target.copy()}
        return np.concatenate([features, target], axis=1)

    def _success(self, state: ObjectCentricState) -> np.ndarray:
        return np.all(self._masks(state) == (self.targets[self._k] > 0.5), axis=1)

    def _rewards(self, obs: Any, success: np.ndarray) -> np.ndarray:
        return np.where(success, 0.0, -1.0).astype(np.float32)

    def _restart(self, env_idx: np.ndarray) -> None:
        rows = []
        for i in env_idx:
            k = int(self._rng(i).integers(len(self.targets)))
            starts = self.starts[k]
            rows.append(starts[self._next[i, k] % len(starts)])
            self._next[i, k] += 1
            self._k[i] = k
        self.system.set_state(self.env, np.stack(rows), env_idx.tolist())

    def compute_reward(self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any) -> np.ndarray:
        return abstract_goal_reward(achieved_goal, desired_goal)


def abstract_goal_reward(achieved: np.ndarray, desired: np.ndarray) -> np.ndarray:
    """0 where the achieved abstract state equals the goal (multi-hot rows), else −1; one row or a batch."""
    return -np.any(np.abs(np.asarray(achieved) - np.asarray(desired)) > 0.5, axis=-1).astype(np.float32)


def _shortcut_list(data: ShortcutData) -> list[tuple[list[str], np.ndarray]]:
    return [(format_atoms(c.target), c.start_states) for c in data.selected]


def _meta(system: System, data: ShortcutData) -> dict[str, Any]:
    targets = sorted({tuple(format_atoms(c.target)) for c in data.selected})
    return {"obs_dim": observation_dim(system), "act_dim": int(system.action_space.shape[0]),
            "atoms": [str(a) for a in system.atom_table.atoms], "targets": [list(t) for t in targets],
            "object_types": {o.name: o.type for o in system.objects}}


def _report(data: ShortcutData, monitor: Any, curves: CurveLogger) -> dict[str, Any]:
    summary = train_summary(monitor, curves)
    return {**summary, "env_steps": {**data.env_steps, **summary["env_steps"]}, "wall_clock_s": dict(data.wall_clock_s),
            **data.counts(), "learned": len({tuple(format_atoms(c.target)) for c in data.selected}),
            "shortcut_data": data.source, "shortcut_data_sha256": data.data_sha256}


class GoalPolicyController:
    """Drives the env towards one target abstract state with the shared goal-conditioned policy."""

    def __init__(self, system: System, act: Any, target: AbstractState, label: str, attempt: int = 0,
                 stochastic: bool = False) -> None:
        self.system = system
        self.act_fn = act
        self.goal = multi_hot(system, target)
        self.label = label
        self.attempt = attempt
        self.stochastic = stochastic
        self.objects = feature_objects(system)
        self._rng: np.random.Generator | None = None

    def reset(self, state: ObjectCentricState) -> None:
        obs = task_observation(state, self.objects)
        self._rng = np.random.default_rng([state_seed(obs), self.attempt]) if self.stochastic else None

    def act(self, state: ObjectCentricState) -> np.ndarray:
        return scale_action(self.system, self.act_fn(state, self.goal, self._rng))


def goal_provider(system: System, targets: list[AbstractState], act: Any, kind: str, attempts: int,
                  stochastic: bool):
    """Shortcut edges for every forward non-option pair whose target the policy was trained on."""
    known = {t: target_id(t) for t in targets}

    def provide(graph: PlanningGraph) -> list[Edge]:
        edges = []
        for s, t in graph.shortcut_pairs():
            tid = known.get(graph.nodes[t])
            if tid is None:
                continue
            target = graph.nodes[t]
            for attempt in range(attempts if stochastic else 1):
                label = f"{kind}[{tid}]" + (f"#{attempt}" if attempt else "")

                def make(target: AbstractState = target, label: str = label, attempt: int = attempt):
                    return GoalPolicyController(system, act, target, label, attempt, stochastic)

                edges.append(Edge(s, t, label, make, is_shortcut=True, shortcut_id=tid))
        return edges

    return provide


def _same_objects(system: System, meta: dict[str, Any]) -> bool:
    """Whether the eval env has the training env's atoms and features (the policy's goals and observations
    name the training objects); if not, no learned edge applies and the planner uses the given options only."""
    same = [str(a) for a in system.atom_table.atoms] == meta["atoms"] and observation_dim(system) == meta["obs_dim"]
    if not same:
        import sys

        print("note: the evaluation env's objects differ from training; the goal-conditioned policy adds no edges",
              file=sys.stderr)
    return same


# ---- Abstract Subgoals ------------------------------------------------------------------------------
@dataclass(frozen=True)
class AbstractSubgoalsConfig:
    """``steps_per_shortcut`` × the number of shortcuts is the PPO budget (capped by ``ppo.total_env_steps``)."""

    ppo: SB3PPOConfig
    steps_per_shortcut: int
    max_shortcuts: int | None = None  # None: SLAP's max_shortcuts
    slap_data: str | None = None


def _prepare(ctx: RunContext, max_shortcuts: int | None, slap_data: str | None, steps_per_shortcut: int,
             total_env_steps: int):
    """Shared start of both ablations: seed, shortcut data, system, metadata and the training budget."""
    seed_everything(ctx.seed)
    data = shortcut_data(ctx, ctx.preset.slap, max_shortcuts, slap_data)
    system = ctx.system_factory()
    meta = _meta(system, data)
    return data, system, meta, min(total_env_steps, steps_per_shortcut * len(data.selected))


class AbstractSubgoalsBaseline(BaselineMethod):
    name = "abstract_subgoals"
    plans = True
    description = ("SLAP ablation: one PPO policy for all shortcuts, observation = object features + multi-hot target "
                   "abstract state; planned like SLAP's shortcuts")
    uses_shortcut_data = True

    def fit(self, ctx: RunContext):
        cfg: AbstractSubgoalsConfig = self.config(ctx)
        data, system, meta, budget = _prepare(ctx, cfg.max_shortcuts, cfg.slap_data, cfg.steps_per_shortcut,
                                              cfg.ppo.total_env_steps)
        if not data.selected:
            return {}, {**data.counts(), "env_steps": dict(data.env_steps), "learned": 0}, meta
        make = functools.partial(MultiShortcutEnv, ctx.system_factory, _shortcut_list(data), meta["object_types"],
                                 ctx.preset.slap.shortcut_horizon)
        if cfg.ppo.vec_env == "batched":
            vec = BatchedMultiShortcutVecEnv(batched_system(ctx.system_factory, cfg.ppo.n_envs, cfg.ppo.sim_backend),
                                             _shortcut_list(data), meta["object_types"],
                                             ctx.preset.slap.shortcut_horizon, cfg.ppo.n_envs)
        else:
            vec = make_vec_env([make] * cfg.ppo.n_envs)
        curves = CurveLogger(ctx.out_dir, cfg.ppo.log_every, ctx.preset.slap.shortcut_horizon,
                             f"{self.name} ({ctx.env_name})")
        model, monitor = train(vec, lambda v: ppo_model(v, cfg.ppo, ctx.seed), budget, curves, self.checkpoint(ctx))
        return {"policy.pt": model.policy}, _report(data, monitor, curves), meta

    def rollout(self, ctx: RunContext, store: ModelStore, task_seeds: list[int], video_dir: Path | None,
                num_videos: int) -> list[Episode]:
        cfg: AbstractSubgoalsConfig = self.config(ctx)
        meta = store.manifest["meta"]
        system = ctx.eval_system()
        slap = ctx.preset.slap
        if "policy.pt" not in store.manifest["files"] or not _same_objects(system, meta):  # no learned edges
            return evaluate_planner(AbstractPlanner(system, ctx.eval_planner()), system, task_seeds, self.name,
                                    video_dir, num_videos, ctx.progress, on_episode=ctx.on_episode)
        policy = load_actor_critic(store, "policy.pt", meta["obs_dim"] + len(meta["atoms"]), meta["act_dim"],
                                   cfg.ppo.net_arch)
        objects = feature_objects(system)

        def act(state: ObjectCentricState, goal: np.ndarray, rng: np.random.Generator | None) -> np.ndarray:
            return policy_action(policy, np.concatenate([task_observation(state, objects), goal]), rng)

        targets = [parse_atoms(t, meta["object_types"]) for t in meta["targets"]]
        provider = goal_provider(system, targets, act, "subgoal", slap.shortcut_attempts, slap.stochastic_policies)
        planner = AbstractPlanner(system, ctx.eval_planner(), provider)
        return evaluate_planner(planner, system, task_seeds, self.name, video_dir, num_videos, ctx.progress, on_episode=ctx.on_episode)


# ---- Abstract HER -----------------------------------------------------------------------------------
def _node_her_buffer_class():
    from stable_baselines3.her.her_replay_buffer import HerReplayBuffer

    class NodeHerReplayBuffer(HerReplayBuffer):
        """HER whose relabelled goals are nodes (abstract states) from ``goal_pool`` (see the module docstring)."""

        def __init__(self, *args: Any, goal_pool: list[list[float]] | None = None, **kwargs: Any) -> None:
            super().__init__(*args, **kwargs)
            self.goal_pool = np.asarray(goal_pool, dtype=np.float32)

        def _sample_goals(self, batch_indices: np.ndarray, env_indices: np.ndarray) -> np.ndarray:
            future = super()._sample_goals(batch_indices, env_indices)  # "future" achieved abstract states
            in_pool = (np.abs(future[:, None, :] - self.goal_pool[None]) < 0.5).all(-1).any(-1)
            random = self.goal_pool[np.random.randint(len(self.goal_pool), size=len(future))]
            return np.where(in_pool[:, None], future, random).astype(np.float32)

        def _get_virtual_samples(self, batch_indices: np.ndarray, env_indices: np.ndarray, env: Any = None):
            data = super()._get_virtual_samples(batch_indices, env_indices, env)
            return data._replace(dones=(data.rewards == 0).float())  # reaching the relabelled goal ends its MDP

    return NodeHerReplayBuffer


def node_her_buffer(goal_pool: np.ndarray) -> tuple[Any, dict[str, Any]]:
    return _node_her_buffer_class(), {"goal_pool": np.asarray(goal_pool, np.float32).tolist()}


@dataclass(frozen=True)
class AbstractHERConfig:
    """``steps_per_shortcut`` × the number of shortcuts is the SAC budget (capped by ``sac.total_env_steps``)."""

    sac: SB3SACConfig
    steps_per_shortcut: int
    max_shortcuts: int | None = None
    slap_data: str | None = None


class AbstractHERBaseline(BaselineMethod):
    name = "abstract_her"
    plans = True
    description = ("SLAP ablation: one SAC policy for all shortcuts with node-based HER (goals = multi-hot abstract "
                   "target states); planned like SLAP's shortcuts")
    uses_shortcut_data = True

    def fit(self, ctx: RunContext):
        cfg: AbstractHERConfig = self.config(ctx)
        data, system, meta, budget = _prepare(ctx, cfg.max_shortcuts, cfg.slap_data, cfg.steps_per_shortcut,
                                              cfg.sac.total_env_steps)
        if not data.selected:
            return {}, {**data.counts(), "env_steps": dict(data.env_steps), "learned": 0}, meta
        pool = np.stack([multi_hot(system, parse_atoms(t, meta["object_types"])) for t in meta["targets"]])
        if cfg.sac.vec_env == "batched":
            vec = BatchedMultiShortcutVecEnv(batched_system(ctx.system_factory, cfg.sac.n_envs, cfg.sac.sim_backend),
                                             _shortcut_list(data), meta["object_types"],
                                             ctx.preset.slap.shortcut_horizon, cfg.sac.n_envs, goal_env=True)
        else:
            vec = make_vec_env([functools.partial(MultiShortcutEnv, ctx.system_factory, _shortcut_list(data),
                                                  meta["object_types"], ctx.preset.slap.shortcut_horizon, True)]
                               * cfg.sac.n_envs)
        curves = CurveLogger(ctx.out_dir, cfg.sac.log_every, ctx.preset.slap.shortcut_horizon,
                             f"{self.name} ({ctx.env_name})")
        buffer_class, buffer_kwargs = node_her_buffer(pool)
        model, monitor = train(vec, lambda v: sac_model(v, cfg.sac, ctx.seed, buffer_class, buffer_kwargs), budget,
                               curves, self.checkpoint(ctx))
        return {"policy.pt": model.policy}, _report(data, monitor, curves), meta

    def rollout(self, ctx: RunContext, store: ModelStore, task_seeds: list[int], video_dir: Path | None,
                num_videos: int) -> list[Episode]:
        cfg: AbstractHERConfig = self.config(ctx)
        meta = store.manifest["meta"]
        system = ctx.eval_system()
        if "policy.pt" not in store.manifest["files"] or not _same_objects(system, meta):  # no learned edges
            return evaluate_planner(AbstractPlanner(system, ctx.eval_planner()), system, task_seeds, self.name,
                                    video_dir, num_videos, ctx.progress, on_episode=ctx.on_episode)
        space = goal_observation_space(meta["obs_dim"], len(meta["atoms"]), multi_hot=True)
        policy = sac_policy(space, meta["act_dim"], cfg.sac.net_arch)
        policy.load_state_dict(store.load_state("policy.pt"))
        policy.set_training_mode(False)
        objects = feature_objects(system)

        def act(state: ObjectCentricState, goal: np.ndarray, rng: np.random.Generator | None) -> np.ndarray:
            obs = {"observation": task_observation(state, objects)[None],
                   "achieved_goal": system.atom_masks(state)[0].astype(np.float32)[None], "desired_goal": goal[None]}
            with torch.no_grad():
                action, _ = policy.predict(obs, deterministic=True)
            return np.asarray(action[0], dtype=np.float64)

        targets = [parse_atoms(t, meta["object_types"]) for t in meta["targets"]]
        provider = goal_provider(system, targets, act, "her", 1, False)
        planner = AbstractPlanner(system, ctx.eval_planner(), provider)
        return evaluate_planner(planner, system, task_seeds, self.name, video_dir, num_videos, ctx.progress, on_episode=ctx.on_episode)
