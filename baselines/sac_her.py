"""Pure RL (SAC+HER): SB3 SAC with a ``HerReplayBuffer`` ("future" relabelling) on the full task.

The goal-conditioned MDP (:class:`HerTaskEnv`) is the full task (:class:`~slap_bench.baselines.common.TaskEnv`)
with a GoalEnv-style dict observation: ``observation`` = every object's features, ``achieved_goal`` = the
goal-relevant features (:class:`GoalSpec`: by default the positions of the objects named in the goal atoms
other than the robot, i.e. the target block's ``(x, y)`` in Obstacle 2D), ``desired_goal`` = their values in
a goal state (the target block on the region centre, on the floor). Reward: 0 when the achieved goal is
within ``tolerance`` (0.01, the paper's) of the desired goal, else −1 (the vectorized ``compute_reward``
that HER relabels with); the episode terminates on the env's own success (which also needs the gripper
empty) and truncates at ``max_episode_steps``. Actions are the shared ``[-1, 1]^d`` box scaled to the env's.

An environment can fix its goal features by defining ``System.her_goal() -> GoalSpec``; otherwise they are
derived as above, with the desired values read from the final state of a Pure Planning solution of the
first training task.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from slap_bench.abstractions.structs import ObjectCentricState, to_numpy
from slap_bench.abstractions.system import System
from slap_bench.baselines.base import BaselineMethod
from slap_bench.baselines.common import (
    CurveLogger,
    EpisodeRunner,
    ModelStore,
    TaskEnv,
    evaluate_episodes,
    feature_objects,
    goal_observation_space,
    seed_everything,
    task_observation,
)
from slap_bench.baselines.ppo import mismatch_episodes, observation_dim
from slap_bench.baselines.sb3_utils import SB3SACConfig, make_vec_env, train, train_summary
from slap_bench.baselines.vec_env import BatchedTaskVecEnv, batched_system
from slap_bench.harness.method import RunContext
from slap_bench.planning.planner import Episode
from slap_bench.shortcuts.mdp import scale_action

POSITION_FEATURES = ("x", "y", "z")


@dataclass(frozen=True)
class GoalSpec:
    """Goal features: ``(object name, feature name)`` pairs, their desired values, and the success radius.
    ``reference[i]`` (optional): an object whose same feature is subtracted from feature ``i``, so that a
    goal relative to an object that moves between tasks (Obstacle Tower's pad) has one desired value."""

    features: tuple[tuple[str, str], ...]
    desired: tuple[float, ...]
    tolerance: float = 0.01
    reference: tuple[str | None, ...] = ()

    def achieved(self, state: ObjectCentricState) -> np.ndarray:
        """The goal features of env 0, float32 ``(G,)``."""
        return self.achieved_batch(state)[0]

    def achieved_batch(self, state: ObjectCentricState) -> np.ndarray:
        """The goal features of every env, float32 ``(B, G)``."""
        def value(name: str, feature: str) -> np.ndarray:
            return np.asarray(to_numpy(state.get(state.object(name), feature)), dtype=np.float64).reshape(-1)

        refs = self.reference or (None,) * len(self.features)
        columns = [value(o, f) - (0.0 if r is None else value(r, f)) for (o, f), r in zip(self.features, refs, strict=True)]
        return np.stack(columns, axis=1).astype(np.float32)

    def record(self) -> dict[str, Any]:
        out: dict[str, Any] = {"features": [list(f) for f in self.features], "desired": list(self.desired),
                               "tolerance": self.tolerance}
        if any(r is not None for r in self.reference):
            out["reference"] = list(self.reference)
        return out

    @classmethod
    def from_record(cls, data: dict[str, Any]) -> GoalSpec:
        return cls(tuple(tuple(f) for f in data["features"]), tuple(data["desired"]), data["tolerance"],
                   tuple(data.get("reference", ())))


def derive_goal_spec(system: System, task_seed: int, planner_config: Any, tolerance: float = 0.01) -> GoalSpec:
    """``system.her_goal()`` if the system defines it; else the positions of the non-robot objects of the
    goal atoms, with desired values from the goal state Pure Planning reaches on ``task_seed``. In a goal
    atom that relates two objects with positions (``On(T, target)`` in Obstacle Tower, whose pad moves
    between tasks) the first is taken relative to the last; objects without features (Obstacle 2D's fixed
    region) give absolute positions."""
    own = getattr(system, "her_goal", None)
    if callable(own):
        return own()
    from slap_bench.planning.planner import AbstractPlanner

    def positioned(o: Any) -> bool:
        return o.type != system.robot_type and system.feature_dim(o.type) > 0

    relative: dict[Any, Any] = {}
    for atom in sorted(system.goal()):
        objs = [o for o in atom.objects if positioned(o)]
        if len(objs) >= 2 and objs[0] not in relative:
            relative[objs[0]] = objs[-1]
    references = set(relative.values()) - set(relative)  # the reference itself is no goal feature
    objects = sorted({o for atom in system.goal() for o in atom.objects if positioned(o)} - references)
    pairs = [(o, f) for o in objects for f in system.feature_names[o.type] if f in POSITION_FEATURES]
    features = tuple((o.name, f) for o, f in pairs)
    if not features:
        raise ValueError(f"{system.name}: no positional goal features; define System.her_goal()")
    reference = tuple(relative[o].name if o in relative else None for o, _ in pairs) if relative else ()
    env = system.make_env(1)
    episode = AbstractPlanner(system, planner_config).solve(env, task_seed)
    if not episode.success:
        raise ValueError(f"{system.name}: Pure Planning did not solve task {task_seed}; define System.her_goal()")
    spec = GoalSpec(features, (0.0,) * len(features), tolerance, reference)
    return GoalSpec(features, tuple(float(v) for v in spec.achieved(system.perceive(env))), tolerance, reference)


def goal_distance(achieved: np.ndarray, desired: np.ndarray) -> np.ndarray:
    """``||achieved - desired||`` (float64) of one goal or of a batch ``(n, G)`` -> ``(n,)``."""
    return np.linalg.norm(np.asarray(achieved, np.float64) - np.asarray(desired, np.float64), axis=-1)


def goal_reward(achieved: np.ndarray, desired: np.ndarray, tolerance: float) -> np.ndarray:
    """0 where ``||achieved - desired|| <= tolerance``, else −1; works on one goal or a batch ``(n, G)``."""
    return -(goal_distance(achieved, desired) > tolerance).astype(np.float32)


class HerTaskEnv(TaskEnv):
    """The full task as a GoalEnv (dict observation, vectorized ``compute_reward``)."""

    def __init__(self, system_factory: Any, task_seeds: list[int], goal: GoalSpec, max_steps: int | None = None):
        super().__init__(system_factory, task_seeds, max_steps)
        self.goal = goal
        self.desired = np.asarray(goal.desired, dtype=np.float32)
        self.observation_space = goal_observation_space(self.observation_space.shape[0], len(goal.features))

    def goal_obs(self, state: ObjectCentricState) -> dict[str, np.ndarray]:
        return {"observation": task_observation(state, self.objects), "achieved_goal": self.goal.achieved(state),
                "desired_goal": self.desired.copy()}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        gym.Env.reset(self, seed=seed)
        return self.goal_obs(self._reset_task(options)), {}

    def step(self, action: np.ndarray):
        state, success = self.step_env(scale_action(self.system, action))
        obs = self.goal_obs(state)
        reward = float(self.compute_reward(obs["achieved_goal"], obs["desired_goal"], {}))
        truncated = self._t >= self.max_steps and not success
        return obs, reward, success, truncated, {"is_success": success, "env_steps": 1, "episode_env_steps": self._t}

    def compute_reward(self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any) -> np.ndarray:
        return goal_reward(achieved_goal, desired_goal, self.goal.tolerance)


class BatchedHerVecEnv(BatchedTaskVecEnv):
    """:class:`HerTaskEnv` with ``num_envs`` envs in one simulator (:class:`BatchedTaskVecEnv`): the same dict
    observations, ``(N, ·)`` per key, reward from :meth:`compute_reward`."""

    def __init__(self, system: System, task_seeds: list[int], goal: GoalSpec, num_envs: int,
                 max_steps: int | None = None):
        self.goal = goal
        self.desired = np.asarray(goal.desired, dtype=np.float32)
        super().__init__(system, task_seeds, num_envs, max_steps)

    def _observation_space(self, dim: int) -> gym.spaces.Space:
        return goal_observation_space(dim, len(self.goal.features))

    def _observe(self, state: ObjectCentricState) -> dict[str, np.ndarray]:
        return {"observation": state.projection(self.objects), "achieved_goal": self.goal.achieved_batch(state),
                "desired_goal": np.tile(self.desired, (self.num_envs, 1))}

    def _rewards(self, obs: Any, success: np.ndarray) -> np.ndarray:
        return self.compute_reward(obs["achieved_goal"], obs["desired_goal"], {})

    def compute_reward(self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any) -> np.ndarray:
        return goal_reward(achieved_goal, desired_goal, self.goal.tolerance)


@dataclass(frozen=True)
class SACHERConfig:
    sac: SB3SACConfig
    tolerance: float = 0.01
    train_episode_steps: int | None = None


def sac_policy(observation_space: gym.spaces.Dict, action_dim: int, net_arch: tuple[int, ...]):
    from stable_baselines3.sac.policies import MultiInputPolicy

    space = gym.spaces.Box(-1.0, 1.0, shape=(action_dim,), dtype=np.float32)
    return MultiInputPolicy(observation_space, space, lr_schedule=lambda _: 0.0, net_arch=list(net_arch))


def sac_model(vec: Any, cfg: SB3SACConfig, seed: int, replay_buffer_class: Any = None,
              replay_buffer_kwargs: dict[str, Any] | None = None):
    from stable_baselines3 import SAC
    from stable_baselines3.her.her_replay_buffer import HerReplayBuffer

    kwargs = {"n_sampled_goal": cfg.n_sampled_goal, "goal_selection_strategy": cfg.goal_selection_strategy,
              **(replay_buffer_kwargs or {})}
    return SAC(
        "MultiInputPolicy", vec, learning_rate=cfg.learning_rate, buffer_size=cfg.buffer_size,
        learning_starts=cfg.learning_starts, batch_size=cfg.batch_size, tau=cfg.tau, gamma=cfg.gamma,
        train_freq=cfg.train_freq, gradient_steps=cfg.gradient_steps, ent_coef=cfg.ent_coef,
        replay_buffer_class=replay_buffer_class or HerReplayBuffer, replay_buffer_kwargs=kwargs,
        # fused Adam: one gradient step per env step makes the optimizer a large share of SAC's CPU cost; same
        # update rule, 1.1-1.7x the env steps/s of torch's default (scripts/bench_sac_optimizer.py, shared CPU)
        policy_kwargs=dict(net_arch=list(cfg.net_arch), optimizer_kwargs={"fused": True}), seed=seed, device="cpu",
        verbose=0,
    )


class SACHERBaseline(BaselineMethod):
    name = "sac_her"
    description = "Pure RL: SB3 SAC + HER (future) on the full task, goal = target position within 0.01"

    def fit(self, ctx: RunContext):
        cfg: SACHERConfig = self.config(ctx)
        seed_everything(ctx.seed)
        system = ctx.system_factory()
        episode = cfg.train_episode_steps or system.max_episode_steps
        if cfg.sac.learning_starts < episode:  # SB3's HER buffer cannot sample before an episode has ended
            raise ValueError(f"learning_starts={cfg.sac.learning_starts} < the training episode length {episode}")
        goal = derive_goal_spec(system, ctx.train_seeds[0], ctx.preset.slap.planner, cfg.tolerance)
        if cfg.sac.vec_env == "batched":
            vec = BatchedHerVecEnv(batched_system(ctx.system_factory, cfg.sac.n_envs, cfg.sac.sim_backend),
                                   list(ctx.train_seeds), goal, cfg.sac.n_envs, cfg.train_episode_steps)
        else:
            vec = make_vec_env([functools.partial(HerTaskEnv, ctx.system_factory, list(ctx.train_seeds), goal,
                                                  cfg.train_episode_steps)] * cfg.sac.n_envs)
        curves = CurveLogger(ctx.out_dir, cfg.sac.log_every, system.max_episode_steps, f"{self.name} ({ctx.env_name})")
        model, monitor = train(vec, lambda v: sac_model(v, cfg.sac, ctx.seed), cfg.sac.total_env_steps, curves,
                               self.checkpoint(ctx))
        report = train_summary(monitor, curves)
        meta = {"obs_dim": observation_dim(system), "act_dim": int(system.action_space.shape[0]),
                "goal": goal.record()}
        report["goal"] = meta["goal"]
        return {"policy.pt": model.policy}, report, meta

    def rollout(self, ctx: RunContext, store: ModelStore, task_seeds: list[int], video_dir: Path | None,
                num_videos: int) -> list[Episode]:
        cfg: SACHERConfig = self.config(ctx)
        meta = store.manifest["meta"]
        system = ctx.eval_system()
        if observation_dim(system) != meta["obs_dim"]:
            return mismatch_episodes(task_seeds, system.max_episode_steps,
                                     f"policy observes {meta['obs_dim']} features, this env has {observation_dim(system)}")
        goal = GoalSpec.from_record(meta["goal"])
        objects = feature_objects(system)
        space = goal_observation_space(meta["obs_dim"], len(goal.features))
        policy = sac_policy(space, meta["act_dim"], cfg.sac.net_arch)
        policy.load_state_dict(store.load_state("policy.pt"))
        policy.set_training_mode(False)
        desired = np.asarray(goal.desired, dtype=np.float32)

        def run(runner: EpisodeRunner) -> None:
            while not runner.done:
                started = time.perf_counter()
                obs = {"observation": task_observation(runner.state, objects)[None],
                       "achieved_goal": goal.achieved(runner.state)[None], "desired_goal": desired[None]}
                action, _ = policy.predict(obs, deterministic=True)
                runner.decision_time_s += time.perf_counter() - started
                runner.step(scale_action(system, np.asarray(action[0])), self.name)

        return evaluate_episodes(system, task_seeds, self.name, run, video_dir, num_videos, ctx.on_episode)
