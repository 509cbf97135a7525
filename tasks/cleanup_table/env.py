"""``SlapCleanupTable-v1``: a Franka Panda must put every toy and the wiper from a table into a bin.

SLAP's *Cleanup Table* task rebuilt as a ManiSkill3 task: irregular toy meshes with convex collision
parts decomposed offline by coacd (``slap_bench.assets``; nothing is decomposed or downloaded at run
time), real PhysX friction grasps, the Obstacle Tower's Panda and its one action space.

Frame and geometry (metres)
---------------------------
ManiSkill's table-top convention: the table top is ``z = 0``, the robot base sits at
``ROBOT_BASE = (-0.615, 0, 0)`` facing +x. The table spans x in [-0.415, 0.185], y in [-0.3, 0.3]. An open
bin (0.6 x 0.3 m outside, 2 cm walls, inner floor at ``z = -0.10``, rim at ``z = -0.005``) stands right
beside the table's +y edge, so its near wall is flush with that edge and just below the table top: a toy
pushed off the +y edge falls into the bin (SLAP's sweeping shortcut). The wiper (an 18 cm blade with a
7 cm handle) lies on the -y half of the table with its blade along x; the toys lie on the +y half.

Action space
------------
The Obstacle Tower's: ``Box(-1, 1, (8,))`` of 7 bounded arm joint-target deltas and the gripper command,
agent ``panda_slap_tower`` (imported from :mod:`slap_bench.tasks.obstacle_tower.env`).

State vector (``get_state()``: float64 numpy ``(num_envs, state_dim)``)
-------------------------------------------------------------------------
::

    13 per actor: toy0 .. toy{K-1}, wiper       [x, y, z, qw, qx, qy, qz, vx, vy, vz, wx, wy, wz]
    31 for the Panda: root pose (7), root velocity (6), qpos (9), qvel (9)
    7  arm controller target joint positions
    K  mesh index of each toy slot in ``toys`` (constant per env: meshes are fixed when the scene is built)

``env.state_layout`` names the slices. Restores work like the tower's (fresh PhysX system on the CPU sim,
no sleeping), so stepping from a restored state is repeatable. ``set_state`` refuses states whose mesh
indices differ from the env's (a state of another toy set).

Per-env meshes
--------------
Slot ``k`` of env ``i`` holds ``toys[(i * num_toys + k) % len(toys)]``: on the GPU sim every sub-scene
builds its own actor per slot (``set_scene_idxs``) and the per-env actors are merged into one batched
actor per slot, as ManiSkill does for YCB objects, so the state keeps one row per env and slot. On the
CPU sim (one env) slot ``k`` holds ``toys[k]``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
import sapien
import torch
from mani_skill.sensors.camera import CameraConfig
from mani_skill.utils import sapien_utils
from mani_skill.utils.registration import register_env
from mani_skill.utils.structs import Actor
from mani_skill.utils.structs.pose import Pose

from slap_bench import assets
from slap_bench.tasks.obstacle_tower.env import REST_SPEED, quat_to_matrix
from slap_bench.tasks.panda import ik
from slap_bench.tasks.panda.env import ROBOT_BASE, PandaTaskEnv, check_range, yaw_quat

__all__ = [
    "ENV_ID",
    "CleanupTableEnv",
    "CleanupView",
    "DEFAULT_TOYS",
    "bin_drop_spots",
    "mesh_points",
    "parse_state",
    "relations",
    "sample_layout",
    "state_dim_for",
    "toy_assignment",
    "view_relations",
]

ENV_ID = "SlapCleanupTable-v1"
MAX_EPISODE_STEPS = 500
DEFAULT_TOYS = ("duck", "dinosaur", "robot_toy")
WIPER_MESH = "wiper"
VALID_NUM_TOYS = (1, 6)
MESH_COLORS = {
    "duck": [0.95, 0.8, 0.15, 1.0],
    "dinosaur": [0.3, 0.7, 0.3, 1.0],
    "robot_toy": [0.25, 0.4, 0.85, 1.0],
    "car": [0.85, 0.2, 0.2, 1.0],
    "bear": [0.55, 0.35, 0.2, 1.0],
    "wiper": [0.2, 0.2, 0.25, 1.0],
}
USER_MESH_COLOR = [0.8, 0.5, 0.8, 1.0]

# ---- geometry ------------------------------------------------------------------------------------------
TABLE_HALF = (0.30, 0.30, 0.02)
TABLE_CENTER = (-0.115, 0.0, -0.02)
TABLE_TOP = 0.0
FLOOR_Z = -0.8
BIN_X = (-0.415, 0.185)  # outer extent
BIN_Y = (0.30, 0.60)
BIN_WALL = 0.02
BIN_FLOOR_TOP = -0.10
BIN_RIM = -0.005  # just below the table top: sweeping over the edge is not blocked
BIN_INNER_X = (BIN_X[0] + BIN_WALL, BIN_X[1] - BIN_WALL)
BIN_INNER_Y = (BIN_Y[0] + BIN_WALL, BIN_Y[1] - BIN_WALL)

# ---- task distribution ---------------------------------------------------------------------------------
TOY_X_RANGE = (-0.25, 0.0)  # 0.37 .. 0.62 m in front of the base: comfortable top-down reach
TOY_Y_RANGE = (0.0, 0.22)  # the +y half, between the wiper and the bin
TOY_CLEARANCE = 0.015  # added to each toy's footprint radius (the reference's collision-free check)
WIPER_X_RANGE = (-0.20, -0.10)
WIPER_Y_RANGE = (-0.20, -0.13)
WIPER_YAW = 0.15  # rad, blade roughly along x (a sweep along +y pushes toys towards the bin)
DROP_GAP = 0.001  # initial bottom height above the table
MAX_LAYOUT_TRIES = 500
TOY_MASS = 0.05  # kg
WIPER_MASS = 0.12
FRICTION = 0.9

# ---- predicate thresholds (shared by evaluate() and the system's predicates) ---------------------------
ON_TABLE_TOL = 0.006  # lowest point within this of the table top
BIN_MARGIN = 0.005  # the object's origin must be this far inside the bin's inner walls
HOLD_WIDTH = (0.006, 0.072)  # finger gap of a closed grasp on a toy or on the wiper's handle
HOLD_BOX = (0.025, 0.018, 0.025)  # |x|, |y| (closing axis), |z| of the grasp point in the TCP frame
READY_XY = 0.015  # ReadyPick: TCP within this (xy) of the grasp point ...
READY_DZ = (0.0, 0.05)  # ... and this far above it, fingers open
OPEN_WIDTH = 0.07
NEAR_XY = 0.03  # HandReadyPick fails while the TCP is this close (xy) ...
NEAR_DZ = (-0.03, 0.10)  # ... and in this band above any object's grasp point
ABOVE_Z = 0.10  # AboveEverything: the object's lowest point above this


def state_dim_for(num_toys: int) -> int:
    return 13 * (num_toys + 1) + 31 + 7 + num_toys


def toy_assignment(toys: Sequence[str], num_toys: int, num_envs: int) -> list[list[int]]:
    """Index into ``toys`` of the mesh in every env's slots (see the module docstring)."""
    return [[(i * num_toys + k) % len(toys) for k in range(num_toys)] for i in range(num_envs)]


@lru_cache(maxsize=64)
def _points(name: str) -> np.ndarray:
    return assets.get_mesh(name).collision_points()


def mesh_points(
    names: Sequence[str], dtype: torch.dtype = torch.float32, device: Any = "cpu"
) -> torch.Tensor:
    """(len(names), V, 3) collision vertices of each mesh in its object frame, padded by repetition."""
    pts = [_points(n) for n in names]
    v = max(len(p) for p in pts)
    padded = [np.concatenate([p, np.repeat(p[:1], v - len(p), axis=0)]) for p in pts]
    return torch.tensor(np.stack(padded), dtype=dtype, device=device)


# ---------------------------------------------------------------------------------------------------------
# Batched geometry shared by the env's success test and the system's predicates (torch, any device)
# ---------------------------------------------------------------------------------------------------------
@dataclass
class CleanupView:
    """Named, batched views of flat states. Movable objects are ordered (toys..., wiper)."""

    pos: torch.Tensor  # (B, m, 3) object origins (= grasp points)
    quat: torch.Tensor  # (B, m, 4) wxyz
    linvel: torch.Tensor  # (B, m, 3)
    angvel: torch.Tensor  # (B, m, 3)
    bottom: torch.Tensor  # (B, m) lowest point of the collision parts
    top: torch.Tensor  # (B, m) highest point
    qpos: torch.Tensor  # (B, 9)
    target_qpos: torch.Tensor  # (B, 7)
    tcp_pos: torch.Tensor  # (B, 3) world frame
    tcp_rot: torch.Tensor  # (B, 3, 3)
    held: torch.Tensor  # (B, m) bool
    mesh_ids: torch.Tensor  # (B, K) long

    @property
    def gripper_width(self) -> torch.Tensor:
        return self.qpos[:, 7] + self.qpos[:, 8]


def parse_state(state: torch.Tensor, toy_points: torch.Tensor, wiper_points: torch.Tensor) -> CleanupView:
    """Split flat states (B, state_dim) into objects, robot and grasps. ``toy_points`` (P, V, 3): the
    collision vertices of the env's ``toys`` pool (indexed by the state's mesh ids), ``wiper_points``
    (W, 3)."""
    num_toys = _num_toys_of(state.shape[-1])
    batch, dev, dt = state.shape[0], state.device, state.dtype
    m = num_toys + 1
    actors = state[:, : 13 * m].reshape(batch, m, 13)
    robot = state[:, 13 * m : 13 * m + 31]
    qpos = robot[:, 13:22]
    target = state[:, 13 * m + 31 : 13 * m + 38]
    mesh_ids = state[:, 13 * m + 38 :].round().long()
    pos, quat = actors[..., 0:3], actors[..., 3:7]
    rot = quat_to_matrix(quat)
    toy_pts = toy_points.to(device=dev, dtype=dt)[mesh_ids.clamp(0, toy_points.shape[0] - 1)]  # (B, K, V, 3)
    wiper_pts = wiper_points.to(device=dev, dtype=dt)
    z_toys = (toy_pts * rot[:, :num_toys, None, 2, :]).sum(-1)  # (B, K, V): world z offsets of the vertices
    z_wiper = (wiper_pts[None] * rot[:, num_toys, None, 2, :]).sum(-1)  # (B, W)
    bottom = torch.cat([z_toys.min(-1).values, z_wiper.min(-1).values[:, None]], 1) + pos[..., 2]
    top = torch.cat([z_toys.max(-1).values, z_wiper.max(-1).values[:, None]], 1) + pos[..., 2]
    tcp_pos, tcp_rot, _, _ = ik.forward_kinematics(qpos[:, :7])
    tcp_pos = tcp_pos + torch.tensor(ROBOT_BASE, dtype=dt, device=dev)
    held = held_flags(tcp_pos, tcp_rot, qpos[:, 7] + qpos[:, 8], pos)
    return CleanupView(
        pos,
        quat,
        actors[..., 7:10],
        actors[..., 10:13],
        bottom,
        top,
        qpos,
        target,
        tcp_pos,
        tcp_rot,
        held,
        mesh_ids,
    )


def _num_toys_of(dim: int) -> int:
    k, rem = divmod(dim - 13 - 31 - 7, 14)
    if rem or not VALID_NUM_TOYS[0] <= k <= VALID_NUM_TOYS[1]:
        raise ValueError(f"a Cleanup Table state has 14 * num_toys + 51 columns, got {dim}")
    return k


def held_flags(
    tcp_pos: torch.Tensor, tcp_rot: torch.Tensor, width: torch.Tensor, grasp: torch.Tensor
) -> torch.Tensor:
    """(B, m) bool: grasp point inside the box between the fingertips and the fingers closed on something."""
    rel = ((grasp - tcp_pos[:, None, :])[..., None, :] * tcp_rot.transpose(-1, -2)[:, None]).sum(-1)
    inside = (rel.abs() <= torch.tensor(HOLD_BOX, dtype=rel.dtype, device=rel.device)).all(-1)
    closed = (width >= HOLD_WIDTH[0]) & (width <= HOLD_WIDTH[1])
    return inside & closed[:, None]


def relations(
    pos: torch.Tensor,
    linvel: torch.Tensor,
    bottom: torch.Tensor,
    held: torch.Tensor,
    tcp_pos: torch.Tensor,
    gripper_width: torch.Tensor,
) -> dict[str, torch.Tensor]:
    """The task's geometric relations, each (B, m) over the movable objects (toys..., wiper), from their
    origins (B, m, 3), velocities (B, m, 3), lowest points (B, m), grasps (B, m), the TCP (B, 3) and the
    finger gap (B,)."""
    x, y = pos[..., 0], pos[..., 1]
    at_rest = torch.linalg.norm(linvel, dim=-1) < REST_SPEED
    over_table = ((x - TABLE_CENTER[0]).abs() < TABLE_HALF[0]) & ((y - TABLE_CENTER[1]).abs() < TABLE_HALF[1])
    on_table = over_table & ((bottom - TABLE_TOP).abs() < ON_TABLE_TOL) & at_rest
    in_bin_xy = (x > BIN_INNER_X[0] + BIN_MARGIN) & (x < BIN_INNER_X[1] - BIN_MARGIN)
    in_bin_xy &= (y > BIN_INNER_Y[0] + BIN_MARGIN) & (y < BIN_INNER_Y[1] - BIN_MARGIN)
    # lowest point below the rim: also an object resting on others in the bin (the wiper on the toys)
    in_bin = in_bin_xy & (bottom < BIN_RIM) & (bottom > BIN_FLOOR_TOP - 0.01) & at_rest & ~held
    dxy = torch.linalg.norm(tcp_pos[:, None, :2] - pos[..., :2], dim=-1)
    dz = tcp_pos[:, None, 2] - pos[..., 2]
    is_open = (gripper_width > OPEN_WIDTH)[:, None]
    ready = on_table & (dxy < READY_XY) & (dz > READY_DZ[0]) & (dz < READY_DZ[1]) & is_open & ~held
    near = (dxy < NEAR_XY) & (dz > NEAR_DZ[0]) & (dz < NEAR_DZ[1])
    return {
        "on_table": on_table,
        "in_bin": in_bin,
        "held": held,
        "ready_pick": ready,
        "near": near,
        "above": bottom > ABOVE_Z,
    }


def view_relations(view: CleanupView) -> dict[str, torch.Tensor]:
    return relations(view.pos, view.linvel, view.bottom, view.held, view.tcp_pos, view.gripper_width)


def bin_drop_spots() -> np.ndarray:
    """(S, 2) candidate drop points inside the bin that a top-down Panda reaches comfortably."""
    xs = np.arange(BIN_INNER_X[0] + 0.07, BIN_INNER_X[1] - 0.05, 0.07)
    ys = np.array([BIN_INNER_Y[0] + 0.07, BIN_INNER_Y[0] + 0.14])
    grid = np.stack(np.meshgrid(xs, ys, indexing="ij"), -1).reshape(-1, 2)
    radius = np.linalg.norm(grid - np.asarray(ROBOT_BASE[:2]), axis=1)
    return grid[radius <= 0.66]


# ---------------------------------------------------------------------------------------------------------
# Task sampling (numpy, one RandomState per env)
# ---------------------------------------------------------------------------------------------------------
@dataclass
class Layout:
    toys: np.ndarray  # (K, 4): x, y, z, yaw
    wiper: np.ndarray  # (4,)


def _footprint_radius(points: np.ndarray) -> float:
    return float(np.linalg.norm(points[:, :2], axis=1).max())


def _circle_hits_box(c: np.ndarray, r: float, box_c: np.ndarray, box_half: np.ndarray, yaw: float) -> bool:
    d = c - box_c
    local = np.array(
        [math.cos(yaw) * d[0] + math.sin(yaw) * d[1], -math.sin(yaw) * d[0] + math.cos(yaw) * d[1]]
    )
    return float(np.linalg.norm(np.maximum(np.abs(local) - box_half, 0.0))) < r


def sample_layout(
    rng: np.random.RandomState, toy_points: Sequence[np.ndarray], wiper_points: np.ndarray
) -> Layout:
    """The wiper on the -y half, then each toy uniformly on the +y half (any yaw) with its footprint
    circle (+ 1.5 cm) clear of earlier toys and the wiper; every object's lowest point 1 mm above the
    table."""
    wyaw = rng.uniform(-WIPER_YAW, WIPER_YAW)
    wxy = np.array([rng.uniform(*WIPER_X_RANGE), rng.uniform(*WIPER_Y_RANGE)])
    wiper = np.array([*wxy, TABLE_TOP + DROP_GAP - wiper_points[:, 2].min(), wyaw])
    w_half = np.abs(wiper_points[:, :2]).max(axis=0)
    placed: list[tuple[np.ndarray, float]] = []
    toys = []
    for k, pts in enumerate(toy_points):
        r = _footprint_radius(pts) + TOY_CLEARANCE
        for _ in range(MAX_LAYOUT_TRIES):
            xy = np.array([rng.uniform(*TOY_X_RANGE), rng.uniform(*TOY_Y_RANGE)])
            yaw = rng.uniform(-math.pi, math.pi)
            if any(np.linalg.norm(xy - c) < r + rc for c, rc in placed):
                continue
            if _circle_hits_box(xy, r, wxy, w_half, wyaw):
                continue
            placed.append((xy, r))
            toys.append((xy[0], xy[1], TABLE_TOP + DROP_GAP - pts[:, 2].min(), yaw))
            break
        else:
            raise RuntimeError(f"could not place toy {k} without overlap after {MAX_LAYOUT_TRIES} tries")
    return Layout(np.array(toys, dtype=np.float64).reshape(-1, 4), wiper)


# ---------------------------------------------------------------------------------------------------------
# The task
# ---------------------------------------------------------------------------------------------------------
def _check_toys(toys: Any) -> tuple[str, ...]:
    valid = assets.available("toy")
    if isinstance(toys, str) or not isinstance(toys, Sequence) or len(toys) == 0:
        raise ValueError(f"toys must be a non-empty sequence of mesh names from {valid}, got {toys!r}")
    for name in toys:
        if name not in valid:
            raise ValueError(f"unknown toy {name!r}; valid toys: {valid}")
    if len(set(toys)) != len(toys):
        raise ValueError(f"toys must be distinct, got {list(toys)}")
    return tuple(toys)


@register_env(ENV_ID, max_episode_steps=MAX_EPISODE_STEPS)
class CleanupTableEnv(PandaTaskEnv):
    """
    **Task Description:**
    A Franka Panda must put every toy (duck, dinosaur and robot toys by default: irregular meshes with
    coacd convex collision parts) and a wiper from the table into the storage bin beside the table
    (SLAP's Cleanup Table). The bin's near wall is flush with the table's +y edge, so toys can also be
    swept into it with the held wiper. Grasps are real PhysX friction grasps; the action space is the
    Obstacle Tower's bounded joint-target deltas plus the gripper.

    **Randomizations:**
    - the wiper's centre is uniform in x in [-0.20, -0.10], y in [-0.20, -0.13], yaw in [-0.15, 0.15]
    - each toy is uniform in x in [-0.25, 0.0], y in [0.0, 0.22], yaw in [-pi, pi], rejected while its
      footprint circle (+ 1.5 cm) meets an earlier toy's or the wiper's footprint
    - the meshes of the toy slots are fixed per env (``toys`` pool, see the module docstring)
    - the robot starts at ManiSkill's rest pose
    Sampling uses one numpy RNG per env (``_batched_episode_rng``).

    **Success Conditions:**
    - every toy and the wiper rests in the bin (origin inside the inner walls, lowest point below the
      rim, at rest, not held): on the bin's floor or on other objects in it
    - the gripper holds nothing

    Keyword arguments: ``toys`` (mesh names, default ``("duck", "dinosaur", "robot_toy")``; see
    ``python -m slap_bench.assets list``), ``num_toys`` (1-6, default ``len(toys)``), ``toy_mass`` (kg,
    0.01-0.5, default 0.05), ``friction`` (0.1-2.0, default 0.9), ``evaluate_on_step``.
    """

    def __init__(
        self,
        *args: Any,
        toys: Sequence[str] = DEFAULT_TOYS,
        num_toys: int | None = None,
        toy_mass: float = TOY_MASS,
        friction: float = FRICTION,
        **kwargs: Any,
    ) -> None:
        self.toys = _check_toys(toys)
        num_toys = len(self.toys) if num_toys is None else num_toys
        check_range("num_toys", num_toys, VALID_NUM_TOYS, integer=True)
        if num_toys > len(self.toys):
            raise ValueError(
                f"num_toys={num_toys} needs at least that many toys, got {len(self.toys)}: {list(toys)}"
            )
        check_range("toy_mass", toy_mass, (0.01, 0.5), integer=False)
        check_range("friction", friction, (0.1, 2.0), integer=False)
        self.num_toys = int(num_toys)
        self.toy_mass = float(toy_mass)
        self.friction = float(friction)
        self.toy_points = mesh_points(self.toys, torch.float64)
        self.wiper_points = mesh_points([WIPER_MESH], torch.float64)[0]
        super().__init__(*args, **kwargs)

    @property
    def slot_names(self) -> list[str]:
        return [f"toy{k}" for k in range(self.num_toys)]

    @property
    def env0_toys(self) -> list[str]:
        """Mesh names of env 0's toy slots (the CPU sim's only env)."""
        return [self.toys[j] for j in toy_assignment(self.toys, self.num_toys, 1)[0]]

    @property
    def _default_human_render_camera_configs(self) -> CameraConfig:
        pose = sapien_utils.look_at([0.35, -0.55, 0.55], [-0.1, 0.15, 0.0])
        return CameraConfig("render_camera", pose, 512, 512, 1.0, 0.01, 100)

    # ---- building -------------------------------------------------------------------------------------
    def _static_box(
        self, builder: Any, half: Sequence[float], center: Sequence[float], color: Sequence[float]
    ) -> None:
        builder.add_box_collision(pose=sapien.Pose(p=list(center)), half_size=list(half))
        if self.scene.can_render():
            builder.add_box_visual(
                pose=sapien.Pose(p=list(center)),
                half_size=list(half),
                material=sapien.render.RenderMaterial(base_color=list(color)),
            )

    def _load_scene(self, options: dict) -> None:
        table = self.scene.create_actor_builder()
        self._static_box(table, TABLE_HALF, TABLE_CENTER, (0.75, 0.65, 0.5, 1))
        table.initial_pose = sapien.Pose()
        self.table = table.build_static(name="table")
        floor = self.scene.create_actor_builder()
        self._static_box(floor, (2.0, 2.0, 0.05), (0.0, 0.0, FLOOR_Z - 0.05), (0.3, 0.3, 0.3, 1))
        floor.initial_pose = sapien.Pose()
        self.floor = floor.build_static(name="floor")
        self.bin = self._build_bin()
        assignment = toy_assignment(self.toys, self.num_toys, self.num_envs)
        self.toy_slots = [
            self._build_slot(
                f"toy{k}", [self.toys[assignment[i][k]] for i in range(self.num_envs)], self.toy_mass, k
            )
            for k in range(self.num_toys)
        ]
        self.wiper = self._build_slot("wiper", [WIPER_MESH] * self.num_envs, WIPER_MASS, self.num_toys)
        ids = torch.tensor(assignment, dtype=torch.float32)
        self._mesh_ids = ids.to(self.device)

    def _build_bin(self) -> Any:
        """Five static boxes: the floor of the bin and its four walls (rim at ``BIN_RIM``)."""
        builder = self.scene.create_actor_builder()
        cx, cy = sum(BIN_X) / 2, sum(BIN_Y) / 2
        hx, hy = (BIN_X[1] - BIN_X[0]) / 2, (BIN_Y[1] - BIN_Y[0]) / 2
        wall_h = (BIN_RIM - (BIN_FLOOR_TOP - BIN_WALL)) / 2
        wall_z = BIN_RIM - wall_h
        color = (0.25, 0.45, 0.75, 1)
        self._static_box(builder, (hx, hy, BIN_WALL / 2), (cx, cy, BIN_FLOOR_TOP - BIN_WALL / 2), color)
        for y in (BIN_Y[0] + BIN_WALL / 2, BIN_Y[1] - BIN_WALL / 2):
            self._static_box(builder, (hx, BIN_WALL / 2, wall_h), (cx, y, wall_z), color)
        for x in (BIN_X[0] + BIN_WALL / 2, BIN_X[1] - BIN_WALL / 2):
            self._static_box(builder, (BIN_WALL / 2, hy - BIN_WALL, wall_h), (x, cy, wall_z), color)
        builder.initial_pose = sapien.Pose()
        return builder.build_static(name="bin")

    def _build_slot(self, name: str, meshes: list[str], mass: float, slot: int) -> Actor:
        """One dynamic actor per env from the cached convex parts, merged into one batched actor."""
        material = sapien.physx.PhysxMaterial(self.friction, self.friction, 0.0)
        per_env = []
        for i, mesh_name in enumerate(meshes):
            mesh = assets.get_mesh(mesh_name)
            builder = self.scene.create_actor_builder()
            builder.add_multiple_convex_collisions_from_file(
                str(mesh.collision_path), material=material, density=mass / mesh.volume, decomposition="none"
            )
            if self.scene.can_render():  # one colour per mesh (the GLB's vertex colours do not render)
                color = MESH_COLORS.get(mesh_name, USER_MESH_COLOR)
                builder.add_visual_from_file(
                    str(mesh.visual_path), material=sapien.render.RenderMaterial(base_color=color)
                )
            builder.set_scene_idxs([i])
            builder.initial_pose = sapien.Pose(p=[0.4, -0.6 + 0.15 * slot, 0.1])  # out of the way until reset
            actor = builder.build(name=f"{name}-{i}")
            self.remove_from_state_dict_registry(actor)
            per_env.append(actor)
        merged = Actor.merge(per_env, name=name)
        self.add_to_state_dict_registry(merged)
        return merged

    def _state_actor_names(self) -> list[str]:
        return [*self.slot_names, "wiper"]  # the table, floor and bin are static: not in the state

    def _extra_state_columns(self) -> dict[str, int]:
        return {"mesh_ids": self.num_toys}  # which mesh each toy slot holds (restores must match it)

    def _expected_state_dim(self) -> int:
        return state_dim_for(self.num_toys)

    # ---- episodes -------------------------------------------------------------------------------------
    def _initialize_episode(self, env_idx: torch.Tensor, options: dict) -> None:
        with torch.device(self.device):
            b = len(env_idx)
            rngs = self._batched_episode_rng[env_idx]
            assignment = toy_assignment(self.toys, self.num_toys, self.num_envs)
            wiper_pts = self.wiper_points.numpy()
            layouts = []
            for j, i in enumerate(env_idx.tolist()):
                pts = [self.toy_points[m].numpy() for m in assignment[i]]
                layouts.append(sample_layout(rngs[j], pts, wiper_pts))
            toys = torch.tensor(np.stack([lay.toys for lay in layouts]), dtype=torch.float32)  # (b, K, 4)
            wiper = torch.tensor(np.stack([lay.wiper for lay in layouts]), dtype=torch.float32)
            for k, slot in enumerate(self.toy_slots):
                self._place(slot, toys[:, k], b)
            self._place(self.wiper, wiper, b)
            qpos = torch.tensor([*ik.Q_REST, 0.04, 0.04], dtype=torch.float32).repeat(b, 1)
            self.agent.reset(qpos)
            self.agent.robot.set_pose(sapien.Pose(p=list(ROBOT_BASE)))

    @staticmethod
    def _place(actor: Actor, xyzyaw: torch.Tensor, b: int) -> None:
        actor.set_pose(Pose.create_from_pq(p=xyzyaw[:, :3], q=yaw_quat(xyzyaw[:, 3])))
        actor.set_linear_velocity(torch.zeros((b, 3)))
        actor.set_angular_velocity(torch.zeros((b, 3)))

    # ---- state ----------------------------------------------------------------------------------------
    def get_state_tensor(self) -> torch.Tensor:
        """The flat state (num_envs, state_dim) as a float32 tensor on the sim device."""
        state = super().get_state_tensor()
        return torch.cat([state, self._mesh_ids.to(state.dtype)], dim=1)

    def _check_restore(self, state: torch.Tensor, env_idx: torch.Tensor | None) -> None:
        """The mesh-index columns must match this env's (a state of another toy set cannot be restored)."""
        ids = self._mesh_ids if env_idx is None else self._mesh_ids[env_idx]
        if not torch.equal(state[:, self.state_layout["mesh_ids"]].round(), ids.to(state.dtype)):
            raise ValueError(
                "state belongs to another toy set: its mesh indices "
                f"{state[:, self.state_layout['mesh_ids']].tolist()} differ from this env's {ids.tolist()}"
            )

    def view(self) -> CleanupView:
        return parse_state(
            self.get_state_tensor(), self.toy_points.to(torch.float32), self.wiper_points.to(torch.float32)
        )

    # ---- success ----------------------------------------------------------------------------------------
    def evaluate(self) -> dict:
        rel = view_relations(self.view())
        in_bin = rel["in_bin"]
        gripper_empty = ~rel["held"].any(dim=1)
        return {
            "objects_in_bin": in_bin.sum(dim=1),
            "gripper_empty": gripper_empty,
            "success": in_bin.all(dim=1) & gripper_empty,
        }

    def _get_obs_extra(self, info: dict) -> dict:
        obs = dict(tcp_pose=self.agent.tcp.pose.raw_pose)
        if self.obs_mode_struct.use_state:
            for name, slot in zip(self.slot_names, self.toy_slots, strict=True):
                obs[f"{name}_pose"] = slot.pose.raw_pose
            obs["wiper_pose"] = self.wiper.pose.raw_pose
        return obs
