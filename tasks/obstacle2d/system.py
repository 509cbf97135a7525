"""The TAMP system of Obstacle 2D: objects, batched predicates, PDDL operators and closed-loop skills.

Object-centric features (from the simulator state vector):
- ``robot``  (1 object):  ``x, y, holding, grip`` (holding is 0/1; grip is the last grip command)
- ``block``  (n objects): ``x, y, vx, vy, held``
- ``surface`` (``table``, ``target_region``): no features; the region is fixed at x = 0.5 on the floor.

System-only kwargs (not passed to the env): ``occluded``, the names of blocks that exist in the simulator
but not in the planner's state (partial observability): ``objects``, ``perceive``/``state_from_array``,
the predicates and the skills never see them. The env kwarg ``goal`` selects the goal atoms (and the env's
success test): ``"target_on_region"`` -> ``On(target_block, target_region), GripperEmpty(robot)``;
``"region_clear"`` -> ``Clear(target_region), GripperEmpty(robot)``. With stochastic dynamics
(``action_noise_std > 0``) the skills align to within ``3 * action_noise_std`` (at most half the grasp
tolerance) instead of exactly, and correct x while descending.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from slap_bench.abstractions.operators import GroundOperator, PlanningDomain
from slap_bench.abstractions.predicates import Predicate
from slap_bench.abstractions.skills import Skill
from slap_bench.abstractions.structs import AbstractState, GroundAtom, Object, ObjectCentricState
from slap_bench.abstractions.system import System
from slap_bench.tasks.obstacle2d.env import (
    BLOCK_SIZE,
    CLEAR_OVERLAP_MARGIN,
    FLOOR_REST_Y,
    GOAL_TOL_X,
    GRASP_TOL_X,
    GRIPPER_SIZE,
    MAX_DELTA,
    MIN_GAP,
    REST_TOL_Y,
    TARGET_REGION_CENTER_X,
    TARGET_REGION_WIDTH,
    WORLD_MAX,
    WORLD_MIN,
    Obstacle2DEnv,
)

DOMAIN_FILE = Path(__file__).with_name("domain.pddl")

ROBOT = Object("robot", "robot")
TABLE = Object("table", "surface")
TARGET_REGION = Object("target_region", "surface")

TOL_EPS = 1e-9  # the env's success test compares with the same slack: goal atoms and success agree
OVERLAP_MARGIN = CLEAR_OVERLAP_MARGIN  # horizontal overlap below this does not count (contact noise)
TRAVEL_MARGIN = 0.02  # clearance kept above other blocks when moving sideways
ALIGN_TOL = 1e-5  # actions are float32: positions closer than this count as reached

FEATURES = {
    "robot": ("x", "y", "holding", "grip"),
    "block": ("x", "y", "vx", "vy", "held"),
    "surface": (),
}


# ---- predicates (each evaluates all groundings at once) --------------------------------------------
# Surfaces are always ordered (table, target_region) (see Obstacle2DSystem.objects), so per-surface
# values are stacked in that order along the last dim.
def _blocks(s: ObjectCentricState) -> dict[str, np.ndarray]:
    """Per-block flags shared by the predicates, each (B, n_blocks) bool; computed once per state."""

    def compute() -> dict[str, np.ndarray]:
        blocks = s.features["block"]
        held = blocks[..., 4] > 0.5
        dx = np.abs(blocks[..., 0] - TARGET_REGION_CENTER_X)
        resting = ~held & (np.abs(blocks[..., 1] - FLOOR_REST_Y) <= REST_TOL_Y + TOL_EPS)
        over_region = ~held & (dx < (BLOCK_SIZE + TARGET_REGION_WIDTH) / 2 - OVERLAP_MARGIN)
        overlap = resting & over_region
        shared = overlap.sum(axis=1, keepdims=True) > 1
        return {
            "held": held,
            "resting": resting,
            "over_region": over_region,
            "overlap": overlap,
            "inside": resting & (dx <= GOAL_TOL_X + TOL_EPS),
            "only": overlap & ~shared,
            "shared": overlap & shared,
        }

    return s.memo("obstacle2d.blocks", compute)


def _with_table(on_table: np.ndarray, on_target: np.ndarray) -> np.ndarray:
    """(B, n_blocks, 2): values for (table, target_region)."""
    return np.stack([on_table, on_target], axis=2)


def _on(s: ObjectCentricState) -> np.ndarray:
    b = _blocks(s)
    return _with_table(b["resting"] & ~b["over_region"], b["inside"])


def _overlap(s: ObjectCentricState) -> np.ndarray:
    b = _blocks(s)
    return _with_table(np.zeros_like(b["overlap"]), b["overlap"])


def _only_overlap(s: ObjectCentricState) -> np.ndarray:
    b = _blocks(s)
    return _with_table(np.zeros_like(b["only"]), b["only"])


def _shared_overlap(s: ObjectCentricState) -> np.ndarray:
    b = _blocks(s)
    return _with_table(np.zeros_like(b["shared"]), b["shared"])


def _holding(s: ObjectCentricState) -> np.ndarray:
    return _blocks(s)["held"][:, None, :]


def _gripper_empty(s: ObjectCentricState) -> np.ndarray:
    return ~_blocks(s)["held"].any(axis=1, keepdims=True)


def _clear(s: ObjectCentricState) -> np.ndarray:
    """The table is always clear; the region is clear when no free block overlaps it."""
    blocked = _blocks(s)["over_region"].any(axis=1)
    return np.stack([np.ones_like(blocked), ~blocked], axis=1)


_IS_TARGET = np.array([[False, True]])


def _is_target(s: ObjectCentricState) -> np.ndarray:
    return np.broadcast_to(_IS_TARGET, (s.batch_size, 2))


def _not_is_target(s: ObjectCentricState) -> np.ndarray:
    return ~_is_target(s)


PREDICATES = (
    Predicate("On", ("block", "surface"), _on),
    Predicate("Overlap", ("block", "surface"), _overlap),
    Predicate("OnlyOverlap", ("block", "surface"), _only_overlap),
    Predicate("SharedOverlap", ("block", "surface"), _shared_overlap),
    Predicate("Holding", ("robot", "block"), _holding),
    Predicate("GripperEmpty", ("robot",), _gripper_empty),
    Predicate("Clear", ("surface",), _clear),
    Predicate("IsTarget", ("surface",), _is_target),
    Predicate("NotIsTarget", ("surface",), _not_is_target),
)


# ---- skills -----------------------------------------------------------------------------------------
class _MoveSkill(Skill):
    """Shared motion: rise to a safe travel height, move across, descend; exact (kinematic gripper).
    ``align_tol`` (set by the system under action noise) is the x error at which the descent starts."""

    align_tol: float = ALIGN_TOL

    def _scene(self, state: ObjectCentricState) -> tuple[float, float, bool, np.ndarray, np.ndarray]:
        robot = state.vector(ROBOT)[0]
        blocks = state.features["block"][0]
        return float(robot[0]), float(robot[1]), bool(robot[2] > 0.5), blocks[:, 0], blocks[:, 1:5]

    def _travel_height(self, state: ObjectCentricState, holding: bool) -> float:
        blocks = state.features["block"][0]
        free = blocks[:, 4] < 0.5
        top = float((blocks[free, 1] + BLOCK_SIZE / 2).max()) if free.any() else 0.0
        below = GRIPPER_SIZE / 2 + (BLOCK_SIZE if holding else 0.0)
        return min(top + below + TRAVEL_MARGIN, WORLD_MAX)

    def _step_to(self, state: ObjectCentricState, tx: float, ty: float, finish_grip: float) -> np.ndarray:
        gx, gy, holding, _, _ = self._scene(state)
        travel = self._travel_height(state, holding)
        if abs(gx - tx) > self.align_tol:
            if gy < travel - ALIGN_TOL:  # rise straight up before moving sideways
                return np.array([0.0, np.clip(travel - gy, -MAX_DELTA, MAX_DELTA), 0.0], dtype=np.float32)
            # above travel height: move across, descending no lower than the travel height
            dy = np.clip(travel - gy, -MAX_DELTA, MAX_DELTA)
            dx = np.clip(tx - gx, -MAX_DELTA, MAX_DELTA)
            return np.array([dx, dy, 0.0], dtype=np.float32)
        dy = np.clip(ty - gy, -MAX_DELTA, MAX_DELTA)
        arrive = abs(ty - gy) <= MAX_DELTA
        dx = np.clip(tx - gx, -MAX_DELTA, MAX_DELTA) if abs(gx - tx) > ALIGN_TOL else 0.0  # noise only
        return np.array([dx, dy, finish_grip if arrive else 0.0], dtype=np.float32)


class PickSkill(_MoveSkill):
    """Pick (from the table or from the target region): stand on the block's top, aligned, and grip."""

    def __init__(self, operator_name: str) -> None:
        self.operator_name = operator_name
        self.block: Object | None = None

    def reset(self, operator: GroundOperator, state: ObjectCentricState) -> None:
        self.block = operator.objects[1]

    def act(self, state: ObjectCentricState) -> np.ndarray:
        assert self.block is not None
        bx = float(state.get(self.block, "x")[0])
        by = float(state.get(self.block, "y")[0])
        return self._step_to(state, bx, by + BLOCK_SIZE / 2 + GRIPPER_SIZE / 2, finish_grip=1.0)


class PlaceSkill(_MoveSkill):
    """Place on the table (the free floor spot nearest the gripper) or in the target region; release
    when the held block touches the floor."""

    def __init__(self, operator_name: str) -> None:
        self.operator_name = operator_name
        self.goal_x: float | None = None

    def reset(self, operator: GroundOperator, state: ObjectCentricState) -> None:
        surface = operator.objects[-1]
        if surface == TARGET_REGION:
            self.goal_x = TARGET_REGION_CENTER_X
        else:
            self.goal_x = free_floor_spot(state, operator.objects[1])

    def act(self, state: ObjectCentricState) -> np.ndarray:
        if self.goal_x is None:  # no free spot: stay still (the edge times out and is dropped)
            return np.zeros(3, dtype=np.float32)
        ty = FLOOR_REST_Y + BLOCK_SIZE / 2 + GRIPPER_SIZE / 2
        return self._step_to(state, self.goal_x, ty, finish_grip=-1.0)


def free_floor_spot(state: ObjectCentricState, held: Object, gap: float = MIN_GAP) -> float | None:
    """The x on the floor, off the target region (touching its edge is allowed) and at least ``gap``
    from other blocks, nearest the gripper: the env's task sampler uses the same notion of a free slot."""
    half = BLOCK_SIZE / 2
    lo, hi = WORLD_MIN, WORLD_MAX  # the range of box centres
    reach = TARGET_REGION_WIDTH / 2 + half
    forbidden = [(TARGET_REGION_CENTER_X - reach, TARGET_REGION_CENTER_X + reach)]
    for block in state.objects_of("block"):
        if block == held:
            continue
        x = float(state.get(block, "x")[0])
        forbidden.append((x - BLOCK_SIZE - gap, x + BLOCK_SIZE + gap))
    free = [(lo, hi)]
    for a, b in forbidden:
        free = [
            seg for s0, s1 in free for seg in ((s0, min(s1, a)), (max(s0, b), s1)) if seg[1] - seg[0] >= -1e-12
        ]
    if not free:
        return None
    gx = float(state.get(ROBOT, "x")[0])
    candidates = [min(max(gx, s0), s1) for s0, s1 in free]
    return min(candidates, key=lambda x: (abs(x - gx), x))


SKILLS = {
    "Pick": lambda: PickSkill("Pick"),
    "PickFromTarget": lambda: PickSkill("PickFromTarget"),
    "PickFromSharedTarget": lambda: PickSkill("PickFromSharedTarget"),
    "Place": lambda: PlaceSkill("Place"),
    "PlaceInTarget": lambda: PlaceSkill("PlaceInTarget"),
}


# ---- the system -------------------------------------------------------------------------------------
SYSTEM_ONLY_KWARGS = ("occluded",)
NOISE_KWARGS = ("action_noise_std", "drop_prob", "physics_variation")  # absent from the planner's model


def _normalize_occluded(occluded: Any, names: list[str]) -> tuple[str, ...]:
    """``occluded`` as a tuple of block names (a str is one name); only non-target blocks may be hidden."""
    valid = names[1:]
    items = [occluded] if isinstance(occluded, str) else occluded
    try:
        items = list(items)
    except TypeError:
        raise ValueError(f"occluded={occluded!r} is invalid: must be a block name or a sequence of "
                         f"block names from {valid}") from None
    bad = [n for n in items if not isinstance(n, str) or n not in valid]
    if bad or len(set(items)) != len(items):
        raise ValueError(
            f"occluded={occluded!r} is invalid: {bad or 'duplicate names'}; the blocks that can be occluded "
            f"in this task are {valid} (the target block cannot)"
        )
    return tuple(n for n in names if n in items)


class Obstacle2DSystem(System):
    """Obstacle 2D: env factory, predicates, operators, skills and goal. ``env_kwargs`` are all the
    kwargs (they describe the split); all but the system-only ``occluded`` go to
    :class:`~slap_bench.tasks.obstacle2d.env.Obstacle2DEnv` (``num_obstacles``, ``num_distractors``,
    ``block_mass``, ``friction``, ``max_episode_steps``, ``action_noise_std``, ``drop_prob``,
    ``physics_variation``, ``goal``)."""

    name = "obstacle2d"
    robot_type = "robot"

    def __init__(self, **env_kwargs: Any) -> None:
        self.env_kwargs = dict(env_kwargs)
        self.sim_kwargs = {k: v for k, v in self.env_kwargs.items() if k not in SYSTEM_ONLY_KWARGS}
        self.domain = PlanningDomain.from_file(DOMAIN_FILE)
        self.predicates = PREDICATES
        probe = Obstacle2DEnv(num_envs=1, **self.sim_kwargs)  # validates the kwargs
        self.sim_block_names = list(probe.block_names)
        self.occluded = _normalize_occluded(self.env_kwargs.get("occluded", ()), self.sim_block_names)
        self.block_names = [n for n in self.sim_block_names if n not in self.occluded]
        self._visible = np.array([self.sim_block_names.index(n) for n in self.block_names], dtype=np.int64)
        self.goal_name = probe.goal
        self.max_episode_steps = probe.max_episode_steps
        noise = probe.action_noise_std
        self.align_tol = min(max(ALIGN_TOL, 3.0 * noise), GRASP_TOL_X / 2) if noise > 0 else ALIGN_TOL
        self._objects = (ROBOT, *(Object(n, "block") for n in self.block_names), TABLE, TARGET_REGION)

    def make_env(self, num_envs: int = 1, render: bool = False) -> Obstacle2DEnv:
        return Obstacle2DEnv(
            num_envs=num_envs, render_mode="rgb_array" if render else None, **self.sim_kwargs
        )

    def make_model_env(self) -> Obstacle2DEnv:
        """The planner's model: the same task without action noise, drops or physics variation."""
        nominal = {k: v for k, v in self.sim_kwargs.items() if k not in NOISE_KWARGS}
        return Obstacle2DEnv(num_envs=1, **nominal)

    @property
    def objects(self) -> tuple[Object, ...]:
        return self._objects

    @property
    def feature_names(self) -> dict[str, tuple[str, ...]]:
        return FEATURES

    def state_from_array(self, states: np.ndarray) -> ObjectCentricState:
        """Object-centric view of simulator state vectors ``(B, state_dim)`` (see the env's layout)."""
        s = np.asarray(states, dtype=np.float64)
        batch = s.shape[0]
        held = np.rint(s[:, 2]).astype(np.int64)
        blocks = s[:, 4:].reshape(batch, -1, 4)
        held_flags = (held[:, None] == np.arange(blocks.shape[1])[None, :]).astype(np.float64)
        if self.occluded:  # hidden blocks are dropped from the planner's state
            blocks, held_flags = blocks[:, self._visible], held_flags[:, self._visible]
        robot = np.stack([s[:, 0], s[:, 1], (held >= 0).astype(np.float64), s[:, 3]], axis=1)[:, None, :]
        return ObjectCentricState(
            self._objects,
            {
                "robot": robot,
                "block": np.concatenate([blocks, held_flags[..., None]], axis=2),
                "surface": np.zeros((batch, 2, 0)),
            },
            FEATURES,
        )

    def perceive(self, env: Obstacle2DEnv) -> ObjectCentricState:
        return self.state_from_array(env.get_state())

    def goal(self) -> AbstractState:
        empty = GroundAtom("GripperEmpty", (ROBOT,))
        if self.goal_name == "region_clear":
            return frozenset({GroundAtom("Clear", (TARGET_REGION,)), empty})
        target = Object(self.block_names[0], "block")
        return frozenset({GroundAtom("On", (target, TARGET_REGION)), empty})

    def skill(self, operator_name: str) -> Skill:
        try:
            skill = SKILLS[operator_name]()
        except KeyError:
            raise KeyError(f"no skill for operator {operator_name!r}; skills: {sorted(SKILLS)}") from None
        if self.align_tol != ALIGN_TOL:
            skill.align_tol = self.align_tol
        return skill
