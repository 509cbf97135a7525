"""stable-baselines3 glue shared by the PPO, SAC+HER, HRL and Abstract baselines: configs, the vector env,
the callback that counts real env steps, logs learning curves and stops at the budget."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from slap_bench.baselines.common import CurveLogger


@dataclass(frozen=True)
class SB3PPOConfig:
    """SB3 PPO settings. ``total_env_steps`` counts real env steps (an HRL decision that runs a skill
    counts every step of it). ``n_envs > 1`` uses ``SubprocVecEnv`` (one process per env)."""

    total_env_steps: int
    n_envs: int = 1
    n_steps: int = 100
    batch_size: int = 16
    n_epochs: int = 10
    learning_rate: float = 3e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.05
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    net_arch: tuple[int, ...] = (64, 64)
    log_every: int = 10_000  # env steps per learning-curve row


@dataclass(frozen=True)
class SB3SACConfig:
    """SB3 SAC (+ HER) settings; ``n_sampled_goal`` k gives a relabelling ratio of k / (k + 1)."""

    total_env_steps: int
    learning_rate: float = 3e-4
    buffer_size: int = 1_000_000
    batch_size: int = 16
    tau: float = 0.005
    gamma: float = 0.99
    learning_starts: int = 1000
    train_freq: int = 1
    gradient_steps: int = 1
    ent_coef: str = "auto"
    net_arch: tuple[int, ...] = (256, 256)
    n_sampled_goal: int = 4
    goal_selection_strategy: str = "future"
    log_every: int = 10_000


def make_vec_env(env_fns: Sequence[Callable[[], gym.Env]]):
    """``SubprocVecEnv`` when there are several envs (parallel on the CPU), else ``DummyVecEnv``."""
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    if len(env_fns) > 1:
        return SubprocVecEnv(list(env_fns), start_method="spawn")
    return DummyVecEnv(list(env_fns))


def ppo_model(vec: Any, cfg: SB3PPOConfig, seed: int):
    from stable_baselines3 import PPO

    return PPO(
        "MlpPolicy", vec, n_steps=cfg.n_steps, batch_size=cfg.batch_size, n_epochs=cfg.n_epochs,
        learning_rate=cfg.learning_rate, gamma=cfg.gamma, gae_lambda=cfg.gae_lambda, clip_range=cfg.clip_range,
        ent_coef=cfg.ent_coef, vf_coef=cfg.vf_coef, max_grad_norm=cfg.max_grad_norm,
        policy_kwargs=dict(net_arch=dict(pi=list(cfg.net_arch), vf=list(cfg.net_arch)), activation_fn=torch.nn.Tanh),
        seed=seed, device="cpu", verbose=0,
    )


def make_monitor(budget: int, curves: CurveLogger):
    """A callback that sums ``info["env_steps"]`` (real env steps per transition), records every finished
    episode (``info["is_success"]``, ``info["episode_env_steps"]``) in ``curves``, and stops at ``budget``."""
    from stable_baselines3.common.callbacks import BaseCallback

    class Monitor(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.env_steps = 0
            self.episodes = 0
            self.successes = 0

        def _on_step(self) -> bool:
            for done, info in zip(self.locals["dones"], self.locals["infos"], strict=True):
                self.env_steps += int(info.get("env_steps", 1))
                if done:
                    ok = bool(info.get("is_success", False))
                    self.episodes += 1
                    self.successes += ok
                    curves.episode(ok, int(info.get("episode_env_steps", 0)))
            curves.steps(self.env_steps)
            return self.env_steps < budget

    return Monitor()


def train_summary(monitor: Any, curves: CurveLogger) -> dict[str, Any]:
    last = [r for r in curves.rows if r["success_rate"] == r["success_rate"]]  # not NaN
    return {
        "env_steps": {"train": int(monitor.env_steps)},
        "train_episodes": int(monitor.episodes),
        "train_success_rate": monitor.successes / monitor.episodes if monitor.episodes else 0.0,
        "train_success_rate_last": last[-1]["success_rate"] if last else None,
    }


def gaussian_mean(policy: Any, obs: np.ndarray) -> np.ndarray:
    """Deterministic action of an SB3 actor-critic (the Gaussian mean), unclipped, float64."""
    with torch.no_grad():
        dist = policy.get_distribution(torch.as_tensor(obs[None], dtype=torch.float32)).distribution
        return dist.mean[0].numpy().astype(np.float64)
