"""``SlapClutteredDrawer-v1``: a Franka Panda must take block T out of a cluttered drawer and put it on the table.

SLAP's *Cluttered Drawer* task rebuilt as a first-class ManiSkill3 task: the cabinet is a real articulation
(a fixed table top with a drawer on a prismatic joint), grasps are PhysX friction grasps, and the robot, its
one action space and the state machinery are the Obstacle Tower's (``ClutteredDrawerEnv`` subclasses
:class:`~slap_bench.tasks.obstacle_tower.env.ObstacleTowerEnv` for them and replaces the scene and the task).

Frame and geometry (metres)
---------------------------
ManiSkill's table-top convention: the cabinet's table top is the plane ``z = 0``; the robot base sits at
``ROBOT_BASE = (-0.615, 0, 0)`` facing +x. The cabinet (root link, fixed) is a 0.6 x 0.8 x 0.02 top
whose front edge is at ``x = 0.085`` (the SLAP reference's drawer body shifted into this frame), on four
legs. Under it a 0.5 x 0.5 drawer (1 cm walls, 5 cm high inside, inner bottom at ``z = -0.09``) slides
along -x on the prismatic joint ``drawer_slide`` (limits [0, 0.3]); a PD drive holds it where it was
opened at reset (``drawer_open``, default 0.25, which puts the drawer centre at ``x = -0.015``).
Blocks are 5 cm cubes (0.5 kg, friction 0.9): T at the drawer centre - 4 cm in x, the blockers B (front,
+x), C (back, -x), D (left, +y) and E (right, -y) with centre distance 2.7 half sizes (a 1.75 cm gap:
closed or open fingers do not fit between T and a blocker).

State vector (``get_state()``: float64 numpy ``(num_envs, state_dim)``)
-------------------------------------------------------------------------
ManiSkill's flat state followed by the arm controller's target::

    13 per block actor, in this order: T, B, C, D, E, clutter X, Y, Z   [x, y, z, qw..qz, v, w]
    31 for the Panda: root pose (7), root velocity (6), qpos (9), qvel (9)
    15 for the cabinet: root pose (7), root velocity (6), drawer qpos (1), drawer qvel (1)
    7  arm controller target joint positions

``env.state_layout`` gives the slices by name. ``set_state`` restores all of it (the tower's canonical
restore into a fresh PhysX system, which is bit-for-bit repeatable on the CPU sim).
"""

from __future__ import annotations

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

from slap_bench.tasks.obstacle_tower.env import (
    ObstacleTowerEnv,
    held_flags,
    quat_to_matrix,
)
from slap_bench.tasks.panda import ik
from slap_bench.tasks.panda.env import ROBOT_BASE, PandaTaskEnv, check_range, yaw_quat

__all__ = [
    "ENV_ID",
    "ClutteredDrawerEnv",
    "DrawerView",
    "block_names_for",
    "parse_state",
    "sample_layout",
    "state_dim_for",
    "surface_contact",
]

ENV_ID = "SlapClutteredDrawer-v1"
MAX_EPISODE_STEPS = 500

# ---- geometry ------------------------------------------------------------------------------------------
BLOCK_HALF = 0.025
TOP_HALF = (0.3, 0.4, 0.01)  # cabinet table top
TOP_FRONT_X = 0.085  # front edge of the table top (x), at cabinet_y = 0
CABINET_X = TOP_FRONT_X + TOP_HALF[0]  # root link origin: table top centre, top surface at z = 0
LEG_HALF = (0.02, 0.02, 0.4)
DRAWER_HALF = (0.25, 0.25)  # outer half sizes in x, y
DRAWER_WALL = 0.01
DRAWER_INNER_HALF = DRAWER_HALF[0] - DRAWER_WALL
DRAWER_FLOOR_Z = -0.09  # inner bottom of the drawer (world z)
DRAWER_WALL_HEIGHT = 0.05  # walls reach z = -0.04, 2 cm below the table top's underside
DRAWER_CLOSED_DX = -0.15  # drawer centre relative to the cabinet root when closed
DRAWER_LIMITS = (0.0, 0.3)
HANDLE_HALF = (0.01, 0.06, 0.01)
FLOOR_Z = -0.8

# ---- task distribution ---------------------------------------------------------------------------------
T_OFFSET_X = -0.04  # T's nominal x relative to the drawer centre (the reference's layout)
BLOCKER_DIST = 2.7 * BLOCK_HALF  # centre distance of each blocker from T
T_JITTER = 0.01  # T's xy jitter (uniform, per axis)
BLOCKER_JITTER = 0.002  # each blocker's xy jitter about its nominal offset
YAW_JITTER = 0.05  # rad, every block
CLUTTER_MIN_T_DIST = 0.17  # clutter never blocks T (the blocking distance bound is 0.15)
CLUTTER_MIN_DIST = 0.1
CLUTTER_MARGIN = 0.045  # clutter centres this far inside the drawer walls ...
CLUTTER_TOP_MARGIN = 0.05  # ... and this far in front of the table top's edge (the hand must fit)
MAX_LAYOUT_TRIES = 1000
BLOCKER_NAMES = ("B", "C", "D", "E")  # front (+x), back (-x), left (+y), right (-y) of T
CLUTTER_NAMES = ("X", "Y", "Z")
VALID_NUM_CLUTTER = (0, 3)
VALID_DRAWER_OPEN = (0.23, 0.3)  # less: the front blocker slides under the table top's edge
VALID_CABINET_Y = (-0.1, 0.1)
BLOCK_MASS = 0.5
BLOCK_FRICTION = 0.9

# ---- predicate thresholds (shared by evaluate() and the system's predicates) ---------------------------
Z_TOL = 0.005  # |bottom(o) - surface| for On(o, surface)
REST_SPEED = 0.1  # m/s, as the tower


def block_names_for(num_clutter: int) -> list[str]:
    """Block names in state order: T, the four blockers, the clutter."""
    return ["T", *BLOCKER_NAMES, *CLUTTER_NAMES[:num_clutter]]


def state_dim_for(num_blocks: int) -> int:
    return 13 * num_blocks + 31 + 15 + 7


# ---------------------------------------------------------------------------------------------------------
# Batched geometry shared by the env's success test and the system's predicates (torch, any device)
# ---------------------------------------------------------------------------------------------------------
@dataclass
class DrawerView:
    """Named, batched views of flat states. Blocks are in state order (T, B, C, D, E, clutter)."""

    pos: torch.Tensor  # (B, m, 3) block centres
    quat: torch.Tensor  # (B, m, 4) wxyz
    linvel: torch.Tensor  # (B, m, 3)
    angvel: torch.Tensor  # (B, m, 3)
    qpos: torch.Tensor  # (B, 9) arm joints and fingers
    target_qpos: torch.Tensor  # (B, 7)
    tcp_pos: torch.Tensor  # (B, 3) world
    tcp_rot: torch.Tensor  # (B, 3, 3)
    held: torch.Tensor  # (B, m) bool
    cabinet_pos: torch.Tensor  # (B, 3) root link = table top centre (top surface at its z)
    drawer_pos: torch.Tensor  # (B, 3) centre of the drawer's inner bottom
    drawer_qpos: torch.Tensor  # (B,)
    drawer_qvel: torch.Tensor  # (B,)

    @property
    def gripper_width(self) -> torch.Tensor:
        return self.qpos[:, 7] + self.qpos[:, 8]


def parse_state(state: torch.Tensor, num_blocks: int) -> DrawerView:
    """Split flat states (B, state_dim) (see the module docstring) into blocks, robot, cabinet and grasps."""
    if state.shape[-1] != state_dim_for(num_blocks):
        raise ValueError(f"state has {state.shape[-1]} columns, expected {state_dim_for(num_blocks)}")
    batch, dev, dt = state.shape[0], state.device, state.dtype
    blocks = state[:, : 13 * num_blocks].reshape(batch, num_blocks, 13)
    robot = state[:, 13 * num_blocks : 13 * num_blocks + 31]
    cabinet = state[:, 13 * num_blocks + 31 : 13 * num_blocks + 46]
    qpos = robot[:, 13:22]
    tcp_pos, tcp_rot, _, _ = ik.forward_kinematics(qpos[:, :7])
    tcp_pos = tcp_pos + torch.tensor(ROBOT_BASE, dtype=dt, device=dev)
    held = held_flags(tcp_pos, tcp_rot, qpos[:, 7] + qpos[:, 8], blocks[..., :3])
    cab_pos = cabinet[:, :3]
    drawer_q = cabinet[:, 13]
    drawer_pos = cab_pos.clone()
    drawer_pos[:, 0] += DRAWER_CLOSED_DX - drawer_q  # the joint slides the drawer along -x
    drawer_pos[:, 2] = DRAWER_FLOOR_Z + cab_pos[:, 2]
    return DrawerView(blocks[..., :3], blocks[..., 3:7], blocks[..., 7:10], blocks[..., 10:13], qpos,
                      state[:, -7:], tcp_pos, tcp_rot, held, cab_pos, drawer_pos, drawer_q, cabinet[:, 14])


def block_bottoms(pos: torch.Tensor, quat: torch.Tensor) -> torch.Tensor:
    """(B, m) lowest point of each cube (exact for any rotation)."""
    vertical = (quat_to_matrix(quat)[..., 2, :].abs() * BLOCK_HALF).sum(-1)
    return pos[..., 2] - vertical


def surface_contact(pos: torch.Tensor, quat: torch.Tensor, linvel: torch.Tensor, cabinet_pos: torch.Tensor,
                    drawer_pos: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """``On(block, table)`` and ``On(block, drawer)`` as (B, m) bool each, for blocks (B, m, ...).

    A block is on a surface when its lowest point is within ``Z_TOL`` of the surface's height, its centre
    lies over the surface (the table top's rectangle; the drawer's inner floor) and it moves slower than
    ``REST_SPEED``. The drawer floor is 9 cm below the table top, so the two never both hold."""
    bottom = block_bottoms(pos, quat)
    rest = torch.linalg.norm(linvel, dim=-1) < REST_SPEED
    rel_t = pos[..., :2] - cabinet_pos[:, None, :2]
    over_top = (rel_t[..., 0].abs() <= TOP_HALF[0]) & (rel_t[..., 1].abs() <= TOP_HALF[1])
    on_table = over_top & ((bottom - cabinet_pos[:, None, 2]).abs() < Z_TOL) & rest
    in_drawer = ((pos[..., :2] - drawer_pos[:, None, :2]).abs() <= DRAWER_INNER_HALF).all(-1)
    on_drawer = in_drawer & ((bottom - drawer_pos[:, None, 2]).abs() < Z_TOL) & rest
    return on_table, on_drawer


# ---------------------------------------------------------------------------------------------------------
# Task sampling (numpy, one RandomState per env: a seed gives the same task for any num_envs)
# ---------------------------------------------------------------------------------------------------------
def drawer_centre_xy(drawer_open: float, cabinet_y: float) -> np.ndarray:
    return np.array([CABINET_X + DRAWER_CLOSED_DX - drawer_open, cabinet_y])


def sample_layout(rng: np.random.RandomState, num_clutter: int, drawer_open: float = 0.25,
                  cabinet_y: float = 0.0) -> np.ndarray:
    """(num_blocks, 4) block x, y, z, yaw in state order: T near the drawer centre, the four blockers
    tight around it, clutter scattered in the drawer's open part away from T and from each other."""
    centre = drawer_centre_xy(drawer_open, cabinet_y)
    z = DRAWER_FLOOR_Z + BLOCK_HALF
    t_xy = centre + np.array([T_OFFSET_X, 0.0]) + rng.uniform(-T_JITTER, T_JITTER, size=2)
    offsets = np.array([[BLOCKER_DIST, 0.0], [-BLOCKER_DIST, 0.0], [0.0, BLOCKER_DIST], [0.0, -BLOCKER_DIST]])
    blocks = [(*t_xy, z, rng.uniform(-YAW_JITTER, YAW_JITTER))]
    for off in offsets:
        xy = t_xy + off + rng.uniform(-BLOCKER_JITTER, BLOCKER_JITTER, size=2)
        blocks.append((*xy, z, rng.uniform(-YAW_JITTER, YAW_JITTER)))
    lo = centre - DRAWER_INNER_HALF + CLUTTER_MARGIN
    hi = np.minimum(centre + DRAWER_INNER_HALF - CLUTTER_MARGIN, [TOP_FRONT_X - CLUTTER_TOP_MARGIN, np.inf])
    for i in range(num_clutter):
        for _ in range(MAX_LAYOUT_TRIES):
            xy = rng.uniform(lo, hi)
            if np.linalg.norm(xy - t_xy) < CLUTTER_MIN_T_DIST:
                continue
            if any(np.hypot(xy[0] - b[0], xy[1] - b[1]) < CLUTTER_MIN_DIST for b in blocks[5:]):
                continue
            blocks.append((*xy, z, rng.uniform(-YAW_JITTER, YAW_JITTER)))
            break
        else:  # pragma: no cover - the drawer leaves room for three
            raise RuntimeError(f"could not place clutter block {i} after {MAX_LAYOUT_TRIES} tries")
    return np.array(blocks, dtype=np.float64)


# ---------------------------------------------------------------------------------------------------------
# The task
# ---------------------------------------------------------------------------------------------------------
@register_env(ENV_ID, max_episode_steps=MAX_EPISODE_STEPS)
class ClutteredDrawerEnv(ObstacleTowerEnv):
    """
    **Task Description:**
    A Franka Panda must take the target block T (green) out of an open drawer and put it on the table top
    of the cabinet above it. T is tightly surrounded by four blockers (front, back, left, right), so no
    grasp of T fits until two opposite blockers are moved away (SLAP's Cluttered Drawer). The cabinet is
    an articulation whose drawer slides on a prismatic joint; grasps are real PhysX friction grasps and
    the only action space is the Obstacle Tower's bounded joint-target deltas plus the gripper.

    **Randomizations:**
    - T is offset from its nominal spot (drawer centre - 4 cm in x) by up to 1 cm in x and y
    - every blocker is offset by up to 2 mm in x and y from 2.7 half sizes beside T; every block's yaw
      is uniform in [-0.05, 0.05] rad
    - the ``num_clutter`` extra blocks are uniform over the drawer's open part, at least 0.17 m from T and
      0.1 m from each other
    - the drawer opening (``drawer_open``) and the cabinet's y offset (``cabinet_y``) are kwargs (fixed per
      env instance); the robot starts at ManiSkill's rest pose
    Sampling uses one numpy RNG per env (``_batched_episode_rng``): a seed gives the same task for any
    ``num_envs``.

    **Success Conditions:**
    - T rests on the table top (bottom within 5 mm of ``z = 0``, centre over the top, at rest)
    - the gripper holds no block

    Keyword arguments: ``num_clutter`` (0-3, default 0), ``drawer_open`` (m, 0.23-0.3, default 0.25),
    ``cabinet_y`` (m, -0.1-0.1, default 0); ``evaluate_on_step=False`` skips the success test in ``step``.
    """

    def __init__(
        self,
        *args: Any,
        num_clutter: int = 0,
        drawer_open: float = 0.25,
        cabinet_y: float = 0.0,
        **kwargs: Any,
    ) -> None:
        check_range("num_clutter", num_clutter, VALID_NUM_CLUTTER, integer=True)
        check_range("drawer_open", drawer_open, VALID_DRAWER_OPEN, integer=False)
        check_range("cabinet_y", cabinet_y, VALID_CABINET_Y, integer=False)
        self.num_clutter = int(num_clutter)
        self.drawer_open = float(drawer_open)
        self.cabinet_y = float(cabinet_y)
        self.block_names = block_names_for(self.num_clutter)
        # the Panda base directly: the tower's __init__ validates the tower's kwargs
        PandaTaskEnv.__init__(self, *args, **kwargs)

    @property
    def _default_human_render_camera_configs(self) -> CameraConfig:
        pose = sapien_utils.look_at([-0.45, 0.6, 0.5], [0.0, 0.0, -0.05])
        return CameraConfig("render_camera", pose, 512, 512, 1.0, 0.01, 100)

    # ---- building -------------------------------------------------------------------------------------
    def _add_box(self, builder: Any, half: Sequence[float], pos: Sequence[float], color: Sequence[float],
                 material: sapien.physx.PhysxMaterial, density: float = 500.0) -> None:
        pose = sapien.Pose(p=list(pos))
        builder.add_box_collision(pose, half_size=list(half), material=material, density=density)
        if self.scene.can_render():
            builder.add_box_visual(pose, half_size=list(half),
                                   material=sapien.render.RenderMaterial(base_color=list(color)))

    def _build_cabinet(self) -> Any:
        """The cabinet articulation: fixed root (table top and legs) and the drawer on ``drawer_slide``."""
        wood, inner = (0.6, 0.45, 0.3, 1), (0.8, 0.7, 0.55, 1)
        material = sapien.physx.PhysxMaterial(0.8, 0.8, 0.0)
        ab = self.scene.create_articulation_builder()
        ab.initial_pose = sapien.Pose(p=[CABINET_X, self.cabinet_y, 0.0])
        root = ab.create_link_builder()
        root.set_name("cabinet_top")
        self._add_box(root, TOP_HALF, (0.0, 0.0, -TOP_HALF[2]), wood, material)
        for sx in (-1, 1):
            for sy in (-1, 1):
                leg = (sx * (TOP_HALF[0] - LEG_HALF[0]), sy * (TOP_HALF[1] - LEG_HALF[1]), -2 * TOP_HALF[2] - LEG_HALF[2])
                self._add_box(root, LEG_HALF, leg, wood, material)
        drawer = ab.create_link_builder(root)
        drawer.set_name("drawer")
        # joint frame rotated by pi about z in both links: positive qpos pulls the drawer out along -x
        flip = sapien.Pose(q=[0.0, 0.0, 0.0, 1.0])
        drawer.set_joint_name("drawer_slide")
        drawer.set_joint_properties(
            "prismatic", limits=[list(DRAWER_LIMITS)],
            pose_in_parent=sapien.Pose(p=[DRAWER_CLOSED_DX, 0.0, DRAWER_FLOOR_Z], q=flip.q), pose_in_child=flip,
            friction=0.0, damping=10.0,
        )
        h, w, half = DRAWER_WALL_HEIGHT, DRAWER_WALL, DRAWER_HALF
        self._add_box(drawer, (half[0], half[1], w / 2), (0.0, 0.0, -w / 2), inner, material)
        for sx in (-1, 1):  # back and front walls
            self._add_box(drawer, (w / 2, half[1], h / 2), (sx * (half[0] - w / 2), 0.0, h / 2), wood, material)
        for sy in (-1, 1):
            self._add_box(drawer, (half[0] - w, w / 2, h / 2), (0.0, sy * (half[1] - w / 2), h / 2), wood, material)
        self._add_box(drawer, HANDLE_HALF, (-half[0] - HANDLE_HALF[0], 0.0, h / 2), (0.2, 0.2, 0.2, 1), material)
        return ab.build(name="cabinet", fix_root_link=True)

    def _load_scene(self, options: dict) -> None:
        self.floor = self._box("floor", (2.0, 2.0, 0.05), (0.3, 0.3, 0.3, 1), "static",
                               sapien.Pose(p=[0.0, 0.0, FLOOR_Z - 0.05]))
        density = BLOCK_MASS / (2 * BLOCK_HALF) ** 3
        colors = {"T": (0.1, 0.8, 0.2, 1)}
        self.blocks = []
        for i, name in enumerate(self.block_names):
            color = colors.get(name, (0.55, 0.55, 0.6, 1) if name in BLOCKER_NAMES else (0.2, 0.4, 0.9, 1))
            pose = sapien.Pose(p=[-0.3, -0.5 + 0.12 * i, 0.3])  # apart in the air; set at every reset
            self.blocks.append(self._box(name, [BLOCK_HALF] * 3, color, "dynamic", pose, density, BLOCK_FRICTION))
        self.cabinet = self._build_cabinet()
        self.drawer_joint = self.cabinet.active_joints[0]
        # a stiff PD drive holds the drawer open (target set per episode, once the GPU buffers exist): the
        # robot cannot nudge it while working inside
        self.drawer_joint.set_drive_properties(stiffness=2000.0, damping=200.0)

    def _state_actor_names(self) -> list[str]:
        return list(self.block_names)

    def _state_articulation_names(self) -> tuple[str, ...]:
        return ("robot", "cabinet")

    def _expected_state_dim(self) -> int:
        return state_dim_for(len(self.block_names))

    # ---- episodes -------------------------------------------------------------------------------------
    def _initialize_episode(self, env_idx: torch.Tensor, options: dict) -> None:
        with torch.device(self.device):
            b = len(env_idx)
            rngs = self._batched_episode_rng[env_idx]
            layouts = [sample_layout(rngs[i], self.num_clutter, self.drawer_open, self.cabinet_y) for i in range(b)]
            blocks = torch.tensor(np.stack(layouts), dtype=torch.float32)  # (b, m, 4)
            # the drawer is opened by its joint first (teleporting it would not carry blocks along)
            self.cabinet.set_qpos(torch.full((b, 1), self.drawer_open))
            self.cabinet.set_qvel(torch.zeros((b, 1)))
            self.drawer_joint.set_drive_target(torch.full((b,), self.drawer_open))
            for i, block in enumerate(self.blocks):
                block.set_pose(Pose.create_from_pq(p=blocks[:, i, :3], q=yaw_quat(blocks[:, i, 3])))
                block.set_linear_velocity(torch.zeros((b, 3)))
                block.set_angular_velocity(torch.zeros((b, 3)))
            qpos = torch.tensor([*ik.Q_REST, 0.04, 0.04], dtype=torch.float32).repeat(b, 1)
            self.agent.reset(qpos)
            self.agent.robot.set_pose(sapien.Pose(p=list(ROBOT_BASE)))

    # ---- success ----------------------------------------------------------------------------------------
    def evaluate(self) -> dict:
        """Success as a pure function of the state vector (the system's predicates read the same view)."""
        view = parse_state(self.get_state_tensor(), len(self.block_names))
        on_table, on_drawer = surface_contact(view.pos, view.quat, view.linvel, view.cabinet_pos, view.drawer_pos)
        gripper_empty = ~view.held.any(dim=1)
        return {
            "t_on_table": on_table[:, 0],
            "t_in_drawer": on_drawer[:, 0],
            "gripper_empty": gripper_empty,
            "drawer_qpos": view.drawer_qpos,
            "success": on_table[:, 0] & gripper_empty,
        }

    def _get_obs_extra(self, info: dict) -> dict:
        obs = dict(tcp_pose=self.agent.tcp.pose.raw_pose, drawer_qpos=self.cabinet.qpos)
        if self.obs_mode_struct.use_state:
            for name, block in zip(self.block_names, self.blocks, strict=True):
                obs[f"{name}_pose"] = block.pose.raw_pose
        return obs

