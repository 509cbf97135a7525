"""Vector envs of the RL baselines that step one env per decision (PPO, SAC+HER, Abstract Subgoals, Abstract
HER): N envs in processes, or in one batched simulator.

``subproc`` (the default) runs one :class:`~slap_bench.baselines.common.TaskEnv` per process
(``SubprocVecEnv``; one env: ``DummyVecEnv``): what ManiSkill's CPU sim allows, one env per simulator.
``batched`` is :class:`BatchedTaskVecEnv`: one simulator holding all N envs (``System.make_env(N)``), stepped
with one ``(N, d)`` action array, perceived and evaluated as one batch, and finished envs reset in place
with :meth:`~slap_bench.abstractions.system.System.reset_envs` (a partial reset). That is the GPU path for the
ManiSkill tasks (``sim_backend="physx_cuda"``, up to ``System.max_batch_envs`` envs); Obstacle 2D batches on
the CPU.

Both kinds give each env the same task sequence for the same seed (env i draws its tasks with a generator
seeded ``seed + i``, as SB3 seeds ``TaskEnv`` i), so on a simulator whose partial reset equals a fresh one
(Obstacle 2D) ``batched`` reproduces ``subproc`` transition for transition. Subclasses change what an episode
is: :class:`~slap_bench.baselines.sac_her.BatchedHerVecEnv` (goal dict observations) and
:class:`~slap_bench.baselines.abstract_goals.BatchedMultiShortcutVecEnv` (episodes from shortcut start states).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from stable_baselines3.common.vec_env import VecEnv

from slap_bench.abstractions.structs import ObjectCentricState, to_numpy
from slap_bench.abstractions.system import System
from slap_bench.baselines.common import feature_objects
from slap_bench.machine import cuda_missing
from slap_bench.shortcuts.mdp import scale_action

VEC_ENV_KINDS = ("subproc", "batched")


def check_vec_env(kind: str, sim_backend: str | None) -> None:
    """Raise a ValueError naming the bad value and the valid ones (for config ``__post_init__``)."""
    if kind not in VEC_ENV_KINDS:
        raise ValueError(f"vec_env={kind!r} is not one of {list(VEC_ENV_KINDS)}")
    if sim_backend is not None and kind != "batched":
        raise ValueError(f"sim_backend={sim_backend!r} needs vec_env='batched' (a process per env runs the env's own backend)")


def training_system_factory(system_factory: Callable[[], System], sim_backend: str | None) -> Callable[[], System]:
    """``system_factory`` with its simulator backend replaced by ``sim_backend`` (None: unchanged). Only the
    training envs use it; evaluation stays on the env's benchmark backend."""
    return system_factory if sim_backend is None else functools.partial(system_factory, sim_backend=sim_backend)


def backend_unavailable(sim_backend: str | None) -> str | None:
    """Why the training backend ``sim_backend`` cannot run on this machine, or None if it can."""
    missing = cuda_missing() if sim_backend == "physx_cuda" else None
    if missing is not None:
        return (f"sim_backend='physx_cuda' needs an NVIDIA GPU ({missing}): on the CPU use a preset whose envs run "
                "one simulator per process (vec_env='subproc'), e.g. 'paper'")
    return None


def batched_system(system_factory: Callable[[], System], num_envs: int, sim_backend: str | None) -> System:
    """The training system of a batched vector env, checked to hold ``num_envs`` envs in one simulator."""
    why = backend_unavailable(sim_backend)
    if why is not None:
        raise ValueError(why)
    try:
        system = training_system_factory(system_factory, sim_backend)()
    except TypeError as err:  # a system without a choice of backend (Obstacle 2D)
        raise ValueError(f"sim_backend={sim_backend!r}: this env has one simulator backend ({err})") from err
    if num_envs > system.max_batch_envs:
        backend = getattr(system, "sim_backend", None)
        raise ValueError(
            f"n_envs={num_envs} envs in one simulator: {system.name} on {backend or 'its simulator'} holds at most "
            f"{system.max_batch_envs} (use vec_env='subproc', or sim_backend='physx_cuda' on a GPU)")
    return system


class BatchedTaskVecEnv(VecEnv):
    """The full-task MDP of :class:`~slap_bench.baselines.common.TaskEnv`, ``num_envs`` envs in one simulator.

    Observation ``(N, obs_dim)`` float32 (every object's features), action ``(N, d)`` in ``[-1, 1]`` scaled to
    the env's box, reward −1 per step, done on the env's success or after ``max_steps`` steps; then
    ``info["terminal_observation"]`` holds the last observation and the env restarts on a training task.
    ``info`` also has ``is_success``, ``env_steps`` (1) and ``episode_env_steps``, as ``TaskEnv``'s.
    """

    def __init__(self, system: System, task_seeds: Sequence[int], num_envs: int, max_steps: int | None = None):
        if not task_seeds:
            raise ValueError("no training task seeds")
        self.system = system
        self.env = system.make_env(num_envs)
        self.task_seeds = [int(s) for s in task_seeds]
        self.objects = feature_objects(system)
        self.max_steps = int(max_steps or system.max_episode_steps)
        dim = sum(system.feature_dim(o.type) for o in self.objects)
        self.render_mode = None
        super().__init__(num_envs, self._observation_space(dim),
                         gym.spaces.Box(-1.0, 1.0, shape=(system.action_space.shape[0],), dtype=np.float32))
        self._rngs: list[np.random.Generator | None] = [None] * num_envs
        self.tasks = np.zeros(num_envs, dtype=np.int64)  # each env's current task seed
        self._t = np.zeros(num_envs, dtype=np.int64)
        self._actions: np.ndarray | None = None

    # ---- what the subclasses change ---------------------------------------------------------------------
    def _observation_space(self, dim: int) -> gym.spaces.Space:
        return gym.spaces.Box(-np.inf, np.inf, shape=(dim,), dtype=np.float32)

    def _observe(self, state: ObjectCentricState) -> Any:
        return state.projection(self.objects)

    def _rewards(self, obs: Any, success: np.ndarray) -> np.ndarray:
        return np.full(self.num_envs, -1.0, dtype=np.float32)

    def _success(self, state: ObjectCentricState) -> np.ndarray:
        """(N,) bool: has each env's episode reached its goal (here: the task's success)."""
        return np.asarray(to_numpy(self.env.evaluate()["success"]), dtype=bool).reshape(self.num_envs)

    def _restart(self, env_idx: np.ndarray) -> None:
        """Start new episodes in the envs ``env_idx`` (all of them at :meth:`reset`): each on a training task
        drawn by its generator."""
        self.tasks[env_idx] = self._draw_tasks(env_idx)
        if len(env_idx) == self.num_envs:
            self.system.reset(self.env, self.tasks.tolist())
        else:
            self.system.reset_envs(self.env, self.tasks[env_idx].tolist(), env_idx.tolist())

    @staticmethod
    def _row(obs: Any, i: int) -> Any:
        """Env ``i``'s observation (a flat array, or a dict of arrays)."""
        return {k: v[i].copy() for k, v in obs.items()} if isinstance(obs, dict) else obs[i].copy()

    @staticmethod
    def _set_rows(obs: Any, rows: np.ndarray, new: Any) -> None:
        for key in obs if isinstance(obs, dict) else (None,):
            target, source = (obs, new) if key is None else (obs[key], new[key])
            target[rows] = source[rows]

    # ---- tasks --------------------------------------------------------------------------------------------
    def _rng(self, i: int) -> np.random.Generator:
        """Env ``i``'s generator (seeded by :meth:`seed` at the next :meth:`reset`, else from entropy)."""
        if self._rngs[i] is None:
            self._rngs[i] = seeding.np_random(None)[0]
        return self._rngs[i]

    def _draw_tasks(self, env_idx: Sequence[int]) -> list[int]:
        return [self.task_seeds[int(self._rng(i).integers(len(self.task_seeds)))] for i in env_idx]

    # ---- VecEnv ---------------------------------------------------------------------------------------
    def reset(self) -> Any:
        for i, seed in enumerate(self._seeds):
            if seed is not None:
                self._rngs[i] = seeding.np_random(seed)[0]
        self._reset_seeds()
        self._reset_options()
        self._restart(np.arange(self.num_envs))
        self._t[:] = 0
        return self._observe(self.system.perceive(self.env))

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> tuple[Any, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        assert self._actions is not None, "step_async first"
        self.env.step(scale_action(self.system, self._actions.reshape(self.num_envs, -1)))
        self._t += 1
        state = self.system.perceive(self.env)
        obs = self._observe(state)
        success = self._success(state)
        rewards = self._rewards(obs, success)
        truncated = (self._t >= self.max_steps) & ~success
        dones = success | truncated
        infos: list[dict[str, Any]] = [
            {"is_success": bool(success[i]), "env_steps": 1, "episode_env_steps": int(self._t[i]),
             "TimeLimit.truncated": bool(truncated[i])}
            for i in range(self.num_envs)
        ]
        finished = np.flatnonzero(dones)
        if finished.size:
            for i in finished:
                infos[i]["terminal_observation"] = self._row(obs, i)
            self._restart(finished)
            self._t[finished] = 0
            self._set_rows(obs, finished, self._observe(self.system.perceive(self.env)))
        return obs, rewards, dones, infos

    def close(self) -> None:
        close = getattr(self.env, "close", None)
        if callable(close):
            close()

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return [getattr(self, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any) -> list[Any]:
        method = getattr(self, method_name)
        return [method(*method_args, **method_kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: Any = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]
