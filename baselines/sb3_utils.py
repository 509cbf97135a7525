"""stable-baselines3 glue shared by the PPO, SAC+HER, HRL and Abstract baselines: configs, the vector env,
the callback that counts real env steps, logs learning curves and stops at the budget."""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from slap_bench.baselines.common import CurveLogger, SaveSchedule, TrainingCheckpoint
from slap_bench.baselines.vec_env import check_vec_env
from slap_bench.io import OMIT_IF_DEFAULT
from slap_bench.shortcuts.mdp import gaussian_mean_std


@dataclass(frozen=True)
class SB3PPOConfig:
    """SB3 PPO settings. ``total_env_steps`` counts real env steps (an HRL decision that runs a skill
    counts every step of it). ``n_envs > 1`` uses ``SubprocVecEnv`` (one process per env) unless ``vec_env``
    is ``"batched"``."""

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
    # Upper bound on the Gaussian's log std, applied after every optimizer step (None: SB3's unbounded one).
    # Without a task reward the entropy bonus raises it by about the learning rate per step; once the std
    # passes ~1e19 its square overflows float32 and PPO stops on NaN. Actions are clipped to the box, so a
    # std beyond e^2 only saturates them further: bounding it there changes almost nothing else.
    max_log_std: float | None = field(default=None, metadata=OMIT_IF_DEFAULT)
    # How the n_envs envs run (baselines/vec_env.py): "subproc", a process each, or "batched", one
    # simulator holding them all; ``sim_backend`` (batched only) replaces the training envs' backend, e.g.
    # "physx_cuda" for the ManiSkill tasks on a GPU. Evaluation always runs on the env's benchmark backend.
    vec_env: str = field(default="subproc", metadata=OMIT_IF_DEFAULT)
    sim_backend: str | None = field(default=None, metadata=OMIT_IF_DEFAULT)

    def __post_init__(self) -> None:
        check_vec_env(self.vec_env, self.sim_backend)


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
    # Parallel envs, as SB3PPOConfig's (one env unless set). SB3 runs ``gradient_steps`` updates per
    # ``train_freq`` vector steps, i.e. per n_envs * train_freq env steps.
    n_envs: int = field(default=1, metadata=OMIT_IF_DEFAULT)
    vec_env: str = field(default="subproc", metadata=OMIT_IF_DEFAULT)
    sim_backend: str | None = field(default=None, metadata=OMIT_IF_DEFAULT)

    def __post_init__(self) -> None:
        check_vec_env(self.vec_env, self.sim_backend)


def make_vec_env(env_fns: Sequence[Callable[[], gym.Env]]):
    """``SubprocVecEnv`` when there are several envs (parallel on the CPU), else ``DummyVecEnv``."""
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    if len(env_fns) > 1:
        return SubprocVecEnv(list(env_fns), start_method="spawn")
    return DummyVecEnv(list(env_fns))


def ppo_model(vec: Any, cfg: SB3PPOConfig, seed: int):
    from stable_baselines3 import PPO

    model = PPO(
        "MlpPolicy", vec, n_steps=cfg.n_steps, batch_size=cfg.batch_size, n_epochs=cfg.n_epochs,
        learning_rate=cfg.learning_rate, gamma=cfg.gamma, gae_lambda=cfg.gae_lambda, clip_range=cfg.clip_range,
        ent_coef=cfg.ent_coef, vf_coef=cfg.vf_coef, max_grad_norm=cfg.max_grad_norm,
        policy_kwargs=dict(net_arch=dict(pi=list(cfg.net_arch), vf=list(cfg.net_arch)), activation_fn=torch.nn.Tanh),
        seed=seed, device="cpu", verbose=0,
    )
    if cfg.max_log_std is not None:
        bound_log_std(model.policy, cfg.max_log_std)
    return model


def bound_log_std(policy: Any, max_log_std: float) -> None:
    """Clamp ``policy.log_std`` to at most ``max_log_std`` after every step of its optimizer (see
    ``SB3PPOConfig.max_log_std``); also clamps it now."""

    def clamp(*_: Any) -> None:
        with torch.no_grad():
            policy.log_std.clamp_(max=max_log_std)

    clamp()
    policy.optimizer.register_step_post_hook(clamp)


CHECKPOINT_EVERY = 50_000  # env steps between training checkpoints of every baseline (TrainingCheckpoint)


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
            self.schedule = SaveSchedule(every)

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
            if checkpoint is None or not self.schedule.due(self.env_steps, budget):
                return
            checkpoint.save({
                "env_steps": self.env_steps, "episodes": self.episodes, "successes": self.successes,
                **model_state(self.model), "curves": curves.state(),
            })

        def restore(self, model: Any, state: dict[str, Any]) -> None:
            restore_model_state(model, state)
            self.env_steps = self.resumed_from = int(state["env_steps"])
            self.episodes, self.successes = int(state["episodes"]), int(state["successes"])
            self.schedule.skip_to(self.env_steps)
            curves.restore(state["curves"])
            self.resumed_wall_clock_s = float(state["curves"]["wall_clock_s"])

    return Monitor()


def _optimizers(model: Any) -> dict[str, Any]:
    """The optimizers of an SB3 model by name: the actor-critic's (PPO), or actor, critic and entropy
    coefficient (SAC)."""
    if hasattr(model, "actor") and hasattr(model, "critic"):
        found = {"actor": model.actor.optimizer, "critic": model.critic.optimizer}
        if getattr(model, "ent_coef_optimizer", None) is not None:
            found["ent_coef"] = model.ent_coef_optimizer
        return found
    return {"policy": model.policy.optimizer}


# Replay-buffer arrays saved with a checkpoint: the filled rows of each (HER's episode bookkeeping included)
_BUFFER_ROWS = ("actions", "rewards", "dones", "timeouts", "ep_start", "ep_length")


def _buffer_state(buffer: Any) -> dict[str, Any]:
    rows = buffer.buffer_size if buffer.full else buffer.pos

    def cut(array: np.ndarray) -> torch.Tensor:
        return torch.from_numpy(np.ascontiguousarray(array[:rows]).copy())

    state: dict[str, Any] = {"pos": int(buffer.pos), "full": bool(buffer.full), "rows": int(rows)}
    for name in ("observations", "next_observations"):
        arrays = getattr(buffer, name)
        state[name] = {k: cut(v) for k, v in arrays.items()} if isinstance(arrays, dict) else cut(arrays)
    state.update({name: cut(getattr(buffer, name)) for name in _BUFFER_ROWS if hasattr(buffer, name)})
    if hasattr(buffer, "_current_ep_start"):
        state["current_ep_start"] = torch.from_numpy(buffer._current_ep_start.copy())
    return state


def _restore_buffer(buffer: Any, state: dict[str, Any]) -> None:
    rows = int(state["rows"])
    for name in ("observations", "next_observations"):
        arrays, saved = getattr(buffer, name), state[name]
        if isinstance(arrays, dict):
            for k in arrays:
                arrays[k][:rows] = saved[k].numpy()
        else:
            arrays[:rows] = saved.numpy()
    for name in _BUFFER_ROWS:
        if name in state:
            getattr(buffer, name)[:rows] = state[name].numpy()
    buffer.pos, buffer.full = int(state["pos"]), bool(state["full"])
    if "current_ep_start" in state:
        buffer._current_ep_start[:] = state["current_ep_start"].numpy()
        # The envs start new episodes: close the one that was under way (HER samples only whole episodes).
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            buffer.truncate_last_trajectory()


def model_state(model: Any) -> dict[str, Any]:
    """What a checkpoint keeps of an SB3 model (tensors and numbers only): the policy (SAC's includes its
    critics and target critics), every optimizer, SAC's entropy coefficient, the step and update counters,
    and an off-policy model's replay buffer (its filled rows: 188 bytes per Obstacle 2D transition, so ~190 MB at 1e6)."""
    state: dict[str, Any] = {
        "num_timesteps": int(model.num_timesteps), "n_updates": int(getattr(model, "_n_updates", 0)),
        "policy": model.policy.state_dict(),
        "optimizers": {name: opt.state_dict() for name, opt in _optimizers(model).items()},
    }
    if getattr(model, "log_ent_coef", None) is not None:
        state["log_ent_coef"] = model.log_ent_coef.detach().clone()
    if getattr(model, "replay_buffer", None) is not None:
        state["replay_buffer"] = _buffer_state(model.replay_buffer)
    return state


def restore_model_state(model: Any, state: dict[str, Any]) -> None:
    """Inverse of :func:`model_state` on a freshly built model of the same settings."""
    model.policy.load_state_dict(state["policy"])
    saved = state["optimizers"] if "optimizers" in state else {"policy": state["optimizer"]}  # PPO's first format
    for name, opt in _optimizers(model).items():
        opt.load_state_dict(saved[name])
    if "log_ent_coef" in state:
        with torch.no_grad():
            model.log_ent_coef.copy_(state["log_ent_coef"])
    if "replay_buffer" in state:
        _restore_buffer(model.replay_buffer, state["replay_buffer"])
    model.num_timesteps, model._n_updates = int(state["num_timesteps"]), int(state["n_updates"])


def learn(model: Any, budget: int, monitor: Any, checkpoint: TrainingCheckpoint | None = None) -> None:
    """``model.learn`` until ``monitor`` has counted ``budget`` real env steps. With ``checkpoint``, a run
    that an earlier process left unfinished continues from its last checkpoint (policy, optimizer, counters
    and learning curve; the envs start new episodes), and progress is saved as training goes."""
    state = checkpoint.load() if checkpoint is not None else None
    if state is not None:
        monitor.restore(model, state)
    model.learn(total_timesteps=budget, callback=monitor, reset_num_timesteps=state is None)


def train(vec: Any, build: Callable[[Any], Any], budget: int, curves: CurveLogger,
          checkpoint: TrainingCheckpoint | None = None) -> tuple[Any, Any]:
    """Build an SB3 model on ``vec`` and train it for ``budget`` real env steps (:func:`make_monitor`,
    resuming from and saving to ``checkpoint``: :func:`learn`); closes ``vec`` and the curve. Returns the
    model and the monitor (for :func:`train_summary`)."""
    monitor = make_monitor(budget, curves, checkpoint)
    try:
        model = build(vec)
        learn(model, budget, monitor, checkpoint)
    finally:
        vec.close()
    curves.close(monitor.env_steps)
    return model, monitor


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
    return gaussian_mean_std(policy, obs)[0].astype(np.float64)
