"""Cleanup Table (ManiSkill3): the task, its predicates, skills, state restore and Pure Planning."""

from __future__ import annotations

import math
from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest
import torch
from panda_states import top_down_joints

from slap_bench.abstractions.skills import SkillController
from slap_bench.abstractions.structs import GroundAtom, Object, format_atoms
from slap_bench.io import atomic_write_json, sha256_file
from slap_bench.planning.planner import AbstractPlanner, PlannerConfig
from slap_bench.planning.simulation import run_controller
from slap_bench.shortcuts.candidates import ShortcutCandidate, shortcut_id
from slap_bench.shortcuts.library import FORMAT_VERSION, Manifest, load_library
from slap_bench.shortcuts.mdp import PolicyController, grip_command, shortcut_actions
from slap_bench.shortcuts.pruning import PruningConfig, rollout_hits
from slap_bench.shortcuts.training import build_policy
from slap_bench.tasks.cleanup_table.env import (
    ABOVE_Z,
    BIN_FLOOR_TOP,
    ENV_ID,
    TOY_CLEARANCE,
    CleanupTableEnv,
    bin_drop_spots,
    mesh_points,
    sample_layout,
    state_dim_for,
    toy_assignment,
)
from slap_bench.tasks.cleanup_table.system import BIN, ROBOT, TABLE, WIPER, CleanupTableSystem, _CleanupScene
from slap_bench.tasks.obstacle_tower.env import ROBOT_BASE
from slap_bench.tasks.obstacle_tower.system import ArmSkill, hold_action
from slap_bench.tasks.panda.tool_plane import TOOL_PLANE_STEP, controller_tcp

DUCK, DINO, ROBOT_TOY = (Object(n, "obj") for n in ("duck", "dinosaur", "robot_toy"))


def a(pred: str, *objs: Object) -> GroundAtom:
    return GroundAtom(pred, objs)


@pytest.fixture(scope="module")
def cleanup() -> CleanupTableSystem:
    return CleanupTableSystem()


@pytest.fixture(scope="module")
def cleanup_env(cleanup: CleanupTableSystem) -> CleanupTableEnv:
    return cleanup.make_env(1)


def atoms_of(system: CleanupTableSystem, state: np.ndarray) -> frozenset:
    return system.abstract(system.state_from_array(state[None]))[0]


def initial_state(system: CleanupTableSystem, env: CleanupTableEnv, seed: int) -> np.ndarray:
    system.reset(env, seed)
    return system.get_state(env)[0]


def run_op(system: CleanupTableSystem, env: CleanupTableEnv, name: str, max_steps: int = 100):
    op = next(o for o in system.ground_operators if str(o) == name)
    atoms = system.abstract_state(env)
    assert op.applicable(atoms), (name, sorted(map(str, atoms)))
    return run_controller(system, env, SkillController(system.skill(op.name), op), op.apply(atoms), max_steps)


# ---- the task ------------------------------------------------------------------------------------------
def test_registered_and_batched_api(cleanup_env: CleanupTableEnv) -> None:
    env = gym.make(ENV_ID, num_envs=1, obs_mode="state", render_backend="none")
    obs, _ = env.reset(seed=3)
    assert obs.shape[0] == 1
    obs, reward, terminated, truncated, info = env.step(hold_action(1))
    assert reward.shape == terminated.shape == info["success"].shape == (1,)
    assert not bool(info["success"][0]) and int(info["objects_in_bin"][0]) == 0
    env.close()
    space = cleanup_env.single_action_space
    assert space.shape == (8,) and np.all(space.low == -1) and np.all(space.high == 1)
    assert cleanup_env.state_dim == state_dim_for(3) == 93
    assert list(cleanup_env.state_layout) == [
        "toy0",
        "toy1",
        "toy2",
        "wiper",
        "robot",
        "controller_target",
        "mesh_ids",
    ]


def test_reset_is_deterministic_and_collision_free(
    cleanup: CleanupTableSystem, cleanup_env: CleanupTableEnv
) -> None:
    s1 = initial_state(cleanup, cleanup_env, 5)
    s2 = initial_state(cleanup, cleanup_env, 6)
    s3 = initial_state(cleanup, cleanup_env, 5)
    assert np.array_equal(s1, s3) and not np.allclose(s1, s2)
    toy_pts = [p.numpy().astype(np.float64) for p in mesh_points(cleanup.toy_names)]
    wiper_pts = mesh_points(["wiper"])[0].numpy().astype(np.float64)
    lay = sample_layout(np.random.RandomState(5), toy_pts, wiper_pts)
    for k in range(3):
        assert np.allclose(s1[13 * k : 13 * k + 2], lay.toys[k, :2], atol=3e-3)  # one settle step later
    assert np.allclose(s1[39:41], lay.wiper[:2], atol=3e-3)
    radii = [np.linalg.norm(p[:, :2], axis=1).max() + TOY_CLEARANCE for p in toy_pts]
    for i in range(3):
        for j in range(i):
            assert np.linalg.norm(lay.toys[i, :2] - lay.toys[j, :2]) >= radii[i] + radii[j]
    assert atoms_of(cleanup, s1) == atoms_of(cleanup, s2)  # same abstract task, different geometry
    assert np.array_equal(s1[-3:], [0, 1, 2])  # mesh ids of the slots


def test_per_env_mesh_assignment() -> None:
    # slot k of env i holds toys[(i * K + k) % len(toys)]: different meshes per env in every slot
    pool = ("duck", "dinosaur", "robot_toy", "car", "bear")
    assignment = toy_assignment(pool, 3, 4)
    assert assignment[0] == [0, 1, 2] and assignment[1] == [3, 4, 0]
    assert all(len(set(row)) == 3 for row in assignment)
    assert len({tuple(row) for row in assignment}) == 4
    assert {assignment[i][0] for i in range(4)} == {0, 3, 1, 4}


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"num_toys": 0}, r"num_toys must be an integer in \[1, 6\], got 0"),
        ({"num_toys": 7}, r"num_toys .* got 7"),
        ({"num_toys": 1.5}, r"num_toys .* got 1.5"),
        ({"num_toys": True}, r"num_toys .* got True"),
        ({"num_toys": 4}, r"num_toys=4 needs at least that many toys, got 3"),
        ({"toys": ("duck", "teapot")}, r"unknown toy 'teapot'; valid toys: \['bear', 'car', 'dinosaur'"),
        ({"toys": ("duck", "duck")}, r"toys must be distinct"),
        ({"toys": "duck"}, r"toys must be a non-empty sequence of mesh names from \["),
        ({"toys": ("wiper",)}, r"unknown toy 'wiper'"),
        ({"toy_mass": 0.0}, r"toy_mass must be a number in \[0.01, 0.5\], got 0.0"),
        ({"friction": float("nan")}, r"friction .* got nan"),
        ({"control_mode": "pd_ee_delta_pose"}, r"control_mode must be 'pd_joint_target_delta_pos'"),
        ({"robot_uids": "panda"}, r"robot_uids must be 'panda_slap_tower'"),
    ],
)
def test_bad_kwargs_raise(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        CleanupTableEnv(num_envs=1, **kwargs)


# ---- predicates on constructed states ------------------------------------------------------------------
def _with_object(state: np.ndarray, index: int, pos, yaw: float = 0.0, vel=(0.0, 0.0, 0.0)) -> np.ndarray:
    s = state.copy()
    row = 13 * index
    s[row : row + 3] = pos
    s[row + 3 : row + 7] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
    s[row + 7 : row + 10] = vel
    return s


def _with_tcp_at(state: np.ndarray, pos, width: float, yaw: float = 0.0, num_toys: int = 3) -> np.ndarray:
    s = state.copy()
    q = top_down_joints(pos, yaw)
    robot = 13 * (num_toys + 1)
    s[robot + 13 : robot + 20] = q
    s[robot + 20 : robot + 22] = width / 2
    s[robot + 31 : robot + 38] = q
    return s


def _bottom_offset(system: CleanupTableSystem, state: np.ndarray, index: int) -> float:
    st = system.state_from_array(state[None])
    obj = st.features["obj"][0, 2 + index]
    return float(obj[2] - obj[14])  # origin height above the lowest point (upright)


def test_initial_atoms(cleanup: CleanupTableSystem, cleanup_env: CleanupTableEnv) -> None:
    atoms = atoms_of(cleanup, initial_state(cleanup, cleanup_env, 0))
    movables = [DUCK, DINO, ROBOT_TOY, WIPER]
    expected = {
        a("GripperEmpty", ROBOT),
        a("HandReadyPick", ROBOT),
        a("NotIsMovable", TABLE),
        a("NotIsMovable", BIN),
    }
    expected |= {a("IsMovable", o) for o in movables} | {a("On", o, TABLE) for o in movables}
    expected |= {a("NotReadyPick", ROBOT, o) for o in movables} | {
        a("NotAboveEverything", o) for o in movables
    }
    expected |= {a("NotHolding", ROBOT, o) for o in [TABLE, BIN, *movables]}
    assert atoms == expected
    assert cleanup.goal() == {a("On", o, BIN) for o in movables} | {a("GripperEmpty", ROBOT)}
    cleanup.domain.check_predicates(cleanup.predicates)
    assert [o.name for o in cleanup.objects] == [
        "robot",
        "table",
        "bin",
        "duck",
        "dinosaur",
        "robot_toy",
        "wiper",
    ]
    assert len(cleanup.ground_operators) == 6 + 6 * 6 + 6 + 6 * 6  # Reach, Grasp, Lift, Drop


def test_on_table_bin_and_above(cleanup: CleanupTableSystem, cleanup_env: CleanupTableEnv) -> None:
    s = initial_state(cleanup, cleanup_env, 0)
    h = _bottom_offset(cleanup, s, 0)
    on = lambda st, x, y: a("On", x, y) in atoms_of(cleanup, st)  # noqa: E731
    assert on(_with_object(s, 0, (-0.1, 0.1, h + 0.004)), DUCK, TABLE)
    assert not on(_with_object(s, 0, (-0.1, 0.1, h + 0.008)), DUCK, TABLE)  # 8 mm up: not touching
    assert not on(_with_object(s, 0, (-0.1, 0.1, h), vel=(0.3, 0, 0)), DUCK, TABLE)  # sliding
    assert not on(_with_object(s, 0, (-0.1, 0.32, h)), DUCK, TABLE)  # past the table's edge
    in_bin = _with_object(s, 0, (-0.2, 0.45, BIN_FLOOR_TOP + h))
    assert on(in_bin, DUCK, BIN) and not on(in_bin, DUCK, TABLE)
    assert on(_with_object(s, 0, (-0.2, 0.45, BIN_FLOOR_TOP + h + 0.05)), DUCK, BIN)  # resting on another toy
    assert not on(_with_object(s, 0, (-0.2, 0.45, 0.05)), DUCK, BIN)  # above the rim
    assert not on(_with_object(s, 0, (-0.2, 0.315, BIN_FLOOR_TOP + h)), DUCK, BIN)  # in the near wall
    above = atoms_of(cleanup, _with_object(s, 0, (-0.1, 0.1, ABOVE_Z + h + 0.01)))
    assert a("AboveEverything", DUCK) in above and a("NotAboveEverything", DUCK) not in above
    below = atoms_of(cleanup, _with_object(s, 0, (-0.1, 0.1, ABOVE_Z + h - 0.01)))
    assert a("AboveEverything", DUCK) not in below and a("NotAboveEverything", DUCK) in below
    # the env's success test reads the same geometry
    done = s
    for k, xy in enumerate([(-0.3, 0.40), (-0.2, 0.40), (-0.1, 0.40)]):
        done = _with_object(done, k, (*xy, BIN_FLOOR_TOP + _bottom_offset(cleanup, s, k)))
    done = _with_object(done, 3, (-0.2, 0.5, BIN_FLOOR_TOP + _bottom_offset(cleanup, s, 3)))
    assert cleanup.goal() <= atoms_of(cleanup, done)
    cleanup_env.set_state(done[None])
    assert bool(cleanup_env.evaluate()["success"][0])
    cleanup_env.set_state(s[None])
    assert not bool(cleanup_env.evaluate()["success"][0])


def test_ready_pick_hand_ready_and_holding(cleanup: CleanupTableSystem, cleanup_env: CleanupTableEnv) -> None:
    s = initial_state(cleanup, cleanup_env, 0)
    duck = s[0:3].copy()
    s = _with_object(s, 0, duck)
    hover = atoms_of(cleanup, _with_tcp_at(s, duck + [0, 0, 0.03], width=0.08))
    assert a("ReadyPick", ROBOT, DUCK) in hover and a("HandReadyPick", ROBOT) not in hover
    assert a("NotReadyPick", ROBOT, DUCK) not in hover and a("NotReadyPick", ROBOT, DINO) in hover
    closed_above = atoms_of(cleanup, _with_tcp_at(s, duck + [0, 0, 0.03], width=0.05))
    assert a("ReadyPick", ROBOT, DUCK) not in closed_above  # fingers must be open
    high = atoms_of(cleanup, _with_tcp_at(s, duck + [0, 0, 0.15], width=0.08))
    assert a("HandReadyPick", ROBOT) in high and a("ReadyPick", ROBOT, DUCK) not in high
    aside = atoms_of(cleanup, _with_tcp_at(s, duck + [0.04, 0, 0.03], width=0.08))
    assert a("HandReadyPick", ROBOT) in aside and a("ReadyPick", ROBOT, DUCK) not in aside
    grasp = atoms_of(cleanup, _with_tcp_at(s, duck, width=0.03))
    assert a("Holding", ROBOT, DUCK) in grasp and a("GripperEmpty", ROBOT) not in grasp
    assert a("NotHolding", ROBOT, DUCK) not in grasp and a("NotHolding", ROBOT, DINO) in grasp
    assert a("GripperEmpty", ROBOT) in atoms_of(cleanup, _with_tcp_at(s, duck, width=0.08))  # open: not held
    assert a("GripperEmpty", ROBOT) in atoms_of(cleanup, _with_tcp_at(s, duck + [0, 0, 0.05], width=0.03))
    st = cleanup.state_from_array(_with_tcp_at(s, duck, width=0.03)[None])
    assert float(st.get(ROBOT, "holding")[0]) == 1.0 and float(st.get(DUCK, "held")[0]) == 1.0


# ---- state save / restore ------------------------------------------------------------------------------
def test_restore_round_trip_and_repeatability(
    cleanup: CleanupTableSystem, cleanup_env: CleanupTableEnv
) -> None:
    rng = np.random.default_rng(0)
    initial_state(cleanup, cleanup_env, 3)
    assert run_op(cleanup, cleanup_env, "Reach(robot, duck)").reached
    saved = cleanup.get_state(cleanup_env)
    assert saved.dtype == np.float64 and saved.shape == (1, 93)
    cleanup.set_state(cleanup_env, saved)
    assert np.abs(cleanup.get_state(cleanup_env) - saved).max() < 1e-7
    actions = rng.uniform(-1, 1, (25, 1, 8)).astype(np.float32)

    def replay(env: CleanupTableEnv) -> np.ndarray:
        cleanup.set_state(env, saved)
        for act in actions:
            env.step(act)
        return cleanup.get_state(env)

    first = replay(cleanup_env)
    initial_state(cleanup, cleanup_env, 4)  # an unrelated history in the same env
    for _ in range(10):
        cleanup_env.step(rng.uniform(-1, 1, (1, 8)).astype(np.float32))
    second = replay(cleanup_env)
    assert np.array_equal(first, second)
    assert not np.allclose(first[0, 83:90], saved[0, 83:90])  # the controller target moved and is restored
    bad = saved.copy()
    bad[0, -1] = 0.0  # a state of another toy set
    with pytest.raises(ValueError, match="another toy set"):
        cleanup_env.set_state(bad)


# ---- skills -------------------------------------------------------------------------------------------
def test_every_skill_from_typical_states(cleanup: CleanupTableSystem, cleanup_env: CleanupTableEnv) -> None:
    initial_state(cleanup, cleanup_env, 2)
    sequence = [
        "Reach(robot, dinosaur)",
        "Grasp(robot, dinosaur, table)",
        "Lift(robot, dinosaur)",
        "Drop(robot, dinosaur, table)",
        "Reach(robot, dinosaur)",
        "Grasp(robot, dinosaur, table)",
        "Lift(robot, dinosaur)",
        "Drop(robot, dinosaur, bin)",
        "Reach(robot, wiper)",
        "Grasp(robot, wiper, table)",
        "Lift(robot, wiper)",
        "Drop(robot, wiper, bin)",
    ]
    for name in sequence:
        rollout = run_op(cleanup, cleanup_env, name)
        assert rollout.reached, (name, rollout.steps)
        assert rollout.steps <= 45, (name, rollout.steps)
    result = cleanup_env.evaluate()
    assert int(result["objects_in_bin"][0]) == 2 and not bool(result["success"][0])
    sc = _CleanupScene(cleanup.perceive(cleanup_env))
    assert sc.in_bin(sc.index(DINO)) and sc.in_bin(sc.index(WIPER))


def test_bin_spots_are_inside_and_reachable() -> None:
    spots = bin_drop_spots()
    assert len(spots) >= 4
    assert np.all(np.linalg.norm(spots - np.asarray(ROBOT_BASE[:2]), axis=1) <= 0.66)
    assert np.all((spots[:, 1] > 0.32 + 0.05) & (spots[:, 1] < 0.58 - 0.05))


# ---- planning ------------------------------------------------------------------------------------------
def test_pure_planning_one_toy() -> None:
    system = CleanupTableSystem(num_toys=1)
    planner = AbstractPlanner(system, PlannerConfig(max_nodes=1300, t_eval=100, max_expansions_per_node=1))
    env = system.make_env(1)
    episode = planner.solve(env, 10_000)
    assert episode.success, episode.failure
    labels = [s.label.split("(")[0] for s in episode.segments]
    assert labels == ["Reach", "Grasp", "Lift", "Drop"] * 2
    assert 80 <= episode.plan_length <= 200
    assert bool(env.evaluate()["success"][0])


def test_sweeping_with_the_held_wiper_is_possible(
    cleanup: CleanupTableSystem, cleanup_env: CleanupTableEnv
) -> None:
    """SLAP's shortcut must be physically possible: with the wiper held, two straight sweeps along +y
    push every toy over the table's edge into the bin (no toy is grasped)."""
    initial_state(cleanup, cleanup_env, 0)
    assert run_op(cleanup, cleanup_env, "Reach(robot, wiper)").reached
    assert run_op(cleanup, cleanup_env, "Grasp(robot, wiper, table)").reached
    sc = _CleanupScene(cleanup.perceive(cleanup_env))
    blade_z = 0.006 + sc.tcp[2] - sc.bottom[sc.index(WIPER)]  # TCP height with the blade 6 mm up

    def go(goal: list[float], speed: float, max_steps: int = 120) -> None:
        for _ in range(max_steps):
            now = _CleanupScene(cleanup.perceive(cleanup_env))
            if np.linalg.norm(now.tcp - np.asarray(goal)) < 0.005:
                return
            cleanup_env.step(ArmSkill._move(now, np.asarray(goal), 0.0, -1.0, vmax=speed)[None])

    for x in (-0.19, -0.05):  # the blade is 18 cm long; the toys lie in x in [-0.25, 0]
        go([x, -0.12, blade_z + 0.12], 0.04)
        go([x, -0.05, blade_z], 0.03)
        go([x, 0.33, blade_z], 0.02)
        go([x, 0.25, blade_z + 0.12], 0.04)
    for _ in range(10):  # hold still while the toys come to rest
        now = _CleanupScene(cleanup.perceive(cleanup_env))
        cleanup_env.step(ArmSkill._move(now, now.tcp, None, -1.0)[None])
    atoms = cleanup.abstract_state(cleanup_env)
    assert {a("On", o, BIN) for o in (DUCK, DINO, ROBOT_TOY)} | {a("Holding", ROBOT, WIPER)} <= atoms


@pytest.fixture(scope="module")
def wiper_held(cleanup: CleanupTableSystem, cleanup_env: CleanupTableEnv) -> np.ndarray:
    """Task 0 after Reach(wiper) and Grasp(wiper): where the sweep shortcuts start."""
    initial_state(cleanup, cleanup_env, 0)
    assert run_op(cleanup, cleanup_env, "Reach(robot, wiper)").reached
    assert run_op(cleanup, cleanup_env, "Grasp(robot, wiper, table)").reached
    return cleanup.get_state(cleanup_env)[0]


def test_tool_plane_actions_slide_the_held_wiper(
    cleanup: CleanupTableSystem, cleanup_env: CleanupTableEnv, wiper_held: np.ndarray
) -> None:
    """The ``tool_plane`` action map moves the commanded TCP by ``TOOL_PLANE_STEP`` per step and axis at
    the start state's height and yaw, repeats its grip command, and emits actions of the shared box."""
    cleanup.set_state(cleanup_env, wiper_held[None])
    actions = shortcut_actions(cleanup, "tool_plane")
    assert actions.dim == 2
    state = cleanup.perceive(cleanup_env)
    actions.reset(state)
    grip = grip_command(cleanup, state)
    _, _, start, yaw = controller_tcp(state)
    for _ in range(20):
        action = actions(state, np.array([0.5, 1.0]))
        assert action.shape == (8,) and np.abs(action).max() <= 1.0 and action[7] == grip
        np.testing.assert_array_equal(actions(state, np.array([[0.5, 1.0]])), action[None])  # batched: (B, 2)
        cleanup_env.step(action[None])
        state = cleanup.perceive(cleanup_env)
    _, _, end, end_yaw = controller_tcp(state)
    moved = (end - start)[0].numpy()
    np.testing.assert_allclose(moved, [20 * 0.5 * TOOL_PLANE_STEP, 20 * TOOL_PLANE_STEP, 0.0], atol=0.01)
    assert abs(float(end_yaw[0] - yaw[0])) < 0.02
    assert a("Holding", ROBOT, WIPER) in cleanup.abstract_state(cleanup_env)
    with pytest.raises(ValueError, match="valid: joint, tool_plane"):
        shortcut_actions(cleanup, "planar")


def test_pruning_rolls_out_through_the_tool_plane_map(cleanup: CleanupTableSystem, wiper_held: np.ndarray) -> None:
    """Pruning's random actions can go through a policy action map, with OU noise: a few tool-plane steps
    keep the wiper held (the source is hit at once), and no rollout reaches the empty abstract state."""
    source = atoms_of(cleanup, wiper_held)
    same = ShortcutCandidate(shortcut_id(source, source), source, source, wiper_held[None])
    never = ShortcutCandidate(shortcut_id(source, frozenset()), source, frozenset(), wiper_held[None])
    config = PruningConfig(n_rollout=2, t_rollout=3, k_rollout=1, actions="tool_plane", noise="ou")
    hits, steps = rollout_hits(cleanup, [same, never], config, seed=0)
    assert hits == {same.id: 2, never.id: 0} and steps == 2 * 3
    with pytest.raises(ValueError, match="unknown shortcut action kind 'wrist'.*valid: joint, tool_plane"):
        rollout_hits(cleanup, [same], replace(config, actions="wrist"), seed=0)


def test_library_loads_a_tool_plane_policy(cleanup: CleanupTableSystem, wiper_held: np.ndarray, tmp_path) -> None:
    """A manifest entry records its policy's action map; the library builds the policy with that map's
    action size, and its controller emits the env's 8-D actions."""
    objects = cleanup.policy_objects({WIPER})
    obs_dim = sum(cleanup.feature_dim(o.type) for o in objects)
    net_arch = (8, 8)
    (tmp_path / "sc").mkdir()
    torch.save(build_policy(obs_dim, 2, net_arch).state_dict(), tmp_path / "sc" / "policy.pt")
    atomic_write_json(tmp_path / "data.json", {"version": FORMAT_VERSION, "candidates": [],
                                               "object_types": {o.name: o.type for o in cleanup.objects}})
    source = atoms_of(cleanup, wiper_held)
    entry = {"status": "done", "source": format_atoms(source), "target": format_atoms(source),
             "policy_objects": [o.name for o in objects], "policy": "sc/policy.pt",
             "policy_sha256": sha256_file(tmp_path / "sc" / "policy.pt"), "eval_success": 1.0, "actions": "tool_plane"}
    Manifest(tmp_path).record("sc", entry)
    (learned,) = load_library(tmp_path, cleanup, net_arch)
    assert learned.actions == "tool_plane" and learned.policy.action_space.shape == (2,)
    controller = PolicyController(cleanup, learned.policy, learned.policy_objects, "sc", actions=learned.actions)
    state = cleanup.state_from_array(wiper_held[None])
    controller.reset(state)
    action = controller.act(state)
    assert action.shape == (8,) and action[7] == grip_command(cleanup, state)
    Manifest(tmp_path).record("sc", {**entry, "actions": "wrist"})
    with pytest.raises(ValueError, match="'wrist'.*valid: joint, tool_plane"):
        load_library(tmp_path, cleanup, net_arch)


def test_sweep_exploration_probe() -> None:
    """``scripts/probe_sweep_exploration.py`` (docs/results.md's evidence that random rollouts do not find the full
    sweep): one JSON line per noise kind whose histogram counts every rollout; bad noise kinds and tasks
    outside the train split fail with the valid choices."""
    import json
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "scripts" / "probe_sweep_exploration.py"
    out = subprocess.run([sys.executable, str(script), "--rollouts", "2", "--steps", "12", "--noise", "iid", "repeat5",
                          "planar_repeat5"], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    rows = [json.loads(line) for line in out.stdout.splitlines()]
    assert [r["noise"] for r in rows] == ["iid", "repeat5", "planar_repeat5"]
    for row in rows:
        assert row["task"] == 0 and len(row["most_toys_in_bin_histogram"]) == 4
        assert sum(row["most_toys_in_bin_histogram"]) == 2 and 0 <= row["all_toys"] <= 2
        assert 0 <= row["exact_one_toy_push"] <= 2 and isinstance(row["one_toy_mismatches"], dict)
        assert 0 <= row["wiper_held_throughout"] <= 2
    for noise in ("pink", "planar_pink"):
        bad = subprocess.run([sys.executable, str(script), "--noise", noise], capture_output=True, text=True,
                             timeout=300)
        assert bad.returncode != 0 and f"'{noise}'" in bad.stderr and "repeat10" in bad.stderr
    bad = subprocess.run([sys.executable, str(script), "--tasks", "10000"], capture_output=True, text=True, timeout=300)
    assert bad.returncode != 0 and "10000" in bad.stderr and "train split" in bad.stderr


def test_sweep_target_moves_only_the_toys_into_the_bin(cleanup: CleanupTableSystem) -> None:
    """The probe's shortcut target: the first N toys' On(table) replaced by On(bin), everything else kept."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "scripts" / "probe_sweep_exploration.py"
    spec = importlib.util.spec_from_file_location("probe_sweep_exploration", path)
    probe = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
    spec.loader.exec_module(probe)  # type: ignore[union-attr]
    source = frozenset({a("Holding", ROBOT, WIPER), *(a("On", o, TABLE) for o in (DUCK, DINO, ROBOT_TOY))})
    target = probe.sweep_target(cleanup, source, 2)
    assert source - target == {a("On", DUCK, TABLE), a("On", DINO, TABLE)}
    assert target - source == {a("On", DUCK, BIN), a("On", DINO, BIN)}
    second = probe.sweep_target(cleanup, source, 1, first=1)  # the one-toy push of the second toy
    assert source - second == {a("On", DINO, TABLE)} and second - source == {a("On", DINO, BIN)}
