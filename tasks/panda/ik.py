"""Batched Franka Panda kinematics in torch: forward kinematics of ``panda_hand_tcp``, its geometric
Jacobian and damped-least-squares (DLS) IK steps.

Everything is a pure tensor function of joint angles ``q`` of shape ``(B, 7)`` in the robot *base* frame,
so the same code runs on the CPU for one env and on a GPU for thousands (no Pinocchio, no mplib, no
per-env Python loop). The chain is read off ManiSkill's ``panda_v2.urdf``: every joint is a fixed
origin transform (translation + roll about x) followed by a rotation about the local z axis.
"""

from __future__ import annotations

import math

import torch

# (x, y, z, roll) of the origin of panda_joint1..7 in its parent link (URDF rpy has only roll terms).
_JOINT_ORIGINS = (
    (0.0, 0.0, 0.333, 0.0),
    (0.0, 0.0, 0.0, -math.pi / 2),
    (0.0, -0.316, 0.0, math.pi / 2),
    (0.0825, 0.0, 0.0, math.pi / 2),
    (-0.0825, 0.384, 0.0, -math.pi / 2),
    (0.0, 0.0, 0.0, math.pi / 2),
    (0.088, 0.0, 0.0, math.pi / 2),
)
FLANGE_TO_TCP_Z = 0.107 + 0.1034  # panda_link8 (0.107) + panda_hand_tcp (0.1034) along link7's z
HAND_YAW = -math.pi / 4  # panda_hand_joint rpy
Q_LOWER = (-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973)
Q_UPPER = (2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973)
# The TableSceneBuilder rest pose: TCP 0.615 m in front of the base, 0.17 m up, pointing down.
Q_REST = (0.0, math.pi / 8, 0.0, -math.pi * 5 / 8, 0.0, math.pi * 3 / 4, math.pi / 4)


def _roll_matrix(roll: float) -> list[list[float]]:
    c, s = math.cos(roll), math.sin(roll)
    return [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]


_CACHE: dict[tuple[torch.dtype, torch.device], tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]] = {}


def _constants(dtype: torch.dtype, device: torch.device) -> tuple[torch.Tensor, ...]:
    """Joint origin rotations (7, 3, 3) and translations (7, 3), TCP offset rotation (3, 3) and translation (3,)."""
    key = (dtype, device)
    if key not in _CACHE:
        rots = torch.tensor([_roll_matrix(o[3]) for o in _JOINT_ORIGINS], dtype=dtype, device=device)
        trans = torch.tensor([o[:3] for o in _JOINT_ORIGINS], dtype=dtype, device=device)
        c, s = math.cos(HAND_YAW), math.sin(HAND_YAW)
        tcp_rot = torch.tensor([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], dtype=dtype, device=device)
        tcp_trans = torch.tensor([0.0, 0.0, FLANGE_TO_TCP_Z], dtype=dtype, device=device)
        _CACHE[key] = (rots, trans, tcp_rot, tcp_trans)
    return _CACHE[key]


def forward_kinematics(q: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """TCP pose and joint frames for joint angles ``q`` (B, 7), in the robot base frame.

    Returns ``(tcp_pos (B, 3), tcp_rot (B, 3, 3), joint_pos (B, 7, 3), joint_axis (B, 7, 3))``; the
    last two (each joint's origin and rotation axis) give the geometric Jacobian.
    """
    rots, trans, tcp_rot, tcp_trans = _constants(q.dtype, q.device)
    batch = q.shape[0]
    c, s = torch.cos(q), torch.sin(q)
    zero, one = torch.zeros_like(c), torch.ones_like(c)
    # (B, 7, 3, 3) rotations about z by each joint angle
    rz = torch.stack([c, -s, zero, s, c, zero, zero, zero, one], dim=-1).reshape(batch, 7, 3, 3)
    rot = torch.eye(3, dtype=q.dtype, device=q.device).expand(batch, 3, 3)
    pos = torch.zeros(batch, 3, dtype=q.dtype, device=q.device)
    joint_pos, joint_axis = [], []
    for i in range(7):
        pos = pos + rot @ trans[i]
        rot = rot @ rots[i]
        joint_pos.append(pos)
        joint_axis.append(rot[:, :, 2])
        rot = rot @ rz[:, i]
    pos = pos + rot @ tcp_trans
    rot = rot @ tcp_rot
    return pos, rot, torch.stack(joint_pos, 1), torch.stack(joint_axis, 1)


def jacobian(tcp_pos: torch.Tensor, joint_pos: torch.Tensor, joint_axis: torch.Tensor) -> torch.Tensor:
    """Geometric Jacobian (B, 6, 7): rows are linear then angular velocity of the TCP."""
    lin = torch.cross(joint_axis, tcp_pos[:, None, :] - joint_pos, dim=-1)
    return torch.cat([lin, joint_axis], dim=-1).transpose(1, 2)


def rotation_error(rot: torch.Tensor, rot_des: torch.Tensor) -> torch.Tensor:
    """Small-angle rotation vector (B, 3) that turns ``rot`` towards ``rot_des``."""
    return 0.5 * torch.cross(rot, rot_des, dim=1).sum(dim=2)


def top_down_rotation(yaw: torch.Tensor) -> torch.Tensor:
    """(B, 3, 3) TCP orientation pointing straight down (tool z = -world z), rotated by ``yaw`` about z.

    ``yaw = 0`` is the rest orientation (tool x along +x, fingers closing along y).
    """
    c, s = torch.cos(yaw), torch.sin(yaw)
    zero, one = torch.zeros_like(yaw), torch.ones_like(yaw)
    # Rz(yaw) @ Rx(pi): columns are the tool axes in the world frame.
    return torch.stack(
        [torch.stack([c, s, zero], -1), torch.stack([s, -c, zero], -1), torch.stack([zero, zero, -one], -1)], -1
    )


def tcp_yaw(rot: torch.Tensor) -> torch.Tensor:
    """Yaw (B,) of a (roughly) top-down TCP orientation: the heading of its x axis."""
    return torch.atan2(rot[:, 1, 0], rot[:, 0, 0])


def dls_step(
    q: torch.Tensor,
    pos_des: torch.Tensor,
    rot_des: torch.Tensor,
    damping: float = 0.05,
    rot_weight: float = 0.5,
    null_gain: float = 0.1,
    q_rest: torch.Tensor | None = None,
    fk: tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor] | None = None,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """One damped-least-squares step from ``q`` (B, 7) towards a TCP pose (base frame).

    The secondary task pulls the arm towards ``q_rest`` in the Jacobian's null space, which keeps the
    redundant elbow away from joint limits. ``fk`` may pass ``forward_kinematics(q)`` if already computed.
    Returns ``(dq, position error (B, 3), rotation error (B, 3))``.
    """
    pos, rot, jpos, jaxis = fk if fk is not None else forward_kinematics(q)
    jac = jacobian(pos, jpos, jaxis)
    err_p = pos_des - pos
    err_r = rotation_error(rot, rot_des)
    err = torch.cat([err_p, rot_weight * err_r], dim=1)
    weights = torch.tensor([1.0, 1.0, 1.0, rot_weight, rot_weight, rot_weight], dtype=q.dtype, device=q.device)
    jw = jac * weights[None, :, None]
    jjt = jw @ jw.transpose(1, 2) + (damping**2) * torch.eye(6, dtype=q.dtype, device=q.device)
    pinv = jw.transpose(1, 2) @ torch.linalg.inv(jjt)  # (B, 7, 6)
    dq = (pinv @ err[:, :, None])[:, :, 0]
    if null_gain > 0.0:
        # project the posture pull with an (almost) undamped pseudo-inverse: with the damped one, I - J+ J
        # leaks into the task space and leaves a steady TCP error of several millimetres
        rest = q_rest if q_rest is not None else torch.tensor(Q_REST, dtype=q.dtype, device=q.device)[None]
        exact = jw.transpose(1, 2) @ torch.linalg.inv(
            jw @ jw.transpose(1, 2) + 1e-6 * torch.eye(6, dtype=q.dtype, device=q.device)
        )
        null = torch.eye(7, dtype=q.dtype, device=q.device) - exact @ jw
        dq = dq + null_gain * (null @ (rest - q)[:, :, None])[:, :, 0]
    return dq, err_p, err_r


def solve_ik(
    q0: torch.Tensor, pos_des: torch.Tensor, rot_des: torch.Tensor, iterations: int = 50, tol: float = 1e-4
) -> tuple[torch.Tensor, torch.Tensor]:
    """Full IK by iterated DLS steps from ``q0`` (a fixed number of iterations, clipped to joint limits).

    Returns ``(q (B, 7), converged (B,) bool)`` where converged means position error below ``tol`` m and
    rotation error below ``10 * tol`` rad.
    """
    lower = torch.tensor(Q_LOWER, dtype=q0.dtype, device=q0.device)
    upper = torch.tensor(Q_UPPER, dtype=q0.dtype, device=q0.device)
    q = q0.clone()
    for _ in range(iterations):
        dq, _, _ = dls_step(q, pos_des, rot_des, damping=0.02, null_gain=0.0)
        q = torch.clamp(q + dq, lower, upper)
    pos, rot, _, _ = forward_kinematics(q)
    ok = (torch.linalg.norm(pos_des - pos, dim=1) < tol) & (
        torch.linalg.norm(rotation_error(rot, rot_des), dim=1) < 10 * tol
    )
    return q, ok
