"""The TAMP system of Cluttered Drawer: objects, batched torch predicates, the ten PDDL operators of the
SLAP reference and closed-loop IK skills that drive the Obstacle Tower's one action space.

Objects and features (``perceive`` reads them off the flat state vector; torch tensors, batched):

- ``robot`` (1): the Obstacle Tower's robot features (``q0..q6``, ``gripper``, ``tq0..tq6``, ``tcp_x..z``,
  ``holding``, ``grip``), so the tower's Cartesian skill machinery reads this state unchanged.
- ``obj`` (table, drawer, T, B, C, D, E, clutter): ``x, y, z, qw..qz, vx..wz, held``. The table is the
  cabinet's top (its centre; the surface is at its z), the drawer the centre of its inner floor (its
  ``vx`` is the drawer's velocity along x).

Skills follow the tower's waypoints (up to a safe height, across, straight down), with DLS IK steps from
the controller target. ``Reach`` first checks, like the reference's collision-checked motion planner, that
the open fingers fit beside the block for one of its two grasp axes; if none fits (T boxed in) it holds
still and the edge times out. All skills are deterministic functions of the state, bounded by the edge's
step limit.

Noisy abstractions (the paper's "suboptimal abstractions" appendix): with ``noise_low=c1, noise_high=c2`` the
Blocking threshold on the gap between a blocker and T is drawn from ``[c1 w, c2 w]`` (``w`` the block
width; nominal ``w``) at every perception, from a hash of the perceived state and ``noise_seed``: a fresh
draw each step that is still a function of the state, so planning stays reproducible.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import torch

from slap_bench.abstractions.operators import GroundOperator
from slap_bench.abstractions.predicates import Predicate
from slap_bench.abstractions.structs import AbstractState, GroundAtom, Object, ObjectCentricState
from slap_bench.tasks.cluttered_drawer.env import (
    BLOCK_HALF,
    DRAWER_INNER_HALF,
    MAX_EPISODE_STEPS,
    TOP_HALF,
    ClutteredDrawerEnv,
    parse_state,
    surface_contact,
)
from slap_bench.tasks.obstacle_tower.env import ROBOT_BASE
from slap_bench.tasks.obstacle_tower.system import (
    FEATURES,
    OBJ_FEATURES,
    ArmSkill,
    _block_yaw,
    _quarter_turns,
    _Scene,
    _wrap,
    best_yaw,
    hand_conflict,
)
from slap_bench.tasks.panda import ik
from slap_bench.tasks.panda.system import PandaTaskSystem

DOMAIN_FILE = Path(__file__).with_name("domain.pddl")

ROBOT = Object("robot", "robot")
TABLE = Object("table", "obj")
DRAWER = Object("drawer", "obj")
TARGET_INDEX = 2  # objects of type obj are ordered (table, drawer, T, blockers, clutter)

# ---- predicate thresholds (the reference's, half = 0.025) ---------------------------------------------
WIDTH = 2 * BLOCK_HALF
READY_DZ = 0.02  # ReadyPick: |tcp_z - o_z| below this ...
READY_XY = 0.025  # ... and xy distance below this
HAND_CLEAR_DZ = 0.042  # HandReadyPick: no movable block this close below/above the TCP (within READY_XY)
BLOCK_RANGE = 6 * BLOCK_HALF  # a blocker's centre is at most this far from T
SIDE_MIN = BLOCK_HALF  # on a side: offset along that axis above this ...
PERP_MAX = 2 * BLOCK_HALF  # ... and offset across it below this
VALID_NOISE = (0.0, 4.0)  # factors c1 <= c2 of the block width

# ---- skill parameters (the rest are the tower's) -----------------------------------------------------
REACH_DZ = 0.008  # Reach stops the TCP this far above the block centre (inside ReadyPick's window)
GRASP_DZ = 0.0
CLOSE_STEPS = 4
LIFT_DZ = 0.05
PLACE_GAP = 0.002
RETREAT_DZ = 0.07  # after a release the TCP rises this far (HandReadyPick needs 4.2 cm)
OPEN_WIDTH = 0.07  # finger gap that counts as open
OPEN_WAIT = 8
POS_TOL = 0.004
YAW_TOL = 0.1
FINGER_HALF_X = 0.012  # an open finger's footprint in the TCP frame: |x| below this ...
FINGER_Y = (0.037, 0.056)  # ... and |y| (closing axis) in this band
SPOT_STEP = 0.02  # grid of candidate placements
SPOT_BLOCK_DIST = 0.1  # placements at least this far from other blocks (the reference's 0.1 m)
SPOT_T_DIST = 0.17  # blocks put back into the drawer end this far from T (no longer blocking)
SPOT_WALL_MARGIN = 0.045
SPOT_TOP_MARGIN = 0.05  # drawer placements this far in front of the table top's edge
TABLE_SPOT_X = (0.03, 0.08)  # table placements: this far behind the table top's front edge ...
TABLE_SPOT_HALF_Y = 0.2  # ... within this of the cabinet's centre line ...
TABLE_SPOT_MAX_RADIUS = 0.77  # ... and reachable top-down from the base


# ---- perception and predicates ------------------------------------------------------------------------
def _noise_draw(s: ObjectCentricState, seed: int) -> torch.Tensor:
    """(B,) uniform [0, 1) numbers, a deterministic hash of each perceived state and ``seed``."""
    obj = s.features["obj"].reshape(s.batch_size, -1).double()
    weights = torch.sin(torch.arange(obj.shape[1], dtype=torch.float64, device=obj.device) * 12.9898 + 78.233)
    value = torch.sin((obj * 1e4 * weights).sum(1) + 0.1234 * seed) * 43758.5453
    return (value - torch.floor(value)).to(torch.float32)


class _DrawerPerception:
    """Every predicate's tensors of one state, computed once (memoised on the state)."""

    def __init__(self, s: ObjectCentricState, noise: tuple[float, float] | None, noise_seed: int) -> None:
        obj = s.features["obj"]
        blocks = obj[:, 2:]
        pos, quat, vel = blocks[..., 0:3], blocks[..., 3:7], blocks[..., 7:10]
        batch, m, dev = obj.shape[0], blocks.shape[1], obj.device
        self.n = m + 2
        on_table, on_drawer = surface_contact(pos, quat, vel, obj[:, 0, 0:3], obj[:, 1, 0:3])
        on = torch.zeros(batch, self.n, self.n, dtype=torch.bool, device=dev)
        on[:, 2:, 0], on[:, 2:, 1] = on_table, on_drawer
        self.on = on
        self.held = obj[..., 13] > 0.5
        tcp = s.features["robot"][:, 0, 15:18]
        dxy = torch.linalg.norm(pos[..., :2] - tcp[:, None, :2], dim=-1)
        dz = (pos[..., 2] - tcp[:, None, 2]).abs()
        ready = on_drawer & (dz < READY_DZ) & (dxy < READY_XY)
        self.ready = torch.cat([torch.zeros(batch, 2, dtype=torch.bool, device=dev), ready], 1)
        self.hand_ready = ~((dz < HAND_CLEAR_DZ) & (dxy < READY_XY)).any(1)
        self.movable = torch.tensor([False, False] + [True] * m, device=dev)
        self.target = torch.zeros(self.n, dtype=torch.bool, device=dev)
        self.target[TARGET_INDEX] = True
        if noise is None:
            threshold = torch.full((batch,), WIDTH, device=dev)
        else:
            threshold = WIDTH * (noise[0] + (noise[1] - noise[0]) * _noise_draw(s, noise_seed))
        self.blocking = self._blocking(obj[..., 0:3], on, threshold)

    def _blocking(self, pos: torch.Tensor, on: torch.Tensor, threshold: torch.Tensor) -> torch.Tensor:
        """(B, 4, n, n) Blocking{Left, Right, Front, Back}(o, t): o a non-target block beside target t in
        the drawer, within ``BLOCK_RANGE``, offset along the side's axis by more than a half size with a
        gap below ``threshold`` (nominal: one block width), and less than a width across it."""
        d = pos[:, :, None, :] - pos[:, None, :, :]  # (B, o, t, 3): o - t
        near = torch.linalg.norm(d, dim=-1) <= BLOCK_RANGE
        blocker = self.movable & ~self.target
        valid = near & blocker[None, :, None] & self.target[None, None, :] & on[:, None, :, 1]
        gap_max = (WIDTH + threshold)[:, None, None]
        dx, dy = d[..., 0], d[..., 1]
        left = (dy > SIDE_MIN) & (dy < gap_max) & (dx.abs() < PERP_MAX)
        right = (dy < -SIDE_MIN) & (-dy < gap_max) & (dx.abs() < PERP_MAX)
        front = (dx > SIDE_MIN) & (dx < gap_max) & (dy.abs() < PERP_MAX)
        back = (dx < -SIDE_MIN) & (-dx < gap_max) & (dy.abs() < PERP_MAX)
        return torch.stack([left, right, front, back], 1) & valid[:, None]


SIDES = ("Left", "Right", "Front", "Back")


def _make_predicates(noise: tuple[float, float] | None, noise_seed: int) -> tuple[Predicate, ...]:
    def view(s: ObjectCentricState) -> _DrawerPerception:
        return s.memo("cluttered_drawer.view", lambda: _DrawerPerception(s, noise, noise_seed))

    def per_obj(mask: Any) -> Any:
        return lambda s: mask(view(s))[None].expand(s.batch_size, -1)

    def blocking(k: int) -> Any:
        return lambda s: view(s).blocking[:, k]

    def clear(k: int) -> Any:
        return lambda s: ~view(s).blocking[:, k].any(1)

    def is_index(name: str) -> Any:
        def mask(s: ObjectCentricState) -> torch.Tensor:
            flags = [o.name == name for o in s.objects_of("obj")]
            return torch.tensor(flags, device=s.features["obj"].device)[None].expand(s.batch_size, -1)

        return mask

    preds = [
        Predicate("On", ("obj", "obj"), lambda s: view(s).on),
        Predicate("ReadyPick", ("robot", "obj"), lambda s: view(s).ready[:, None]),
        Predicate("NotReadyPick", ("robot", "obj"), lambda s: (view(s).movable & ~view(s).ready)[:, None]),
        Predicate("HandReadyPick", ("robot",), lambda s: view(s).hand_ready[:, None]),
        Predicate("Holding", ("robot", "obj"), lambda s: view(s).held[:, None]),
        Predicate("NotHolding", ("robot", "obj"), lambda s: ~view(s).held[:, None]),
        Predicate("GripperEmpty", ("robot",), lambda s: ~view(s).held.any(1, keepdim=True)),
        Predicate("IsTargetObject", ("obj",), per_obj(lambda v: v.target)),
        Predicate("NotIsTargetObject", ("obj",), per_obj(lambda v: ~v.target)),
        *(Predicate(f"Blocking{side}", ("obj", "obj"), blocking(k)) for k, side in enumerate(SIDES)),
        *(Predicate(f"{side}Clear", ("obj",), clear(k)) for k, side in enumerate(SIDES)),
        Predicate("IsMovable", ("obj",), per_obj(lambda v: v.movable)),
        Predicate("NotIsMovable", ("obj",), per_obj(lambda v: ~v.movable)),
        Predicate("IsTable", ("obj",), is_index(TABLE.name)),
        Predicate("IsDrawer", ("obj",), is_index(DRAWER.name)),
    ]
    return tuple(preds)


PREDICATES = _make_predicates(None, 0)


# ---- geometry helpers of the skills -------------------------------------------------------------------
def _rects_overlap(c1: np.ndarray, yaw1: float, half1: np.ndarray, c2: np.ndarray, yaw2: float,
                   half2: np.ndarray) -> bool:
    """Whether two rectangles in the plane overlap (separating-axis test)."""
    axes = [np.array([math.cos(a), math.sin(a)]) for a in (yaw1, yaw1 + math.pi / 2, yaw2, yaw2 + math.pi / 2)]
    a1, a2 = axes[:2], axes[2:]
    d = c2 - c1
    for axis in axes:
        r1 = sum(h * abs(axis @ u) for h, u in zip(half1, a1, strict=True))
        r2 = sum(h * abs(axis @ u) for h, u in zip(half2, a2, strict=True))
        if abs(d @ axis) >= r1 + r2:
            return False
    return True


def fingers_fit(sc: _Scene, i: int, yaw: float) -> bool:
    """Whether both open fingers of a top-down grasp of block ``i`` at ``yaw`` (tool x heading) stay clear
    of every other block (the check the reference's motion planner does with collision geometry)."""
    closing = np.array([math.sin(yaw), -math.cos(yaw)])  # tool y in the world
    mid = 0.5 * (FINGER_Y[0] + FINGER_Y[1])
    half = np.array([FINGER_HALF_X, 0.5 * (FINGER_Y[1] - FINGER_Y[0])])
    for sign in (-1.0, 1.0):
        finger = sc.pos[i, :2] + sign * mid * closing
        for k in range(2, len(sc.names)):
            if k == i or sc.held[k] or sc.top[k] < sc.pos[i, 2] - BLOCK_HALF:
                continue
            yaw_k = _block_yaw(sc.quat[k])
            if _rects_overlap(finger, yaw, half, sc.pos[k, :2], yaw_k, np.array([BLOCK_HALF, BLOCK_HALF])):
                return False
    return True


def grasp_yaw(sc: _Scene, i: int) -> float | None:
    """The grasp yaw for block ``i``: of its two grasp axes (nearer the current TCP yaw first), the first
    whose open fingers fit beside it; None when neither does."""
    for yaw in _quarter_turns(_block_yaw(sc.quat[i]), prefer=sc.ref[3]):
        if fingers_fit(sc, i, yaw):
            return yaw
    return None


def _grid(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    xs = np.arange(lo[0], hi[0] + 1e-9, SPOT_STEP)
    ys = np.arange(lo[1], hi[1] + 1e-9, SPOT_STEP)
    return np.stack(np.meshgrid(xs, ys, indexing="ij"), -1).reshape(-1, 2)


def free_spot(sc: _Scene, held: int, support: str, yaws: list[float]) -> np.ndarray | None:
    """The free spot nearest the held block on ``support`` ("table": the table top's front band;
    "drawer": the drawer's open part, away from T): at least ``SPOT_BLOCK_DIST`` from other blocks and
    where the hand, at one of ``yaws``, clears the blocks around it."""
    if support == "table":
        front = sc.pos[0, 0] - TOP_HALF[0]  # the table top's front edge
        lo = np.array([front + TABLE_SPOT_X[0], sc.pos[0, 1] - TABLE_SPOT_HALF_Y])
        hi = np.array([front + TABLE_SPOT_X[1], sc.pos[0, 1] + TABLE_SPOT_HALF_Y])
        grid = _grid(lo, hi)
        grid = grid[np.linalg.norm(grid - np.asarray(ROBOT_BASE[:2]), axis=1) <= TABLE_SPOT_MAX_RADIUS]
        surface_z = float(sc.pos[0, 2])
    else:
        centre = sc.pos[1, :2]
        lo = centre - DRAWER_INNER_HALF + SPOT_WALL_MARGIN
        front = sc.pos[0, 0] - TOP_HALF[0]  # the hand must stay in front of the table top's edge
        hi = np.minimum(centre + DRAWER_INNER_HALF - SPOT_WALL_MARGIN, [front - SPOT_TOP_MARGIN, np.inf])
        grid = _grid(lo, hi)
        grid = grid[np.linalg.norm(grid - sc.pos[TARGET_INDEX, :2], axis=1) >= SPOT_T_DIST]
        surface_z = float(sc.pos[1, 2])
    ok = np.ones(len(grid), dtype=bool)
    for k in range(2, len(sc.names)):
        if k != held:
            ok &= np.linalg.norm(grid - sc.pos[k, :2], axis=1) >= SPOT_BLOCK_DIST
    candidates = grid[ok]
    order = np.argsort(np.linalg.norm(candidates - sc.pos[held, :2], axis=1), kind="stable")
    tcp_z = surface_z + BLOCK_HALF + PLACE_GAP + (sc.tcp[2] - sc.pos[held, 2])
    for idx in order:
        if min(hand_conflict(sc, candidates[idx], y, tcp_z, {held}) for y in yaws) <= 0:
            return candidates[idx].copy()
    return None


def _tcp_yaw(sc: _Scene) -> float:
    return float(ik.tcp_yaw(torch.as_tensor(sc.tcp_rot)[None])[0])


# ---- skills -------------------------------------------------------------------------------------------
class ReachSkill(ArmSkill):
    """Reach: fingers open, up to a safe height, above the block (turned to a grasp axis whose fingers
    fit), straight down until the TCP is just above the block centre. Holds still if no axis fits."""

    def reset(self, operator: GroundOperator, state: ObjectCentricState) -> None:
        self.objects = operator.objects
        self.block = operator.objects[1]
        self._set_phase("approach")
        sc = _Scene(state)
        self.yaw = grasp_yaw(sc, sc.index(self.block))

    def act(self, state: ObjectCentricState) -> np.ndarray:
        sc = _Scene(state)
        self.phase_steps += 1
        if self.yaw is None:
            return self._move(sc, sc.ref[2], None, 1.0)  # no collision-free grasp: the planner fails here
        bpos = sc.pos[sc.index(self.block)]
        if self.phase == "approach" and sc.width < OPEN_WIDTH and self.phase_steps <= OPEN_WAIT:
            return self._move(sc, sc.ref[2], None, 1.0)
        if self.phase == "approach":
            action = self._go_above(sc, bpos[:2], self.yaw, 1.0, skip=set())
            if action is not None:
                return action
            self._set_phase("descend")
        return self._move(sc, bpos + np.array([0.0, 0.0, REACH_DZ]), self.yaw, 1.0)


class GraspSkill(ArmSkill):
    """Grasp* (from a Reach pose): straight down to the block centre at the nearer grasp axis, close,
    lift. Ends (by the caller) once the block has left the drawer floor."""

    def reset(self, operator: GroundOperator, state: ObjectCentricState) -> None:
        self.objects = operator.objects
        self.block = operator.objects[1]
        self._set_phase("descend")
        sc = _Scene(state)
        self.yaw = _quarter_turns(_block_yaw(sc.quat[sc.index(self.block)]), prefer=_tcp_yaw(sc))[0]
        self.grasp_at: np.ndarray | None = None

    def act(self, state: ObjectCentricState) -> np.ndarray:
        sc = _Scene(state)
        self.phase_steps += 1
        i = sc.index(self.block)
        if self.phase == "descend":
            goal = sc.pos[i] + np.array([0.0, 0.0, GRASP_DZ])
            yaw_err = abs(_wrap(_tcp_yaw(sc) - self.yaw))
            if self._arrived(sc, goal, POS_TOL) and yaw_err < YAW_TOL:
                self.grasp_at = goal
                self._set_phase("close")
            else:
                return self._move(sc, goal, self.yaw, 1.0, vmax=0.02)
        assert self.grasp_at is not None
        if self.phase == "close":
            if self.phase_steps > CLOSE_STEPS and sc.held[i]:
                self._set_phase("lift")
            else:
                return self._move(sc, self.grasp_at, self.yaw, -1.0)
        return self._move(sc, self.grasp_at + np.array([0.0, 0.0, LIFT_DZ]), None, -1.0, vmax=0.02)


class PlaceSkill(ArmSkill):
    """PlaceTarget (the table top's front band) and Place<Side>Object (back into the drawer, away from
    T): up, across, down until the block almost touches the surface, release, rise."""

    def __init__(self, operator_name: str, support: str) -> None:
        super().__init__(operator_name)
        self.support = support

    def reset(self, operator: GroundOperator, state: ObjectCentricState) -> None:
        self.objects = operator.objects
        self.block = operator.objects[1]
        self._set_phase("approach")
        sc = _Scene(state)
        i = sc.index(self.block)
        yaws = _quarter_turns(_tcp_yaw(sc))
        self.spot = free_spot(sc, i, self.support, yaws)
        surface = 0 if self.support == "table" else 1
        self.surface_z = float(sc.pos[surface, 2])
        self.yaw = yaws[0]
        if self.spot is not None:
            tcp_z = self.surface_z + BLOCK_HALF + PLACE_GAP + (sc.tcp[2] - sc.pos[i, 2])
            self.yaw = best_yaw(sc, self.spot, tcp_z, yaws, {i})
        self.release_at: np.ndarray | None = None

    def act(self, state: ObjectCentricState) -> np.ndarray:
        sc = _Scene(state)
        self.phase_steps += 1
        i = sc.index(self.block)
        if self.spot is None:
            return self._move(sc, sc.ref[2], None, -1.0)  # no free spot: hold still (the edge times out)
        if self.phase in ("approach", "descend"):
            offset = sc.pos[i] - sc.tcp  # where the block hangs relative to the TCP
            if self.phase == "approach":
                action = self._go_above(sc, self.spot - offset[:2], self.yaw, -1.0, skip={i})
                if action is not None:
                    return action
                self._set_phase("descend")
            bottom = float(sc.bottom[i])
            goal = np.array([*(self.spot - offset[:2]), self.surface_z + PLACE_GAP + BLOCK_HALF - offset[2]])
            if bottom - self.surface_z < PLACE_GAP + 0.002 and self._arrived(sc, goal, POS_TOL):
                self.release_at = sc.tcp.copy()
                self._set_phase("release")
            else:
                return self._move(sc, goal, self.yaw, -1.0)
        assert self.release_at is not None
        if self.phase == "release":
            if sc.width < OPEN_WIDTH and self.phase_steps <= OPEN_WAIT:
                return self._move(sc, self.release_at, None, 1.0)
            self._set_phase("retreat")
        return self._move(sc, self.release_at + np.array([0.0, 0.0, RETREAT_DZ]), None, 1.0)


SKILLS = {
    "Reach": lambda: ReachSkill("Reach"),
    **{name: (lambda n=name: GraspSkill(n))
       for name in ("GraspFrontBack", "GraspLeftRight", "GraspFullClear", "GraspNonTarget")},
    "PlaceTarget": lambda: PlaceSkill("PlaceTarget", "table"),
    **{f"Place{side}Object": (lambda n=f"Place{side}Object": PlaceSkill(n, "drawer")) for side in SIDES},
}


# ---- the system -----------------------------------------------------------------------------------------
def _check_noise(low: float | None, high: float | None) -> tuple[float, float] | None:
    if low is None and high is None:
        return None
    ok = all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in (low, high))
    if not ok or not (VALID_NOISE[0] <= float(low) <= float(high) <= VALID_NOISE[1]):  # type: ignore[arg-type]
        raise ValueError(f"noise_low and noise_high must satisfy {VALID_NOISE[0]} <= noise_low <= noise_high <= "
                         f"{VALID_NOISE[1]}, got noise_low={low!r}, noise_high={high!r}")
    return float(low), float(high)  # type: ignore[arg-type]


class ClutteredDrawerSystem(PandaTaskSystem):
    """Cluttered Drawer: env factory, predicates, operators, skills and goal. ``env_kwargs`` go to
    :class:`~slap_bench.tasks.cluttered_drawer.env.ClutteredDrawerEnv` (``num_clutter``, ``drawer_open``,
    ``cabinet_y``); ``noise_low=c1``, ``noise_high=c2`` (both or neither) and ``noise_seed`` give the noisy
    Blocking predicates (scalar kwargs, so that results files record them as the split does)."""

    name = "cluttered_drawer"
    env_cls = ClutteredDrawerEnv
    features = FEATURES
    skills = SKILLS
    max_episode_steps = MAX_EPISODE_STEPS

    def __init__(self, sim_backend: str = "physx_cpu", noise_low: float | None = None,
                 noise_high: float | None = None, noise_seed: int = 0, **env_kwargs: Any) -> None:
        blocking_noise = _check_noise(noise_low, noise_high)
        predicates = PREDICATES if blocking_noise is None else _make_predicates(blocking_noise, int(noise_seed))
        super().__init__(sim_backend, DOMAIN_FILE, predicates, env_kwargs)
        # recorded with results (and hashed with the split): the env's kwargs plus the noise settings
        if blocking_noise is not None:
            self.env_kwargs.update(noise_low=noise_low, noise_high=noise_high)
        if noise_seed != 0:
            self.env_kwargs["noise_seed"] = int(noise_seed)
        self.blocking_noise = blocking_noise
        self.replan_every_step = blocking_noise is not None
        self.noise_seed = int(noise_seed)
        self._objects = (ROBOT, TABLE, DRAWER, *(Object(n, "obj") for n in self.block_names))

    def _read_probe(self, probe: ClutteredDrawerEnv) -> None:
        self.block_names = list(probe.block_names)

    def state_from_array(self, states: Any) -> ObjectCentricState:
        """Object-centric view of flat state vectors ``(B, state_dim)`` (numpy or torch)."""
        states = self.flat_states(states)
        view = parse_state(states, len(self.block_names))
        batch, dt, dev = states.shape[0], states.dtype, states.device
        holding = view.held.any(dim=1, keepdim=True).to(dt)
        robot = torch.cat([view.qpos[:, :7], view.gripper_width[:, None], view.target_qpos, view.tcp_pos,
                           holding, 1.0 - 2.0 * holding], dim=1)[:, None, :]
        ident = torch.tensor([1.0, 0.0, 0.0, 0.0], dtype=dt, device=dev).expand(batch, 4)
        zeros3 = torch.zeros(batch, 3, dtype=dt, device=dev)
        drawer_vel = torch.stack([-view.drawer_qvel, zeros3[:, 0], zeros3[:, 0]], 1)
        table = torch.cat([view.cabinet_pos, ident, zeros3, zeros3, zeros3[:, :1]], 1)
        drawer = torch.cat([view.drawer_pos, ident, drawer_vel, zeros3, zeros3[:, :1]], 1)
        blocks = torch.cat([view.pos, view.quat, view.linvel, view.angvel, view.held[..., None].to(dt)], 2)
        obj = torch.cat([table[:, None], drawer[:, None], blocks], 1)
        assert obj.shape == (batch, len(self._objects) - 1, len(OBJ_FEATURES))
        return ObjectCentricState(self._objects, {"robot": robot, "obj": obj}, FEATURES)

    def goal(self) -> AbstractState:
        return frozenset({GroundAtom("On", (Object("T", "obj"), TABLE)), GroundAtom("GripperEmpty", (ROBOT,))})


__all__ = [
    "ClutteredDrawerSystem",
    "PREDICATES",
    "SKILLS",
    "ROBOT",
    "TABLE",
    "DRAWER",
    "fingers_fit",
    "free_spot",
    "grasp_yaw",
]
