"""The TAMP system of Cleanup Table: objects, batched torch predicates, the four PDDL operators (Reach,
Grasp, Lift, Drop) and closed-loop IK skills that drive the Obstacle Tower's action space.

Objects and features (``perceive`` reads them off the flat state vector; torch tensors, batched):

- ``robot`` (1): the Obstacle Tower's robot features (joints, finger gap, controller target, TCP, holding,
  grip command that keeps the hold state).
- ``obj`` (table, bin, the toys by mesh name, wiper): ``x, y, z`` origin (= grasp point), ``qw..qz``,
  ``vx..wz``, ``held`` (0/1), ``bottom`` and ``top`` (lowest / highest point of the collision parts).
  The table and the bin never move.

Skills reuse the tower's Cartesian waypoint follower (:class:`ArmSkill`: bounded steps of a commanded
top-down TCP through one damped-least-squares IK step, travel at a safe height above the objects):
Reach hovers the open hand above the grasp point, Grasp descends, closes and lifts 5 cm, Lift raises the
held object until it is 13 cm above the table, Drop carries it above a free spot in the bin (or on the
table), lowers it, releases it and retreats upwards. All are deterministic and bounded by iterations.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path
from typing import Any

import numpy as np
import torch

from slap_bench.abstractions.operators import GroundOperator
from slap_bench.abstractions.predicates import Predicate
from slap_bench.abstractions.structs import AbstractState, GroundAtom, Object, ObjectCentricState
from slap_bench.tasks.cleanup_table.env import (
    ABOVE_Z,
    BIN_FLOOR_TOP,
    BIN_INNER_X,
    BIN_INNER_Y,
    BIN_RIM,
    BIN_X,
    BIN_Y,
    MAX_EPISODE_STEPS,
    OPEN_WIDTH,
    TABLE_CENTER,
    TABLE_TOP,
    TOY_X_RANGE,
    WIPER_MESH,
    CleanupTableEnv,
    bin_drop_spots,
    mesh_points,
    parse_state,
    relations,
)
from slap_bench.tasks.obstacle_tower.env import ROBOT_BASE, quat_to_matrix
from slap_bench.tasks.obstacle_tower.system import (
    HAND_ABOVE_TCP,
    ROBOT_FEATURES,
    YAW_TOL,
    ArmSkill,
    _Scene,
    _wrap,
    hand_conflict,
)
from slap_bench.tasks.panda import ik
from slap_bench.tasks.panda.system import PandaTaskSystem, hold_action

DOMAIN_FILE = Path(__file__).with_name("domain.pddl")

ROBOT = Object("robot", "robot")
TABLE = Object("table", "obj")
BIN = Object("bin", "obj")
WIPER = Object("wiper", "obj")

OBJ_FEATURES = (
    "x",
    "y",
    "z",
    "qw",
    "qx",
    "qy",
    "qz",
    "vx",
    "vy",
    "vz",
    "wx",
    "wy",
    "wz",
    "held",
    "bottom",
    "top",
)
FEATURES = {"robot": ROBOT_FEATURES, "obj": OBJ_FEATURES}
_FIXED = 2  # objects of type obj are ordered (table, bin, toys..., wiper)

# ---- skill parameters ---------------------------------------------------------------------------------
HOVER_DZ = 0.03  # Reach: open hand this far above the grasp point (ReadyPick: 0 .. 5 cm)
GRASP_DZ = 0.003  # TCP height above the grasp point when closing (keeps the fingertips off the table)
DESCEND_SPEED = 0.02
CLOSE_STEPS = 4
RETRY_STEPS = 8
OPEN_WAIT = 6
LIFT_DZ = 0.05  # Grasp lifts this far (On(o, table) ends when the object leaves the table by 6 mm)
LIFT_MARGIN = 0.03  # Lift raises the object's lowest point to ABOVE_Z + this
CARRY_MARGIN = 0.02  # Drop carries the object's lowest point at least ABOVE_Z + this
RELEASE_GAP = 0.01  # Drop lowers the object's lowest point to this far above what lies under the spot ...
RIM_CLEARANCE = 0.01  # ... but keeps the hand's underside this far above the bin's rim
SUPPORT_RADIUS = 0.06  # objects in the bin this close (xy) to the spot count as lying under it
WIPER_HALF_LENGTH = 0.09  # ... plus this for the wiper's blade
LOWER_STEPS = 30
TABLE_RELEASE_GAP = 0.006  # ... or to this far above the table top (table)
RETREAT_DZ = 0.12
ARRIVE_TOL = 0.005
SPOT_STEP = 0.03
SPOT_MIN_DIST = 0.09  # a free table spot is this far (xy) from every other movable object
SPOT_Y_RANGE = (-0.25, 0.22)
SPOT_RADIUS = (0.38, 0.66)  # comfortable top-down reach from the robot base


# ---- perception and predicates ------------------------------------------------------------------------
def _rel(s: ObjectCentricState) -> dict[str, torch.Tensor]:
    """The env's relations over the movable objects, computed once per state."""

    def compute() -> dict[str, torch.Tensor]:
        obj, robot = s.features["obj"][:, _FIXED:], s.features["robot"][:, 0]
        tcp = robot[:, ROBOT_FEATURES.index("tcp_x") : ROBOT_FEATURES.index("tcp_z") + 1]
        return relations(
            obj[..., 0:3],
            obj[..., 7:10],
            obj[..., 14],
            obj[..., 13] > 0.5,
            tcp,
            robot[:, ROBOT_FEATURES.index("gripper")],
        )

    return s.memo("cleanup_table.rel", compute)


def _pad(s: ObjectCentricState, movable_values: torch.Tensor) -> torch.Tensor:
    """(B, m) values over the movables -> (B, n) over all objects of type obj (False for table and bin)."""
    fixed = torch.zeros(movable_values.shape[0], _FIXED, dtype=torch.bool, device=movable_values.device)
    return torch.cat([fixed, movable_values], dim=1)


def _movable(s: ObjectCentricState) -> torch.Tensor:
    n = s.features["obj"].shape[1]
    mask = torch.arange(n, device=s.features["obj"].device) >= _FIXED
    return mask[None].expand(s.batch_size, -1)


def _on(s: ObjectCentricState) -> torch.Tensor:
    rel = _rel(s)
    on_table, in_bin = _pad(s, rel["on_table"]), _pad(s, rel["in_bin"])
    out = torch.zeros(*on_table.shape, on_table.shape[1], dtype=torch.bool, device=on_table.device)
    out[:, :, 0] = on_table
    out[:, :, 1] = in_bin
    return out


def _ready_pick(s: ObjectCentricState) -> torch.Tensor:
    return _pad(s, _rel(s)["ready_pick"])[:, None, :]


def _not_ready_pick(s: ObjectCentricState) -> torch.Tensor:
    return ~_ready_pick(s) & _movable(s)[:, None, :]


def _hand_ready_pick(s: ObjectCentricState) -> torch.Tensor:
    return ~_rel(s)["near"].any(dim=1, keepdim=True)


def _holding(s: ObjectCentricState) -> torch.Tensor:
    return _pad(s, _rel(s)["held"])[:, None, :]


def _not_holding(s: ObjectCentricState) -> torch.Tensor:
    return ~_holding(s)


def _gripper_empty(s: ObjectCentricState) -> torch.Tensor:
    return ~_rel(s)["held"].any(dim=1, keepdim=True)


def _above_everything(s: ObjectCentricState) -> torch.Tensor:
    return _pad(s, _rel(s)["above"])


def _not_above_everything(s: ObjectCentricState) -> torch.Tensor:
    return ~_above_everything(s) & _movable(s)


PREDICATES = (
    Predicate("On", ("obj", "obj"), _on),
    Predicate("ReadyPick", ("robot", "obj"), _ready_pick),
    Predicate("NotReadyPick", ("robot", "obj"), _not_ready_pick),
    Predicate("HandReadyPick", ("robot",), _hand_ready_pick),
    Predicate("Holding", ("robot", "obj"), _holding),
    Predicate("NotHolding", ("robot", "obj"), _not_holding),
    Predicate("GripperEmpty", ("robot",), _gripper_empty),
    Predicate("AboveEverything", ("obj",), _above_everything),
    Predicate("NotAboveEverything", ("obj",), _not_above_everything),
    Predicate("IsMovable", ("obj",), _movable),
    Predicate("NotIsMovable", ("obj",), lambda s: ~_movable(s)),
)


# ---- skills -------------------------------------------------------------------------------------------
class _CleanupScene(_Scene):
    """Env 0 of a perceived state as float64 numpy, with the attributes the tower's ``ArmSkill`` reads."""

    def __init__(self, state: ObjectCentricState) -> None:
        robot = state.features["robot"][0].detach().cpu().double().numpy()[0]
        self.q = robot[0:7]
        self.width = float(robot[7])
        self.target_q = robot[8:15]
        self.tcp = robot[15:18]
        self.holding = bool(robot[18] > 0.5)
        obj = state.features["obj"][0].detach().cpu().double().numpy()
        self.names = [o.name for o in state.objects_of("obj")]
        self.pos = obj[:, 0:3]
        self.quat = obj[:, 3:7]
        self.held = obj[:, 13] > 0.5
        self.bottom = obj[:, 14]
        self.top = obj[:, 15]

    def grasp_yaw(self, i: int) -> float:
        """Tool yaw that closes the fingers along object i's local y axis, folded to [-pi/2, pi/2]."""
        rot = quat_to_matrix(torch.as_tensor(self.quat[i], dtype=torch.float64)[None])[0].numpy()
        yaw = math.atan2(rot[1, 0], rot[0, 0])
        return (yaw + math.pi / 2) % math.pi - math.pi / 2

    def choose_grasp_yaw(self, i: int) -> float:
        """The grasp yaw across object i's narrow (local y) axis, or the quarter turn (closing along its
        length, at most 6.5 cm for a normalized toy; the wiper's handle is square) when the hand's
        footprint would hit a neighbour at the grasp height (the tower's ``hand_conflict``)."""
        primary = self.grasp_yaw(i)
        turned = (primary + math.pi) % math.pi - math.pi / 2  # primary + pi/2, folded to [-pi/2, pi/2)
        z = float(self.pos[i, 2]) + GRASP_DZ
        conflicts = [hand_conflict(self, self.pos[i, :2], yaw, z, {i}) for yaw in (primary, turned)]
        return primary if conflicts[0] <= 0 or conflicts[0] <= conflicts[1] else turned

    def measured_yaw(self) -> float:
        return float(ik.tcp_yaw(torch.as_tensor(self.tcp_rot)[None])[0])

    def in_bin(self, k: int) -> bool:
        x, y, z = self.pos[k]
        return bool(
            BIN_INNER_X[0] < x < BIN_INNER_X[1] and BIN_INNER_Y[0] < y < BIN_INNER_Y[1] and z < BIN_RIM
        )


class ReachSkill(ArmSkill):
    """Reach: wait for the fingers to open, travel above the object at a safe height while turning to
    its grasp yaw, then hover the open hand ``HOVER_DZ`` above its grasp point."""

    def reset(self, operator: GroundOperator, state: ObjectCentricState) -> None:
        self.objects = operator.objects
        self.target = operator.objects[1]
        self._set_phase("approach")

    def act(self, state: ObjectCentricState) -> np.ndarray:
        sc = _CleanupScene(state)
        self.phase_steps += 1
        i = sc.index(self.target)
        grasp, yaw = sc.pos[i], sc.choose_grasp_yaw(i)
        if self.phase == "approach" and sc.width < OPEN_WIDTH and self.phase_steps <= OPEN_WAIT:
            return self._move(sc, sc.ref[2], None, 1.0)  # fingers still opening after a release
        if self.phase == "approach":
            action = self._go_above(sc, grasp[:2], yaw, 1.0, skip=set())
            if action is not None:
                return action
            self._set_phase("hover")
        return self._move(sc, grasp + np.array([0.0, 0.0, HOVER_DZ]), yaw, 1.0)


class GraspSkill(ArmSkill):
    """Grasp: turn to the grasp yaw, descend to the grasp point, close, lift ``LIFT_DZ``; a grasp not
    detected after closing is retried (open, re-descend). Ends once the object has left the table."""

    def reset(self, operator: GroundOperator, state: ObjectCentricState) -> None:
        self.objects = operator.objects
        self.target = operator.objects[1]
        self._set_phase("descend")
        self.grasp_at: np.ndarray | None = None
        self.yaw = 0.0

    def act(self, state: ObjectCentricState) -> np.ndarray:
        sc = _CleanupScene(state)
        self.phase_steps += 1
        i = sc.index(self.target)
        if self.phase == "descend":
            self.yaw = sc.choose_grasp_yaw(i)
            goal = sc.pos[i] + np.array([0.0, 0.0, GRASP_DZ])
            aligned = abs(_wrap(sc.measured_yaw() - self.yaw)) < YAW_TOL
            if not aligned:  # turn at the hover height first: the open fingers clear the object there
                goal = np.array([goal[0], goal[1], max(sc.tcp[2], goal[2])])
            if aligned and self._arrived(sc, goal, ARRIVE_TOL) and sc.width > OPEN_WIDTH:
                self.grasp_at = goal
                self._set_phase("close")
            else:
                return self._move(sc, goal, self.yaw, 1.0, vmax=DESCEND_SPEED)
        if self.phase == "close":
            assert self.grasp_at is not None
            if self.phase_steps > CLOSE_STEPS and sc.held[i]:
                self._set_phase("lift")
            elif self.phase_steps > CLOSE_STEPS + RETRY_STEPS:
                self._set_phase("reopen")
            else:
                return self._move(sc, self.grasp_at, self.yaw, -1.0)
        if self.phase == "reopen":
            if sc.width > OPEN_WIDTH:
                self._set_phase("descend")
            return self._move(sc, sc.tcp, None, 1.0)
        assert self.grasp_at is not None
        return self._move(sc, self.grasp_at + np.array([0.0, 0.0, LIFT_DZ]), None, -1.0, vmax=DESCEND_SPEED)


class LiftSkill(ArmSkill):
    """Lift: straight up until the held object's lowest point is ``LIFT_MARGIN`` above ``ABOVE_Z``."""

    def reset(self, operator: GroundOperator, state: ObjectCentricState) -> None:
        self.objects = operator.objects
        sc = _CleanupScene(state)
        i = sc.index(operator.objects[1])
        rise = max(0.0, ABOVE_Z + LIFT_MARGIN - float(sc.bottom[i]))
        self.goal = sc.tcp + np.array([0.0, 0.0, rise])

    def act(self, state: ObjectCentricState) -> np.ndarray:
        return self._move(_CleanupScene(state), self.goal, None, -1.0)


class DropSkill(ArmSkill):
    """Drop: carry the held object (lowest point above ``ABOVE_Z``) straight across to above a free spot
    in the bin or on the table, lower it, open, and retreat upwards."""

    def reset(self, operator: GroundOperator, state: ObjectCentricState) -> None:
        self.objects = operator.objects
        self.support = operator.objects[2]
        sc = _CleanupScene(state)
        i = sc.index(operator.objects[1])
        self.offset = sc.pos[i, :2] - sc.tcp[:2]  # where the object hangs relative to the TCP
        hang = sc.tcp[2] - sc.bottom[i]  # TCP height above the object's lowest point
        self.carry_z = max(float(sc.tcp[2]), ABOVE_Z + CARRY_MARGIN + hang)
        if self.support == BIN:
            self.spot: np.ndarray | None = free_bin_spot(sc, i)
            # lower it onto whatever lies under the spot (a long fall bounces toys out), hand above the rim
            radius = SUPPORT_RADIUS + (WIPER_HALF_LENGTH if sc.names[i] == WIPER.name else 0.0)
            under = [
                k
                for k in range(_FIXED, len(sc.names))
                if k != i and sc.in_bin(k) and np.linalg.norm(sc.pos[k, :2] - self.spot) < radius
            ]
            support_top = max([BIN_FLOOR_TOP, *(float(sc.top[k]) for k in under)])
            self.release_z = max(support_top + RELEASE_GAP + hang, BIN_RIM + RIM_CLEARANCE - HAND_ABOVE_TCP)
        else:
            self.spot = free_table_spot(sc, i)
            self.release_z = TABLE_TOP + TABLE_RELEASE_GAP + hang
        self._set_phase("carry")

    def act(self, state: ObjectCentricState) -> np.ndarray:
        sc = _CleanupScene(state)
        self.phase_steps += 1
        if self.spot is None:
            return self._move(sc, sc.tcp, None, -1.0)  # nowhere to put it: hold still (the edge times out)
        xy = self.spot - self.offset
        if self.phase == "carry":
            goal = np.array([xy[0], xy[1], self.carry_z])
            if np.linalg.norm(sc.tcp[:2] - xy) > 0.01:
                return self._move(sc, goal, None, -1.0)
            self._set_phase("lower")
        if self.phase == "lower":
            goal = np.array([xy[0], xy[1], self.release_z])
            if not self._arrived(sc, goal, ARRIVE_TOL) and self.phase_steps <= LOWER_STEPS:
                return self._move(sc, goal, None, -1.0)  # (a blocked descent releases where it stopped)
            self._set_phase("release")
            self.release_at = sc.tcp.copy()
        if self.phase == "release":
            if sc.width <= OPEN_WIDTH:
                return self._move(sc, self.release_at, None, 1.0)
            self._set_phase("retreat")
        return self._move(sc, self.release_at + np.array([0.0, 0.0, RETREAT_DZ]), None, 1.0)


def free_bin_spot(sc: _CleanupScene, held: int) -> np.ndarray:
    """The reachable bin spot farthest from the objects already in the bin (the first spot if empty)."""
    spots = bin_drop_spots()
    inside = [k for k in range(_FIXED, len(sc.names)) if k != held and sc.in_bin(k)]
    if not inside:
        return spots[0].copy()
    dist = np.min(np.linalg.norm(spots[:, None, :] - sc.pos[inside][None, :, :2], axis=2), axis=1)
    return spots[int(np.argmax(dist))].copy()


def free_table_spot(sc: _CleanupScene, held: int) -> np.ndarray | None:
    """The reachable table spot nearest the held object at least ``SPOT_MIN_DIST`` from the others."""
    xs = np.arange(TOY_X_RANGE[0], TOY_X_RANGE[1] + 1e-9, SPOT_STEP)
    ys = np.arange(SPOT_Y_RANGE[0], SPOT_Y_RANGE[1] + 1e-9, SPOT_STEP)
    grid = np.stack(np.meshgrid(xs, ys, indexing="ij"), -1).reshape(-1, 2)
    radius = np.linalg.norm(grid - np.asarray(ROBOT_BASE[:2]), axis=1)
    ok = (radius >= SPOT_RADIUS[0]) & (radius <= SPOT_RADIUS[1])
    for k in range(_FIXED, len(sc.names)):
        if k != held:
            ok &= np.linalg.norm(grid - sc.pos[k, :2], axis=1) >= SPOT_MIN_DIST
    if not ok.any():
        return None
    candidates = grid[ok]
    return candidates[int(np.argmin(np.linalg.norm(candidates - sc.pos[held, :2], axis=1)))].copy()


SKILLS = {"Reach": ReachSkill, "Grasp": GraspSkill, "Lift": LiftSkill, "Drop": DropSkill}


# ---- the system -----------------------------------------------------------------------------------------
class CleanupTableSystem(PandaTaskSystem):
    """Cleanup Table: env factory, predicates, operators, skills and goal. ``env_kwargs`` go to
    :class:`~slap_bench.tasks.cleanup_table.env.CleanupTableEnv` (``toys``, ``num_toys``, ``toy_mass``,
    ``friction``). Objects are named after env 0's toy meshes. The settle step after a reset (see
    ``PandaTaskSystem.reset``) also lets the toys settle by their 1 mm gap."""

    name = "cleanup_table"
    env_cls = CleanupTableEnv
    features = FEATURES
    skills = {name: functools.partial(cls, name) for name, cls in SKILLS.items()}
    max_episode_steps = MAX_EPISODE_STEPS

    def __init__(self, sim_backend: str = "physx_cpu", **env_kwargs: Any) -> None:
        super().__init__(sim_backend, DOMAIN_FILE, PREDICATES, env_kwargs)
        self.toy_points = mesh_points(self.toys)
        self.wiper_points = mesh_points([WIPER_MESH])[0]
        self._objects = (ROBOT, TABLE, BIN, *(Object(n, "obj") for n in self.toy_names), WIPER)

    def _read_probe(self, probe: CleanupTableEnv) -> None:
        self.toys = probe.toys
        self.toy_names = probe.env0_toys

    @property
    def movables(self) -> tuple[Object, ...]:
        return self._objects[1 + _FIXED :]

    def state_from_array(self, states: Any) -> ObjectCentricState:
        """Object-centric view of flat state vectors ``(B, state_dim)`` (numpy or torch)."""
        states = self.flat_states(states)
        view = parse_state(states, self.toy_points, self.wiper_points)
        batch, dev, dt = states.shape[0], states.device, states.dtype
        holding = view.held.any(dim=1, keepdim=True).to(dt)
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
        movable = torch.cat(
            [
                view.pos,
                view.quat,
                view.linvel,
                view.angvel,
                view.held[..., None].to(dt),
                view.bottom[..., None],
                view.top[..., None],
            ],
            dim=2,
        )
        fixed = torch.tensor(
            [
                _fixed_row(TABLE_CENTER, -0.04, TABLE_TOP),
                _fixed_row((sum(BIN_X) / 2, sum(BIN_Y) / 2, BIN_FLOOR_TOP), BIN_FLOOR_TOP - 0.02, BIN_RIM),
            ],
            dtype=dt,
            device=dev,
        ).expand(batch, -1, -1)
        obj = torch.cat([fixed, movable], dim=1)
        return ObjectCentricState(self._objects, {"robot": robot, "obj": obj}, FEATURES)

    def goal(self) -> AbstractState:
        atoms = {GroundAtom("On", (o, BIN)) for o in self.movables}
        return frozenset(atoms | {GroundAtom("GripperEmpty", (ROBOT,))})


def _fixed_row(center: tuple[float, float, float], bottom: float, top: float) -> list[float]:
    return [*center, 1.0, 0.0, 0.0, 0.0] + [0.0] * 6 + [0.0, bottom, top]


__all__ = [
    "BIN",
    "CleanupTableSystem",
    "FEATURES",
    "PREDICATES",
    "ROBOT",
    "SKILLS",
    "TABLE",
    "WIPER",
    "free_bin_spot",
    "free_table_spot",
    "hold_action",
]
