"""stable-baselines3 glue shared by the PPO, SAC+HER, HRL and Abstract baselines: configs, the vector env,
the callback that counts real env steps, logs learning curves and stops at the budget."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from slap_bench.baselines.common import CurveLogger, TrainingCheckpoint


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


CHECKPOINT_EVERY = 50_000  # env steps between training checkpoints (TrainingCheckpoint; ~100 kB each)


def make_monitor(budget: int, curves: CurveLogger, checkpoint: TrainingCheckpoint | None = None,
                 every: int | None = None):
    """A callback that sums ``info["env_steps"]`` (real env steps per transition), records every finished
    episode (``info["is_success"]``, ``info["episode_env_steps"]``) in ``curves``, and stops at ``budget``.
    With ``checkpoint`` it saves the run every ``every`` env steps (default ``CHECKPOINT_EVERY``; see
    :func:`learn`)."""
    from stable_baselines3.common.callbacks import BaseCallback

    every = CHECKPOINT_EVERY if every is None else every

    class Monitor(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.env_steps = 0
            self.episodes = 0
            self.successes = 0
            self.resumed_from = 0
            self.resumed_wall_clock_s = 0.0  # training wall clock of the stopped run, at its checkpoint
            self._next_save = every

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

        def _on_rollout_start(self) -> None:
            # between a policy update and the next rollout, where the policy, its optimizer and the counters agree
            if checkpoint is None or self.env_steps < self._next_save or self.env_steps >= budget:
                return
            while self._next_save <= self.env_steps:
                self._next_save += every
            model = self.model
            checkpoint.save({
                "env_steps": self.env_steps, "episodes": self.episodes, "successes": self.successes,
                "num_timesteps": int(model.num_timesteps), "n_updates": int(getattr(model, "_n_updates", 0)),
                "policy": model.policy.state_dict(), "optimizer": model.policy.optimizer.state_dict(),
                "curves": curves.state(),
            })

        def restore(self, model: Any, state: dict[str, Any]) -> None:
            model.policy.load_state_dict(state["policy"])
            model.policy.optimizer.load_state_dict(state["optimizer"])
            model.num_timesteps, model._n_updates = int(state["num_timesteps"]), int(state["n_updates"])
            self.env_steps = self.resumed_from = int(state["env_steps"])
            self.episodes, self.successes = int(state["episodes"]), int(state["successes"])
            while self._next_save <= self.env_steps:
                self._next_save += every
            curves.restore(state["curves"])
            self.resumed_wall_clock_s = float(state["curves"]["wall_clock_s"])

    return Monitor()


def learn(model: Any, budget: int, monitor: Any, checkpoint: TrainingCheckpoint | None = None) -> None:
    """``model.learn`` until ``monitor`` has counted ``budget`` real env steps. With ``checkpoint``, a run
    that an earlier process left unfinished continues from its last checkpoint (policy, optimizer, counters
    and learning curve; the envs start new episodes), and progress is saved as training goes."""
    state = checkpoint.load() if checkpoint is not None else None
    if state is not None:
        monitor.restore(model, state)
    model.learn(total_timesteps=budget, callback=monitor, reset_num_timesteps=state is None)


def train_summary(monitor: Any, curves: CurveLogger) -> dict[str, Any]:
    last = [r for r in curves.rows if r["success_rate"] == r["success_rate"]]  # not NaN
    return {
        "env_steps": {"train": int(monitor.env_steps)},
        "train_episodes": int(monitor.episodes),
        "train_success_rate": monitor.successes / monitor.episodes if monitor.episodes else 0.0,
        "train_success_rate_last": last[-1]["success_rate"] if last else None,
        "resumed_from_env_steps": int(getattr(monitor, "resumed_from", 0)),
        "resumed_from_wall_clock_s": round(float(getattr(monitor, "resumed_wall_clock_s", 0.0)), 2),
    }


def gaussian_mean(policy: Any, obs: np.ndarray) -> np.ndarray:
    """Deterministic action of an SB3 actor-critic (the Gaussian mean), unclipped, float64."""
    with torch.no_grad():
        dist = policy.get_distribution(torch.as_tensor(obs[None], dtype=torch.float32)).distribution
        return dist.mean[0].numpy().astype(np.float64)
