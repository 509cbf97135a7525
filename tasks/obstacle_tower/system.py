"""The TAMP system of Obstacle Tower: objects, batched torch predicates, the six PDDL operators and
closed-loop IK skills that drive the task's one action space.

Objects and features (``perceive`` reads them off the flat state vector; torch tensors, batched):

- ``robot`` (1): ``q0..q6`` arm joints, ``gripper`` finger gap (m), ``tq0..tq6`` the arm controller's
  joint target, ``tcp_x, tcp_y, tcp_z`` (forward kinematics, world frame), ``holding`` (0/1) and
  ``grip``, the gripper command that keeps the hold state (-1 closed while holding, +1 open otherwise;
  used by shortcut policies that do not learn the gripper).
- ``obj`` (table, target, T, obstacles bottom to top, distractors): ``x, y, z`` centre, ``qw, qx, qy,
  qz``, linear and angular velocity ``vx..wz`` and ``held`` (0/1). The table and the pad never move.

One object type for surfaces and blocks, as in the SLAP reference, so that ``On`` relates any two of
them; ``IsMovable`` and ``IsTarget`` tell them apart in the operators.

Skills are waypoint followers in Cartesian space: each step moves a commanded TCP pose (top-down, with
a yaw) a bounded distance towards the phase's waypoint, converts it with one damped-least-squares IK
step from the controller's joint target, and outputs the joint delta (clipped to the action bound).
Waypoints go straight up to a safe height above the blocks under the path, straight across, and
straight down. Everything is a deterministic function of the perceived state; no wall-clock bound.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import torch

from slap_bench.abstractions.operators import GroundOperator
from slap_bench.abstractions.predicates import Predicate
from slap_bench.abstractions.skills import Skill
from slap_bench.abstractions.structs import AbstractState, GroundAtom, Object, ObjectCentricState
from slap_bench.tasks.obstacle_tower.env import (
    BLOCK_HALF,
    BLOCK_X_RANGE,
    BLOCK_Y_RANGE,
    MAX_EPISODE_STEPS,
    MAX_JOINT_DELTA,
    PAD_HALF,
    PAD_TOP,
    ROBOT_BASE,
    ObstacleTowerEnv,
    _footprints,
    object_half_extents,
    on_relation,
    parse_state,
    quat_to_matrix,
)
from slap_bench.tasks.panda import ik
from slap_bench.tasks.panda.system import PandaTaskSystem, hold_action

DOMAIN_FILE = Path(__file__).with_name("domain.pddl")

ROBOT = Object("robot", "robot")
TABLE = Object("table", "obj")
TARGET = Object("target", "obj")

ROBOT_FEATURES = (
    *(f"q{i}" for i in range(7)),
    "gripper",
    *(f"tq{i}" for i in range(7)),
    "tcp_x",
    "tcp_y",
    "tcp_z",
    "holding",
    "grip",
)
OBJ_FEATURES = ("x", "y", "z", "qw", "qx", "qy", "qz", "vx", "vy", "vz", "wx", "wy", "wz", "held")
FEATURES = {"robot": ROBOT_FEATURES, "obj": OBJ_FEATURES}

# ---- skill parameters ---------------------------------------------------------------------------------
V_TRAVEL = 0.04  # m per step of the commanded TCP in free motion (the joint bound may slow it further)
V_FINE = 0.006  # minimum commanded speed close to a waypoint
SLOWDOWN = 0.5  # commanded speed = clip(SLOWDOWN * distance, V_FINE, V_TRAVEL)
YAW_RATE = 0.15  # rad per step
YAW_TOL = 0.1  # measured TCP yaw within this of the grasp yaw before closing
POS_TOL = 0.003  # measured TCP within this of a waypoint counts as arrived
MIN_TRAVEL_Z = 0.09  # TCP height never lower than this while moving across
CLEAR_EMPTY = 0.035  # TCP clearance above block tops while moving across with an empty gripper
CLEAR_HOLDING = 0.06  # ... and while holding a block (it hangs 2.5 cm below the TCP)
CORRIDOR = 0.1  # blocks whose centre is this close to the straight xy path count for the safe height
GRASP_DZ = 0.0  # TCP height relative to the block centre when grasping
CLOSE_STEPS = 4  # steps with the gripper closing before lifting
LIFT_DZ = 0.05  # lift above the grasp height (Pick ends once the block leaves its support by 5 mm)
PLACE_GAP = 0.002  # lower a held block until its bottom is this far above the support
RETRY_STEPS = 6  # a grasp not detected this long after closing is retried (open, re-approach)
OPEN_WIDTH = 0.064  # finger gap that counts as open
OPEN_WAIT = 6  # at most this many steps waiting for the fingers to open before moving off
FREE_SPOT_STEP = 0.03  # grid of candidate table spots
FREE_SPOT_BLOCK_DIST = 0.1  # min centre distance of a table spot from other blocks
FREE_SPOT_PAD_DIST = 0.12  # min centre distance of a table spot from the pad centre
HAND_HALF = (0.032, 0.104)  # Panda hand footprint half sizes along the TCP x and y (closing) axes
HAND_ABOVE_TCP = 0.037  # the hand's underside is this far above the TCP (fingers reach 1 cm below it)
HAND_MARGIN = 0.008
FREE_SPOT_MIN_RADIUS = 0.38  # spots at least this far from the robot base (comfortable top-down reach)
FREE_SPOT_MAX_RADIUS = 0.68


# ---- perception and predicates ------------------------------------------------------------------------
def _view(s: ObjectCentricState) -> dict[str, torch.Tensor]:
    """Shared tensors of a state: On (B, n, n), held (B, n); computed once per state."""

    def compute() -> dict[str, torch.Tensor]:
        obj = s.features["obj"]
        pos, quat, vel = obj[..., 0:3], obj[..., 3:7], obj[..., 7:10]
        n = pos.shape[1]
        movable = torch.tensor([False, False] + [True] * (n - 2), device=pos.device)
        on, _ = on_relation(pos, quat, vel, object_half_extents(pos), movable)
        return {"on": on, "held": obj[..., 13] > 0.5, "movable": movable}

    return s.memo("obstacle_tower.view", compute)


def _on(s: ObjectCentricState) -> torch.Tensor:
    return _view(s)["on"]


def _nothing_on(s: ObjectCentricState) -> torch.Tensor:
    return ~_view(s)["on"].any(dim=1)


def _holding(s: ObjectCentricState) -> torch.Tensor:
    return _view(s)["held"][:, None, :]


def _not_holding(s: ObjectCentricState) -> torch.Tensor:
    return ~_holding(s)


def _gripper_empty(s: ObjectCentricState) -> torch.Tensor:
    return ~_view(s)["held"].any(dim=1, keepdim=True)


def _is_movable(s: ObjectCentricState) -> torch.Tensor:
    return _view(s)["movable"][None].expand(s.batch_size, -1)


def _not_is_movable(s: ObjectCentricState) -> torch.Tensor:
    return ~_is_movable(s)


def _is_target(s: ObjectCentricState) -> torch.Tensor:
    n = s.features["obj"].shape[1]
    mask = torch.zeros(n, dtype=torch.bool, device=s.features["obj"].device)
    mask[1] = True  # objects of type obj are ordered (table, target, blocks...)
    return mask[None].expand(s.batch_size, -1)


def _not_is_target(s: ObjectCentricState) -> torch.Tensor:
    return ~_is_target(s)


PREDICATES = (
    Predicate("On", ("obj", "obj"), _on),
    Predicate("NothingOn", ("obj",), _nothing_on),
    Predicate("Holding", ("robot", "obj"), _holding),
    Predicate("NotHolding", ("robot", "obj"), _not_holding),
    Predicate("GripperEmpty", ("robot",), _gripper_empty),
    Predicate("IsMovable", ("obj",), _is_movable),
    Predicate("NotIsMovable", ("obj",), _not_is_movable),
    Predicate("IsTarget", ("obj",), _is_target),
    Predicate("NotIsTarget", ("obj",), _not_is_target),
)


# ---- skills -------------------------------------------------------------------------------------------
def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


def _block_yaw(quat: np.ndarray) -> float:
    """Yaw of a (roughly upright) cube, folded to [-pi/4, pi/4] (cubes are 90-degree symmetric)."""
    rot = quat_to_matrix(torch.as_tensor(quat, dtype=torch.float64)[None])[0].numpy()
    axis = np.argmin(np.abs(rot[2, :2]))  # the more horizontal of the body x / y axes
    yaw = math.atan2(rot[1, axis], rot[0, axis])
    return (yaw + math.pi / 4) % (math.pi / 2) - math.pi / 4


def hand_conflict(sc: _Scene, xy: np.ndarray, yaw: float, tcp_z: float, skip: set[int]) -> float:
    """How far (m) the highest block under the hand's footprint reaches above the hand's underside, for
    a top-down TCP at ``(xy, tcp_z)`` with ``yaw``; <= 0 means the hand clears every block."""
    ax = np.array([math.cos(yaw), math.sin(yaw)])  # tool x in the world
    ay = np.array([math.sin(yaw), -math.cos(yaw)])  # tool y (closing axis)
    worst = -1.0
    for k in range(2, len(sc.names)):
        if k in skip or sc.held[k]:
            continue
        d = sc.pos[k, :2] - xy
        if abs(d @ ax) < HAND_HALF[0] + BLOCK_HALF * math.sqrt(2) and abs(d @ ay) < HAND_HALF[1] + BLOCK_HALF * math.sqrt(2):
            worst = max(worst, float(sc.top[k]) - (tcp_z + HAND_ABOVE_TCP - HAND_MARGIN))
    return worst


def best_yaw(sc: _Scene, xy: np.ndarray, tcp_z: float, yaws: list[float], skip: set[int]) -> float:
    """The first of ``yaws`` whose hand footprint clears the blocks around ``xy``, else the least bad."""
    conflicts = [hand_conflict(sc, xy, y, tcp_z, skip) for y in yaws]
    for yaw, c in zip(yaws, conflicts, strict=True):
        if c <= 0:
            return yaw
    return yaws[int(np.argmin(conflicts))]


def _quarter_turns(yaw: float, prefer: float | None = None) -> list[float]:
    """``yaw`` and the quarter turn towards zero (both keep the wrist well inside its range), the one
    nearer ``prefer`` (the current TCP yaw: less turning) first."""
    turns = [yaw, yaw - math.pi / 2 if yaw > 0 else yaw + math.pi / 2]
    if prefer is not None and abs(_wrap(turns[1] - prefer)) < abs(_wrap(turns[0] - prefer)):
        turns.reverse()
    return turns


class _Scene:
    """Env 0 of a perceived state as float64 numpy (what the skills read)."""

    def __init__(self, state: ObjectCentricState) -> None:
        robot = state.features["robot"][0].detach().cpu().double().numpy()[0]
        self.q = robot[0:7]
        self.width = float(robot[7])
        self.target_q = robot[8:15]
        self.tcp = robot[15:18]
        self.holding = bool(robot[18] > 0.5)
        obj = state.features["obj"][0].detach().cpu().double()
        self.names = [o.name for o in state.objects_of("obj")]
        self.pos = obj[:, 0:3].numpy()
        self.quat = obj[:, 3:7].numpy()
        self.held = obj[:, 13].numpy() > 0.5
        vertical, _, _ = _footprints(quat_to_matrix(obj[None, :, 3:7]), object_half_extents(obj[None, :, 0:3]))
        self.top = (obj[:, 2] + vertical[0]).numpy()
        self.bottom = (obj[:, 2] - vertical[0]).numpy()

    def index(self, obj: Object) -> int:
        return self.names.index(obj.name)

    @property
    def tcp_rot(self) -> np.ndarray:
        """Measured TCP orientation (3, 3) (forward kinematics of the measured joints)."""
        if not hasattr(self, "_tcp_rot"):
            q = torch.as_tensor(self.q, dtype=torch.float64)[None]
            self._tcp_rot = ik.forward_kinematics(q)[1][0].numpy()
        return self._tcp_rot

    @property
    def ref(self) -> tuple[torch.Tensor, tuple[torch.Tensor, ...], np.ndarray, float]:
        """The controller target: joints (1, 7), its forward kinematics, TCP position (world) and yaw."""
        if not hasattr(self, "_ref"):
            q_t = torch.as_tensor(self.target_q, dtype=torch.float64)[None]
            fk = ik.forward_kinematics(q_t)
            pos = fk[0][0].numpy() + np.asarray(ROBOT_BASE)
            self._ref = (q_t, fk, pos, float(ik.tcp_yaw(fk[1])[0]))
        return self._ref


class ArmSkill(Skill):
    """Shared Cartesian motion: bounded steps of a commanded top-down TCP pose through DLS IK."""

    def __init__(self, operator_name: str) -> None:
        self.operator_name = operator_name
        self.phase = "approach"
        self.phase_steps = 0
        self.objects: tuple[Object, ...] = ()

    def _set_phase(self, phase: str) -> None:
        if phase != self.phase:
            self.phase, self.phase_steps = phase, 0

    # -- motion primitives
    @staticmethod
    def _travel_height(sc: _Scene, start_xy: np.ndarray, goal_xy: np.ndarray, skip: set[int]) -> float:
        seg = goal_xy - start_xy
        length2 = float(seg @ seg)
        best = MIN_TRAVEL_Z
        clear = CLEAR_HOLDING if sc.holding else CLEAR_EMPTY
        for i in range(2, len(sc.names)):
            if i in skip or sc.held[i]:
                continue
            p = sc.pos[i, :2]
            t = 0.0 if length2 < 1e-12 else float(np.clip((p - start_xy) @ seg / length2, 0.0, 1.0))
            if np.linalg.norm(start_xy + t * seg - p) < CORRIDOR:
                best = max(best, float(sc.top[i]) + clear)
        return best

    @staticmethod
    def _move(sc: _Scene, goal: np.ndarray, goal_yaw: float | None, grip: float, vmax: float = V_TRAVEL) -> np.ndarray:
        """One action moving the commanded TCP (the controller target's FK) towards ``goal`` (world)."""
        base = np.asarray(ROBOT_BASE)
        q_t, fk, ref, ref_yaw = sc.ref
        delta = goal - ref
        dist = float(np.linalg.norm(delta))
        speed = float(np.clip(SLOWDOWN * dist, V_FINE, vmax))
        cmd = goal if dist <= speed else ref + delta * (speed / dist)
        yaw = ref_yaw if goal_yaw is None else ref_yaw + float(np.clip(_wrap(goal_yaw - ref_yaw), -YAW_RATE, YAW_RATE))
        rot = ik.top_down_rotation(torch.tensor([yaw], dtype=torch.float64))
        dq, _, _ = ik.dls_step(q_t, torch.as_tensor(cmd - base, dtype=torch.float64)[None], rot, fk=fk)
        dq = dq[0].numpy()
        peak = float(np.abs(dq).max())
        if peak > MAX_JOINT_DELTA:
            dq = dq * (MAX_JOINT_DELTA / peak)
        action = np.empty(8, dtype=np.float32)
        action[:7] = np.clip(dq / MAX_JOINT_DELTA, -1.0, 1.0)
        action[7] = grip
        return action

    @staticmethod
    def _arrived(sc: _Scene, goal: np.ndarray, tol: float = POS_TOL) -> bool:
        ref = sc.ref[2]
        return bool(np.linalg.norm(sc.tcp - goal) < tol and np.linalg.norm(ref - goal) < tol)

    def _go_above(self, sc: _Scene, goal_xy: np.ndarray, yaw: float | None, grip: float, skip: set[int]) -> np.ndarray | None:
        """Rise to a safe height, then move straight to above ``goal_xy``; None once above it."""
        z_safe = self._travel_height(sc, sc.tcp[:2], goal_xy, skip)
        above = np.array([goal_xy[0], goal_xy[1], max(z_safe, min(sc.tcp[2], z_safe + 0.1))])
        if np.linalg.norm(sc.tcp[:2] - goal_xy) <= 0.01 and sc.tcp[2] >= above[2] - 0.04:
            return None
        if sc.tcp[2] < z_safe - 0.01 and np.linalg.norm(sc.tcp[:2] - goal_xy) > 0.01:
            return self._move(sc, np.array([sc.tcp[0], sc.tcp[1], z_safe + 0.005]), yaw, grip)
        return self._move(sc, above, yaw, grip)


class PickSkill(ArmSkill):
    """Pick / PickFromTarget / Unstack: above the block, straight down with the gripper open (aligned to
    the block's yaw), close, lift. Ends (by the caller) once the block has left its support."""

    def reset(self, operator: GroundOperator, state: ObjectCentricState) -> None:
        self.objects = operator.objects
        self.block = operator.objects[1]
        self._set_phase("approach")
        self.grasp_at: np.ndarray | None = None
        self.yaw: float | None = None

    def act(self, state: ObjectCentricState) -> np.ndarray:
        sc = _Scene(state)
        self.phase_steps += 1
        i = sc.index(self.block)
        bpos = sc.pos[i]
        if self.phase in ("approach", "descend") or self.yaw is None:
            # of the cube's two grasp axes, one whose hand footprint clears neighbouring stacks
            turns = _quarter_turns(_block_yaw(sc.quat[i]), prefer=sc.ref[3])
            self.yaw = best_yaw(sc, bpos[:2], bpos[2] + GRASP_DZ, turns, {i})
        yaw = self.yaw
        if self.phase == "approach" and sc.width < OPEN_WIDTH and self.phase_steps <= OPEN_WAIT:
            # fingers still opening from a release: moving now would drag the block just let go
            return self._move(sc, sc.ref[2], None, 1.0)
        if self.phase == "approach":
            action = self._go_above(sc, bpos[:2], yaw, 1.0, skip=set())
            if action is not None:
                return action
            self._set_phase("descend")
        if self.phase == "descend":
            goal = np.array([bpos[0], bpos[1], bpos[2] + GRASP_DZ])
            yaw_err = abs(_wrap(float(ik.tcp_yaw(torch.as_tensor(sc.tcp_rot)[None])[0]) - yaw))
            if self._arrived(sc, goal) and sc.width > 0.07 and yaw_err < YAW_TOL:
                self.grasp_at = goal
                self._set_phase("close")
            else:
                return self._move(sc, goal, yaw, 1.0)
        if self.phase == "close":
            assert self.grasp_at is not None
            if self.phase_steps > CLOSE_STEPS and sc.held[i]:
                self._set_phase("lift")
            elif self.phase_steps > CLOSE_STEPS + RETRY_STEPS:
                self._set_phase("reopen")
            else:
                return self._move(sc, self.grasp_at, yaw, -1.0)
        if self.phase == "reopen":
            if sc.width > 0.075:
                self._set_phase("approach")
                return self._move(sc, sc.tcp + np.array([0.0, 0.0, 0.03]), yaw, 1.0)
            return self._move(sc, sc.tcp, None, 1.0)
        assert self.grasp_at is not None
        return self._move(sc, self.grasp_at + np.array([0.0, 0.0, LIFT_DZ]), None, -1.0, vmax=0.02)


class PlaceSkill(ArmSkill):
    """Place (a free table spot nearest the block), PlaceInTarget (the pad centre) and Stack (on a block):
    to a safe height, across, straight down until the block almost touches the support, release."""

    def reset(self, operator: GroundOperator, state: ObjectCentricState) -> None:
        self.objects = operator.objects
        self.block, self.support = operator.objects[1], operator.objects[2]
        self._set_phase("approach")
        self.last_tcp_z: float | None = None
        sc = _Scene(state)
        self.spot: np.ndarray | None
        i = sc.index(self.block)
        yaws = _quarter_turns(float(ik.tcp_yaw(torch.as_tensor(sc.tcp_rot)[None])[0]))
        if self.support == TABLE:
            self.spot = free_table_spot(sc, i, yaws)
            xy, support_top = self.spot, 0.0
        else:
            self.spot = None  # the pad centre or the supporting block's current centre, read every step
            j = sc.index(self.support)
            xy, support_top = sc.pos[j, :2], float(sc.top[j])
        # the hand turns (with the block) to a yaw whose footprint clears the blocks around the goal
        tcp_z = support_top + PLACE_GAP + (sc.pos[i, 2] - sc.bottom[i]) - (sc.pos[i, 2] - sc.tcp[2])
        self.yaw = yaws[0] if xy is None else best_yaw(sc, xy, tcp_z, yaws, {i, sc.index(self.support)})

    def act(self, state: ObjectCentricState) -> np.ndarray:
        sc = _Scene(state)
        self.phase_steps += 1
        i, j = sc.index(self.block), sc.index(self.support)
        if self.support == TABLE and self.spot is None:
            return self._move(sc, sc.tcp, None, -1.0)  # no free spot: hold still (the edge times out)
        spot = self.spot if self.spot is not None else sc.pos[j, :2]
        offset = sc.pos[i] - sc.tcp  # where the block hangs relative to the TCP
        support_top = 0.0 if self.support == TABLE else float(sc.top[j])
        if self.phase == "approach":
            action = self._go_above(sc, spot - offset[:2], self.yaw, -1.0, skip={i})
            if action is not None:
                return action
            self._set_phase("descend")
        if self.phase == "descend":
            goal_z = support_top + PLACE_GAP + (sc.pos[i, 2] - sc.bottom[i]) - offset[2]
            goal = np.array([spot[0] - offset[0], spot[1] - offset[1], goal_z])
            low_enough = sc.bottom[i] - support_top < PLACE_GAP + 0.002
            # A heavy block can slip down in the fingers and land before the hand arrives (the goal then
            # keeps moving down with the hand, and table friction holds the hand a few mm off in x-y), so
            # also release once the hand stalls within 1 cm of the spot.
            stalled = (self.last_tcp_z is not None and abs(sc.tcp[2] - self.last_tcp_z) < 1e-4
                       and bool(np.linalg.norm(sc.tcp[:2] - goal[:2]) < 0.01))
            self.last_tcp_z = float(sc.tcp[2])
            if low_enough and (self._arrived(sc, goal, 0.004) or stalled):
                self._set_phase("release")
                self.release_at = sc.tcp.copy()
            else:
                return self._move(sc, goal, self.yaw, -1.0)
        return self._move(sc, self.release_at, None, 1.0)


def free_table_spot(sc: _Scene, held: int, yaws: list[float] | None = None) -> np.ndarray | None:
    """The reachable table spot nearest the held block whose centre is at least ``FREE_SPOT_BLOCK_DIST``
    from every other block and ``FREE_SPOT_PAD_DIST`` from the pad (grid of ``FREE_SPOT_STEP``), and
    where the hand, at one of ``yaws``, clears the blocks around it (stacks next to the spot)."""
    xs = np.arange(BLOCK_X_RANGE[0], BLOCK_X_RANGE[1] + 1e-9, FREE_SPOT_STEP)
    ys = np.arange(BLOCK_Y_RANGE[0], BLOCK_Y_RANGE[1] + 1e-9, FREE_SPOT_STEP)
    grid = np.stack(np.meshgrid(xs, ys, indexing="ij"), -1).reshape(-1, 2)
    radius = np.linalg.norm(grid - np.asarray(ROBOT_BASE[:2]), axis=1)
    ok = (radius >= FREE_SPOT_MIN_RADIUS) & (radius <= FREE_SPOT_MAX_RADIUS)
    ok &= np.linalg.norm(grid - sc.pos[1, :2], axis=1) >= FREE_SPOT_PAD_DIST
    for k in range(2, len(sc.names)):
        if k != held:
            ok &= np.linalg.norm(grid - sc.pos[k, :2], axis=1) >= FREE_SPOT_BLOCK_DIST
    if not ok.any():
        return None
    candidates = grid[ok]
    order = np.argsort(np.linalg.norm(candidates - sc.pos[held, :2], axis=1), kind="stable")
    tcp_z = BLOCK_HALF + PLACE_GAP + (sc.tcp[2] - sc.pos[held, 2])
    for idx in order:  # nearest first; the first spot the hand can reach without touching a stack
        spot = candidates[idx]
        if yaws is None or min(hand_conflict(sc, spot, y, tcp_z, {held}) for y in yaws) <= 0:
            return spot.copy()
    return None


SKILLS = {
    "Pick": lambda: PickSkill("Pick"),
    "PickFromTarget": lambda: PickSkill("PickFromTarget"),
    "Unstack": lambda: PickSkill("Unstack"),
    "Place": lambda: PlaceSkill("Place"),
    "PlaceInTarget": lambda: PlaceSkill("PlaceInTarget"),
    "Stack": lambda: PlaceSkill("Stack"),
}


# ---- the system -----------------------------------------------------------------------------------------
class ObstacleTowerSystem(PandaTaskSystem):
    """Obstacle Tower: env factory, predicates, operators, skills and goal. ``env_kwargs`` go to
    :class:`~slap_bench.tasks.obstacle_tower.env.ObstacleTowerEnv` (``num_obstacles``,
    ``num_distractors``, ``block_mass``, ``block_friction``)."""

    name = "obstacle_tower"
    env_cls = ObstacleTowerEnv
    features = FEATURES
    skills = SKILLS
    max_episode_steps = MAX_EPISODE_STEPS

    def __init__(self, sim_backend: str = "physx_cpu", **env_kwargs: Any) -> None:
        super().__init__(sim_backend, DOMAIN_FILE, PREDICATES, env_kwargs)
        self._objects = (ROBOT, TABLE, TARGET, *(Object(n, "obj") for n in self.block_names))

    def _read_probe(self, probe: ObstacleTowerEnv) -> None:
        self.block_names = list(probe.block_names)

    def state_from_array(self, states: Any) -> ObjectCentricState:
        """Object-centric view of flat state vectors ``(B, state_dim)`` (numpy or torch)."""
        states = self.flat_states(states)
        view = parse_state(states, len(self.block_names))
        batch = states.shape[0]
        holding = view.held.any(dim=1, keepdim=True).to(states.dtype)
        robot = torch.cat(
            [
                view.qpos[:, :7],
                view.gripper_width[:, None],
                view.target_qpos,
                view.tcp_pos,
                holding,
                1.0 - 2.0 * holding,
            ],
            dim=1,
        )[:, None, :]
        obj = torch.cat([view.pos, view.quat, view.linvel, view.angvel, view.held[..., None].to(states.dtype)], dim=2)
        assert obj.shape == (batch, len(self._objects) - 1, len(OBJ_FEATURES))
        return ObjectCentricState(self._objects, {"robot": robot, "obj": obj}, FEATURES)

    def goal(self) -> AbstractState:
        t = Object("T", "obj")
        return frozenset({GroundAtom("On", (t, TARGET)), GroundAtom("GripperEmpty", (ROBOT,))})


__all__ = [
    "ObstacleTowerSystem",
    "PREDICATES",
    "SKILLS",
    "ROBOT",
    "TABLE",
    "TARGET",
    "FEATURES",
    "free_table_spot",
    "hand_conflict",
    "hold_action",
    "PAD_HALF",
    "PAD_TOP",
    "BLOCK_HALF",
]
