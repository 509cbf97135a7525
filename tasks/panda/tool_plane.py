"""Shortcut policies that move the tool in its horizontal plane (the Panda tasks' ``tool_plane`` action map).

This is a parametrization of the policy's action, not a new action space: each step becomes the env's
joint-delta action through one damped-least-squares IK step, as the skills' motions do, so plan lengths stay
comparable. It exists for exploration: random joint-space actions shake a held tool loose and rarely move
it far (Cleanup Table's wiper), while a tool kept level at its height and yaw can only slide across the
table (``scripts/probe_sweep_exploration.py --noise planar_ou``).
"""

from __future__ import annotations

import numpy as np
import torch

from slap_bench.abstractions.structs import ObjectCentricState
from slap_bench.tasks.panda import ik
from slap_bench.tasks.panda.env import MAX_JOINT_DELTA, ROBOT_BASE

# m per step and axis at |action| = 1: a quarter of the skills' free-motion speed (4 cm), slow enough that a
# pushed toy stays ahead of the blade
TOOL_PLANE_STEP = 0.01


def controller_tcp(
    state: ObjectCentricState, robot_type: str = "robot"
) -> tuple[torch.Tensor, tuple[torch.Tensor, ...], torch.Tensor, torch.Tensor]:
    """Every env's controller target: joints (B, 7) float64, their forward kinematics, the TCP position in
    the world (B, 3) and its yaw (B,)."""
    first = state.feature_names[robot_type].index("tq0")
    q_t = _float64(state.features[robot_type][:, 0, first : first + 7])
    fk = ik.forward_kinematics(q_t)
    return q_t, fk, fk[0] + torch.tensor(ROBOT_BASE, dtype=torch.float64), ik.tcp_yaw(fk[1])


def _float64(array: object) -> torch.Tensor:
    tensor = array if isinstance(array, torch.Tensor) else torch.as_tensor(array)
    return tensor.detach().cpu().double()


class ToolPlaneActions:
    """A policy action ``(dx, dy)`` in ``[-1, 1]^2`` moves the commanded TCP by up to ``step`` m per axis,
    at the commanded height and yaw of the state ``reset`` saw; the gripper repeats that state's grip
    command. ``__call__(state, normalized)`` maps ``(2,)`` to the env's ``(8,)`` action (env 0) or
    ``(B, 2)`` to ``(B, 8)``: 7 joint deltas normalized by their per-step bound, then the grip."""

    dim = 2

    def __init__(self, robot_type: str = "robot", step: float = TOOL_PLANE_STEP) -> None:
        self.robot_type = robot_type
        self.step = step
        self._height = self._yaw = self._grip = torch.zeros(1, dtype=torch.float64)

    def reset(self, state: ObjectCentricState) -> None:
        _, _, tcp, yaw = controller_tcp(state, self.robot_type)
        self._height, self._yaw = tcp[:, 2].clone(), yaw
        robot = state.objects_of(self.robot_type)[0]
        self._grip = _float64(state.get(robot, "grip")).clone()

    def __call__(self, state: ObjectCentricState, normalized: np.ndarray) -> np.ndarray:
        single = np.ndim(normalized) == 1
        q_t, fk, tcp, _ = controller_tcp(state, self.robot_type)
        xy = torch.as_tensor(np.atleast_2d(normalized)[:, :2], dtype=torch.float64).clamp(-1.0, 1.0)
        goal = torch.cat([tcp[:, :2] + self.step * xy, self._height[:, None]], dim=1)
        goal = goal - torch.tensor(ROBOT_BASE, dtype=torch.float64)
        dq = ik.dls_step(q_t, goal, ik.top_down_rotation(self._yaw), fk=fk)[0]
        # the largest joint delta at the per-step bound keeps the motion's direction
        dq = dq * (MAX_JOINT_DELTA / dq.abs().amax(dim=1, keepdim=True).clamp_min(MAX_JOINT_DELTA))
        action = torch.cat([(dq / MAX_JOINT_DELTA).clamp(-1.0, 1.0), self._grip[:, None]], dim=1)
        out = action.numpy().astype(np.float32)
        return out[0] if single else out
