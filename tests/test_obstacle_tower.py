"""Obstacle Tower (ManiSkill3): the task, its predicates, skills, state restore and Pure Planning."""

from __future__ import annotations

import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from panda_states import top_down_joints

from slap_bench.abstractions.skills import SkillController
from slap_bench.abstractions.structs import GroundAtom, Object
from slap_bench.planning.planner import AbstractPlanner, PlannerConfig
from slap_bench.planning.simulation import run_controller
from slap_bench.tasks.obstacle_tower.env import (
    BLOCK_HALF,
    ENV_ID,
    MAX_JOINT_DELTA,
    PAD_TOP,
    ObstacleTowerEnv,
    sample_layout,
    state_dim_for,
)
from slap_bench.tasks.obstacle_tower.system import (
    FREE_SPOT_BLOCK_DIST,
    FREE_SPOT_PAD_DIST,
    ROBOT,
    TABLE,
    TARGET,
    ObstacleTowerSystem,
    _Scene,
    free_table_spot,
    hold_action,
)

ROOT = Path(__file__).resolve().parents[1]
T, B, C, D = (Object(n, "obj") for n in "TBCD")


def a(pred: str, *objs: Object) -> GroundAtom:
    return GroundAtom(pred, objs)


@pytest.fixture(scope="module")
def tower() -> ObstacleTowerSystem:
    return ObstacleTowerSystem()


@pytest.fixture(scope="module")
def tower_env(tower: ObstacleTowerSystem) -> ObstacleTowerEnv:
    return tower.make_env(1)


def atoms_of(system: ObstacleTowerSystem, state: np.ndarray) -> frozenset:
    return system.abstract(system.state_from_array(state[None]))[0]


def initial_state(system: ObstacleTowerSystem, env: ObstacleTowerEnv, seed: int) -> np.ndarray:
    system.reset(env, seed)
    return system.get_state(env)[0]


def run_op(system: ObstacleTowerSystem, env: ObstacleTowerEnv, name: str, max_steps: int = 150):
    op = next(o for o in system.ground_operators if str(o) == name)
    atoms = system.abstract_state(env)
    assert op.applicable(atoms), (name, sorted(map(str, atoms)))
    return run_controller(system, env, SkillController(system.skill(op.name), op), op.apply(atoms), max_steps)


# ---- the task ------------------------------------------------------------------------------------------
def test_registered_and_batched_api(tower_env: ObstacleTowerEnv) -> None:
    env = gym.make(ENV_ID, num_envs=1, obs_mode="state", render_backend="none")
    obs, _ = env.reset(seed=3)
    assert obs.shape[0] == 1
    obs, reward, terminated, truncated, info = env.step(hold_action(1))
    assert reward.shape == terminated.shape == info["success"].shape == (1,)
    assert not bool(info["success"][0])
    env.close()
    space = tower_env.single_action_space
    assert space.shape == (8,) and np.all(space.low == -1) and np.all(space.high == 1)
    assert tower_env.state_dim == state_dim_for(4) == 103
    assert list(tower_env.state_layout)[:5] == ["target", "T", "B", "C", "D"]


def test_reset_is_deterministic_per_seed(tower: ObstacleTowerSystem, tower_env: ObstacleTowerEnv) -> None:
    s1 = initial_state(tower, tower_env, 5)
    s2 = initial_state(tower, tower_env, 6)
    s3 = initial_state(tower, tower_env, 5)
    assert np.array_equal(s1, s3)
    assert not np.allclose(s1, s2)
    # the task of a seed is the sampler's layout for a RandomState of that seed (any num_envs)
    lay = sample_layout(np.random.RandomState(5), 3, 0)
    assert np.allclose(s1[0:2], lay.region_xy, atol=1e-6)
    for i in range(4):
        assert np.allclose(s1[13 * (1 + i) : 13 * (1 + i) + 2], lay.blocks[i, :2], atol=2e-3)
    # the tower stands on the pad, T rests on the table away from it
    assert np.linalg.norm(lay.blocks[0, :2] - lay.region_xy) >= 0.14
    assert np.allclose(lay.blocks[1:, 2], PAD_TOP + BLOCK_HALF * np.array([1, 3, 5]))
    assert atoms_of(tower, s1) == atoms_of(tower, s2)  # same abstract task, different geometry


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"num_obstacles": 5}, r"num_obstacles must be an integer in \[0, 4\], got 5"),
        ({"num_obstacles": -1}, r"num_obstacles .* got -1"),
        ({"num_obstacles": 1.5}, r"num_obstacles .* got 1.5"),
        ({"num_obstacles": True}, r"num_obstacles .* got True"),
        ({"num_distractors": 4}, r"num_distractors must be an integer in \[0, 3\], got 4"),
        ({"block_mass": 0.0}, r"block_mass must be a number in \[0.05, 2.0\], got 0.0"),
        ({"block_mass": float("nan")}, r"block_mass .* got nan"),
        ({"block_friction": 5}, r"block_friction must be a number in \[0.1, 2.0\], got 5"),
        ({"control_mode": "pd_ee_delta_pose"}, r"control_mode must be 'pd_joint_target_delta_pos'"),
        ({"robot_uids": "panda"}, r"robot_uids must be 'panda_slap_tower'"),
    ],
)
def test_bad_kwargs_raise(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        ObstacleTowerEnv(num_envs=1, **kwargs)


def test_distractors_and_options_build() -> None:
    system = ObstacleTowerSystem(num_obstacles=2, num_distractors=2, block_mass=1.0, block_friction=0.6)
    env = system.make_env(1)
    s = initial_state(system, env, 11)
    atoms = atoms_of(system, s)
    x, y = Object("X", "obj"), Object("Y", "obj")
    assert {a("On", x, TABLE), a("On", y, TABLE), a("On", Object("C", "obj"), B), a("On", B, TARGET)} <= atoms
    assert [o.name for o in system.objects] == ["robot", "table", "target", "T", "B", "C", "X", "Y"]


# ---- predicates on constructed states ------------------------------------------------------------------
def _with_block(state: np.ndarray, index: int, pos, yaw: float = 0.0, vel=(0.0, 0.0, 0.0)) -> np.ndarray:
    s = state.copy()
    row = 13 * (1 + index)
    s[row : row + 3] = pos
    s[row + 3 : row + 7] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
    s[row + 7 : row + 10] = vel
    return s


def _with_tcp_at(state: np.ndarray, pos, width: float, num_blocks: int = 4) -> np.ndarray:
    """The robot's joints (and controller target) set by IK so that the TCP is at ``pos``, top-down."""
    s = state.copy()
    q = top_down_joints(pos)
    robot = 13 * (1 + num_blocks)
    s[robot + 13 : robot + 20] = q
    s[robot + 20 : robot + 22] = width / 2
    s[-7:] = q
    return s


def test_initial_atoms_match_the_reference(tower: ObstacleTowerSystem, tower_env: ObstacleTowerEnv) -> None:
    atoms = atoms_of(tower, initial_state(tower, tower_env, 0))
    blocks = [T, B, C, D]
    expected = {a("GripperEmpty", ROBOT), a("IsTarget", TARGET), a("NotIsMovable", TABLE), a("NotIsMovable", TARGET)}
    expected |= {a("IsMovable", o) for o in blocks} | {a("NotIsTarget", o) for o in [TABLE, *blocks]}
    expected |= {a("NotHolding", ROBOT, o) for o in [TABLE, TARGET, *blocks]}
    expected |= {a("NothingOn", D), a("NothingOn", T)}
    expected |= {a("On", B, TARGET), a("On", C, B), a("On", D, C), a("On", T, TABLE), a("On", TARGET, TABLE)}
    assert atoms == expected  # the 26 atoms the reference measures
    assert tower.goal() == {a("On", T, TARGET), a("GripperEmpty", ROBOT)}
    tower.domain.check_predicates(tower.predicates)
    assert len(tower.ground_operators) == 6 * 6 * 6  # the paper's 216 ground skills


def test_on_thresholds(tower: ObstacleTowerSystem, tower_env: ObstacleTowerEnv) -> None:
    s = initial_state(tower, tower_env, 0)
    pad = s[0:3]
    far = (pad[0] - 0.2, pad[1], BLOCK_HALF)
    s = _with_block(s, 1, (0.0, 0.45, 2 * BLOCK_HALF + 0.3))  # B out of the way (in the air)
    s = _with_block(s, 2, (0.0, -0.45, BLOCK_HALF))
    s = _with_block(s, 3, (0.1, -0.45, BLOCK_HALF))
    on = lambda st, x, y: a("On", x, y) in atoms_of(tower, st)  # noqa: E731
    # T exactly on the pad, 4 mm above it (still On), 6 mm above (not), moving fast (not)
    assert on(_with_block(s, 0, (*pad[:2], PAD_TOP + BLOCK_HALF)), T, TARGET)
    assert on(_with_block(s, 0, (*pad[:2], PAD_TOP + BLOCK_HALF + 0.004)), T, TARGET)
    assert not on(_with_block(s, 0, (*pad[:2], PAD_TOP + BLOCK_HALF + 0.006)), T, TARGET)
    assert not on(_with_block(s, 0, (*pad[:2], PAD_TOP + BLOCK_HALF), vel=(0.2, 0, 0)), T, TARGET)
    # on the pad's edge: resting on the pad (the highest support), not on the table
    edge = _with_block(s, 0, (pad[0] + 0.03 + BLOCK_HALF - 0.004, pad[1], PAD_TOP + BLOCK_HALF))
    assert on(edge, T, TARGET) and not on(edge, T, TABLE)
    # just beside the pad (footprints apart): on the table
    beside = _with_block(s, 0, (pad[0] + 0.03 + BLOCK_HALF + 0.002, pad[1], BLOCK_HALF))
    assert on(beside, T, TABLE) and not on(beside, T, TARGET)
    # rotated 45 degrees, corner over the pad (separating-axis footprints, not bounding boxes)
    corner = 0.03 + BLOCK_HALF * math.sqrt(2) - 0.003
    rot = _with_block(s, 0, (pad[0] + corner, pad[1], PAD_TOP + BLOCK_HALF), yaw=math.pi / 4)
    assert on(rot, T, TARGET)
    diag_apart = _with_block(s, 0, (pad[0] + 0.032, pad[1] + 0.032 + BLOCK_HALF, BLOCK_HALF), yaw=0.0)
    assert on(diag_apart, T, TABLE)
    # stacking: T on D, 2 cm off-centre still overlaps
    d_top = (*far[:2], BLOCK_HALF)
    st = _with_block(_with_block(s, 3, d_top), 0, (far[0] + 0.02, far[1], 3 * BLOCK_HALF))
    atoms = atoms_of(tower, st)
    assert a("On", T, D) in atoms and a("NothingOn", D) not in atoms and a("NothingOn", T) in atoms


def test_holding_and_gripper_flags(tower: ObstacleTowerSystem, tower_env: ObstacleTowerEnv) -> None:
    s = initial_state(tower, tower_env, 0)
    t_pos = s[13:16].copy()
    s = _with_block(s, 0, t_pos)  # yaw 0, aligned with the top-down TCP
    closed = _with_tcp_at(s, t_pos, width=0.05)
    atoms = atoms_of(tower, closed)
    assert a("Holding", ROBOT, T) in atoms and a("GripperEmpty", ROBOT) not in atoms
    assert a("NotHolding", ROBOT, T) not in atoms and a("NotHolding", ROBOT, B) in atoms
    state = tower.state_from_array(closed[None])
    assert float(state.get(ROBOT, "holding")[0]) == 1.0 and float(state.get(ROBOT, "grip")[0]) == -1.0
    assert float(state.get(T, "held")[0]) == 1.0
    opened = atoms_of(tower, _with_tcp_at(s, t_pos, width=0.08))
    assert a("GripperEmpty", ROBOT) in opened and a("NotHolding", ROBOT, T) in opened
    off = atoms_of(tower, _with_tcp_at(s, t_pos + np.array([0.0, 0.0, 0.04]), width=0.05))
    assert a("GripperEmpty", ROBOT) in off
    # the task's own success test reads the same state through the same geometry
    tower_env.set_state(closed[None])
    assert not bool(tower_env.evaluate()["gripper_empty"][0])


# ---- state save / restore ------------------------------------------------------------------------------
def test_restore_round_trip_and_repeatability(tower: ObstacleTowerSystem, tower_env: ObstacleTowerEnv) -> None:
    rng = np.random.default_rng(0)
    initial_state(tower, tower_env, 3)
    for _ in range(15):
        tower_env.step(rng.uniform(-1, 1, (1, 8)).astype(np.float32))
    saved = tower.get_state(tower_env)
    assert saved.dtype == np.float64 and saved.shape == (1, 103)
    tower.set_state(tower_env, saved)
    assert np.abs(tower.get_state(tower_env) - saved).max() < 1e-7
    actions = rng.uniform(-1, 1, (20, 1, 8)).astype(np.float32)

    def replay(env: ObstacleTowerEnv) -> np.ndarray:
        tower.set_state(env, saved)
        for act in actions:
            env.step(act)
        return tower.get_state(env)

    first = replay(tower_env)
    for _ in range(7):  # an unrelated history in the same env: random steps, then a whole skill
        tower_env.step(rng.uniform(-1, 1, (1, 8)).astype(np.float32))
    initial_state(tower, tower_env, 4)
    assert run_op(tower, tower_env, "Unstack(robot, D, C)").reached
    second = replay(tower_env)
    other = tower.make_env(1)
    tower.reset(other, 9)  # a fresh env on another task, after its warm-up step
    third = replay(other)
    assert np.array_equal(first, second) and np.array_equal(first, third)
    # without the canonical restore (fresh PhysX system), PhysX's hidden contact state leaks through
    other.set_state(saved, canonical=False)
    assert np.abs(tower.get_state(other) - saved).max() < 1e-7
    # the controller target is part of the state: a restore brings back where the arm was heading
    assert not np.allclose(first[0, -7:], saved[0, -7:])


# ---- skills -------------------------------------------------------------------------------------------
def test_every_skill_from_typical_states(tower: ObstacleTowerSystem, tower_env: ObstacleTowerEnv) -> None:
    initial_state(tower, tower_env, 2)
    sequence = [
        "Unstack(robot, D, C)",
        "Stack(robot, D, T)",
        "Unstack(robot, C, B)",
        "Place(robot, C, table)",
        "PickFromTarget(robot, B, target)",
        "Place(robot, B, table)",
        "Unstack(robot, D, T)",
        "Place(robot, D, table)",
        "Pick(robot, T, table)",
        "PlaceInTarget(robot, T, target)",
    ]
    for name in sequence:
        rollout = run_op(tower, tower_env, name)
        assert rollout.reached, (name, rollout.steps)
        assert rollout.steps <= 45, (name, rollout.steps)
    result = tower_env.evaluate()
    assert bool(result["success"][0])


def test_place_releases_a_heavy_block_that_slipped_in_the_grasp() -> None:
    # Doubled mass with high friction (the test_heavy split): the block slips down in the fingers and lands
    # before the hand reaches its waypoint; Place must still let go (it used to hold on until timeout).
    system = ObstacleTowerSystem(block_mass=1.0, block_friction=1.8)
    env = system.make_env(1)
    initial_state(system, env, 40000)
    for name in ("Unstack(robot, D, C)", "Place(robot, D, table)"):
        rollout = run_op(system, env, name)
        assert rollout.reached, (name, rollout.steps)
        assert rollout.steps <= 45, (name, rollout.steps)


def test_grasp_survives_fast_motion(tower: ObstacleTowerSystem, tower_env: ObstacleTowerEnv) -> None:
    initial_state(tower, tower_env, 4)
    op = next(o for o in tower.ground_operators if str(o) == "Pick(robot, T, table)")
    controller = SkillController(tower.skill("Pick"), op)
    atoms = tower.abstract_state(tower_env)
    assert run_controller(tower, tower_env, controller, op.apply(atoms), 150).reached
    for _ in range(4):  # the skill keeps lifting: clear of the table before shaking
        tower_env.step(controller.act(tower.perceive(tower_env))[None])

    def rel() -> tuple[np.ndarray, bool]:
        st = tower.perceive(tower_env)
        tcp = np.array([float(st.get(ROBOT, f)[0]) for f in ("tcp_x", "tcp_y", "tcp_z")])
        pos = np.array([float(st.get(T, f)[0]) for f in ("x", "y", "z")])
        return pos - tcp, float(st.get(ROBOT, "holding")[0]) == 1.0

    start, held = rel()
    assert held
    slip = 0.0
    for t in range(40):  # full-rate zig-zag of every joint
        action = np.full((1, 8), -1.0, dtype=np.float32)
        action[0, :7] = (1 if (t // 4) % 2 == 0 else -1) * np.array([1, -0.5, 1, 0.5, 1, -1, 1])
        tower_env.step(action)
        now, held = rel()
        assert held, t
        slip = max(slip, float(np.linalg.norm(now - start)))
    assert slip < 0.003


def test_free_table_spot(tower: ObstacleTowerSystem, tower_env: ObstacleTowerEnv) -> None:
    initial_state(tower, tower_env, 1)
    assert run_op(tower, tower_env, "Unstack(robot, D, C)").reached
    sc = _Scene(tower.perceive(tower_env))
    d = sc.index(D)
    spot = free_table_spot(sc, d)
    assert spot is not None
    assert np.linalg.norm(spot - sc.pos[1, :2]) >= FREE_SPOT_PAD_DIST - 1e-9
    for k in range(2, len(sc.names)):
        if k != d:
            assert np.linalg.norm(spot - sc.pos[k, :2]) >= FREE_SPOT_BLOCK_DIST - 1e-9
    assert free_table_spot(sc, d) is not None and np.array_equal(free_table_spot(sc, d), spot)


def test_action_bound_is_respected(tower: ObstacleTowerSystem, tower_env: ObstacleTowerEnv) -> None:
    initial_state(tower, tower_env, 0)
    before = tower.get_state(tower_env)[0, -7:]
    tower_env.step(np.ones((1, 8), dtype=np.float32) * 5.0)  # clipped to the box
    after = tower.get_state(tower_env)[0, -7:]
    assert np.abs(after - before).max() <= MAX_JOINT_DELTA + 1e-6


# ---- planning ------------------------------------------------------------------------------------------
def test_pure_planning_small_tower(monkeypatch: pytest.MonkeyPatch) -> None:
    system = ObstacleTowerSystem(num_obstacles=1)
    config = PlannerConfig(max_nodes=1300, t_eval=150, max_expansions_per_node=1, restore_before_edges=True)
    episode = AbstractPlanner(system, config).solve(system.make_env(1), 10_000)
    assert episode.success, episode.failure
    assert [s.label.split("(")[0] for s in episode.segments] == ["PickFromTarget", "Place", "Pick", "PlaceInTarget"]
    assert 60 <= episode.plan_length <= 160
    # restoring the real env before each edge makes every edge repeat its planned simulation exactly
    assert [s.steps for s in episode.segments] == [s.planned_steps for s in episode.segments]
    assert episode.restore_steps == np.cumsum([0] + [s.steps for s in episode.segments[:-1]]).tolist()
    # the certificate replays the actions with the same restores
    from slap_bench.harness.results import episode_record
    from slap_bench.leaderboard.certificate import replay_episode
    from slap_bench.leaderboard.schema import EpisodeRecord

    record = EpisodeRecord.model_validate(episode_record(episode))
    restored_at: list[int] = []
    original = ObstacleTowerSystem.set_state
    monkeypatch.setattr(
        ObstacleTowerSystem, "set_state",
        lambda self, env, states: (restored_at.append(int(env.unwrapped.elapsed_steps[0]) - 1),
                                   original(self, env, states))[1],
    )
    certified = replay_episode(system, record, system.max_episode_steps)
    assert certified.passed, certified.failed_checks
    assert restored_at == episode.restore_steps  # elapsed_steps counts the warm-up step after reset


def test_throughput_measure() -> None:
    from slap_bench.harness.throughput import measure

    assert measure("obstacle_tower", 1, 20, predicates=True) > 0


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA GPU (physx_cuda)")
def test_gpu_batched_envs_match_cpu_tasks() -> None:
    env = ObstacleTowerEnv(num_envs=4, sim_backend="physx_cuda", obs_mode="none")
    env.reset(seed=[5, 6, 7, 8])
    result = env.evaluate()
    assert result["success"].shape == (4,)
    state = env.get_state()
    lay = sample_layout(np.random.RandomState(7), 3, 0)
    assert np.allclose(state[2, 0:2], lay.region_xy, atol=1e-5)


@pytest.mark.parametrize("env_name", ["obstacle_tower", "cluttered_drawer", "cleanup_table"])
def test_direct_cpu_state_read_equals_maniskills(env_name: str) -> None:
    from mani_skill.utils import common

    from slap_bench.harness.envs import ENVS
    from slap_bench.tasks.panda.env import sim_state_tensor

    system = ENVS[env_name].system_factory()()
    env = system.make_env(1)
    system.reset(env, 0)
    rng = np.random.default_rng(0)
    for _ in range(20):
        env.step(rng.uniform(-1, 1, (1, 8)).astype(np.float32))
        expected = common.flatten_state_dict(env.unwrapped.scene.get_sim_state(), use_torch=True)
        assert torch.equal(sim_state_tensor(env.unwrapped), expected)


TOWER_LIBRARY = Path(__file__).parent / "data" / "tower_default_seed0_library"


def test_the_committed_library_is_the_four_obstacle_entrys() -> None:
    """tests/data holds the shortcut library behind the four-obstacle SLAP entry (its policies and manifest;
    data.json keeps only the object types): its manifest hashes to the entry's checkpoint and it loads."""
    import hashlib
    import json

    from slap_bench.harness.presets import PRESETS
    from slap_bench.shortcuts.library import load_library

    entry = json.loads((Path(__file__).parents[1] / "leaderboards" / "obstacle_tower"
                        / "slap-default-test_four_obstacles.json").read_text())
    manifest = (TOWER_LIBRARY / "manifest.json").read_bytes()
    assert hashlib.sha256(manifest).hexdigest() == entry["runs"][0]["checkpoint_sha256"]
    learned = load_library(TOWER_LIBRARY, ObstacleTowerSystem(), PRESETS["obstacle_tower"]["default"].slap.ppo.net_arch)
    used = {sid for e in entry["runs"][0]["episodes"] for sid in e["shortcuts_used"]}
    assert len(learned) == 4 and used <= {sc.id for sc in learned}


def test_a_shared_shortcut_run_decides_each_edge_as_its_own_run_would(tower: ObstacleTowerSystem) -> None:
    """On PhysX too, one run of a shortcut sample towards all of its targets (Edge.rollout_key) gives every
    edge the outcome of simulating it alone: reached or not, the same steps and the same end state, bit for
    bit. Four samples of the largest group out of the start node of test task 10000 (11 targets each;
    measured: 2 of the 44 edges reached their targets)."""
    from collections import defaultdict

    from slap_bench import slap
    from slap_bench.harness.presets import PRESETS

    planner = slap.make_planner(tower, PRESETS["obstacle_tower"]["default"].slap, TOWER_LIBRARY)
    env = tower.make_env(1)
    tower.reset(env, 10_000)
    state, atoms = tower.get_state(env)[0], tower.abstract_state(env)
    env.close()
    graph = planner.graph(atoms)
    groups = defaultdict(list)
    for edge in graph.edges:
        if edge.rollout_key is not None and edge.source == 0:
            groups[edge.rollout_key].append(edge)
    largest = max(len(g) for g in groups.values())
    chosen = sorted((k for k, g in groups.items() if len(g) == largest), key=lambda k: (k[0], k[2]))[:4]
    assert largest > 1 and len(chosen) == 4
    reached = 0
    for key in chosen:
        edges = groups[key]
        run = planner.simulator.run_to_targets(edges[0].make_controller(), state, [graph.nodes[e.target] for e in edges],
                                               100)
        for edge in edges:
            alone = planner.simulator.run(edge.make_controller(), state, graph.nodes[edge.target], 100)
            shared = run.outcome(graph.nodes[edge.target], 100)
            assert alone.reached == (shared is not None), (key, edge.target)
            if shared is not None:
                assert alone.steps == shared[0] and np.array_equal(alone.end_state, shared[1])
                reached += 1
    assert reached > 0
