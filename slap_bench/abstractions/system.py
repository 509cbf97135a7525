"""The per-environment bundle that SLAP and every baseline program against."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterable, Sequence
from functools import cached_property
from typing import Any, Protocol

import gymnasium as gym
import numpy as np

from slap_bench.abstractions.operators import GroundOperator, PlanningDomain
from slap_bench.abstractions.predicates import AtomTable, Predicate
from slap_bench.abstractions.skills import Skill
from slap_bench.abstractions.structs import AbstractState, GroundAtom, Object, ObjectCentricState, to_numpy


class SlapEnv(Protocol):
    """What a simulator must offer (ManiSkill-style, batched: every array has a leading env dim)."""

    num_envs: int
    single_action_space: gym.spaces.Box

    def reset(self, seed: Any = None, options: dict | None = None) -> tuple[Any, dict]: ...

    def step(self, action: np.ndarray) -> tuple[Any, Any, Any, Any, dict]: ...

    def get_state(self) -> np.ndarray: ...

    def set_state(self, state: np.ndarray) -> None: ...

    def evaluate(self) -> dict[str, Any]: ...

    def render(self) -> np.ndarray: ...


class System(ABC):
    """Env factory, types, predicates, operators, skills, goal, policy features and state save/restore.

    One ``System`` describes one task configuration (its env kwargs fix the objects). Simulator states
    are opaque ``float64`` vectors of shape ``(state_dim,)`` per env (``get_state`` gives ``(N, state_dim)``);
    restoring one and stepping is the canonical way to simulate from it.
    """

    name: str
    max_batch_envs: int = 1 << 20  # most envs one simulator may hold (ManiSkill on the CPU: 1)
    domain: PlanningDomain
    predicates: tuple[Predicate, ...]
    robot_type: str
    max_episode_steps: int
    env_kwargs: dict[str, Any]
    # Noisy abstractions (a perceiver whose atoms may be wrong at any step): planners then monitor the
    # abstract state at every step and replan from it (the paper's protocol for its noisy variants).
    replan_every_step: bool = False
    # Parametrizations of shortcut-policy actions besides "joint" (the env's own box), each built by
    # ``policy_actions`` (see ``slap_bench.shortcuts.mdp.shortcut_actions``).
    policy_action_kinds: tuple[str, ...] = ()

    # ---- to implement per environment -------------------------------------------------------------
    @abstractmethod
    def make_env(self, num_envs: int = 1, render: bool = False) -> SlapEnv:
        """A fresh simulator for this task configuration (``render``: able to return RGB frames)."""

    def make_model_env(self) -> SlapEnv:
        """The single-env simulator the planner simulates edges in: its model of the world. The same as
        the real env by default; a stochastic variant returns its nominal (noise-free) dynamics."""
        return self.make_env(1)

    @property
    @abstractmethod
    def objects(self) -> tuple[Object, ...]:
        """All objects of a task, in a fixed order."""

    @abstractmethod
    def perceive(self, env: SlapEnv) -> ObjectCentricState:
        """Batched object-centric state of ``env``."""

    @abstractmethod
    def goal(self) -> AbstractState:
        """Atoms that every goal abstract state contains."""

    @abstractmethod
    def skill(self, operator_name: str) -> Skill:
        """A fresh instance of the skill implementing ``operator_name``."""

    # ---- shared machinery ---------------------------------------------------------------------------
    @cached_property
    def atom_table(self) -> AtomTable:
        self.domain.check_predicates(self.predicates)
        return AtomTable(self.predicates, self.objects)

    @cached_property
    def ground_operators(self) -> tuple[GroundOperator, ...]:
        return self.domain.ground_all(self.objects)

    @property
    def action_space(self) -> gym.spaces.Box:
        """The one action space of this env: skills, shortcut policies and baselines all use it."""
        return self._action_space

    @cached_property
    def _action_space(self) -> gym.spaces.Box:
        return self.make_env(1).single_action_space

    def abstract(self, state: ObjectCentricState) -> list[AbstractState]:
        return self.atom_table.abstract(state)

    def abstract_state(self, env: SlapEnv) -> AbstractState:
        """The abstract state env 0 is in now (perceive, then abstract)."""
        return self.abstract(self.perceive(env))[0]

    def atom_masks(self, state: ObjectCentricState) -> np.ndarray:
        """``(B, n_atoms)`` truth table of all ground atoms, as numpy."""
        return to_numpy(self.atom_table.evaluate(state))

    def policy_actions(self, kind: str) -> Any:
        """The shortcut-policy action map ``kind`` (one of ``policy_action_kinds``): an object with ``dim``,
        ``reset(state)`` and ``__call__(state, normalized) -> env action``."""
        raise ValueError(f"{self.name} has no shortcut action kind {kind!r}")

    def reset(self, env: SlapEnv, seed: int | Sequence[int]) -> None:
        """Reset ``env`` to the task(s) of ``seed`` and take the env's settle step if it needs one."""
        env.reset(seed=seed)

    def reset_envs(self, env: SlapEnv, seeds: Sequence[int], env_idx: Sequence[int]) -> None:
        """Reset only the envs ``env_idx`` (a partial reset), env ``env_idx[k]`` to the task of ``seeds[k]``;
        the other envs keep their state and are not stepped. Resetting every env is :meth:`reset`."""
        env_idx = [int(i) for i in env_idx]
        seeds = [int(s) for s in seeds]
        if len(seeds) != len(env_idx):
            raise ValueError(f"{len(seeds)} seeds for {len(env_idx)} envs: give one task seed per reset env")
        if sorted(env_idx) == list(range(env.num_envs)):
            order = np.argsort(env_idx)
            self.reset(env, [seeds[k] for k in order])
        elif env_idx:
            self._reset_envs(env, seeds, env_idx)

    def _reset_envs(self, env: SlapEnv, seeds: list[int], env_idx: list[int]) -> None:
        """A partial reset of some (not all) envs; the simulator's own (Obstacle 2D's ``options["env_idx"]``)."""
        env.reset(seed=seeds, options={"env_idx": env_idx})

    def get_state(self, env: SlapEnv) -> np.ndarray:
        return np.asarray(env.get_state(), dtype=np.float64).copy()

    def set_state(self, env: SlapEnv, states: np.ndarray, env_idx: Sequence[int] | None = None) -> None:
        """Restore ``states`` (one row for all envs, or one per env) into every env, or with ``env_idx`` into
        those envs only (row ``k`` into env ``env_idx[k]``; the other envs keep their state)."""
        states = np.asarray(states, dtype=np.float64)
        rows = env.num_envs if env_idx is None else len(env_idx)
        if states.ndim == 1:
            states = np.broadcast_to(states, (rows, states.shape[0]))
        if env_idx is not None and sorted(int(i) for i in env_idx) != list(range(env.num_envs)):
            self._set_states(env, np.ascontiguousarray(states), [int(i) for i in env_idx])
            return
        if env_idx is not None:
            states = states[np.argsort(np.asarray(env_idx))]
        env.set_state(np.ascontiguousarray(states))

    def _set_states(self, env: SlapEnv, states: np.ndarray, env_idx: list[int]) -> None:
        """Restore some (not all) envs: here the others' own state is written back with them, which is exact
        for a simulator whose state vector is all it keeps (Obstacle 2D)."""
        full = self.get_state(env)
        full[env_idx] = states
        env.set_state(full)

    def policy_objects(self, relevant: Iterable[Object]) -> list[Object]:
        """Objects whose features a shortcut policy observes: the robot, then the relevant objects with
        features, sorted by (type, name). Featureless objects (fixed surfaces) carry no information."""
        robots = [o for o in self.objects if o.type == self.robot_type]
        others = sorted({o for o in relevant if o.type != self.robot_type and self.feature_dim(o.type) > 0})
        return robots + others

    def feature_dim(self, type_name: str) -> int:
        return len(self.feature_names.get(type_name, ()))

    @property
    @abstractmethod
    def feature_names(self) -> dict[str, tuple[str, ...]]:
        """Names of the per-type features that ``perceive`` fills in (policy observations use all)."""

    def relevant_objects(self, atoms: Iterable[GroundAtom]) -> set[Object]:
        return {o for atom in atoms for o in atom.objects}

    def pddl_problem(self, env: SlapEnv, name: str = "task") -> str:
        """The current task of ``env`` (env 0) as a PDDL problem of this system's domain."""
        from slap_bench.abstractions.operators import pddl_problem

        init = self.abstract_state(env)
        return pddl_problem(self.domain, name, self.objects, init, self.goal())

    def describe(self) -> dict[str, Any]:
        """Plain-data description for results files."""
        return {"name": self.name, "env_kwargs": dict(self.env_kwargs), "objects": [o.name for o in self.objects]}
