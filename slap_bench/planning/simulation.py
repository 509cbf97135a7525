"""Running a controller in the simulator until it reaches a target abstract state."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from slap_bench.abstractions.skills import Controller
from slap_bench.abstractions.structs import AbstractState
from slap_bench.abstractions.system import SlapEnv, System


@dataclass
class Rollout:
    """What one controller run did: ``steps`` env steps, whether it reached the target atoms exactly."""

    reached: bool
    steps: int
    end_state: np.ndarray
    actions: list[np.ndarray] = field(default_factory=list)
    end_atoms: AbstractState | None = None


@dataclass
class Arrivals:
    """One controller run checked against several target abstract states: ``first`` maps each target that
    was reached to the step count and state of its first arrival. ``limit`` is the run's step limit and
    ``complete`` says that it stopped early because every target it could reach was reached."""

    limit: int
    steps: int
    first: dict[AbstractState, tuple[int, np.ndarray]]
    complete: bool

    def decides(self, target: AbstractState, max_steps: int) -> bool:
        """Whether this run tells how a run with ``max_steps`` towards ``target`` alone would end: a run
        towards one target is the prefix of this one up to its first arrival there (or up to its limit)."""
        return target in self.first or self.complete or self.limit >= max_steps

    def outcome(self, target: AbstractState, max_steps: int) -> tuple[int, np.ndarray] | None:
        """(steps, end state) of the run towards ``target`` alone with ``max_steps``; None if it fails."""
        hit = self.first.get(target)
        return hit if hit is not None and hit[0] <= max_steps else None


class EdgeSimulator:
    """Simulates edges from restored states in a private single-env simulator.

    Success means the perceived abstract state *equals* the target node's (checked after every step);
    failure means ``t_eval`` steps without that. ``env_steps`` counts every simulated step.
    """

    def __init__(self, system: System, t_eval: int, env: SlapEnv | None = None) -> None:
        self.system = system
        self.t_eval = t_eval
        self.env = env if env is not None else system.make_model_env()
        self.env_steps = 0
        self._needs_reset = True

    def restart(self) -> None:
        """Reset the private simulator before the next run if its env is stochastic (``env.stochastic``):
        ``set_state`` does not restore its noise generator, so without this the simulations of an episode
        would depend on earlier episodes. Deterministic envs are left alone (resets can be costly)."""
        if getattr(self.env, "stochastic", False):
            self._needs_reset = True

    def _restore(self, start_state: np.ndarray) -> None:
        if self._needs_reset:
            self.system.reset(self.env, 0)
            self._needs_reset = False
        self.system.set_state(self.env, start_state)

    def run(
        self, controller: Controller, start_state: np.ndarray, target: AbstractState, max_steps: int | None = None
    ) -> Rollout:
        """Run ``controller`` from ``start_state`` for at most ``min(t_eval, max_steps)`` steps."""
        self._restore(start_state)
        limit = self.t_eval if max_steps is None else min(self.t_eval, max_steps)
        return run_controller(self.system, self.env, controller, target, limit, counter=self)

    def run_to_targets(
        self, controller: Controller, start_state: np.ndarray, targets: Sequence[AbstractState], max_steps: int
    ) -> Arrivals:
        """Run ``controller`` once from ``start_state`` and record its first arrival at each of ``targets``
        (at most ``min(t_eval, max_steps)`` steps, fewer once all are reached). It decides, in one run, every
        edge whose controller behaves the same whatever its target (``Edge.rollout_key``)."""
        self._restore(start_state)
        limit = min(self.t_eval, max_steps)
        return run_to_targets(self.system, self.env, controller, targets, limit, counter=self)


def run_controller(
    system: System,
    env: SlapEnv,
    controller: Controller,
    target: AbstractState,
    max_steps: int,
    counter: EdgeSimulator | None = None,
    on_step: object | None = None,
    arrived: Callable[[AbstractState], bool] | None = None,
) -> Rollout:
    """Step ``env`` (num_envs == 1) with ``controller`` until the abstract state equals ``target``, or,
    when ``arrived`` is given, until it holds for the perceived abstract state (``reached`` then says so)."""
    table = system.atom_table
    try:
        target_mask = table.to_mask(target)
    except KeyError:
        if arrived is None:
            return Rollout(False, 0, system.get_state(env)[0])
        target_mask = None
    state = system.perceive(env)
    controller.reset(state)
    actions: list[np.ndarray] = []
    reached = False
    for _ in range(max_steps):
        action = np.asarray(controller.act(state), dtype=np.float32)
        actions.append(action)
        env.step(action[None])
        if counter is not None:
            counter.env_steps += 1
        state = system.perceive(env)
        if on_step is not None:
            on_step(env, controller.label)  # type: ignore[operator]
        mask = system.atom_masks(state)[0]
        if arrived(table.to_set(mask)) if arrived is not None else np.array_equal(mask, target_mask):
            reached = True
            break
    end_atoms = table.to_set(system.atom_masks(state)[0])
    return Rollout(reached, len(actions), system.get_state(env)[0], actions, end_atoms)


def run_to_targets(
    system: System,
    env: SlapEnv,
    controller: Controller,
    targets: Sequence[AbstractState],
    max_steps: int,
    counter: EdgeSimulator | None = None,
) -> Arrivals:
    """Step ``env`` (num_envs == 1) with ``controller`` for ``max_steps``, or until every target abstract
    state has been perceived once, recording the first arrival at each (see ``EdgeSimulator.run_to_targets``)."""
    table = system.atom_table
    by_mask: dict[bytes, AbstractState] = {}
    for target in targets:
        try:
            by_mask[table.to_mask(target).tobytes()] = target
        except KeyError:  # an atom outside the table: never perceived
            continue
    first: dict[AbstractState, tuple[int, np.ndarray]] = {}
    steps = 0
    if by_mask:
        state = system.perceive(env)
        controller.reset(state)
        while steps < max_steps and len(first) < len(by_mask):
            env.step(np.asarray(controller.act(state), dtype=np.float32)[None])
            steps += 1
            if counter is not None:
                counter.env_steps += 1
            state = system.perceive(env)
            hit = by_mask.get(np.asarray(system.atom_masks(state)[0], dtype=bool).tobytes())
            if hit is not None and hit not in first:
                first[hit] = (steps, system.get_state(env)[0])
    return Arrivals(max_steps, steps, first, complete=len(first) == len(by_mask))
