"""Pure RL (PPO): one flat SB3 PPO policy on the full task, sparse reward.

MDP (:class:`~slap_bench.baselines.common.TaskEnv`): reset to a training task, observe every object's
features (object-centric state), act in ``[-1, 1]^d`` scaled to the env's action box, reward −1 per env
step, the episode ends at the goal (the env's success) or at ``max_episode_steps``. Evaluation runs the
deterministic policy (the Gaussian mean) for at most ``max_episode_steps`` steps on each test task.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from slap_bench.baselines.base import BaselineMethod
from slap_bench.baselines.common import (
    CurveLogger,
    EpisodeRunner,
    ModelStore,
    TaskEnv,
    evaluate_episodes,
    feature_objects,
    seed_everything,
    task_observation,
)
from slap_bench.baselines.sb3_utils import (
    SB3PPOConfig,
    gaussian_mean,
    make_vec_env,
    ppo_model,
    train,
    train_summary,
)
from slap_bench.baselines.vec_env import BatchedTaskVecEnv, batched_system
from slap_bench.harness.method import RunContext
from slap_bench.planning.planner import Episode
from slap_bench.shortcuts.mdp import scale_action
from slap_bench.shortcuts.training import build_policy


@dataclass(frozen=True)
class PPOBaselineConfig:
    ppo: SB3PPOConfig
    train_episode_steps: int | None = None  # None: the env's max_episode_steps


def observation_dim(system: Any) -> int:
    return sum(system.feature_dim(o.type) for o in feature_objects(system))


def load_actor_critic(store: ModelStore, name: str, obs_dim: int, act_dim: int, net_arch: tuple[int, ...]):
    policy = build_policy(obs_dim, act_dim, tuple(net_arch))
    policy.load_state_dict(store.load_state(name))
    policy.set_training_mode(False)
    return policy


def mismatch_episodes(task_seeds: list[int], limit: int, message: str) -> list[Episode]:
    """Failed episodes for an eval env a flat policy cannot observe (other objects than in training)."""
    return [Episode(t, False, limit, 0, 0.0, 0, 0, failure=message) for t in task_seeds]


class PPOBaseline(BaselineMethod):
    name = "ppo"
    description = "Pure RL: flat SB3 PPO on the full task, sparse -1/step reward, object-centric state"

    def fit(self, ctx: RunContext):
        cfg: PPOBaselineConfig = self.config(ctx)
        seed_everything(ctx.seed)
        system = ctx.system_factory()
        make = functools.partial(TaskEnv, ctx.system_factory, list(ctx.train_seeds), cfg.train_episode_steps)
        if cfg.ppo.vec_env == "batched":
            vec = BatchedTaskVecEnv(batched_system(ctx.system_factory, cfg.ppo.n_envs, cfg.ppo.sim_backend),
                                    list(ctx.train_seeds), cfg.ppo.n_envs, cfg.train_episode_steps)
        else:
            vec = make_vec_env([make] * cfg.ppo.n_envs)
        curves = CurveLogger(ctx.out_dir, cfg.ppo.log_every, system.max_episode_steps, f"{self.name} ({ctx.env_name})")
        model, monitor = train(vec, lambda v: ppo_model(v, cfg.ppo, ctx.seed), cfg.ppo.total_env_steps, curves,
                               self.checkpoint(ctx))
        report = train_summary(monitor, curves)
        meta = {"obs_dim": observation_dim(system), "act_dim": int(system.action_space.shape[0])}
        return {"policy.pt": model.policy}, report, meta

    def rollout(self, ctx: RunContext, store: ModelStore, task_seeds: list[int], video_dir: Path | None,
                num_videos: int) -> list[Episode]:
        cfg: PPOBaselineConfig = self.config(ctx)
        meta = store.manifest["meta"]
        system = ctx.eval_system()
        if observation_dim(system) != meta["obs_dim"]:
            return mismatch_episodes(task_seeds, system.max_episode_steps,
                                     f"policy observes {meta['obs_dim']} features, this env has {observation_dim(system)}")
        policy = load_actor_critic(store, "policy.pt", meta["obs_dim"], meta["act_dim"], cfg.ppo.net_arch)
        objects = feature_objects(system)

        def run(runner: EpisodeRunner) -> None:
            while not runner.done:
                started = time.perf_counter()
                action = gaussian_mean(policy, task_observation(runner.state, objects))
                runner.decision_time_s += time.perf_counter() - started
                runner.step(scale_action(system, np.clip(action, -1.0, 1.0)), self.name)

        return evaluate_episodes(system, task_seeds, self.name, run, video_dir, num_videos, ctx.on_episode)
