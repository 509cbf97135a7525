"""Running a controller in the simulator until it reaches a target abstract state."""

from __future__ import annotations

from collections.abc import Callable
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

    def run(
        self, controller: Controller, start_state: np.ndarray, target: AbstractState, max_steps: int | None = None
    ) -> Rollout:
        """Run ``controller`` from ``start_state`` for at most ``min(t_eval, max_steps)`` steps."""
        if self._needs_reset:
            self.system.reset(self.env, 0)
            self._needs_reset = False
        self.system.set_state(self.env, start_state)
        limit = self.t_eval if max_steps is None else min(self.t_eval, max_steps)
        return run_controller(self.system, self.env, controller, target, limit, counter=self)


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
