"""``SlapObstacleTower-v1``: a Franka Panda must put block T on a target pad that a tower of blocks covers.

This is SLAP's *Obstacle Tower* task rebuilt as a first-class ManiSkill3 task (real PhysX grasps, no
teleporting, no attachments), batched over envs on ``physx_cpu`` (one env) and ``physx_cuda`` (N envs).

Frame and geometry (metres)
---------------------------
ManiSkill's table-top convention: the table top is the plane ``z = 0``, the robot base sits at
``ROBOT_BASE = (-0.615, 0, 0)`` facing +x. Blocks are 5 cm cubes (``BLOCK_HALF = 0.025``). The target
region is a thin kinematic pad (``PAD_HALF = (0.03, 0.03, 0.001)``, top at ``z = 0.002``) on the table; a
tower of ``num_obstacles`` cubes stands on it. T and ``num_distractors`` further cubes rest on the table.

Action space
------------
The Panda's one action space (``slap_bench.tasks.panda.env``): ``Box(-1, 1, (8,))``, 7 arm joint-target
deltas of at most ``MAX_JOINT_DELTA = 0.087`` rad and one gripper command (``+1`` open, ``-1`` close).

State vector (``get_state()``: float64 numpy ``(num_envs, state_dim)``)
-------------------------------------------------------------------------
ManiSkill's flat state followed by the arm controller's target::

    13 per actor, in this order: target pad, T, obstacles (bottom to top), distractors
        [x, y, z, qw, qx, qy, qz, vx, vy, vz, wx, wy, wz]
    31 for the Panda: root pose (7), root velocity (6), qpos (9), qvel (9)
    7  arm controller target joint positions

``env.state_layout`` gives the slices by name. The static table and floor are not part of the state
(they never move). ``set_state`` restores all of it, controller target included, bit-repeatably on the
CPU sim (``PandaTaskEnv.set_state``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import sapien
import torch
from mani_skill.sensors.camera import CameraConfig
from mani_skill.utils import sapien_utils
from mani_skill.utils.registration import register_env
from mani_skill.utils.structs.pose import Pose

from slap_bench.tasks.panda import ik
from slap_bench.tasks.panda.env import (
    AGENT_UID,
    CONTROL_MODE,
    MAX_JOINT_DELTA,
    ROBOT_BASE,
    PandaSlapTower,
    PandaTaskEnv,
    check_range,
    yaw_quat,
)

__all__ = [
    "ENV_ID",
    "AGENT_UID",
    "CONTROL_MODE",
    "MAX_JOINT_DELTA",
    "ROBOT_BASE",
    "ObstacleTowerEnv",
    "block_names_for",
    "sample_layout",
    "quat_to_matrix",
    "on_relation",
    "held_flags",
    "object_half_extents",
    "parse_state",
    "state_dim_for",
    "StateView",
]

ENV_ID = "SlapObstacleTower-v1"
MAX_EPISODE_STEPS = 500

# ---- geometry ------------------------------------------------------------------------------------------
BLOCK_HALF = 0.025
PAD_HALF = (0.03, 0.03, 0.001)
PAD_TOP = 2 * PAD_HALF[2]
TABLE_HALF = (0.45, 0.6, 0.02)
TABLE_CENTER = (-0.1, 0.0, -TABLE_HALF[2])
FLOOR_Z = -0.8
GRIPPER_OPEN_WIDTH = 0.08  # finger gap when fully open

# ---- task distribution ---------------------------------------------------------------------------------
REGION_X_RANGE = (-0.20, -0.03)  # pad centre (world x), i.e. 0.415 .. 0.585 m in front of the base
REGION_Y_RANGE = (-0.15, 0.15)
BLOCK_X_RANGE = (-0.27, 0.03)  # T and distractors
BLOCK_Y_RANGE = (-0.25, 0.25)
MIN_T_REGION_DIST = 0.14  # centre distance of T (and distractors) from the pad centre
MIN_BLOCK_DIST = 0.11  # centre distance between blocks scattered on the table
TOWER_JITTER_XY = 0.003
TOWER_JITTER_YAW = 0.1
SCATTER_YAW = math.pi / 4  # table blocks: yaw uniform in [-pi/4, pi/4] (cubes are 90-degree symmetric)
MAX_LAYOUT_TRIES = 1000
VALID_NUM_OBSTACLES = (0, 4)
VALID_NUM_DISTRACTORS = (0, 3)
VALID_BLOCK_MASS = (0.05, 2.0)  # kg
VALID_BLOCK_FRICTION = (0.1, 2.0)
OBSTACLE_NAMES = ("B", "C", "D", "E")
DISTRACTOR_NAMES = ("X", "Y", "Z")

Q_REST = ik.Q_REST

# ---- predicate thresholds (shared by evaluate() and the system's predicates) ---------------------------
Z_TOL = 0.005  # |bottom(a) - top(b)| for On(a, b)  (the reference's 5 mm)
OVERLAP_MIN = 0.002  # footprints must overlap by more than this (m) in the separating-axis sense
SUPPORT_EPS = 1e-3  # On picks the highest supporting surface (a block on the 2 mm pad is not on the table)
REST_SPEED = 0.1  # m/s: both objects of On nearly at rest (PhysX velocity noise of resting stacks ~1e-2)
HOLD_WIDTH = (0.040, 0.056)  # finger gap of a closed grasp on a 5 cm cube
HOLD_BOX = (0.02, 0.012, 0.03)  # |x|, |y| (closing axis), |z| of the block centre in the TCP frame


def block_names_for(num_obstacles: int, num_distractors: int) -> list[str]:
    """Block names in state order: T, obstacles bottom to top, distractors."""
    return ["T", *OBSTACLE_NAMES[:num_obstacles], *DISTRACTOR_NAMES[:num_distractors]]


# ---------------------------------------------------------------------------------------------------------
# Batched geometry shared by the env's success test and the system's predicates (torch, any device)
# ---------------------------------------------------------------------------------------------------------
def quat_to_matrix(q: torch.Tensor) -> torch.Tensor:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4) in wxyz order."""
    w, x, y, z = q.unbind(-1)
    return torch.stack(
        [
            torch.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            torch.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            torch.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def _footprints(rot: torch.Tensor, half: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Vertical half extent (B, n), footprint axes (B, n, 2, 2) and footprint half sizes (B, n, 2).

    A box's footprint is taken as the rectangle spanned by its two most horizontal body axes (exact for
    upright boxes at any yaw and for cubes lying on any face); its height is exact for any rotation.
    """
    zc = rot[..., 2, :].abs()  # (B, n, 3): |z component| of each body axis
    vertical = (zc * half).sum(-1)
    order = torch.argsort(zc, dim=-1, stable=True)[..., :2]  # the two most horizontal axes
    axes = torch.gather(rot[..., :2, :], -1, order[..., None, :].expand(*order.shape[:-1], 2, 2))  # (B,n,2,2)
    axes = axes / torch.linalg.norm(axes, dim=-2, keepdim=True).clamp_min(1e-9)
    halves = torch.gather(half.expand_as(zc), -1, order)
    return vertical, axes, halves


def footprint_overlap(pos: torch.Tensor, rot: torch.Tensor, half: torch.Tensor) -> torch.Tensor:
    """(B, n, n) overlap depth of the xy footprints of every object pair (separating-axis test; <= 0 means
    apart). ``pos`` (B, n, 3), ``rot`` (B, n, 3, 3), ``half`` (n, 3) box half extents."""
    _, axes, halves = _footprints(rot, half)
    # candidate separating axes: the two axes of each box of the pair -> (B, n, n, 4, 2)
    ax_a = axes.transpose(-1, -2)[:, :, None].expand(-1, -1, axes.shape[1], -1, -1)
    ax_b = axes.transpose(-1, -2)[:, None, :].expand(-1, axes.shape[1], -1, -1, -1)
    cand = torch.cat([ax_a, ax_b], dim=-2)
    d = pos[:, None, :, :2] - pos[:, :, None, :2]  # (B, n, n, 2): b - a
    dist = (cand * d[..., None, :]).sum(-1).abs()  # (B, n, n, 4)

    def radius(axes_o: torch.Tensor, halves_o: torch.Tensor) -> torch.Tensor:
        # projection radius of box o on each candidate axis: sum_k half_k |u . axis_k|
        proj = (cand[..., :, None, :] * axes_o.transpose(-1, -2)[..., None, :, :]).sum(-1).abs()
        return (proj * halves_o[..., None, :]).sum(-1)

    n = axes.shape[1]
    ra = radius(axes[:, :, None].expand(-1, -1, n, -1, -1), halves[:, :, None].expand(-1, -1, n, -1))
    rb = radius(axes[:, None, :].expand(-1, n, -1, -1, -1), halves[:, None, :].expand(-1, n, -1, -1))
    return (ra + rb - dist).min(dim=-1).values


def on_relation(
    pos: torch.Tensor, quat: torch.Tensor, vel: torch.Tensor, half: torch.Tensor, movable: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """``On(a, b)`` for every pair, as (B, n, n) bool, and a's bottom-below-b's-top "touching" (B, n, n).

    Objects are ordered (table, pad, blocks...). On(a, b): a is not the table, a != b, their footprints overlap by more than ``OVERLAP_MIN``, a's lowest
    point is within ``Z_TOL`` of b's highest point, b is the highest such support of a (within
    ``SUPPORT_EPS``), and both move slower than ``REST_SPEED``. Touching(a, b): a is movable, footprints
    overlap and a's bottom is no higher than ``Z_TOL`` above b's top (a rests on or leans against b).
    """
    rot = quat_to_matrix(quat)
    vertical, _, _ = _footprints(rot, half)
    bottom = pos[..., 2] - vertical
    top = pos[..., 2] + vertical
    overlap = footprint_overlap(pos, rot, half) > OVERLAP_MIN
    n = pos.shape[1]
    eye = torch.eye(n, dtype=torch.bool, device=pos.device)
    gap = bottom[:, :, None] - top[:, None, :]  # (B, a, b)
    # anything but the table can rest on something (the pad rests on the table, as in the reference)
    rests = torch.ones_like(movable)
    rests[0] = False
    cand = overlap & (gap.abs() < Z_TOL) & ~eye & rests[None, :, None]
    top_b = torch.where(cand, top[:, None, :].expand_as(gap), torch.full_like(gap, -1e9))
    highest = top_b.max(dim=2, keepdim=True).values
    support = cand & (top[:, None, :] >= highest - SUPPORT_EPS)
    rest = torch.linalg.norm(vel, dim=-1) < REST_SPEED
    on = support & rest[:, :, None] & rest[:, None, :]
    touching = overlap & (gap < Z_TOL) & ~eye & movable[None, :, None]
    return on, touching


def held_flags(
    tcp_pos: torch.Tensor, tcp_rot: torch.Tensor, gripper_width: torch.Tensor, block_pos: torch.Tensor
) -> torch.Tensor:
    """(B, m) bool: block centre inside the grasp box between the fingertips and the fingers closed on it."""
    rel = ((block_pos - tcp_pos[:, None, :])[..., None, :] * tcp_rot.transpose(-1, -2)[:, None]).sum(-1)
    box = torch.tensor(HOLD_BOX, dtype=rel.dtype, device=rel.device)
    inside = (rel.abs() <= box).all(dim=-1)
    closed = (gripper_width >= HOLD_WIDTH[0]) & (gripper_width <= HOLD_WIDTH[1])
    return inside & closed[:, None]


@dataclass
class StateView:
    """Named, batched views of flat state vectors. Objects are ordered (table, target pad, blocks...)."""

    pos: torch.Tensor  # (B, n, 3) centres
    quat: torch.Tensor  # (B, n, 4) wxyz
    linvel: torch.Tensor  # (B, n, 3)
    angvel: torch.Tensor  # (B, n, 3)
    movable: torch.Tensor  # (n,) bool
    qpos: torch.Tensor  # (B, 9) arm joints and the two fingers
    target_qpos: torch.Tensor  # (B, 7) arm controller target
    tcp_pos: torch.Tensor  # (B, 3) world frame, forward kinematics of qpos
    tcp_rot: torch.Tensor  # (B, 3, 3)
    held: torch.Tensor  # (B, n) bool (always False for the table and the pad)

    @property
    def gripper_width(self) -> torch.Tensor:
        return self.qpos[:, 7] + self.qpos[:, 8]


def state_dim_for(num_blocks: int) -> int:
    return 13 * (1 + num_blocks) + 31 + 7


def object_half_extents(pos: torch.Tensor) -> torch.Tensor:
    """(n, 3) box half extents of (table, pad, blocks...) for an object tensor of shape (B, n, 3)."""
    n = pos.shape[1]
    return torch.tensor([TABLE_HALF, PAD_HALF] + [[BLOCK_HALF] * 3] * (n - 2), dtype=pos.dtype, device=pos.device)


def parse_state(state: torch.Tensor, num_blocks: int) -> StateView:
    """Split flat states (B, state_dim) (see the module docstring) into object arrays, the robot and grasps."""
    if state.shape[-1] != state_dim_for(num_blocks):
        raise ValueError(f"state has {state.shape[-1]} columns, expected {state_dim_for(num_blocks)}")
    batch, dev, dt = state.shape[0], state.device, state.dtype
    actors = state[:, : 13 * (1 + num_blocks)].reshape(batch, 1 + num_blocks, 13)
    table = torch.tensor([*TABLE_CENTER, 1.0, 0.0, 0.0, 0.0] + [0.0] * 6, dtype=dt, device=dev).expand(batch, 1, 13)
    objs = torch.cat([table, actors], dim=1)
    robot = state[:, 13 * (1 + num_blocks) : 13 * (1 + num_blocks) + 31]
    qpos = robot[:, 13:22]
    target = state[:, -7:]
    tcp_pos, tcp_rot, _, _ = ik.forward_kinematics(qpos[:, :7])
    tcp_pos = tcp_pos + torch.tensor(ROBOT_BASE, dtype=dt, device=dev)
    held_blocks = held_flags(tcp_pos, tcp_rot, qpos[:, 7] + qpos[:, 8], objs[:, 2:, :3])
    held = torch.cat([torch.zeros(batch, 2, dtype=torch.bool, device=dev), held_blocks], dim=1)
    movable = torch.tensor([False, False] + [True] * num_blocks, device=dev)
    return StateView(objs[..., :3], objs[..., 3:7], objs[..., 7:10], objs[..., 10:13], movable, qpos, target,
                     tcp_pos, tcp_rot, held)


# ---------------------------------------------------------------------------------------------------------
# Task sampling (numpy, one RandomState per env: a seed gives the same task for any num_envs)
# ---------------------------------------------------------------------------------------------------------
@dataclass
class Layout:
    region_xy: np.ndarray  # (2,)
    blocks: np.ndarray  # (num_blocks, 4): x, y, z, yaw in state order


def sample_layout(rng: np.random.RandomState, num_obstacles: int, num_distractors: int) -> Layout:
    """A task: the pad, the tower on it (small jitter), T and the distractors on the table, all reachable."""
    region = np.array([rng.uniform(*REGION_X_RANGE), rng.uniform(*REGION_Y_RANGE)])
    tower = []
    for k in range(num_obstacles):
        jitter = rng.uniform(-TOWER_JITTER_XY, TOWER_JITTER_XY, size=2)
        z = PAD_TOP + BLOCK_HALF + 2 * BLOCK_HALF * k
        tower.append((*(region + jitter), z, rng.uniform(-TOWER_JITTER_YAW, TOWER_JITTER_YAW)))
    scattered: list[tuple[float, float, float, float]] = []
    for i in range(1 + num_distractors):
        for _ in range(MAX_LAYOUT_TRIES):
            xy = np.array([rng.uniform(*BLOCK_X_RANGE), rng.uniform(*BLOCK_Y_RANGE)])
            if np.linalg.norm(xy - region) < MIN_T_REGION_DIST:
                continue
            if any(np.hypot(xy[0] - b[0], xy[1] - b[1]) < MIN_BLOCK_DIST for b in scattered):
                continue
            scattered.append((xy[0], xy[1], BLOCK_HALF, rng.uniform(-SCATTER_YAW, SCATTER_YAW)))
            break
        else:  # pragma: no cover - the ranges leave plenty of room
            raise RuntimeError(f"could not place block {i} after {MAX_LAYOUT_TRIES} tries")
    blocks = np.array([scattered[0], *tower, *scattered[1:]], dtype=np.float64).reshape(-1, 4)
    return Layout(region, blocks)


@register_env(ENV_ID, max_episode_steps=MAX_EPISODE_STEPS)
class ObstacleTowerEnv(PandaTaskEnv):
    """
    **Task Description:**
    A Franka Panda must put the target block T (green) on a target pad (red). A tower of
    ``num_obstacles`` blocks stands on the pad, so it has to be taken down first (SLAP's Obstacle Tower).
    Grasps are real PhysX friction grasps; the only action space is bounded joint-target deltas plus the
    gripper (see the module docstring).

    **Randomizations:**
    - the pad's centre is uniform in x in [-0.20, -0.03], y in [-0.15, 0.15] (table frame)
    - every tower block is offset by up to 3 mm in x and y and 0.1 rad in yaw
    - T and the ``num_distractors`` distractors are uniform on the table (x in [-0.27, 0.03], y in
      [-0.25, 0.25]) at least 0.14 m from the pad centre and 0.11 m from each other, yaw in [-pi/4, pi/4]
    - the robot always starts at ManiSkill's rest pose (no noise)
    Sampling uses one numpy RNG per env (``_batched_episode_rng``): a seed gives the same task for any
    ``num_envs``.

    **Success Conditions:**
    - T rests on the pad (On(T, target): bottom within 5 mm of the pad top, footprints overlapping, at rest)
    - no other block touches the pad
    - the gripper holds no block

    Keyword arguments: ``num_obstacles`` (0-4, default 3), ``num_distractors`` (0-3, default 0),
    ``block_mass`` (kg, 0.05-2.0, default 0.5) and ``block_friction`` (0.1-2.0, default 0.9);
    ``evaluate_on_step=False`` skips the success test inside ``step`` (see ``get_info``).
    """

    agent: PandaSlapTower

    def __init__(
        self,
        *args: Any,
        num_obstacles: int = 3,
        num_distractors: int = 0,
        block_mass: float = 0.5,
        block_friction: float = 0.9,
        **kwargs: Any,
    ) -> None:
        check_range("num_obstacles", num_obstacles, VALID_NUM_OBSTACLES, integer=True)
        check_range("num_distractors", num_distractors, VALID_NUM_DISTRACTORS, integer=True)
        check_range("block_mass", block_mass, VALID_BLOCK_MASS, integer=False)
        check_range("block_friction", block_friction, VALID_BLOCK_FRICTION, integer=False)
        self.num_obstacles = int(num_obstacles)
        self.num_distractors = int(num_distractors)
        self.block_mass = float(block_mass)
        self.block_friction = float(block_friction)
        self.block_names = block_names_for(self.num_obstacles, self.num_distractors)
        super().__init__(*args, **kwargs)

    # ---- configuration --------------------------------------------------------------------------------
    @property
    def _default_human_render_camera_configs(self) -> CameraConfig:
        pose = sapien_utils.look_at([0.45, 0.55, 0.55], [-0.1, 0.0, 0.08])
        return CameraConfig("render_camera", pose, 512, 512, 1.0, 0.01, 100)

    # ---- building -------------------------------------------------------------------------------------
    def _box(self, name: str, half: Sequence[float], color: Sequence[float], kind: str, pose: sapien.Pose,
             density: float = 1000.0, friction: float = 0.5):
        builder = self.scene.create_actor_builder()
        material = sapien.physx.PhysxMaterial(friction, friction, 0.0)
        builder.add_box_collision(half_size=list(half), material=material, density=density)
        if self.scene.can_render():
            builder.add_box_visual(half_size=list(half), material=sapien.render.RenderMaterial(base_color=list(color)))
        builder.initial_pose = pose
        if kind == "static":
            return builder.build_static(name=name)
        if kind == "kinematic":
            return builder.build_kinematic(name=name)
        return builder.build(name=name)

    def _load_scene(self, options: dict) -> None:
        self.table = self._box("table", TABLE_HALF, (0.75, 0.65, 0.5, 1), "static", sapien.Pose(p=list(TABLE_CENTER)))
        self.floor = self._box("floor", (2.0, 2.0, 0.05), (0.3, 0.3, 0.3, 1), "static",
                               sapien.Pose(p=[0.0, 0.0, FLOOR_Z - 0.05]))
        self.pad = self._box("target", PAD_HALF, (0.9, 0.15, 0.15, 1), "kinematic",
                             sapien.Pose(p=[-0.1, 0.0, PAD_HALF[2]]))
        density = self.block_mass / (2 * BLOCK_HALF) ** 3
        colors = {"T": (0.1, 0.8, 0.2, 1)}
        self.blocks = []
        for i, name in enumerate(self.block_names):
            color = colors.get(name, (0.55, 0.55, 0.6, 1) if name in OBSTACLE_NAMES else (0.2, 0.4, 0.9, 1))
            # initial poses far apart (overwritten at every reset)
            pose = sapien.Pose(p=[0.2, -0.5 + 0.12 * i, BLOCK_HALF])
            self.blocks.append(self._box(name, [BLOCK_HALF] * 3, color, "dynamic", pose, density, self.block_friction))

    def _state_actor_names(self) -> list[str]:
        return ["target", *self.block_names]

    def _expected_state_dim(self) -> int:
        return state_dim_for(len(self.block_names))

    # ---- episodes -------------------------------------------------------------------------------------
    def _initialize_episode(self, env_idx: torch.Tensor, options: dict) -> None:
        with torch.device(self.device):
            b = len(env_idx)
            rngs = self._batched_episode_rng[env_idx]
            layouts = [sample_layout(rngs[i], self.num_obstacles, self.num_distractors) for i in range(b)]
            region = torch.tensor(np.stack([lay.region_xy for lay in layouts]), dtype=torch.float32)
            blocks = torch.tensor(np.stack([lay.blocks for lay in layouts]), dtype=torch.float32)  # (b, m, 4)
            pad_p = torch.cat([region, torch.full((b, 1), PAD_HALF[2])], dim=1)
            self.pad.set_pose(Pose.create_from_pq(p=pad_p, q=yaw_quat(torch.zeros(b))))
            for i, block in enumerate(self.blocks):
                block.set_pose(Pose.create_from_pq(p=blocks[:, i, :3], q=yaw_quat(blocks[:, i, 3])))
                block.set_linear_velocity(torch.zeros((b, 3)))
                block.set_angular_velocity(torch.zeros((b, 3)))
            qpos = torch.tensor([*Q_REST, 0.04, 0.04], dtype=torch.float32).repeat(b, 1)
            self.agent.reset(qpos)
            self.agent.robot.set_pose(sapien.Pose(p=list(ROBOT_BASE)))

    # ---- success ----------------------------------------------------------------------------------------
    def evaluate(self) -> dict:
        """Success as a pure function of the state vector (the system's predicates read the same view)."""
        view = parse_state(self.get_state_tensor(), len(self.block_names))
        on, touching = on_relation(view.pos, view.quat, view.linvel, object_half_extents(view.pos), view.movable)
        t_on_target = on[:, 2, 1]
        others_touch = touching[:, 3:, 1].any(dim=1)
        gripper_empty = ~view.held.any(dim=1)
        return {
            "t_on_target": t_on_target,
            "obstacle_touches_target": others_touch,
            "gripper_empty": gripper_empty,
            "success": t_on_target & ~others_touch & gripper_empty,
        }

    def _get_obs_extra(self, info: dict) -> dict:
        obs = dict(tcp_pose=self.agent.tcp.pose.raw_pose, target_pose=self.pad.pose.raw_pose)
        if self.obs_mode_struct.use_state:
            for name, block in zip(self.block_names, self.blocks, strict=True):
                obs[f"{name}_pose"] = block.pose.raw_pose
        return obs
