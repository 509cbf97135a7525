"""``SlapObstacle2D-v1``: a batched 2-D side-view block world simulated with pymunk.

This is the *Obstacle 2D* environment of SLAP (Shortcut Learning for Abstract Planning). A square gripper
must put a target block onto a target region on the floor, but one or two obstacle blocks overlap that
region and have to be moved away first.

World and units
---------------
Everything is axis-aligned and nothing rotates (x to the right, y up). All positions are box centres in
world units, and the world bounds apply to those centres, as in the SLAP authors' reference: every box
centre (gripper and blocks) lies in ``[WORLD_MIN, WORLD_MAX]^2 = [0, 1]^2``. Blocks and the gripper are
0.2 wide, so their bodies occupy ``[-0.1, 1.1]`` horizontally. The physical world is closed by thick static
boxes whose inner faces are the floor at ``y = FLOOR_Y = 0`` (a block resting on it has centre
``y = FLOOR_REST_Y = 0.1``), the walls at ``x = WALL_INNER_MIN = -0.1`` and ``x = WALL_INNER_MAX = 1.1``
and the ceiling at ``y = CEILING_Y = 1.1``. The commanded gripper centre is clipped to ``x in [0, 1]`` and
``y in [0.1, 1.0]`` (``[0.3, 1.0]`` while holding, so that the held block hanging below it stays above the
floor); a block centre pushed against a wall is at ``x = 0`` or ``x = 1``. One env step lasts
``STEP_DURATION`` simulated seconds (``NUM_SUBSTEPS`` physics substeps); velocities are in world units per
simulated second.

State vector (float64, shape ``(num_envs, state_dim(num_blocks))``)
--------------------------------------------------------------------
::

    index                     meaning
    0  GRIPPER_X_IDX          gripper centre x
    1  GRIPPER_Y_IDX          gripper centre y
    2  HELD_IDX               index of the held block, -1.0 if none
    3  GRIP_IDX               last accepted grip command, clipped to [-1, 1]
    4 + 4 * i + 0             block i centre x
    4 + 4 * i + 1             block i centre y
    4 + 4 * i + 2             block i velocity x (0 while held)
    4 + 4 * i + 3             block i velocity y (0 while held)

Blocks are ordered ``target_block, obstacle0, .., distractor0, ..`` (see ``Obstacle2DEnv.block_names``).
The state vector is the *complete* simulator state: every env step is a pure function of it and of the
action, so ``set_state(get_state())`` followed by the same actions reproduces a run bit for bit.

Observation (float32, shape ``(num_envs, obs_dim(num_blocks))``)
------------------------------------------------------------------
``[gx, gy, holding (0.0 or 1.0), x_0, y_0, x_1, y_1, ...]`` with blocks in the same order as the state.

Exact restore design
--------------------
Chipmunk caches contacts (warm-starting the solver from earlier impulses) and its spatial index numbers
shapes by insertion count, so with a persistent ``Space`` the future depends on hidden history (measured:
25 of 39 restores from mid-run states diverged). Each env step therefore builds a fresh space from the
state vector, always inserting objects in the same order (same shape ids, pair order and solver order),
runs the substeps, reads the state back and frees the space. Two backends make identical Chipmunk calls:

- ``"cffi"`` (default): calls pymunk's bundled Chipmunk through pymunk's own cffi binding, skipping the
  Python wrappers; about 70 us per ``simulate_step`` (a persistent pymunk space, which is not exact,
  costs about 55 us), i.e. roughly 11-14k env steps/s for a single env.
- ``"pymunk"``: the same through pymunk's public API (about 170 us per step); used automatically if
  pymunk's private binding ever lacks a needed symbol, and as the reference in the tests (results are
  bit-identical).

Stochastic dynamics (optional, off by default)
----------------------------------------------
Three constructor kwargs make execution stochastic; with their defaults (all 0) the env is exactly the
deterministic env above, bit for bit, and draws no random numbers after the task layout:

- ``action_noise_std``: Gaussian noise of this std is added to ``dx`` and ``dy`` of every step (before
  clipping to ``MAX_DELTA``);
- ``drop_prob``: after every step in which a block is held, it is dropped (released at rest, as on a
  release command) with this probability;
- ``physics_variation``: at reset, the env's block mass and friction are multiplied by independent factors
  uniform in ``[1 - v, 1 + v]`` (per env and task).

The noise comes from a per-env generator seeded at reset from the task seed (independently of the layout
generator, so a seed gives the same initial state with or without noise): a run is deterministic given the
seed and the actions. This noise generator and the sampled physics factors are *not* part of the state
vector and are *not* restored by ``set_state``: a planner that simulates from a restored state (in this env
or another instance) does not get an exact continuation of the real run, as on a real robot, and must
replan online when execution leaves the planned path. ``set_state(get_state())`` is still exact when all
three kwargs are 0.

Goals
-----
``goal="target_on_region"`` (default): the success test below. ``goal="region_clear"``: nothing is held
and no free block overlaps the target region horizontally by ``CLEAR_OVERLAP_MARGIN`` or more (the
``Clear(target_region)`` predicate of the system).
"""

from __future__ import annotations

import math
import threading
from collections.abc import Sequence
from typing import Any

import gymnasium
import numpy as np
import pymunk
from gymnasium import spaces

__all__ = [
    "BLOCK_SIZE",
    "GRIPPER_SIZE",
    "TARGET_REGION_CENTER_X",
    "TARGET_REGION_WIDTH",
    "FLOOR_REST_Y",
    "GRASP_TOL_X",
    "GRASP_TOL_Y",
    "GRASP_MAX_SPEED",
    "GOAL_TOL_X",
    "REST_TOL_Y",
    "MAX_DELTA",
    "COLLISION_TOL",
    "CLEAR_OVERLAP_MARGIN",
    "VALID_GOALS",
    "MIN_GAP",
    "WORLD_MIN",
    "WORLD_MAX",
    "FLOOR_Y",
    "CEILING_Y",
    "WALL_INNER_MIN",
    "WALL_INNER_MAX",
    "GRIPPER_X_IDX",
    "GRIPPER_Y_IDX",
    "HELD_IDX",
    "GRIP_IDX",
    "BLOCK_OFFSET",
    "BLOCK_STRIDE",
    "ENV_ID",
    "Obstacle2DEnv",
    "block_names_for",
    "block_slice",
    "obs_dim",
    "sample_initial_state",
    "simulate_step",
    "state_dim",
]

ENV_ID = "SlapObstacle2D-v1"

# ---------------------------------------------------------------------------------------------------------
# Geometry (world units)
# ---------------------------------------------------------------------------------------------------------
WORLD_MIN = 0.0  # range of box centres (gripper and blocks), in x and y
WORLD_MAX = 1.0
BLOCK_SIZE = 0.2
GRIPPER_SIZE = 0.2
TARGET_REGION_CENTER_X = 0.5
TARGET_REGION_WIDTH = 0.2
FLOOR_REST_Y = BLOCK_SIZE / 2.0  # centre y of a block resting on the floor
# Inner faces of the static walls: a box centre pushed against a wall is at WORLD_MIN / WORLD_MAX.
FLOOR_Y = WORLD_MIN  # floor top
WALL_INNER_MIN = WORLD_MIN - BLOCK_SIZE / 2.0  # left wall's right face (-0.1)
WALL_INNER_MAX = WORLD_MAX + BLOCK_SIZE / 2.0  # right wall's left face (1.1)
CEILING_Y = WORLD_MAX + GRIPPER_SIZE / 2.0  # ceiling's bottom face (1.1): gripper centre y <= WORLD_MAX
WALL_THICKNESS = 0.5

# ---------------------------------------------------------------------------------------------------------
# Action, grasp, goal and collision tolerances
# ---------------------------------------------------------------------------------------------------------
MAX_DELTA = 0.1  # max |dx|, |dy| of the gripper per env step
GRASP_TOL_X = 0.01  # |block.x - gripper.x| allowed for a grasp
GRASP_TOL_Y = 0.01  # |block_top - gripper_bottom| allowed for a grasp
GRASP_MAX_SPEED = 0.1  # a block moving faster than this (units / s) cannot be grasped
GRIP_CLOSE_THRESHOLD = 0.5  # grip > this grasps
GRIP_OPEN_THRESHOLD = -0.5  # grip < this releases
GOAL_TOL_X = 0.01  # |target.x - region centre| allowed for success
REST_TOL_Y = 0.005  # |y - resting height| allowed for "resting"
COLLISION_TOL = 0.005  # interpenetration depth above which a step is reverted
MIN_GAP = 0.01  # min horizontal gap between blocks in sampled initial states
CLEAR_OVERLAP_MARGIN = 0.002  # horizontal overlap with the region below this does not count (contact noise)
VALID_GOALS = ("target_on_region", "region_clear")
_NOISE_SEED_TAG = 0x5EED  # mixed into the task seed for the noise generator (independent of the layout)

# ---------------------------------------------------------------------------------------------------------
# Physics
# ---------------------------------------------------------------------------------------------------------
STEP_DURATION = 0.1  # simulated seconds per env step
NUM_SUBSTEPS = 10
SUBSTEP_DT = STEP_DURATION / NUM_SUBSTEPS
GRAVITY = 100.0  # strong gravity so that released blocks land and settle within 2 env steps
COLLISION_SLOP = 5e-4
# Fraction of an overlap that Chipmunk corrects per substep; converted to pymunk's per-second convention.
OVERLAP_CORRECTION_PER_SUBSTEP = 0.5
COLLISION_BIAS = (1.0 - OVERLAP_CORRECTION_PER_SUBSTEP) ** (1.0 / SUBSTEP_DT)
SOLVER_ITERATIONS = 10
# Overlap projection (see ``simulate_step``): near-zero-duration solver passes without gravity, each of
# which pushes overlapping free blocks fully apart, so impacts never leave boxes deep inside each other.
PROJECTION_PASSES = 10
PROJECTION_DT = 1e-7
STATIC_FRICTION = 1.0  # walls / floor; Chipmunk multiplies the two shapes' frictions

# ---------------------------------------------------------------------------------------------------------
# Task distribution
# ---------------------------------------------------------------------------------------------------------
# Centre-x ranges of a floor block fully off the region (left, right); the target block and the
# distractors are sampled from them, and free slots are counted in them.
OFF_REGION_X_RANGES = ((0.0, 0.3), (0.7, 1.0))
TARGET_X_RANGES = OFF_REGION_X_RANGES  # target block fully off the region, either side
DISTRACTOR_X_RANGES = OFF_REGION_X_RANGES
OBSTACLE_X_RANGE = (0.35, 0.65)  # overlaps the region by >= 0.05
GRIPPER_INIT_X_RANGE = (WORLD_MIN, WORLD_MAX)
GRIPPER_INIT_Y_RANGE = (0.6, 0.9)
MAX_LAYOUT_TRIES = 10_000  # rejection-sampling attempts per layout (deterministic given the rng)
MAX_PLACEMENT_TRIES = 100  # attempts per block within one layout attempt
VALID_NUM_OBSTACLES = (1, 2)
VALID_NUM_DISTRACTORS = (0, 1, 2)

# ---------------------------------------------------------------------------------------------------------
# State layout
# ---------------------------------------------------------------------------------------------------------
GRIPPER_X_IDX = 0
GRIPPER_Y_IDX = 1
HELD_IDX = 2
GRIP_IDX = 3
BLOCK_OFFSET = 4
BLOCK_STRIDE = 4

_HALF_BLOCK = BLOCK_SIZE / 2.0
_HALF_GRIPPER = GRIPPER_SIZE / 2.0
_GRIPPER_GROUP = 1  # gripper and held block never collide with each other
_TOL_EPS = 1e-9  # slack on tolerance comparisons so that e.g. an offset of exactly 0.01 counts as 0.01


def state_dim(num_blocks: int) -> int:
    """Length of the state vector for ``num_blocks`` blocks."""
    return BLOCK_OFFSET + BLOCK_STRIDE * num_blocks


def obs_dim(num_blocks: int) -> int:
    """Length of the observation vector for ``num_blocks`` blocks."""
    return 3 + 2 * num_blocks


def block_slice(i: int) -> slice:
    """Slice of block ``i``'s ``(x, y, vx, vy)`` in the state vector."""
    start = BLOCK_OFFSET + BLOCK_STRIDE * i
    return slice(start, start + BLOCK_STRIDE)


def block_names_for(num_obstacles: int, num_distractors: int) -> list[str]:
    """Block names in state order: ``target_block, obstacle0.., distractor0..``."""
    return (
        ["target_block"]
        + [f"obstacle{i}" for i in range(num_obstacles)]
        + [f"distractor{i}" for i in range(num_distractors)]
    )


# ---------------------------------------------------------------------------------------------------------
# Geometry helpers
# ---------------------------------------------------------------------------------------------------------
def _box_penetration(x0: float, y0: float, x1: float, y1: float, size: float) -> float:
    """Interpenetration depth of two axis-aligned boxes whose half sides sum to ``size`` (0 if apart)."""
    ox = size - abs(x0 - x1)
    oy = size - abs(y0 - y1)
    if ox <= 0.0 or oy <= 0.0:
        return 0.0
    return ox if ox < oy else oy


def _wall_penetration(x: float, y: float, half: float) -> float:
    """Depth by which a box of half side ``half`` centred at ``(x, y)`` sticks into a wall, floor or ceiling."""
    return max(
        WALL_INNER_MIN - (x - half),
        (x + half) - WALL_INNER_MAX,
        FLOOR_Y - (y - half),
        (y + half) - CEILING_Y,
        0.0,
    )


def _max_penetration(gx: float, gy: float, xs: list[float], ys: list[float], held: int) -> float:
    """Largest interpenetration among gripper, blocks and world boundaries.

    Args:
        gx, gy: gripper centre.
        xs, ys: block centres, length ``num_blocks``.
        held: index of the held block or -1. The gripper/held-block pair touches by construction and is
            not checked.

    Returns:
        Maximum penetration depth (>= 0).
    """
    worst = _wall_penetration(gx, gy, _HALF_GRIPPER)
    n = len(xs)
    for i in range(n):
        xi, yi = xs[i], ys[i]
        pen = _wall_penetration(xi, yi, _HALF_BLOCK)
        if pen > worst:
            worst = pen
        if i != held:
            pen = _box_penetration(gx, gy, xi, yi, _HALF_GRIPPER + _HALF_BLOCK)
            if pen > worst:
                worst = pen
        for j in range(i + 1, n):
            pen = _box_penetration(xi, yi, xs[j], ys[j], BLOCK_SIZE)
            if pen > worst:
                worst = pen
    return worst


# ---------------------------------------------------------------------------------------------------------
# Physics: one env step as a pure function of the state
# ---------------------------------------------------------------------------------------------------------
def _clip_target(gx: float, gy: float, dx: float, dy: float, holding: bool) -> tuple[float, float]:
    """Commanded gripper target: centre clipped to ``[WORLD_MIN, WORLD_MAX]`` in x and to
    ``[FLOOR_Y + GRIPPER_SIZE / 2 (+ BLOCK_SIZE if holding), WORLD_MAX]`` in y, so that neither the gripper
    nor a held block below it ever reaches into the floor, a wall or the ceiling."""
    dx = min(max(dx, -MAX_DELTA), MAX_DELTA)
    dy = min(max(dy, -MAX_DELTA), MAX_DELTA)
    x_lo, x_hi = WORLD_MIN, WORLD_MAX
    y_lo = FLOOR_Y + _HALF_GRIPPER + (BLOCK_SIZE if holding else 0.0)
    y_hi = WORLD_MAX
    tx = min(max(gx + dx, x_lo), x_hi)
    ty = min(max(gy + dy, y_lo), y_hi)
    return tx, ty


# Static boxes (left, bottom, right, top): floor, ceiling, left wall, right wall.
_OUT_L = WALL_INNER_MIN - WALL_THICKNESS
_OUT_R = WALL_INNER_MAX + WALL_THICKNESS
_OUT_B = FLOOR_Y - WALL_THICKNESS
_OUT_T = CEILING_Y + WALL_THICKNESS
_WALL_BBS = (
    (_OUT_L, _OUT_B, _OUT_R, FLOOR_Y),
    (_OUT_L, CEILING_Y, _OUT_R, _OUT_T),
    (_OUT_L, _OUT_B, WALL_INNER_MIN, _OUT_T),
    (WALL_INNER_MAX, _OUT_B, _OUT_R, _OUT_T),
)
_ALL_BITS = 0xFFFFFFFF


class _PymunkWorld:
    """Reference physics backend: a fresh pymunk ``Space`` built from one env's state row, for one step.

    The gripper (and a held block) is kinematic and moves with constant velocity ``(vgx, vgy)`` over the
    substeps, so it pushes free blocks physically; free blocks are dynamic. Objects are always created and
    added in the same order, so Chipmunk's shape ids, pair order and solver order depend on the row only.
    ``_CffiWorld`` makes exactly the same Chipmunk calls, in the same order, without pymunk's Python
    wrappers (bit-identical results, several times faster).
    """

    def __init__(
        self, row: list[float], vgx: float, vgy: float, held: int, block_mass: float, friction: float
    ) -> None:
        num_blocks = (len(row) - BLOCK_OFFSET) // BLOCK_STRIDE
        self.held = held
        space = pymunk.Space()
        space.gravity = (0.0, -GRAVITY)
        space.collision_slop = COLLISION_SLOP
        space.collision_bias = COLLISION_BIAS
        space.iterations = SOLVER_ITERATIONS
        static = space.static_body
        for bb in _WALL_BBS:
            wall = pymunk.Poly.create_box_bb(static, pymunk.BB(*bb))
            wall.friction = STATIC_FRICTION
            wall.elasticity = 0.0
            space.add(wall)

        self.gripper = self._add_box(
            space,
            pymunk.Body(body_type=pymunk.Body.KINEMATIC),
            row[GRIPPER_X_IDX],
            row[GRIPPER_Y_IDX],
            vgx,
            vgy,
            GRIPPER_SIZE,
            0.0,
            _GRIPPER_GROUP,
        )
        self.bodies: list[pymunk.Body] = []
        for i in range(num_blocks):
            k = BLOCK_OFFSET + BLOCK_STRIDE * i
            if i == held:
                body = self._add_box(
                    space,
                    pymunk.Body(body_type=pymunk.Body.KINEMATIC),
                    row[k],
                    row[k + 1],
                    vgx,
                    vgy,
                    BLOCK_SIZE,
                    0.0,
                    _GRIPPER_GROUP,
                )
            else:
                body = self._add_box(
                    space,
                    pymunk.Body(block_mass, math.inf),
                    row[k],
                    row[k + 1],
                    row[k + 2],
                    row[k + 3],
                    BLOCK_SIZE,
                    friction,
                    0,
                )
            self.bodies.append(body)
        self.space = space

    @staticmethod
    def _add_box(
        space: pymunk.Space,
        body: pymunk.Body,
        x: float,
        y: float,
        vx: float,
        vy: float,
        size: float,
        friction: float,
        group: int,
    ) -> pymunk.Body:
        body.position = (x, y)
        body.velocity = (vx, vy)
        shape = pymunk.Poly.create_box(body, (size, size))
        shape.friction = friction
        shape.elasticity = 0.0
        shape.filter = pymunk.ShapeFilter(group, _ALL_BITS, _ALL_BITS)
        space.add(body, shape)
        return body

    def run(self, num_substeps: int) -> None:
        """Advance by ``num_substeps`` substeps of ``SUBSTEP_DT``."""
        for _ in range(num_substeps):
            self.space.step(SUBSTEP_DT)

    def halt_gripper(self, tx: float, ty: float) -> None:
        """Snap the gripper (and held block) to their exact commanded poses and stop them."""
        self.gripper.position = (tx, ty)
        self.gripper.velocity = (0.0, 0.0)
        if self.held >= 0:
            body = self.bodies[self.held]
            body.position = (tx, ty - _HALF_GRIPPER - _HALF_BLOCK)
            body.velocity = (0.0, 0.0)

    def project_overlaps(self) -> None:
        """Resolve interpenetrations by position correction only (call ``halt_gripper`` first).

        Runs ``PROJECTION_PASSES`` solver passes of ``PROJECTION_DT`` with gravity off and full overlap
        correction per pass. Free blocks are pushed out of each other, the gripper and the world
        boundaries; a block pinned between immovable boxes (gripper, held block, walls) stays overlapped.
        """
        self.space.gravity = (0.0, 0.0)
        self.space.collision_bias = 0.0  # Chipmunk corrects 1 - bias**dt of the overlap per pass: all
        for _ in range(PROJECTION_PASSES):
            self.space.step(PROJECTION_DT)

    def read_blocks(self) -> tuple[list[float], list[float], list[float], list[float]]:
        """Block states ``(xs, ys, vxs, vys)``, lists of length ``num_blocks`` (held block: velocity 0)."""
        xs: list[float] = []
        ys: list[float] = []
        vxs: list[float] = []
        vys: list[float] = []
        for i, body in enumerate(self.bodies):
            p = body.position
            v = body.velocity if i != self.held else pymunk.Vec2d(0.0, 0.0)
            xs.append(p.x)
            ys.append(p.y)
            vxs.append(v.x)
            vys.append(v.y)
        return xs, ys, vxs, vys

    def release(self) -> None:
        """Free Chipmunk memory (pymunk does it when the objects are garbage collected)."""


class _CffiWorld:
    """Fast physics backend: ``_PymunkWorld``'s Chipmunk calls made directly through pymunk's cffi binding.

    Objects must be freed with ``release``. ``simulate_step`` frees each world only after the next one has
    been built, which keeps the C heap from shrinking and re-growing (page faults) on every env step.
    """

    def __init__(
        self, row: list[float], vgx: float, vgy: float, held: int, block_mass: float, friction: float
    ) -> None:
        cp = _cp_lib
        num_blocks = (len(row) - BLOCK_OFFSET) // BLOCK_STRIDE
        self.held = held
        self.shapes: list[Any] = []
        space = self.space = cp.cpSpaceNew()
        cp.cpSpaceSetGravity(space, (0.0, -GRAVITY))
        cp.cpSpaceSetCollisionSlop(space, COLLISION_SLOP)
        cp.cpSpaceSetCollisionBias(space, COLLISION_BIAS)
        cp.cpSpaceSetIterations(space, SOLVER_ITERATIONS)
        static = self.static = cp.cpBodyNewStatic()
        cp.cpSpaceAddBody(space, static)
        for bb in _WALL_BBS:
            wall = cp.cpBoxShapeNew2(static, bb, 0.0)
            cp.cpShapeSetFriction(wall, STATIC_FRICTION)
            cp.cpShapeSetElasticity(wall, 0.0)
            cp.cpSpaceAddShape(space, wall)
            self.shapes.append(wall)

        self.gripper = self._add_box(
            cp.cpBodyNewKinematic(),
            row[GRIPPER_X_IDX],
            row[GRIPPER_Y_IDX],
            vgx,
            vgy,
            GRIPPER_SIZE,
            0.0,
            _GRIPPER_GROUP,
        )
        self.bodies: list[Any] = []
        for i in range(num_blocks):
            k = BLOCK_OFFSET + BLOCK_STRIDE * i
            if i == held:
                body = self._add_box(
                    cp.cpBodyNewKinematic(), row[k], row[k + 1], vgx, vgy, BLOCK_SIZE, 0.0, _GRIPPER_GROUP
                )
            else:
                body = self._add_box(
                    cp.cpBodyNew(block_mass, math.inf),
                    row[k],
                    row[k + 1],
                    row[k + 2],
                    row[k + 3],
                    BLOCK_SIZE,
                    friction,
                    0,
                )
            self.bodies.append(body)

    def _add_box(
        self, body: Any, x: float, y: float, vx: float, vy: float, size: float, friction: float, group: int
    ) -> Any:
        cp = _cp_lib
        cp.cpBodySetPosition(body, (x, y))
        cp.cpBodySetVelocity(body, (vx, vy))
        shape = cp.cpBoxShapeNew(body, size, size, 0.0)
        cp.cpShapeSetFriction(shape, friction)
        cp.cpShapeSetElasticity(shape, 0.0)
        cp.cpShapeSetFilter(shape, (group, _ALL_BITS, _ALL_BITS))
        cp.cpSpaceAddBody(self.space, body)
        cp.cpSpaceAddShape(self.space, shape)
        self.shapes.append(shape)
        return body

    def run(self, num_substeps: int) -> None:
        """Advance by ``num_substeps`` substeps of ``SUBSTEP_DT``."""
        step, space = _cp_lib.cpSpaceStep, self.space
        for _ in range(num_substeps):
            step(space, SUBSTEP_DT)

    def halt_gripper(self, tx: float, ty: float) -> None:
        """Snap the gripper (and held block) to their exact commanded poses and stop them."""
        cp = _cp_lib
        cp.cpBodySetPosition(self.gripper, (tx, ty))
        cp.cpBodySetVelocity(self.gripper, (0.0, 0.0))
        if self.held >= 0:
            body = self.bodies[self.held]
            cp.cpBodySetPosition(body, (tx, ty - _HALF_GRIPPER - _HALF_BLOCK))
            cp.cpBodySetVelocity(body, (0.0, 0.0))

    def project_overlaps(self) -> None:
        """Same as ``_PymunkWorld.project_overlaps``."""
        cp = _cp_lib
        cp.cpSpaceSetGravity(self.space, (0.0, 0.0))
        cp.cpSpaceSetCollisionBias(self.space, 0.0)
        for _ in range(PROJECTION_PASSES):
            cp.cpSpaceStep(self.space, PROJECTION_DT)

    def read_blocks(self) -> tuple[list[float], list[float], list[float], list[float]]:
        """Block states ``(xs, ys, vxs, vys)``, lists of length ``num_blocks`` (held block: velocity 0)."""
        get_p, get_v = _cp_lib.cpBodyGetPosition, _cp_lib.cpBodyGetVelocity
        xs: list[float] = []
        ys: list[float] = []
        vxs: list[float] = []
        vys: list[float] = []
        for i, body in enumerate(self.bodies):
            p = get_p(body)
            xs.append(p.x)
            ys.append(p.y)
            if i == self.held:
                vxs.append(0.0)
                vys.append(0.0)
            else:
                v = get_v(body)
                vxs.append(v.x)
                vys.append(v.y)
        return xs, ys, vxs, vys

    def release(self) -> None:
        """Remove and free every shape, body and the space."""
        cp, space = _cp_lib, self.space
        for shape in self.shapes:
            cp.cpSpaceRemoveShape(space, shape)
            cp.cpShapeFree(shape)
        for body in [self.static, self.gripper, *self.bodies]:
            cp.cpSpaceRemoveBody(space, body)
            cp.cpBodyFree(body)
        cp.cpSpaceFree(space)
        self.shapes = []
        self.bodies = []


_CP_SYMBOLS = (
    "cpSpaceNew",
    "cpSpaceFree",
    "cpSpaceSetGravity",
    "cpSpaceSetCollisionSlop",
    "cpSpaceSetCollisionBias",
    "cpSpaceSetIterations",
    "cpSpaceAddBody",
    "cpSpaceAddShape",
    "cpSpaceRemoveBody",
    "cpSpaceRemoveShape",
    "cpSpaceStep",
    "cpBodyNew",
    "cpBodyNewKinematic",
    "cpBodyNewStatic",
    "cpBodyFree",
    "cpBodySetPosition",
    "cpBodySetVelocity",
    "cpBodyGetPosition",
    "cpBodyGetVelocity",
    "cpBoxShapeNew",
    "cpBoxShapeNew2",
    "cpShapeFree",
    "cpShapeSetFriction",
    "cpShapeSetElasticity",
    "cpShapeSetFilter",
)
try:  # pymunk's own cffi binding of its bundled Chipmunk (private module: fall back if it changes)
    from pymunk._chipmunk import lib as _cp_lib

    CFFI_BACKEND_AVAILABLE = all(hasattr(_cp_lib, name) for name in _CP_SYMBOLS)
except ImportError:  # pragma: no cover
    _cp_lib = None
    CFFI_BACKEND_AVAILABLE = False

PHYSICS_BACKENDS: dict[str, type] = {"pymunk": _PymunkWorld}
if CFFI_BACKEND_AVAILABLE:
    PHYSICS_BACKENDS["cffi"] = _CffiWorld
DEFAULT_PHYSICS_BACKEND = "cffi" if CFFI_BACKEND_AVAILABLE else "pymunk"


class _Retired(threading.local):
    """Per-thread slot holding the last world until the next one is built (see ``_CffiWorld``)."""

    world: Any = None


_retired = _Retired()


def _retire(world: Any) -> None:
    """Keep ``world`` alive until the next call, and free the previously retired one."""
    previous, _retired.world = _retired.world, world
    if previous is not None:
        previous.release()


def _find_graspable(
    tx: float, ty: float, xs: list[float], ys: list[float], vxs: list[float], vys: list[float]
) -> int:
    """Index of the first block that can be grasped by a gripper at ``(tx, ty)``, or -1.

    A block is graspable when it is centred under the gripper (``GRASP_TOL_X``), its top is at the
    gripper's bottom (``GRASP_TOL_Y``), it moves slower than ``GRASP_MAX_SPEED`` and snapping it to the
    gripper does not make it interpenetrate anything by more than ``COLLISION_TOL``.
    """
    gripper_bottom = ty - _HALF_GRIPPER
    snap_y = gripper_bottom - _HALF_BLOCK
    for i in range(len(xs)):
        if abs(xs[i] - tx) > GRASP_TOL_X + _TOL_EPS:
            continue
        if abs(ys[i] + _HALF_BLOCK - gripper_bottom) > GRASP_TOL_Y + _TOL_EPS:
            continue
        if math.hypot(vxs[i], vys[i]) > GRASP_MAX_SPEED:
            continue
        snapped_x = list(xs)
        snapped_y = list(ys)
        snapped_x[i] = tx
        snapped_y[i] = snap_y
        if _max_penetration(tx, ty, snapped_x, snapped_y, i) > COLLISION_TOL:
            continue
        return i
    return -1


def simulate_step(
    state: np.ndarray,
    action: np.ndarray,
    block_mass: float = 1.0,
    friction: float = 0.5,
    backend: str | None = None,
) -> tuple[np.ndarray, bool]:
    """Advance one env's state by one env step. Pure function: same inputs give bit-identical outputs.

    1. Clip ``(dx, dy)`` and the commanded gripper centre (``_clip_target``: the gripper and a held block
       stay inside the walls and above the floor).
    2. Build a fresh space from ``state`` and run ``NUM_SUBSTEPS`` substeps with the gripper moving at
       constant velocity; snap the gripper and held block to their exact commanded poses.
    3. Overlap check: if any two boxes (or a box and the world boundary) now interpenetrate by more than
       ``COLLISION_TOL``, the gripper is halted and the overlaps are projected out
       (``_PymunkWorld.project_overlaps``). Transient overlaps (a falling block hitting the floor or another
       block within the last substep, a block that was pressed into the floor and then left) are removed
       that way. Squeezes (pressing a block into the floor, a wall or another pinned block) cannot be
       projected out, and then the whole step is reverted to ``state``. Hence every state returned by a
       step has all interpenetrations <= ``COLLISION_TOL``.
    4. Grasp (``grip > 0.5``, nothing held) or release (``grip < -0.5``).

    Args:
        state: (state_dim,) float64 state vector (see module docstring).
        action: (3,) ``(dx, dy, grip)``; dx, dy are clipped to ``[-MAX_DELTA, MAX_DELTA]``, grip to [-1, 1].
        block_mass: mass of each block.
        friction: friction coefficient of each block.
        backend: ``"cffi"`` (fast, default when available) or ``"pymunk"`` (reference); both give
            bit-identical results.

    Returns:
        ``(next_state, collision)``: the (state_dim,) float64 next state and whether the step was reverted
        (then ``next_state`` equals ``state``).
    """
    row = np.asarray(state, dtype=np.float64).tolist()
    dx, dy, grip = np.asarray(action, dtype=np.float64).tolist()
    if not (math.isfinite(dx) and math.isfinite(dy) and math.isfinite(grip)):
        raise ValueError(f"action must be finite, got {tuple(action)}")
    grip = min(max(grip, -1.0), 1.0)
    held = int(row[HELD_IDX])
    gx, gy = row[GRIPPER_X_IDX], row[GRIPPER_Y_IDX]

    world_cls = PHYSICS_BACKENDS[backend or DEFAULT_PHYSICS_BACKEND]

    tx, ty = _clip_target(gx, gy, dx, dy, held >= 0)
    world = world_cls(row, (tx - gx) / STEP_DURATION, (ty - gy) / STEP_DURATION, held, block_mass, friction)
    try:
        world.run(NUM_SUBSTEPS)
        world.halt_gripper(tx, ty)
        xs, ys, vxs, vys = world.read_blocks()
        if _max_penetration(tx, ty, xs, ys, held) > COLLISION_TOL:
            world.project_overlaps()
            xs, ys, vxs, vys = world.read_blocks()
            squeezed = _max_penetration(tx, ty, xs, ys, held) > COLLISION_TOL
        else:
            squeezed = False
    finally:
        _retire(world)
    if squeezed or not all(math.isfinite(v) for v in xs + ys + vxs + vys):
        return np.array(state, dtype=np.float64, copy=True), True

    if held < 0 and grip > GRIP_CLOSE_THRESHOLD:
        held = _find_graspable(tx, ty, xs, ys, vxs, vys)
        if held >= 0:
            xs[held] = tx
            ys[held] = ty - _HALF_GRIPPER - _HALF_BLOCK
            vxs[held] = 0.0
            vys[held] = 0.0
    elif held >= 0 and grip < GRIP_OPEN_THRESHOLD:
        vxs[held] = 0.0  # released blocks start at rest and fall from the next step on
        vys[held] = 0.0
        held = -1

    out = [tx, ty, float(held), grip]
    for i in range(len(xs)):
        out.extend((xs[i], ys[i], vxs[i], vys[i]))
    return np.array(out, dtype=np.float64), False


# ---------------------------------------------------------------------------------------------------------
# Task sampling
# ---------------------------------------------------------------------------------------------------------
def _gap_ok(x: float, placed: list[float]) -> bool:
    """Whether a floor block at ``x`` keeps at least ``MIN_GAP`` from all ``placed`` floor blocks."""
    return all(abs(x - p) >= BLOCK_SIZE + MIN_GAP for p in placed)


def _free_slots(placed: Sequence[float]) -> list[float]:
    """A largest set of free floor slots off the target region, given the floor blocks at ``placed``.

    A slot is a centre x in ``OFF_REGION_X_RANGES`` where one more floor block fits with ``MIN_GAP`` to
    every placed block; the returned slots also keep ``MIN_GAP`` to each other, so blocks can be put into
    all of them at once. Greedy leftmost packing per range, which is optimal on a line.

    The task sampler passes the blocks that stay put (target and distractors), not the obstacles: those
    are the blocks to be moved into the slots. With two obstacles each one can block slots on at most one
    side of the region, so moving first the obstacle whose slot the other one does not block always works.
    """
    reach = BLOCK_SIZE + MIN_GAP
    eps = 1e-12
    slots: list[float] = []
    for lo, hi in OFF_REGION_X_RANGES:
        c = lo
        while c <= hi + eps:
            blockers = [p for p in placed if abs(c - p) < reach - eps]
            if blockers:
                c = max(blockers) + reach  # every centre in [c, that) overlaps one of the blockers
                continue
            slots.append(min(c, hi))
            c += reach
    return slots


def _required_free_slots(num_obstacles: int) -> int:
    """Free floor slots a sampled layout must leave, so that every obstacle can be put on the floor."""
    return max(1, num_obstacles)


def _sample_floor_x(
    rng: np.random.Generator, ranges: Sequence[tuple[float, float]], placed: list[float]
) -> float | None:
    """Sample a centre x uniformly from ``ranges`` (weighted by length) keeping the gap to ``placed``."""
    lengths = np.array([hi - lo for lo, hi in ranges])
    probs = lengths / lengths.sum()
    for _ in range(MAX_PLACEMENT_TRIES):
        k = int(rng.choice(len(ranges), p=probs)) if len(ranges) > 1 else 0
        lo, hi = ranges[k]
        x = float(rng.uniform(lo, hi))
        if _gap_ok(x, placed):
            return x
    return None


def _sample_block_xs(
    rng: np.random.Generator, num_obstacles: int, num_distractors: int
) -> list[float] | None:
    """One attempt at sampling block centre xs (target, obstacles, distractors); None if it failed."""
    side = int(rng.integers(2))
    xs = [float(rng.uniform(*TARGET_X_RANGES[side]))]
    for _ in range(num_obstacles):
        x = _sample_floor_x(rng, [OBSTACLE_X_RANGE], xs)
        if x is None:
            return None
        xs.append(x)
    for _ in range(num_distractors):
        x = _sample_floor_x(rng, DISTRACTOR_X_RANGES, xs)
        if x is None:
            return None
        xs.append(x)
    staying = [xs[0], *xs[1 + num_obstacles :]]  # target and distractors: the obstacles will be moved
    if len(_free_slots(staying)) < _required_free_slots(num_obstacles):
        return None
    return xs


def sample_initial_state(rng: np.random.Generator, num_obstacles: int, num_distractors: int) -> np.ndarray:
    """Sample one initial state from the task distribution (rejection sampling, see ``Obstacle2DEnv``).

    Args:
        rng: the only source of randomness (the result is a deterministic function of its state).
        num_obstacles: obstacle blocks overlapping the target region.
        num_distractors: extra blocks on the floor off the region.

    Returns:
        (state_dim,) float64 state with all blocks resting on the floor and the gripper empty.

    Raises:
        RuntimeError: if no valid layout is found within ``MAX_LAYOUT_TRIES`` attempts.
    """
    for _ in range(MAX_LAYOUT_TRIES):
        xs = _sample_block_xs(rng, num_obstacles, num_distractors)
        if xs is not None:
            break
    else:
        raise RuntimeError(
            f"could not sample a layout for num_obstacles={num_obstacles}, num_distractors={num_distractors} "
            f"in {MAX_LAYOUT_TRIES} tries (rejection sampling: blocks {MIN_GAP} apart and "
            f"{_required_free_slots(num_obstacles)} free floor slot(s) off the target region)"
        )
    gx = float(rng.uniform(*GRIPPER_INIT_X_RANGE))
    gy = float(rng.uniform(*GRIPPER_INIT_Y_RANGE))
    state = np.zeros(state_dim(len(xs)), dtype=np.float64)
    state[GRIPPER_X_IDX] = gx
    state[GRIPPER_Y_IDX] = gy
    state[HELD_IDX] = -1.0
    state[GRIP_IDX] = 0.0
    for i, x in enumerate(xs):
        state[block_slice(i)] = (x, FLOOR_REST_Y, 0.0, 0.0)
    ys = [FLOOR_REST_Y] * len(xs)
    assert _max_penetration(gx, gy, xs, ys, -1) == 0.0, "sampled gripper overlaps a block or a wall"
    return state


def _off_region_capacity() -> int:
    """How many blocks fit on the floor without overlapping the region, with ``MIN_GAP`` between them."""
    return len(_free_slots([]))


def _check_layout_feasible(num_obstacles: int, num_distractors: int) -> None:
    """Raise ValueError if no layout can satisfy the task distribution's constraints."""
    # Off the region there must be room for the target, every distractor and the free slots.
    slots = _required_free_slots(num_obstacles)
    needed = 1 + num_distractors + slots
    capacity = _off_region_capacity()
    if needed > capacity:
        ranges = " U ".join(f"[{lo}, {hi}]" for lo, hi in OFF_REGION_X_RANGES)
        max_distractors = capacity - 1 - slots
        valid = (
            f"0 <= num_distractors <= {max_distractors}"
            if max_distractors >= 0
            else "no num_distractors (num_obstacles is too large)"
        )
        raise ValueError(
            f"num_obstacles={num_obstacles}, num_distractors={num_distractors} is infeasible: the floor off "
            f"the target region (block centre x in {ranges}) holds at most {capacity} blocks of size "
            f"{BLOCK_SIZE} with gap {MIN_GAP}, but the target block, {num_distractors} distractor(s) and "
            f"{slots} free slot(s) for the obstacle(s) need {needed}; valid range for "
            f"num_obstacles={num_obstacles}: {valid}"
        )
    probe = np.random.default_rng(0)
    for _ in range(MAX_LAYOUT_TRIES):
        if _sample_block_xs(probe, num_obstacles, num_distractors) is not None:
            return
    raise ValueError(
        f"num_obstacles={num_obstacles}, num_distractors={num_distractors} is infeasible: no valid layout "
        f"found in {MAX_LAYOUT_TRIES} tries"
    )


# ---------------------------------------------------------------------------------------------------------
# Argument validation
# ---------------------------------------------------------------------------------------------------------
def _check_int(
    name: str, value: Any, lo: int, hi: int | None = None, choices: Sequence[int] | None = None
) -> int:
    valid = f"one of {list(choices)}" if choices is not None else f"an int in [{lo}, {hi if hi else 'inf'})"
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name}={value!r} is invalid: must be {valid}")
    value = int(value)
    if choices is not None and value not in choices:
        raise ValueError(f"{name}={value!r} is invalid: must be {valid}")
    if value < lo or (hi is not None and value >= hi):
        raise ValueError(f"{name}={value!r} is invalid: must be {valid}")
    return value


def _check_float(name: str, value: Any, lo: float, lo_inclusive: bool) -> float:
    valid = f"a finite float {'>=' if lo_inclusive else '>'} {lo}"
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name}={value!r} is invalid: must be {valid}")
    value = float(value)
    if not math.isfinite(value) or value < lo or (value == lo and not lo_inclusive):
        raise ValueError(f"{name}={value!r} is invalid: must be {valid}")
    return value


# ---------------------------------------------------------------------------------------------------------
# Environment
# ---------------------------------------------------------------------------------------------------------
class Obstacle2DEnv(gymnasium.Env):
    """**Task:** put the target block onto the target region, after moving the obstacle block(s) off it.

    A 2-D side view. A square kinematic gripper moves by at most ``MAX_DELTA`` per step in x and y and
    can grasp a block sitting directly below it. Blocks are dynamic, fall under gravity and are pushed by
    the gripper and by a held block. Everything is batched over ``num_envs`` (leading dimension always
    present); each env is simulated independently.

    **Randomizations** (per env, from ``np.random.default_rng(seed_i)`` only):

    - the target block rests on the floor fully off the target region, centre x uniform in
      ``[0.0, 0.3]`` or ``[0.7, 1.0]`` (side chosen at random);
    - ``num_obstacles`` (1 or 2) obstacle blocks rest on the floor with centre x in ``[0.35, 0.65]``, so
      each overlaps the region by at least 0.05;
    - ``num_distractors`` (0, 1 or 2) blocks rest on the floor fully off the region (centre x in
      ``[0.0, 0.3]`` or ``[0.7, 1.0]``);
    - all floor blocks keep a horizontal gap >= ``MIN_GAP``, and the target and distractors leave at
      least ``max(1, num_obstacles)`` free floor slots off the region (x where a block fits with
      ``MIN_GAP`` to them and to the other slots), so every obstacle can be put on the floor. Layouts are
      drawn by rejection sampling (at most ``MAX_LAYOUT_TRIES`` tries, deterministic given the seed). The
      floor off the region holds 4 blocks, so ``num_obstacles=2, num_distractors=2`` (needs 5) is
      infeasible and raises ValueError in the constructor;
    - the gripper starts empty at x uniform in ``[0, 1]``, y uniform in ``[0.6, 0.9]``.

    **Action** (per env): ``(dx, dy, grip)`` in ``[-0.1, 0.1] x [-0.1, 0.1] x [-1, 1]``. The commanded
    gripper centre is clipped to ``x in [0, 1]``, ``y in [0.1, 1.0]`` (``[0.3, 1.0]`` while holding, so a
    held block stays above the floor). ``grip > 0.5`` grasps the
    first block under the gripper (centred within ``GRASP_TOL_X``, top within ``GRASP_TOL_Y`` of the
    gripper bottom, at rest); ``grip < -0.5`` releases the held block; otherwise the hold is unchanged.
    A step that would make two boxes interpenetrate by more than ``COLLISION_TOL`` (e.g. pressing a
    block into the floor or a wall) is reverted and flagged in ``info["collision"]``.

    **Success:** nothing is held and the target block rests on the floor (centre y within ``REST_TOL_Y``
    of ``FLOOR_REST_Y``) with ``|x - 0.5| <= GOAL_TOL_X``.

    **Reward:** -1 every step (sparse); ``terminated`` = success, ``truncated`` = elapsed steps reached
    ``max_episode_steps``. The env never auto-resets.

    **Optional kwargs** (defaults reproduce the task above exactly): ``action_noise_std``, ``drop_prob`` and
    ``physics_variation`` make the dynamics stochastic (seeded from the task seed, not restored by
    ``set_state``); ``goal="region_clear"`` makes success "nothing held and no free block overlaps the
    region". See the module docstring.

    State and observation layouts are documented in the module docstring.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        num_envs: int = 1,
        num_obstacles: int = 1,
        num_distractors: int = 0,
        block_mass: float = 1.0,
        friction: float = 0.5,
        max_episode_steps: int = 100,
        render_mode: str | None = None,
        render_size: int = 256,
        action_noise_std: float = 0.0,
        drop_prob: float = 0.0,
        physics_variation: float = 0.0,
        goal: str = "target_on_region",
    ) -> None:
        self.num_envs = _check_int("num_envs", num_envs, 1)
        self.num_obstacles = _check_int("num_obstacles", num_obstacles, 0, choices=VALID_NUM_OBSTACLES)
        self.num_distractors = _check_int(
            "num_distractors", num_distractors, 0, choices=VALID_NUM_DISTRACTORS
        )
        self.block_mass = _check_float("block_mass", block_mass, 0.0, lo_inclusive=False)
        self.friction = _check_float("friction", friction, 0.0, lo_inclusive=True)
        self.max_episode_steps = _check_int("max_episode_steps", max_episode_steps, 1)
        self.action_noise_std = _check_float("action_noise_std", action_noise_std, 0.0, lo_inclusive=True)
        self.drop_prob = _check_float("drop_prob", drop_prob, 0.0, lo_inclusive=True)
        if self.drop_prob > 1.0:
            raise ValueError(f"drop_prob={drop_prob!r} is invalid: must be a float in [0, 1]")
        self.physics_variation = _check_float("physics_variation", physics_variation, 0.0, lo_inclusive=True)
        if self.physics_variation >= 1.0:
            raise ValueError(f"physics_variation={physics_variation!r} is invalid: must be a float in [0, 1)")
        if goal not in VALID_GOALS:
            raise ValueError(f"goal={goal!r} is invalid: must be one of {list(VALID_GOALS)}")
        self.goal = goal
        self.stochastic = self.action_noise_std > 0 or self.drop_prob > 0 or self.physics_variation > 0
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode={render_mode!r} is invalid: must be one of [None, 'rgb_array']")
        self.render_mode = render_mode
        self.render_size = _check_int("render_size", render_size, 16, 4097)
        _check_layout_feasible(self.num_obstacles, self.num_distractors)

        self.block_names: list[str] = block_names_for(self.num_obstacles, self.num_distractors)
        self.num_blocks = len(self.block_names)
        self.state_dim = state_dim(self.num_blocks)
        self.obs_dim = obs_dim(self.num_blocks)

        self.single_action_space = spaces.Box(
            low=np.array([-MAX_DELTA, -MAX_DELTA, -1.0], dtype=np.float32),
            high=np.array([MAX_DELTA, MAX_DELTA, 1.0], dtype=np.float32),
            dtype=np.float32,
        )
        self.action_space = spaces.Box(
            low=np.tile(self.single_action_space.low, (self.num_envs, 1)),
            high=np.tile(self.single_action_space.high, (self.num_envs, 1)),
            dtype=np.float32,
        )
        self.single_observation_space = spaces.Box(
            low=WORLD_MIN, high=WORLD_MAX, shape=(self.obs_dim,), dtype=np.float32
        )
        self.observation_space = spaces.Box(
            low=WORLD_MIN, high=WORLD_MAX, shape=(self.num_envs, self.obs_dim), dtype=np.float32
        )

        self._state = np.zeros((self.num_envs, self.state_dim), dtype=np.float64)
        self._elapsed_steps = np.zeros(self.num_envs, dtype=np.int64)
        self._rngs: list[np.random.Generator | None] = [None] * self.num_envs
        # stochastic dynamics only: per-env noise generators and (mass, friction), set at reset
        self._noise_rngs: list[np.random.Generator | None] = [None] * self.num_envs
        self._physics = [(self.block_mass, self.friction)] * self.num_envs
        self._has_reset = False

    # ------------------------------------------------------------------------------------------------
    # Reset
    # ------------------------------------------------------------------------------------------------
    def _resolve_seeds(self, seed: int | Sequence[int] | None, env_idx: np.ndarray) -> list[int | None]:
        """Per-env seeds for the envs in ``env_idx`` (int: ``seed + env index``; sequence: one per env)."""
        if seed is None:
            return [None] * len(env_idx)
        if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            return [int(seed) + int(i) for i in env_idx]
        seeds = list(seed)
        if len(seeds) != len(env_idx):
            raise ValueError(
                f"seed sequence has length {len(seeds)}, expected one seed per reset env ({len(env_idx)})"
            )
        return [int(s) for s in seeds]

    def reset(
        self, *, seed: int | Sequence[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Sample new tasks.

        Args:
            seed: int (env ``i`` uses ``seed + i``), a sequence (one seed per reset env) or None (continue
                each env's generator; fresh OS entropy on first use).
            options: ``{"env_idx": [...]}`` resets only those envs (partial reset); others keep their state
                and elapsed steps.

        Returns:
            ``(obs, info)``: obs (num_envs, obs_dim) float32; info with ``success`` (N,) bool,
            ``collision`` (N,) bool (all False) and ``elapsed_steps`` (N,) int.
        """
        options = options or {}
        if "env_idx" in options and options["env_idx"] is not None:
            env_idx = np.asarray(options["env_idx"], dtype=np.int64).reshape(-1)
            if env_idx.size and (env_idx.min() < 0 or env_idx.max() >= self.num_envs):
                raise ValueError(f"options['env_idx']={env_idx.tolist()} out of range [0, {self.num_envs})")
        else:
            env_idx = np.arange(self.num_envs)
        if not self._has_reset and len(env_idx) < self.num_envs:
            raise ValueError("the first reset must reset all envs (no options['env_idx'])")
        for i, s in zip(env_idx, self._resolve_seeds(seed, env_idx), strict=True):
            if s is not None or self._rngs[i] is None:
                self._rngs[i] = np.random.default_rng(s)
            self._state[i] = sample_initial_state(self._rngs[i], self.num_obstacles, self.num_distractors)
            self._elapsed_steps[i] = 0
            if self.stochastic:
                self._reset_noise(i, s)
        self._has_reset = True
        info = {
            "success": self.evaluate()["success"],
            "collision": np.zeros(self.num_envs, dtype=bool),
            "elapsed_steps": self._elapsed_steps.copy(),
        }
        return self._get_obs(), info

    def _reset_noise(self, i: int, seed: int | None) -> None:
        """Seed env ``i``'s noise generator from its task seed and sample its physics factors."""
        rng = np.random.default_rng(None if seed is None else [_NOISE_SEED_TAG, seed])
        self._noise_rngs[i] = rng
        mass, friction = self.block_mass, self.friction
        if self.physics_variation > 0:
            v = self.physics_variation
            mass *= float(rng.uniform(1.0 - v, 1.0 + v))
            friction *= float(rng.uniform(1.0 - v, 1.0 + v))
        self._physics[i] = (mass, friction)

    @property
    def physics_params(self) -> list[tuple[float, float]]:
        """Per env ``(block_mass, friction)`` in use (varied per task when ``physics_variation > 0``)."""
        return list(self._physics)

    def _stochastic_step(self, i: int, action: np.ndarray) -> tuple[np.ndarray, bool]:
        rng = self._noise_rngs[i]
        assert rng is not None
        action = action.copy()
        if self.action_noise_std > 0:
            action[:2] += rng.normal(0.0, self.action_noise_std, size=2)
        mass, friction = self._physics[i]
        row, collision = simulate_step(self._state[i], action, mass, friction)
        if self.drop_prob > 0 and row[HELD_IDX] >= 0 and rng.random() < self.drop_prob:
            held = int(row[HELD_IDX])
            row[BLOCK_OFFSET + BLOCK_STRIDE * held + 2 : BLOCK_OFFSET + BLOCK_STRIDE * held + 4] = 0.0
            row[HELD_IDX] = -1.0
        return row, collision

    # ------------------------------------------------------------------------------------------------
    # Step
    # ------------------------------------------------------------------------------------------------
    def step(
        self, action: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """Advance every env by one step.

        Args:
            action: (num_envs, 3) array, or (3,) when ``num_envs == 1``.

        Returns:
            ``obs`` (N, obs_dim) float32, ``reward`` (N,) float32 (-1), ``terminated`` (N,) bool (success),
            ``truncated`` (N,) bool, ``info`` with ``success``, ``collision`` (N,) bool and
            ``elapsed_steps`` (N,) int.
        """
        if not self._has_reset:
            raise RuntimeError("call reset() before step()")
        action = np.asarray(action, dtype=np.float64)
        if action.shape == (3,) and self.num_envs == 1:
            action = action[None]
        if action.shape != (self.num_envs, 3):
            raise ValueError(f"action has shape {action.shape}, expected ({self.num_envs}, 3)")
        if not np.all(np.isfinite(action)):
            raise ValueError("action contains non-finite values")

        collision = np.zeros(self.num_envs, dtype=bool)
        for i in range(self.num_envs):
            if self.stochastic:
                self._state[i], collision[i] = self._stochastic_step(i, action[i])
            else:
                self._state[i], collision[i] = simulate_step(
                    self._state[i], action[i], self.block_mass, self.friction
                )
        self._elapsed_steps += 1

        success = self.evaluate()["success"]
        reward = np.full(self.num_envs, -1.0, dtype=np.float32)
        truncated = self._elapsed_steps >= self.max_episode_steps
        info = {"success": success, "collision": collision, "elapsed_steps": self._elapsed_steps.copy()}
        return self._get_obs(), reward, success.copy(), truncated, info

    # ------------------------------------------------------------------------------------------------
    # State, observation, evaluation
    # ------------------------------------------------------------------------------------------------
    def get_state(self) -> np.ndarray:
        """Complete simulator state, (num_envs, state_dim) float64 copy."""
        return self._state.copy()

    def set_state(self, state: np.ndarray) -> None:
        """Restore a state from ``get_state`` ((num_envs, state_dim), or (state_dim,) when num_envs == 1).

        Does not change elapsed steps, nor the noise generators and physics factors of stochastic
        dynamics (see the module docstring).
        """
        state = np.array(state, dtype=np.float64, copy=True)
        if state.shape == (self.state_dim,) and self.num_envs == 1:
            state = state[None]
        if state.shape != (self.num_envs, self.state_dim):
            raise ValueError(f"state has shape {state.shape}, expected ({self.num_envs}, {self.state_dim})")
        if not np.all(np.isfinite(state)):
            raise ValueError("state contains non-finite values")
        held = state[:, HELD_IDX]
        if np.any((held != np.round(held)) | (held < -1) | (held >= self.num_blocks)):
            raise ValueError(
                f"state held index {held.tolist()} must be -1 or an int in [0, {self.num_blocks})"
            )
        self._state = state
        self._has_reset = True

    @property
    def elapsed_steps(self) -> np.ndarray:
        """(num_envs,) int steps since each env's last reset (copy)."""
        return self._elapsed_steps.copy()

    def _get_obs(self) -> np.ndarray:
        """(num_envs, obs_dim) float32 observation from the state."""
        s = self._state
        obs = np.empty((self.num_envs, self.obs_dim), dtype=np.float32)
        obs[:, 0] = s[:, GRIPPER_X_IDX]
        obs[:, 1] = s[:, GRIPPER_Y_IDX]
        obs[:, 2] = s[:, HELD_IDX] >= 0
        blocks = s[:, BLOCK_OFFSET:].reshape(self.num_envs, self.num_blocks, BLOCK_STRIDE)
        obs[:, 3:] = blocks[:, :, :2].reshape(self.num_envs, 2 * self.num_blocks)
        return obs

    def evaluate(self) -> dict[str, np.ndarray]:
        """Success per env (of ``self.goal``): ``{"success": (num_envs,) bool}``."""
        s = self._state
        if self.goal == "region_clear":
            blocks = s[:, BLOCK_OFFSET:].reshape(self.num_envs, self.num_blocks, BLOCK_STRIDE)
            free = np.arange(self.num_blocks)[None, :] != np.rint(s[:, HELD_IDX])[:, None]
            reach = (BLOCK_SIZE + TARGET_REGION_WIDTH) / 2 - CLEAR_OVERLAP_MARGIN
            over = free & (np.abs(blocks[:, :, 0] - TARGET_REGION_CENTER_X) < reach)
            return {"success": (s[:, HELD_IDX] < 0) & ~over.any(axis=1)}
        tx = s[:, BLOCK_OFFSET]
        ty = s[:, BLOCK_OFFSET + 1]
        nothing_held = s[:, HELD_IDX] < 0
        on_floor = np.abs(ty - FLOOR_REST_Y) <= REST_TOL_Y + _TOL_EPS
        on_region = np.abs(tx - TARGET_REGION_CENTER_X) <= GOAL_TOL_X + _TOL_EPS
        return {"success": nothing_held & on_floor & on_region}

    # ------------------------------------------------------------------------------------------------
    # Rendering
    # ------------------------------------------------------------------------------------------------
    def render_all(self) -> np.ndarray:
        """(num_envs, H, W, 3) uint8 images of every env."""
        from slap_bench.tasks.obstacle2d.render import render_state

        return np.stack(
            [
                render_state(self._state[i], self.num_obstacles, self.num_distractors, self.render_size)
                for i in range(self.num_envs)
            ]
        )

    def render(self) -> np.ndarray:
        """(H, W, 3) uint8 image of env 0."""
        from slap_bench.tasks.obstacle2d.render import render_state

        return render_state(self._state[0], self.num_obstacles, self.num_distractors, self.render_size)

    def close(self) -> None:
        """Nothing to release (spaces are rebuilt per step)."""


if ENV_ID not in gymnasium.registry:
    gymnasium.register(
        ENV_ID,
        entry_point="slap_bench.tasks.obstacle2d.env:Obstacle2DEnv",
        max_episode_steps=None,
        disable_env_checker=True,
    )
