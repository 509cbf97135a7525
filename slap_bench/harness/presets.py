"""Named, typed presets per environment: ``smoke`` (CI-sized), ``default`` (the README's main job) and
``paper`` (the paper's values). Every results file records the preset it ran with, verbatim."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from slap_bench.io import plain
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


@dataclass(frozen=True)
class MethodPreset:
    """A preset of a method with its own configuration (a method of your own: docs/adding_a_method.md).

    ``config`` is a dict or a dataclass of plain data (numbers, strings, lists, dicts); the results file
    records it verbatim beside ``num_train_tasks``, how many of the env's frozen training tasks the method
    gets (``RunContext.train_seeds``)."""

    name: str
    description: str
    num_train_tasks: int = 0
    config: Any = field(default_factory=dict)

    def record(self) -> dict[str, Any]:
        """What the results file records as the method's config."""
        return {"num_train_tasks": self.num_train_tasks, **plain(self.config)}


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


def _obstacle_tower() -> dict[str, Preset]:
    # Skills take 20-35 steps; t_eval leaves room for a re-grasp. One expansion per node: on test task
    # 10000, re-expanding nodes from costlier paths found the same 189-step plan with 34 % more simulation.
    # PhysX restores repeat bit for bit but do not continue a run exactly: restore the real env before each
    # edge so that executing a (chaotic) shortcut repeats its planned simulation (PlannerConfig docs).
    planner = PlannerConfig(max_nodes=1300, t_eval=150, max_expansions_per_node=1, max_replans=5,
                            restore_before_edges=True)
    return {
        "smoke": Preset(
            "smoke",
            "CI-sized: 1 training task, 10 rollouts of 100 steps (K=1), 2 shortcuts x 3k PPO steps",
            SlapConfig(
                planner=planner,
                pruning=PruningConfig(n_rollout=10, t_rollout=100, k_rollout=1),
                ppo=PPOConfig(total_timesteps=3_000, n_envs=2, n_steps=100, batch_size=50),
                shortcut_horizon=100,
                max_shortcuts=2,
                train_useless=False,
                keep_grip=True,
                max_path_simulations=300,
            ),
            num_train_tasks=1,
        ),
        "default": Preset(
            "default",
            "Fits 2 CPU cores in under 2 h: 10 training tasks (300 edge simulations per graph), paper pruning "
            "(N=100, T=300, K=5) from the 12 source nodes with the largest possible saving, gripper kept by "
            "shortcut policies (as in the reference, whose RL cannot grasp), value-ordered PPO up to 100k steps "
            "per shortcut, 400k in all; at planning 3 samples per shortcut edge plus up to 5 retries while all "
            "fail, each at most the 100-step training horizon",
            SlapConfig(
                planner=planner,
                pruning=PruningConfig(n_rollout=100, t_rollout=300, k_rollout=5),
                ppo=PPOConfig(total_timesteps=100_000, n_envs=4, n_steps=100, batch_size=100),
                shortcut_horizon=100,
                max_shortcuts=150,
                rl_step_budget=400_000,
                train_useless=False,
                keep_grip=True,
                max_path_simulations=300,
                prune_max_sources=12,
                # Knocking the tower over succeeds in ~40 % of samples: retries make a failed pair rare
                # (measured on test task 10000: 247 steps with 3 samples, 80 with retries, the 6th sample).
                shortcut_retries=5,
                shortcut_max_steps=100,
            ),
            num_train_tasks=10,
        ),
        "paper": Preset(
            "paper",
            "Paper values: 10 training tasks, N=100, T=300, K=5, t_eval 150, PPO batch 16, 100-step shortcut "
            "episodes, 3000 episodes per shortcut (300k steps), lr 3e-4, entropy 0.01, gripper kept",
            SlapConfig(
                planner=planner,
                pruning=PruningConfig(n_rollout=100, t_rollout=300, k_rollout=5),
                ppo=PPOConfig(total_timesteps=300_000, n_envs=1, n_steps=100, batch_size=16, window=100),
                shortcut_horizon=100,
                max_shortcuts=150,
                keep_grip=True,
            ),
            num_train_tasks=10,
        ),
    }


PRESETS: dict[str, dict[str, Preset]] = {"obstacle2d": _obstacle2d(), "obstacle_tower": _obstacle_tower()}


def _cluttered_drawer() -> dict[str, Preset]:
    # Skills take 10-35 steps (Reach ~25, Grasp ~10, Place ~33); t_eval 100 leaves room for slow releases
    # and bounds the cost of the Reach edges that cannot fit the fingers (they hold still until t_eval).
    planner = PlannerConfig(max_nodes=1300, t_eval=100, max_expansions_per_node=1, max_replans=5,
                            restore_before_edges=True)  # see _obstacle_tower
    return {
        "smoke": Preset(
            "smoke",
            "CI-sized: 1 training task, 10 rollouts of 100 steps (K=1), 2 shortcuts x 3k PPO steps",
            SlapConfig(
                planner=planner,
                pruning=PruningConfig(n_rollout=10, t_rollout=100, k_rollout=1),
                ppo=PPOConfig(total_timesteps=3_000, n_envs=2, n_steps=100, batch_size=50),
                shortcut_horizon=100,
                max_shortcuts=2,
                train_useless=False,
                keep_grip=True,
                max_path_simulations=300,
            ),
            num_train_tasks=1,
        ),
        "default": Preset(
            "default",
            "Fits 2 CPU cores in under 2 h: 10 training tasks (300 edge simulations per graph), paper pruning "
            "(N=100, T=300, K=5) from the 12 source nodes with the largest possible saving, gripper kept by "
            "shortcut policies (the reference's 'wiggle' shortcut moves open fingers), value-ordered PPO up to "
            "100k steps per shortcut, 600k in all",
            SlapConfig(
                planner=planner,
                pruning=PruningConfig(n_rollout=100, t_rollout=300, k_rollout=5),
                ppo=PPOConfig(total_timesteps=100_000, n_envs=4, n_steps=100, batch_size=100),
                shortcut_horizon=100,
                max_shortcuts=150,
                rl_step_budget=600_000,
                train_useless=False,
                keep_grip=True,
                max_path_simulations=300,
                # Pruning every source (the smoke run's single graph has ~100) at N=100, T=300 would cost
                # millions of steps; the 12 most valuable include the start states the wiggle leaves from.
                prune_max_sources=12,
                shortcut_retries=7,
                shortcut_max_steps=40,
            ),
            num_train_tasks=10,
        ),
        "paper": Preset(
            "paper",
            "Paper values: 10 training tasks, N=100, T=300, K=5, PPO batch 16, 100-step shortcut episodes, "
            "1500 episodes per shortcut (150k steps), lr 3e-4, entropy 0.01, gripper kept",
            SlapConfig(
                planner=planner,
                pruning=PruningConfig(n_rollout=100, t_rollout=300, k_rollout=5),
                ppo=PPOConfig(total_timesteps=150_000, n_envs=1, n_steps=100, batch_size=16, window=100),
                shortcut_horizon=100,
                max_shortcuts=150,
                keep_grip=True,
            ),
            num_train_tasks=10,
        ),
    }


PRESETS["cluttered_drawer"] = _cluttered_drawer()


def _cleanup_table() -> dict[str, Preset]:
    # Skills take 5-40 steps (Reach ~20, Grasp ~10, Lift ~6, Drop ~30); t_eval 100 leaves room for a re-grasp.
    # Default shortcut episodes are 300 steps as in the reference code (a scripted two-pass sweep of all toys
    # takes ~120 steps); the paper's appendix trains 100-step episodes (paper preset).
    planner = PlannerConfig(max_nodes=1300, t_eval=100, max_expansions_per_node=1, max_replans=5,
                            restore_before_edges=True)  # see _obstacle_tower
    # The goal is 16 options deep and every order of the 4 objects is a path: 300 breadth-first edge
    # simulations (the tower's cap) never reach it, so no candidate would get a value (a saving) to train on.
    path_simulations = 2000
    return {
        "smoke": Preset(
            "smoke",
            "CI-sized: 1 training task (2000 edge simulations: enough to reach the goal), 10 rollouts of 100 "
            "steps (K=1) from the 8 most valuable source nodes, 2 shortcuts x 3k PPO steps",
            SlapConfig(
                planner=planner,
                pruning=PruningConfig(n_rollout=10, t_rollout=100, k_rollout=1),
                ppo=PPOConfig(total_timesteps=3_000, n_envs=2, n_steps=100, batch_size=50),
                shortcut_horizon=100,
                max_shortcuts=2,
                train_useless=False,
                keep_grip=True,
                max_path_simulations=path_simulations,
                prune_max_sources=8,
            ),
            num_train_tasks=1,
        ),
        "default": Preset(
            "default",
            "10 training tasks (2000 edge simulations per graph), paper pruning (N=100, T=300, K=5) from the 12 "
            "source nodes with the largest possible saving, gripper kept by shortcut policies (the sweep keeps "
            "the wiper held), 300-step shortcut episodes, value-ordered PPO up to 100k steps per shortcut, "
            "600k in all",
            SlapConfig(
                planner=planner,
                pruning=PruningConfig(n_rollout=100, t_rollout=300, k_rollout=5),
                ppo=PPOConfig(total_timesteps=100_000, n_envs=4, n_steps=300, batch_size=100),
                shortcut_horizon=300,
                max_shortcuts=150,
                rl_step_budget=600_000,
                train_useless=False,
                keep_grip=True,
                max_path_simulations=path_simulations,
                prune_max_sources=12,
            ),
            num_train_tasks=10,
        ),
        "paper": Preset(
            "paper",
            "Paper values: 10 training tasks, N=100, T=300, K=5, PPO batch 16, 3500 episodes x 100 steps per "
            "shortcut (350k steps; the reference code's config has 300-step episodes), lr 3e-4, entropy 0.01, "
            "gripper kept",
            SlapConfig(
                planner=planner,
                pruning=PruningConfig(n_rollout=100, t_rollout=300, k_rollout=5),
                ppo=PPOConfig(total_timesteps=350_000, n_envs=1, n_steps=100, batch_size=16, window=100),
                shortcut_horizon=100,
                max_shortcuts=150,
                keep_grip=True,
            ),
            num_train_tasks=10,
        ),
    }


PRESETS["cleanup_table"] = _cleanup_table()
