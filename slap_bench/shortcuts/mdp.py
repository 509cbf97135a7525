"""The shortcut MDP and the policy controller that executes a learned shortcut.

MDP of a shortcut from abstract state ``s`` to ``t``: reset to one of its start states (round-robin),
reward −1 per step, terminate when the abstract state *equals* ``t``, truncate at ``horizon`` steps.
The observation is the projection of the state onto the robot and the shortcut's relevant objects in a
fixed order (see :meth:`System.policy_objects`). Actions are normalized to ``[-1, 1]^d`` and scaled to
the env's own action box, so policies, skills and baselines share one action space. With
``keep_grip`` the gripper dimension is not learned: it repeats the start state's grip command.

A system may offer other parametrizations of the policy's action (``System.policy_action_kinds``, e.g.
the Panda tasks' ``tool_plane``: a horizontal tool displacement turned into the joint-delta action by an
IK step, as the skills move). The env still receives actions of its one shared space.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from slap_bench.abstractions.structs import AbstractState, Object, ObjectCentricState
from slap_bench.abstractions.system import System


def scale_action(system: System, normalized: np.ndarray) -> np.ndarray:
    """Map ``[-1, 1]^d`` to the env's action box."""
    space = system.action_space
    normalized = np.clip(np.asarray(normalized, dtype=np.float64), -1.0, 1.0)
    return (space.low + (normalized + 1.0) * 0.5 * (space.high - space.low)).astype(np.float32)


class JointActions:
    """The default action map: the policy acts in the env's own action box, normalized to ``[-1, 1]^d``;
    with ``keep_grip`` the gripper dimension ``grip_index`` repeats the grip command of the state
    ``reset`` saw."""

    def __init__(self, system: System, keep_grip: bool = False, grip_index: int = -1) -> None:
        self.system = system
        self.keep_grip = keep_grip
        self.grip_index = grip_index
        self.dim = system.action_space.shape[0]
        self._grip = 0.0

    def reset(self, state: ObjectCentricState) -> None:
        self._grip = grip_command(self.system, state)

    def __call__(self, state: ObjectCentricState, normalized: np.ndarray) -> np.ndarray:
        action = scale_action(self.system, normalized)
        if self.keep_grip:
            action[self.grip_index] = self._grip
        return action


def shortcut_actions(system: System, kind: str = "joint", keep_grip: bool = False, grip_index: int = -1) -> Any:
    """The map from a shortcut policy's normalized action to an env action: ``joint`` (:class:`JointActions`)
    or one of the system's ``policy_action_kinds`` (which keep the grip by construction)."""
    if kind == "joint":
        return JointActions(system, keep_grip, grip_index)
    if kind in system.policy_action_kinds:
        return system.policy_actions(kind)
    raise ValueError(f"unknown shortcut action kind {kind!r} for {system.name}; valid: "
                     f"{', '.join(('joint', *system.policy_action_kinds))}")


def observe(state: ObjectCentricState, objects: Sequence[Object]) -> np.ndarray:
    """Policy observation of env 0: the features of ``objects`` concatenated, float32 ``(obs_dim,)``."""
    return state.projection(objects)[0]


class ShortcutEnv(gym.Env):
    """Single-env gymnasium MDP for one shortcut (SB3-compatible)."""

    metadata = {"render_modes": []}

    def __init__(
        self,
        system: System,
        target: AbstractState,
        start_states: np.ndarray,
        policy_objects: Sequence[Object],
        horizon: int,
        keep_grip: bool = False,
        grip_index: int = -1,
        actions: str = "joint",
    ) -> None:
        if len(start_states) == 0:
            raise ValueError("a shortcut MDP needs at least one start state")
        self.system = system
        self.env = system.make_env(1)
        system.reset(self.env, 0)
        self.target_mask = system.atom_table.to_mask(target)
        self.start_states = np.asarray(start_states, dtype=np.float64)
        self.policy_objects = list(policy_objects)
        self.horizon = horizon
        self.actions = shortcut_actions(system, actions, keep_grip, grip_index)
        dim = sum(system.feature_dim(o.type) for o in self.policy_objects)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(dim,), dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(self.actions.dim,), dtype=np.float32)
        self._next_start = 0
        self._t = 0
        self._state: ObjectCentricState | None = None
        self.env_steps = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        start = self.start_states[self._next_start % len(self.start_states)]
        self._next_start += 1
        self.system.set_state(self.env, start)
        self._t = 0
        self._state = state = self.system.perceive(self.env)
        self.actions.reset(state)
        return observe(state, self.policy_objects), {}

    def step(self, action: np.ndarray):
        assert self._state is not None, "reset() first"
        self.env.step(self.actions(self._state, action)[None])
        self._t += 1
        self.env_steps += 1
        self._state = state = self.system.perceive(self.env)
        reached = bool(np.array_equal(self.system.atom_masks(state)[0], self.target_mask))
        truncated = self._t >= self.horizon and not reached
        return observe(state, self.policy_objects), -1.0, reached, truncated, {"is_success": reached}


def grip_command(system: System, state: ObjectCentricState) -> float:
    """The grip command that keeps the current hold state (used when policies do not learn the grip)."""
    robot = state.objects_of(system.robot_type)[0]
    names = system.feature_names[system.robot_type]
    if "grip" in names:
        return float(state.get(robot, "grip")[0])
    return 0.0


def gaussian_mean_std(policy: Any, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and standard deviation ``(act_dim,)`` float32 of an SB3 Gaussian policy at one observation.

    For an SB3 ``ActorCriticPolicy`` this runs the actor network directly: the same float32 operations as
    ``get_distribution`` (so bit-identical results) without building a ``torch.distributions.Normal``,
    which costs about as much as the network itself (measured ~0.37 vs ~0.20 ms per call, 64-64 MLP). Other
    policies (gSDE, the tests' stand-ins) go through ``get_distribution``."""
    from stable_baselines3.common.distributions import DiagGaussianDistribution
    from stable_baselines3.common.policies import ActorCriticPolicy

    with torch.no_grad():
        x = torch.as_tensor(obs[None], dtype=torch.float32)
        if isinstance(policy, ActorCriticPolicy) and isinstance(policy.action_dist, DiagGaussianDistribution):
            features = policy.extract_features(x, policy.pi_features_extractor)
            mean = policy.action_net(policy.mlp_extractor.forward_actor(features))[0]
            return mean.numpy(), torch.exp(policy.log_std).numpy()
        dist = policy.get_distribution(x).distribution
        return dist.mean[0].numpy(), dist.stddev[0].numpy()


def policy_action(policy: Any, obs: np.ndarray, rng: np.random.Generator | None) -> np.ndarray:
    """Normalized action of an SB3 Gaussian policy: the mean, or (with ``rng``) a sample drawn from our
    own seeded generator, so that simulating an edge and executing it draw the same actions."""
    mean, std = gaussian_mean_std(policy, obs)
    mean = mean.astype(np.float64)
    if rng is None:
        return mean
    return mean + std * rng.standard_normal(mean.shape)


def state_seed(obs: np.ndarray) -> int:
    """A seed derived from an observation: the same start state always gets the same draws."""
    return int.from_bytes(hashlib.sha256(np.ascontiguousarray(obs, dtype=np.float32).tobytes()).digest()[:8], "little")


class PolicyController:
    """Runs a learned shortcut policy in an env whose objects are mapped by a substitution.

    ``stochastic`` samples from the policy (seeded from the start state and ``attempt``, so repeatable)
    rather than taking its mean: a deterministic policy that runs into a blocked move in a simulator
    that reverts such moves would repeat it forever. ``seed_from_state=False`` seeds from the label and
    ``attempt`` only: for simulators whose restores are not exact continuations (PhysX), where the planner's
    simulated start and the real one differ in the last digits and a state-derived seed would give the
    real run other draws than the rollout it planned with.
    """

    def __init__(
        self,
        system: System,
        policy: Any,
        objects: Sequence[Object],
        label: str,
        keep_grip: bool = False,
        grip_index: int = -1,
        stochastic: bool = True,
        attempt: int = 0,
        seed_from_state: bool = True,
        actions: str = "joint",
    ) -> None:
        self.system = system
        self.attempt = attempt
        self.seed_from_state = seed_from_state
        self.policy = policy
        self.objects = list(objects)
        self.label = label
        self.actions = shortcut_actions(system, actions, keep_grip, grip_index)
        self.stochastic = stochastic
        self._rng: np.random.Generator | None = None

    def reset(self, state: ObjectCentricState) -> None:
        self.actions.reset(state)
        obs = observe(state, self.objects)
        key = state_seed(obs) if self.seed_from_state else state_seed(np.frombuffer(self.label.encode(), np.uint8))
        self._rng = np.random.default_rng([key, self.attempt]) if self.stochastic else None

    def act(self, state: ObjectCentricState) -> np.ndarray:
        return self.actions(state, policy_action(self.policy, observe(state, self.objects), self._rng))
