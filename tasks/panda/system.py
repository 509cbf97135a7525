"""What the three Panda systems (Obstacle Tower, Cluttered Drawer, Cleanup Table) share: building their
envs, the settle step after a reset, reading flat states and looking up skills."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from slap_bench.abstractions.operators import PlanningDomain
from slap_bench.abstractions.predicates import Predicate
from slap_bench.abstractions.skills import Skill
from slap_bench.abstractions.structs import Object
from slap_bench.abstractions.system import System
from slap_bench.tasks.panda.env import PandaTaskEnv

__all__ = ["PandaTaskSystem", "hold_action"]


def hold_action(num_envs: int = 1) -> np.ndarray:
    """Arm still, gripper open: the warm-up action."""
    action = np.zeros((num_envs, 8), dtype=np.float32)
    action[:, 7] = 1.0
    return action


class PandaTaskSystem(System):
    """Base of the Panda tasks' systems. A subclass sets ``env_cls``, ``features`` and ``skills``, calls
    ``__init__`` with its domain file and predicates, reads what it needs off the probe env in
    ``_read_probe`` (object names, state width) and sets ``self._objects``; it implements
    ``state_from_array`` (flat states to an object-centric state) and ``goal``.

    ``env_args`` go to the env; ``env_kwargs`` (recorded with results and hashed with a split) are the
    same unless a subclass adds system-only settings to them (the Drawer's noisy predicates)."""

    robot_type = "robot"
    policy_action_kinds = ("tool_plane",)  # tasks/panda/tool_plane.py
    env_cls: type[PandaTaskEnv]
    features: dict[str, tuple[str, ...]]
    skills: dict[str, Callable[[], Skill]]
    max_episode_steps: int

    def __init__(self, sim_backend: str, domain_file: Path, predicates: tuple[Predicate, ...],
                 env_args: dict[str, Any]) -> None:
        self._env_args = dict(env_args)
        self.env_kwargs = dict(env_args)
        self.sim_backend = sim_backend
        self.max_batch_envs = 1 if sim_backend == "physx_cpu" else 4096  # PhysX CPU: one env per process
        self.domain = PlanningDomain.from_file(domain_file)
        self.predicates = predicates
        if sim_backend == "physx_cpu":
            torch.set_num_threads(1)  # tiny tensors: intra-op threads only add latency on a CPU sim
        probe = self.env_cls(num_envs=1, obs_mode="none", sim_backend="physx_cpu", **self._env_args)  # checks kwargs
        self.state_dim = probe.state_dim
        self._read_probe(probe)
        probe.close()
        self._objects: tuple[Object, ...] = ()

    def _read_probe(self, probe: PandaTaskEnv) -> None:
        """Read task facts (object names, meshes) off a one-env probe of the configured env."""

    def make_env(self, num_envs: int = 1, render: bool = False) -> PandaTaskEnv:
        return self.env_cls(
            num_envs=num_envs,
            obs_mode="none",
            reward_mode="none",
            evaluate_on_step=False,
            sim_backend=self.sim_backend,
            render_mode="rgb_array" if render else None,
            render_backend="cpu" if render else "none",
            **self._env_args,
        )

    @property
    def objects(self) -> tuple[Object, ...]:
        return self._objects

    @property
    def feature_names(self) -> dict[str, tuple[str, ...]]:
        return self.features

    def reset(self, env: PandaTaskEnv, seed: int | list[int]) -> None:
        """Reset to the task(s) of ``seed``, then take one hold-still step (gripper open): PhysX needs
        one step after a reset before restores are repeatable."""
        env.reset(seed=seed)
        env.step(hold_action(env.num_envs))

    def _reset_envs(self, env: PandaTaskEnv, seeds: list[int], env_idx: list[int]) -> None:
        """ManiSkill's partial reset (GPU sim), without the hold-still step (it would step every env).

        ``BaseEnv.reset`` replaces the episode seeds of all envs with the ones it is given and rebuilds every
        env's episode RNG from them, so the envs that keep their episode are passed their own seeds."""
        episode_seeds = np.asarray(env._episode_seed, dtype=np.int64).copy()
        episode_seeds[env_idx] = seeds
        env.reset(seed=episode_seeds.tolist(),
                  options={"env_idx": torch.as_tensor(env_idx, dtype=torch.long, device=env.device)})

    def _set_states(self, env: PandaTaskEnv, states: np.ndarray, env_idx: list[int]) -> None:
        """ManiSkill restores by index (GPU sim; the CPU sim holds one env)."""
        env.set_state(states, env_idx=torch.as_tensor(env_idx, dtype=torch.long, device=env.device))

    def flat_states(self, states: Any) -> torch.Tensor:
        """Flat states ``(B, state_dim)`` (numpy or torch, or one ``(state_dim,)`` row) as float32 torch."""
        if isinstance(states, np.ndarray):
            states = torch.from_numpy(np.ascontiguousarray(states, dtype=np.float32))
        states = states.to(torch.float32)
        if states.ndim == 1:
            states = states[None]
        if states.shape[1] != self.state_dim:
            raise ValueError(f"state has {states.shape[1]} columns, expected {self.state_dim}")
        return states

    def state_from_array(self, states: Any) -> Any:
        """Object-centric view of flat state vectors ``(B, state_dim)`` (numpy or torch)."""
        raise NotImplementedError

    def perceive(self, env: PandaTaskEnv) -> Any:
        return self.state_from_array(env.get_state_tensor())

    def policy_actions(self, kind: str) -> Any:
        if kind != "tool_plane":
            return super().policy_actions(kind)
        from slap_bench.tasks.panda.tool_plane import ToolPlaneActions

        return ToolPlaneActions(self.robot_type)

    def skill(self, operator_name: str) -> Skill:
        try:
            return self.skills[operator_name]()
        except KeyError:
            raise KeyError(f"no skill for operator {operator_name!r}; skills: {sorted(self.skills)}") from None
