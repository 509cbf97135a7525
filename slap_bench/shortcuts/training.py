"""Training one PPO policy per shortcut (stable-baselines3), in parallel worker processes.

A worker gets a plain-data job, rebuilds the system from its factory, trains on the shortcut MDP,
evaluates the deterministic policy from every start state, and writes the policy weights (a torch
``state_dict``; loaded back with ``weights_only=True``, never unpickled) and a metrics file atomically.
"""

from __future__ import annotations

import io
import time
from collections import deque
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from slap_bench.abstractions.structs import AbstractState, Object
from slap_bench.abstractions.system import System
from slap_bench.io import atomic_write_bytes, atomic_write_json, sha256_bytes
from slap_bench.shortcuts.mdp import ShortcutEnv, policy_action, state_seed


@dataclass(frozen=True)
class PPOConfig:
    """Per-shortcut PPO settings (paper: lr 3e-4, 10 epochs, gamma 0.99, entropy 0.01, 64-64 tanh MLP)."""

    total_timesteps: int = 50_000
    n_envs: int = 4
    n_steps: int = 64
    batch_size: int = 64
    n_epochs: int = 10
    learning_rate: float = 3e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    ent_coef: float = 0.01
    net_arch: tuple[int, ...] = (64, 64)
    stop_success: float = 0.95  # early stop: success rate over the last `window` training episodes
    window: int = 100
    give_up_fraction: float = 0.4  # stop a shortcut that has never succeeded after this budget share


@dataclass
class TrainingJob:
    """Everything a worker needs (picklable plain data plus an importable system factory)."""

    shortcut_id: str
    system_factory: Callable[[], System]
    target: AbstractState
    start_states: np.ndarray
    policy_objects: list[Object]
    horizon: int
    keep_grip: bool
    grip_index: int
    stochastic: bool
    ppo: PPOConfig
    seed: int
    out_dir: str
    actions: str = "joint"  # the policy's action map (slap_bench.shortcuts.mdp.shortcut_actions)


@dataclass
class TrainingResult:
    shortcut_id: str
    env_steps: int
    wall_clock_s: float
    train_success: float
    eval_success: float
    eval_mean_length: float | None
    stopped: str
    policy_sha256: str
    extra: dict[str, Any] = field(default_factory=dict)


def build_policy(observation_dim: int, action_dim: int, net_arch: tuple[int, ...]):
    """The SB3 actor-critic used for every shortcut (built the same way for training and loading)."""
    from stable_baselines3.common.policies import ActorCriticPolicy

    obs_space = gym.spaces.Box(-np.inf, np.inf, shape=(observation_dim,), dtype=np.float32)
    act_space = gym.spaces.Box(-1.0, 1.0, shape=(action_dim,), dtype=np.float32)
    return ActorCriticPolicy(
        obs_space,
        act_space,
        lr_schedule=lambda _: 0.0,
        net_arch=dict(pi=list(net_arch), vf=list(net_arch)),
        activation_fn=torch.nn.Tanh,
    )


def load_policy(path: str | Path, observation_dim: int, action_dim: int, net_arch: tuple[int, ...]):
    policy = build_policy(observation_dim, action_dim, net_arch)
    state = torch.load(path, map_location="cpu", weights_only=True)
    policy.load_state_dict(state)
    policy.set_training_mode(False)
    return policy


def train_shortcut(job: TrainingJob) -> TrainingResult:
    """Train, evaluate and save one shortcut policy. Deterministic given ``job.seed`` on the CPU."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import DummyVecEnv

    torch.set_num_threads(1)
    started = time.perf_counter()
    system = job.system_factory()
    cfg = job.ppo

    def make_env() -> ShortcutEnv:
        return ShortcutEnv(
            system, job.target, job.start_states, job.policy_objects, job.horizon, job.keep_grip, job.grip_index,
            job.actions,
        )

    envs = [make_env for _ in range(cfg.n_envs)]
    vec = DummyVecEnv(envs)
    # Spread the start states over the parallel envs so each sees a different one first.
    for i, env in enumerate(vec.envs):
        env.unwrapped._next_start = i  # type: ignore[attr-defined]

    class EarlyStop(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.outcomes: deque[bool] = deque(maxlen=cfg.window)
            self.ever = False
            self.reason = "budget"

        def _on_step(self) -> bool:
            for done, info in zip(self.locals["dones"], self.locals["infos"], strict=True):
                if done:
                    ok = bool(info.get("is_success", False))
                    self.outcomes.append(ok)
                    self.ever |= ok
            if len(self.outcomes) == cfg.window and np.mean(self.outcomes) >= cfg.stop_success:
                self.reason = "converged"
                return False
            if not self.ever and self.num_timesteps >= cfg.give_up_fraction * cfg.total_timesteps:
                self.reason = "never succeeded"
                return False
            return True

    model = PPO(
        "MlpPolicy",
        vec,
        n_steps=cfg.n_steps,
        batch_size=cfg.batch_size,
        n_epochs=cfg.n_epochs,
        learning_rate=cfg.learning_rate,
        gamma=cfg.gamma,
        gae_lambda=cfg.gae_lambda,
        ent_coef=cfg.ent_coef,
        policy_kwargs=dict(net_arch=dict(pi=list(cfg.net_arch), vf=list(cfg.net_arch)), activation_fn=torch.nn.Tanh),
        seed=job.seed,
        device="cpu",
        verbose=0,
    )
    callback = EarlyStop()
    model.learn(total_timesteps=cfg.total_timesteps, callback=callback)
    env_steps = sum(e.unwrapped.env_steps for e in vec.envs)  # type: ignore[attr-defined]

    # Evaluate the policy as the planner will run it (same seeded sampling), once per start state.
    evaluator = make_env()
    successes, lengths = [], []
    for i in range(min(len(job.start_states), 64)):
        evaluator._next_start = i
        obs, _ = evaluator.reset()
        rng = np.random.default_rng([state_seed(obs), 0]) if job.stochastic else None
        reached = False
        for t in range(job.horizon):
            action = policy_action(model.policy, obs, rng)
            obs, _, terminated, truncated, _ = evaluator.step(action)
            if terminated:
                reached = True
                lengths.append(t + 1)
                break
            if truncated:
                break
        successes.append(reached)

    out = Path(job.out_dir)
    buffer = io.BytesIO()
    torch.save(model.policy.state_dict(), buffer)
    atomic_write_bytes(out / "policy.pt", buffer.getvalue())
    result = TrainingResult(
        shortcut_id=job.shortcut_id,
        env_steps=int(env_steps),
        wall_clock_s=time.perf_counter() - started,
        train_success=float(np.mean(callback.outcomes)) if callback.outcomes else 0.0,
        eval_success=float(np.mean(successes)) if successes else 0.0,
        eval_mean_length=float(np.mean(lengths)) if lengths else None,
        stopped=callback.reason,
        policy_sha256=sha256_bytes(buffer.getvalue()),
    )
    atomic_write_json(out / "metrics.json", asdict(result))
    return result
