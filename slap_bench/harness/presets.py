"""Named, typed presets per environment: ``smoke`` (CI-sized), ``default`` (the README's main job) and
``paper`` (the paper's values). Every results file records the preset it ran with, verbatim."""

from __future__ import annotations

from dataclasses import dataclass

from slap_bench.planning.planner import PlannerConfig
from slap_bench.shortcuts.pruning import PruningConfig
from slap_bench.shortcuts.training import PPOConfig
from slap_bench.slap import SlapConfig


@dataclass(frozen=True)
class Preset:
    name: str
    description: str
    slap: SlapConfig
    num_train_tasks: int


def _obstacle2d() -> dict[str, Preset]:
    planner = PlannerConfig(max_nodes=1300, t_eval=50, max_expansions_per_node=None, max_replans=5)
    return {
        "smoke": Preset(
            "smoke",
            "CI-sized: 2 training tasks, 100 rollouts of 50 steps, 3 shortcuts x 6k PPO steps",
            SlapConfig(
                planner=planner,
                pruning=PruningConfig(n_rollout=100, t_rollout=50, k_rollout=1),
                ppo=PPOConfig(total_timesteps=6_000, n_envs=4, n_steps=64, batch_size=64),
                shortcut_horizon=50,
                max_shortcuts=3,
                train_useless=False,
            ),
            num_train_tasks=2,
        ),
        "default": Preset(
            "default",
            "Main job: 40 training tasks (more shortcut start states than the paper's 10), paper pruning (N=1000, T=100, K=1), value-ordered PPO (up to 100k "
            "steps per shortcut, 500k in all, early stopping), minibatch 64 (faster than the paper's 16 on CPU)",
            SlapConfig(
                planner=planner,
                pruning=PruningConfig(n_rollout=1000, t_rollout=100, k_rollout=1),
                ppo=PPOConfig(total_timesteps=100_000, n_envs=4, n_steps=64, batch_size=64),
                shortcut_horizon=50,
                max_shortcuts=150,
                rl_step_budget=500_000,
                train_useless=False,
                keep_grip=True,
            ),
            num_train_tasks=40,
        ),
        "paper": Preset(
            "paper",
            "Paper values: 10 training tasks, N=1000, T=100, K=1, PPO batch 16, 1000 episodes x 50 steps "
            "per shortcut (50k steps), lr 3e-4, entropy 0.01",
            SlapConfig(
                planner=planner,
                pruning=PruningConfig(n_rollout=1000, t_rollout=100, k_rollout=1),
                ppo=PPOConfig(total_timesteps=50_000, n_envs=1, n_steps=50, batch_size=16, window=100),
                shortcut_horizon=50,
                max_shortcuts=150,
            ),
            num_train_tasks=10,
        ),
    }


PRESETS: dict[str, dict[str, Preset]] = {"obstacle2d": _obstacle2d()}
