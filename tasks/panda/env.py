"""The Franka Panda shared by the three ManiSkill3 tasks (Obstacle Tower, Cluttered Drawer, Cleanup Table):
its one action space, and the env base class that gives every task the same state vector and restores.

Action space (skills, shortcut policies and RL baselines alike)
---------------------------------------------------------------
``Box(-1, 1, (8,))``: 7 arm joint deltas scaled by ``MAX_JOINT_DELTA = 0.087`` rad (the SLAP reference's
per-step bound at ``action_scale = 0.015``) and one gripper command (``+1`` open, ``-1`` close, linear in
between; ManiSkill's Panda mimic gripper). The arm controller (``pd_joint_target_delta_pos`` of the
``panda_slap_tower`` agent) accumulates the deltas in a joint *target* that the PD drives track, so the arm
moves the full commanded delta (about 1.5 steps behind) instead of ManiSkill's ~40 % with target-less delta
control. The target is clipped to the joint limits and to ``MAX_TARGET_LEAD`` rad around the measured
joints, which bounds wind-up when the arm is blocked. Control runs at 20 Hz with 5 PhysX substeps (100 Hz).

State vector and restores (:class:`PandaTaskEnv`)
--------------------------------------------------
ManiSkill's flat sim state followed by the arm controller's target (and task-specific columns after it):
the target is part of the dynamics, so a state without it would not restore the next steps. On the CPU
sim, ``set_state`` first moves every body into a fresh PhysX system and takes one warm-up substep, and
sleeping is disabled: stepping from a restored state is then repeatable bit for bit, whatever the env did
before. A restore is *not* an exact continuation of the run that produced the state (that run's PhysX
contact caches are not part of any state).
"""

from __future__ import annotations

import math
from copy import deepcopy
from dataclasses import dataclass
from typing import Any

import numpy as np
import sapien
import torch
from mani_skill.agents.controllers import PDJointPosMimicControllerConfig
from mani_skill.agents.controllers.pd_joint_pos import PDJointPosController, PDJointPosControllerConfig
from mani_skill.agents.registration import register_agent
from mani_skill.agents.robots.panda.panda import Panda
from mani_skill.envs.sapien_env import BaseEnv
from mani_skill.utils import common
from mani_skill.utils.structs.types import GPUMemoryConfig, SceneConfig, SimConfig
from sapien import physx

__all__ = [
    "AGENT_UID",
    "CONTROL_MODE",
    "MAX_JOINT_DELTA",
    "ROBOT_BASE",
    "PandaSlapTower",
    "PandaTaskEnv",
    "check_range",
    "sim_state_tensor",
    "yaw_quat",
]

AGENT_UID = "panda_slap_tower"
CONTROL_MODE = "pd_joint_target_delta_pos"
ROBOT_BASE = (-0.615, 0.0, 0.0)  # ManiSkill's table-top convention: table top at z = 0, robot facing +x
MAX_JOINT_DELTA = 0.087  # rad per env step and arm joint
MAX_TARGET_LEAD = 0.35  # rad: the joint target never leads the measured joints by more
CONTROLLER_TARGET_DIM = 7


# ---- the robot and its controller -------------------------------------------------------------------
class TargetDeltaJointController(PDJointPosController):
    """Joint-delta control that accumulates a target: ``target = clip(target + delta)``, where the clip keeps
    the target inside the joint limits and within ``max_lead`` rad of the measured joint positions."""

    config: TargetDeltaJointControllerConfig

    def set_action(self, action: torch.Tensor) -> None:
        action = self._preprocess_action(action)
        self._step = 0
        self._start_qpos = self.qpos
        limits = self.articulation.get_qlimits()[0, self.active_joint_indices]
        lead = self.config.max_lead
        target = self._target_qpos + action
        target = torch.minimum(torch.maximum(target, self.qpos - lead), self.qpos + lead)
        self._target_qpos = torch.minimum(torch.maximum(target, limits[:, 0]), limits[:, 1])
        self.set_drive_targets(self._target_qpos)


@dataclass
class TargetDeltaJointControllerConfig(PDJointPosControllerConfig):
    max_lead: float = MAX_TARGET_LEAD
    controller_cls = TargetDeltaJointController


@register_agent(override=True)
class PandaSlapTower(Panda):
    """ManiSkill's Panda with one control mode: bounded joint-target deltas plus the mimic gripper."""

    uid = AGENT_UID

    @property
    def _controller_configs(self) -> dict:
        arm = TargetDeltaJointControllerConfig(
            self.arm_joint_names,
            lower=-MAX_JOINT_DELTA,
            upper=MAX_JOINT_DELTA,
            stiffness=self.arm_stiffness,
            damping=self.arm_damping,
            force_limit=self.arm_force_limit,
            use_delta=True,
            use_target=True,
        )
        gripper = PDJointPosMimicControllerConfig(
            self.gripper_joint_names,
            lower=-0.01,
            upper=0.04,
            stiffness=self.gripper_stiffness,
            damping=self.gripper_damping,
            force_limit=self.gripper_force_limit,
            mimic={"panda_finger_joint2": {"joint": "panda_finger_joint1"}},
        )
        return deepcopy({CONTROL_MODE: dict(arm=arm, gripper=gripper)})


# ---- small helpers ----------------------------------------------------------------------------------
def check_range(name: str, value: Any, valid: tuple, integer: bool) -> None:
    """Raise a ValueError naming ``name``, the bad value and the valid range unless ``value`` is in it."""
    lo, hi = valid
    if integer:
        ok = isinstance(value, (int, np.integer)) and not isinstance(value, bool) and lo <= value <= hi
        if not ok:
            raise ValueError(f"{name} must be an integer in [{lo}, {hi}], got {value!r}")
    else:
        ok = isinstance(value, (int, float, np.floating, np.integer)) and not isinstance(value, bool)
        if not ok or not (lo <= float(value) <= hi) or not math.isfinite(float(value)):
            raise ValueError(f"{name} must be a number in [{lo}, {hi}], got {value!r}")


def yaw_quat(yaw: torch.Tensor) -> torch.Tensor:
    """Quaternions (..., 4), wxyz, of rotations by ``yaw`` about the world z axis."""
    zero = torch.zeros_like(yaw)
    return torch.stack([torch.cos(yaw / 2), zero, zero, torch.sin(yaw / 2)], -1)


def sim_state_tensor(env: BaseEnv) -> torch.Tensor:
    """ManiSkill's flat sim state, ``flatten_state_dict(scene.get_sim_state())``: on the CPU sim read straight
    from the PhysX bodies (the same float32 values, measured equal; 0.05 ms instead of 0.54 ms per call,
    which matters because the planner perceives the state after every simulated step)."""
    if env.gpu_sim_enabled:
        return common.flatten_state_dict(env.scene.get_sim_state(), use_torch=True)
    parts: list[np.ndarray] = []
    registry = env.scene.state_dict_registry
    for actor in registry.actors.values():
        if actor.px_body_type == "static":
            continue
        pose = actor._objs[0].pose
        if actor.px_body_type == "dynamic":
            body = actor._bodies[0]
            parts += [pose.p, pose.q, body.linear_velocity, body.angular_velocity]
        else:
            parts += [pose.p, pose.q, np.zeros(6, np.float32)]
    for articulation in registry.articulations.values():
        root = articulation.root._objs[0]
        pose = root.entity_pose
        px = articulation._objs[0]
        parts += [pose.p, pose.q, root.linear_velocity, root.angular_velocity, px.qpos, px.qvel]
    return torch.from_numpy(np.concatenate(parts).astype(np.float32))[None].to(env.device)


# ---- the env base -----------------------------------------------------------------------------------
class PandaTaskEnv(BaseEnv):
    """ManiSkill env base of the SLAP table-top tasks: the ``panda_slap_tower`` agent at ``ROBOT_BASE`` with
    its one control mode, the sim config that makes restores repeatable, and the flat state vector.

    A task subclass builds its scene and episodes as any ManiSkill task does, names the actors and
    articulations its state holds in registry order (``_state_actor_names``, ``_state_articulation_names``)
    and the state width it expects (``_expected_state_dim``: a check that ManiSkill's registry has not
    changed), and may append columns after the controller target (``_extra_state_columns``). Keyword
    argument ``evaluate_on_step=False`` skips the success test inside ``step`` (see ``get_info``).
    """

    SUPPORTED_ROBOTS = [AGENT_UID]
    SUPPORTED_REWARD_MODES = ["sparse", "none"]
    agent: PandaSlapTower

    def __init__(self, *args: Any, robot_uids: str = AGENT_UID, evaluate_on_step: bool = True,
                 **kwargs: Any) -> None:
        if robot_uids != AGENT_UID:
            raise ValueError(f"robot_uids must be {AGENT_UID!r}, got {robot_uids!r}")
        mode = kwargs.pop("control_mode", CONTROL_MODE)
        if mode != CONTROL_MODE:
            raise ValueError(f"control_mode must be {CONTROL_MODE!r} (the task's one action space), got {mode!r}")
        kwargs.setdefault("render_backend", "none")
        self.evaluate_on_step = bool(evaluate_on_step)
        super().__init__(*args, robot_uids=robot_uids, control_mode=CONTROL_MODE, **kwargs)
        self.state_layout = self._compute_state_layout()
        self.state_dim = max(part.stop for part in self.state_layout.values())

    # ---- what a task declares -------------------------------------------------------------------------
    def _state_actor_names(self) -> list[str]:
        """Names of the non-static actors in the state, in registry order."""
        raise NotImplementedError

    def _state_articulation_names(self) -> tuple[str, ...]:
        """Layout names of the articulations in the state, in registry order (the robot first)."""
        return ("robot",)

    def _expected_state_dim(self) -> int:
        raise NotImplementedError

    def _extra_state_columns(self) -> dict[str, int]:
        """Task columns after the controller target: name -> width."""
        return {}

    # ---- configuration --------------------------------------------------------------------------------
    @property
    def _default_sim_config(self) -> SimConfig:
        n = max(self.num_envs, 1)
        return SimConfig(
            sim_freq=100,
            control_freq=20,
            # no sleeping: a body's wake counter is PhysX state outside get_state(), so with sleeping on,
            # a block could fall asleep at different times after the same restore (measured)
            scene_config=SceneConfig(sleep_threshold=0.0),
            gpu_memory_config=GPUMemoryConfig(
                max_rigid_contact_count=max(2**19, n * 1024),
                max_rigid_patch_count=max(2**18, n * 512),
                found_lost_pairs_capacity=2**25,
            ),
        )

    @property
    def _default_sensor_configs(self) -> list:
        return []

    def _load_agent(self, options: dict) -> None:
        super()._load_agent(options, sapien.Pose(p=list(ROBOT_BASE)))

    def _compute_state_layout(self) -> dict[str, slice]:
        layout: dict[str, slice] = {}
        start = 0
        raw = self._init_raw_state
        for name, value in raw["actors"].items():
            layout[name] = slice(start, start + value.shape[-1])
            start += value.shape[-1]
        arts = list(raw["articulations"].values())
        names = self._state_articulation_names()
        if len(arts) != len(names):
            raise RuntimeError(f"unexpected articulations in the state: {list(raw['articulations'])}")
        for value, key in zip(arts, names, strict=True):
            layout[key] = slice(start, start + value.shape[-1])
            start += value.shape[-1]
        layout["controller_target"] = slice(start, start + CONTROLLER_TARGET_DIM)
        start += CONTROLLER_TARGET_DIM
        for name, width in self._extra_state_columns().items():
            layout[name] = slice(start, start + width)
            start += width
        expected = self._state_actor_names()
        # fail loudly if ManiSkill ever reorders its registry
        if list(raw["actors"]) != expected or start != self._expected_state_dim():
            raise RuntimeError(f"unexpected actor order in the state: {list(raw['actors'])}, expected {expected}")
        return layout

    # ---- state ----------------------------------------------------------------------------------------
    def get_state_tensor(self) -> torch.Tensor:
        """The flat state (num_envs, state_dim) as a float32 tensor on the sim device."""
        sim = sim_state_tensor(self)
        target = self.agent.controller.controllers["arm"]._target_qpos
        return torch.cat([sim, target.to(sim.dtype)], dim=1)

    def get_state(self) -> np.ndarray:  # noqa: D401 - SlapEnv protocol
        """The complete state, float64 numpy (num_envs, state_dim); see the module docstring."""
        return self.get_state_tensor().detach().cpu().numpy().astype(np.float64)

    def _check_restore(self, state: torch.Tensor, env_idx: torch.Tensor | None) -> None:
        """Raise a ValueError if ``state`` (float32 rows) cannot be restored into this env."""

    def set_state(self, state: Any, env_idx: torch.Tensor | None = None, canonical: bool | None = None) -> None:
        """Restore states (len(env_idx) or num_envs rows) including the arm controller's target.

        ``canonical`` (default: on the CPU sim) first gives PhysX a clean slate (see ``_fresh_physx_system``),
        which makes stepping from the restored state independent of the env's history, bit for bit, with or
        without rendering. It is off on the GPU sim (all envs share one PhysX system there)."""
        state = common.to_tensor(state, device=self.device).to(torch.float32)
        if state.ndim == 1:
            state = state[None]
        if state.shape[1] != self.state_dim:
            raise ValueError(f"state has {state.shape[1]} columns, expected {self.state_dim}")
        self._check_restore(state, env_idx)
        if canonical is None:
            canonical = not self.gpu_sim_enabled
        sim = state[:, : self.state_layout["controller_target"].start]
        if canonical:
            if self.gpu_sim_enabled:
                raise ValueError("canonical restores need the CPU sim")
            self._fresh_physx_system()
            BaseEnv.set_state(self, sim, env_idx)
            self.scene.step()  # PhysX warm-up: its first step after creation differs from later ones
        BaseEnv.set_state(self, sim, env_idx)
        self._set_controller_target(state[:, self.state_layout["controller_target"]], env_idx)

    def _fresh_physx_system(self) -> None:
        """Move every entity, in creation order, into a newly created PhysX CPU system (about 0.5 ms).

        PhysX keeps state that ``get_state`` cannot see: contact pairs with their caches and the order in
        which its solver visits them (set by the history of pair creation and removal). Restoring only
        poses and velocities therefore gives trajectories that depend, by up to ~1e-4 m, on what the env
        did before (measured: 33 of 48 restores differed). A fresh system has no such history; with
        sleeping disabled (see ``_default_sim_config``) the next steps are a function of the state alone
        (measured: 0 of 48 differed, across envs and histories)."""
        old = self.scene.sub_scenes[0]
        entities = list(old.entities)
        timestep = self.scene.px.timestep
        self._set_scene_config()  # the global PhysX config that new systems are created with
        px = physx.PhysxCpuSystem()
        # the render system carries over: it only mirrors poses (measured: the same trajectories as headless)
        scene = sapien.Scene([px, old.render_system] if self.scene.can_render() else [px])
        for entity in entities:
            entity.remove_from_scene()
        for entity in entities:
            scene.add_entity(entity)
        px.timestep = timestep
        self.scene.sub_scenes[0] = scene
        self.scene.px = px

    def set_state_dict(self, state: dict, env_idx: torch.Tensor | None = None) -> None:
        super().set_state_dict(state, env_idx)
        if "controller" in state:
            self._set_controller_target(common.to_tensor(state["controller"]["arm"]["target_qpos"],
                                                         device=self.device), env_idx)

    def _set_controller_target(self, target: torch.Tensor, env_idx: torch.Tensor | None) -> None:
        arm = self.agent.controller.controllers["arm"]
        if env_idx is None:
            arm._target_qpos = target.clone()
        else:
            new = arm._target_qpos.clone()
            new[env_idx] = target
            arm._target_qpos = new

    # ---- success ----------------------------------------------------------------------------------------
    def get_info(self) -> dict:
        """ManiSkill's per-step info; with ``evaluate_on_step=False`` (planning and RL through a task's
        ``System``, which perceives the state itself) the success test is skipped, so ``step`` reports
        ``terminated = False`` and callers ask ``evaluate()`` when they need it."""
        if self.evaluate_on_step:
            return super().get_info()
        return {"elapsed_steps": self.elapsed_steps if not self.gpu_sim_enabled else self._elapsed_steps.clone()}

    def compute_sparse_reward(self, obs: Any, action: torch.Tensor, info: dict) -> torch.Tensor:
        return info["success"].to(torch.float32)
