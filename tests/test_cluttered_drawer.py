"""Cluttered Drawer (ManiSkill3): the task, its drawer articulation, predicates, skills, state restore and
Pure Planning."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
import torch
from panda_states import top_down_joints

from slap_bench.abstractions.skills import SkillController
from slap_bench.abstractions.structs import GroundAtom, Object
from slap_bench.planning.planner import AbstractPlanner, PlannerConfig
from slap_bench.planning.simulation import run_controller
from slap_bench.tasks.cluttered_drawer.env import (
    BLOCK_HALF,
    DRAWER_FLOOR_Z,
    ENV_ID,
    ClutteredDrawerEnv,
    drawer_centre_xy,
    sample_layout,
    state_dim_for,
)
from slap_bench.tasks.cluttered_drawer.system import (
    DRAWER,
    ROBOT,
    SPOT_T_DIST,
    TABLE,
    ClutteredDrawerSystem,
    fingers_fit,
    grasp_yaw,
)
from slap_bench.tasks.obstacle_tower.system import _Scene, hold_action

T, B, C, D, E = (Object(n, "obj") for n in "TBCDE")
BLOCK_Z = DRAWER_FLOOR_Z + BLOCK_HALF
ROBOT_ROW = 13 * 5  # the Panda's 31 state columns follow the five blocks' 13 each


def a(pred: str, *objs: Object) -> GroundAtom:
    return GroundAtom(pred, objs)


@pytest.fixture(scope="module")
def drawer() -> ClutteredDrawerSystem:
    return ClutteredDrawerSystem()


@pytest.fixture(scope="module")
def drawer_env(drawer: ClutteredDrawerSystem) -> ClutteredDrawerEnv:
    return drawer.make_env(1)


def atoms_of(system: ClutteredDrawerSystem, state: np.ndarray) -> frozenset:
    return system.abstract(system.state_from_array(state[None]))[0]


def initial_state(system: ClutteredDrawerSystem, env: ClutteredDrawerEnv, seed: int) -> np.ndarray:
    system.reset(env, seed)
    return system.get_state(env)[0]


def run_op(system: ClutteredDrawerSystem, env: ClutteredDrawerEnv, name: str, max_steps: int = 100):
    op = next(o for o in system.ground_operators if str(o) == name)
    atoms = system.abstract_state(env)
    assert op.applicable(atoms), (name, sorted(map(str, atoms)))
    return run_controller(system, env, SkillController(system.skill(op.name), op), op.apply(atoms), max_steps)


def _with_block(state: np.ndarray, index: int, pos, yaw: float = 0.0) -> np.ndarray:
    s = state.copy()
    row = 13 * index
    s[row : row + 3] = pos
    s[row + 3 : row + 7] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
    s[row + 7 : row + 13] = 0.0
    return s


def _with_tcp_at(state: np.ndarray, pos, width: float, yaw: float = 0.0) -> np.ndarray:
    """The robot's joints (and controller target) set by IK so that the TCP is at ``pos``, top-down."""
    s = state.copy()
    q = top_down_joints(pos, yaw, iterations=200)
    s[ROBOT_ROW + 13 : ROBOT_ROW + 20] = q
    s[ROBOT_ROW + 20 : ROBOT_ROW + 22] = width / 2
    s[-7:] = q
    return s


# ---- the task ------------------------------------------------------------------------------------------
def test_registered_and_batched_api(drawer_env: ClutteredDrawerEnv) -> None:
    env = gym.make(ENV_ID, num_envs=1, obs_mode="state", render_backend="none")
    obs, _ = env.reset(seed=3)
    assert obs.shape[0] == 1
    obs, reward, terminated, truncated, info = env.step(hold_action(1))
    assert reward.shape == terminated.shape == info["success"].shape == (1,)
    assert not bool(info["success"][0]) and bool(info["t_in_drawer"][0])
    env.close()
    space = drawer_env.single_action_space
    assert space.shape == (8,) and np.all(space.low == -1) and np.all(space.high == 1)
    assert drawer_env.state_dim == state_dim_for(5) == 118
    assert list(drawer_env.state_layout) == ["T", "B", "C", "D", "E", "robot", "cabinet", "controller_target"]


def test_drawer_is_an_open_prismatic_articulation(drawer: ClutteredDrawerSystem, drawer_env: ClutteredDrawerEnv) -> None:
    initial_state(drawer, drawer_env, 0)
    joint = drawer_env.drawer_joint
    assert joint.name == "drawer_slide" and joint.type[0] == "prismatic"
    assert drawer_env.cabinet.qpos.shape == (1, 1)  # one degree of freedom
    for _ in range(20):
        drawer_env.step(hold_action(1))
    assert abs(float(drawer_env.cabinet.qpos[0, 0]) - 0.25) < 2e-3  # opened at reset, held by its drive
    state = drawer.state_from_array(drawer.get_state(drawer_env))
    assert np.allclose([float(state.get(DRAWER, f)[0]) for f in "xyz"], [*drawer_centre_xy(0.25, 0.0), DRAWER_FLOOR_Z],
                       atol=2e-3)
    # the drawer_open kwarg moves the drawer and its contents (blocks are sampled relative to it)
    system = ClutteredDrawerSystem(drawer_open=0.23)
    env = system.make_env(1)
    s = initial_state(system, env, 0)
    assert abs(float(env.cabinet.qpos[0, 0]) - 0.23) < 2e-3
    assert s[0] - initial_state(drawer, drawer_env, 0)[0] == pytest.approx(0.02, abs=2e-3)
    assert a("On", T, DRAWER) in atoms_of(system, s)


def test_reset_is_deterministic_per_seed(drawer: ClutteredDrawerSystem, drawer_env: ClutteredDrawerEnv) -> None:
    s1 = initial_state(drawer, drawer_env, 5)
    s2 = initial_state(drawer, drawer_env, 6)
    s3 = initial_state(drawer, drawer_env, 5)
    assert np.array_equal(s1, s3)
    assert not np.allclose(s1, s2)
    lay = sample_layout(np.random.RandomState(5), 0)
    for i in range(5):
        assert np.allclose(s1[13 * i : 13 * i + 2], lay[i, :2], atol=2e-3)
    # the blockers sit 2.7 half sizes from T on its four sides (a gap of 1.75 cm, jitter 2 mm)
    gaps = np.abs(lay[1:5, :2] - lay[0, :2]).max(axis=1) - 2 * BLOCK_HALF
    assert np.all((gaps > 0.013) & (gaps < 0.022))
    assert atoms_of(drawer, s1) == atoms_of(drawer, s2)  # same abstract task, different geometry


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"num_clutter": 4}, r"num_clutter must be an integer in \[0, 3\], got 4"),
        ({"num_clutter": 1.0}, r"num_clutter .* got 1.0"),
        ({"drawer_open": 0.5}, r"drawer_open must be a number in \[0.23, 0.3\], got 0.5"),
        ({"cabinet_y": float("nan")}, r"cabinet_y .* got nan"),
        ({"control_mode": "pd_ee_delta_pose"}, r"control_mode must be 'pd_joint_target_delta_pos'"),
        ({"robot_uids": "panda"}, r"robot_uids must be 'panda_slap_tower'"),
    ],
)
def test_bad_kwargs_raise(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        ClutteredDrawerEnv(num_envs=1, **kwargs)


def test_bad_noise_raises() -> None:
    with pytest.raises(ValueError, match=r"0.0 <= noise_low <= noise_high <= 4.0, got noise_low=2, noise_high=1"):
        ClutteredDrawerSystem(noise_low=2, noise_high=1)
    with pytest.raises(ValueError, match=r"got noise_low=0.5, noise_high=None"):
        ClutteredDrawerSystem(noise_low=0.5)


def test_clutter_builds_and_never_blocks() -> None:
    system = ClutteredDrawerSystem(num_clutter=3)
    env = system.make_env(1)
    for seed in (20_000, 20_001):
        s = initial_state(system, env, seed)
        atoms = atoms_of(system, s)
        clutter = [Object(n, "obj") for n in "XYZ"]
        assert {a("On", o, DRAWER) for o in clutter} <= atoms
        assert not any(x in atom.objects for atom in atoms if atom.predicate.startswith("Blocking") for x in clutter)
        assert {a(f"Blocking{side}", o, T) for side, o in zip(("Front", "Back", "Left", "Right"), (B, C, D, E),
                                                                strict=True)} <= atoms
    assert [o.name for o in system.objects] == ["robot", "table", "drawer", "T", "B", "C", "D", "E", "X", "Y", "Z"]


# ---- predicates ----------------------------------------------------------------------------------------
def test_initial_atoms_match_the_reference(drawer: ClutteredDrawerSystem, drawer_env: ClutteredDrawerEnv) -> None:
    atoms = atoms_of(drawer, initial_state(drawer, drawer_env, 0))
    blocks = [T, B, C, D, E]
    # the reference's measured initial atoms
    assert {a("BlockingFront", B, T), a("BlockingBack", C, T), a("BlockingLeft", D, T), a("BlockingRight", E, T),
            a("HandReadyPick", ROBOT), a("GripperEmpty", ROBOT)} <= atoms
    assert {a("On", o, DRAWER) for o in blocks} | {a("NotReadyPick", ROBOT, o) for o in blocks} <= atoms
    assert not any(a(f"{side}Clear", T) in atoms for side in ("Left", "Right", "Front", "Back"))
    assert {a("IsTable", TABLE), a("IsDrawer", DRAWER), a("IsTargetObject", T), a("NotIsMovable", DRAWER)} <= atoms
    assert sum(atom.predicate.startswith("Blocking") for atom in atoms) == 4
    assert not any(atom.predicate in ("ReadyPick", "Holding", "On") and TABLE in atom.objects for atom in atoms)
    assert drawer.goal() == {a("On", T, TABLE), a("GripperEmpty", ROBOT)}
    drawer.domain.check_predicates(drawer.predicates)
    assert {op.name for op in drawer.domain.operators} == {"Reach", "GraspFrontBack", "GraspLeftRight", "GraspFullClear", "GraspNonTarget", "PlaceTarget",
                     "PlaceFrontObject", "PlaceBackObject", "PlaceLeftObject", "PlaceRightObject"}


def test_blocking_thresholds(drawer: ClutteredDrawerSystem, drawer_env: ClutteredDrawerEnv) -> None:
    s = initial_state(drawer, drawer_env, 0)
    t = s[0:3].copy()
    blocking = lambda st: a("BlockingFront", B, T) in atoms_of(drawer, st)  # noqa: E731
    front_clear = lambda st: a("FrontClear", T) in atoms_of(drawer, st)  # noqa: E731
    # B in front of T (+x): blocking while its gap is below one block width (centre distance < 0.1)
    for dx, expected in ((0.0675, True), (0.098, True), (0.102, False), (0.2, False)):
        st = _with_block(s, 1, (t[0] + dx, t[1], BLOCK_Z))
        assert blocking(st) == expected and front_clear(st) == (not expected), dx
    # offset sideways by a block width or more: no longer in front
    assert blocking(_with_block(s, 1, (t[0] + 0.0675, t[1] + 0.045, BLOCK_Z)))
    assert not blocking(_with_block(s, 1, (t[0] + 0.0675, t[1] + 0.052, BLOCK_Z)))
    # lifted (held) above its spot it still blocks; T out of the drawer: nothing blocks it
    assert blocking(_with_block(s, 1, (t[0] + 0.0675, t[1], BLOCK_Z + 0.05)))
    lifted_t = _with_block(s, 0, (t[0], t[1], BLOCK_Z + 0.03))
    atoms = atoms_of(drawer, lifted_t)
    assert not any(atom.predicate.startswith("Blocking") for atom in atoms)
    assert {a(f"{side}Clear", T) for side in ("Left", "Right", "Front", "Back")} <= atoms


def test_noisy_blocking_threshold(drawer: ClutteredDrawerSystem, drawer_env: ClutteredDrawerEnv) -> None:
    s = initial_state(drawer, drawer_env, 0)
    t = s[0:3]
    gap_03 = _with_block(s, 1, (t[0] + 2 * BLOCK_HALF + 0.03, t[1], BLOCK_Z))  # gap 0.6 w
    tight = ClutteredDrawerSystem(noise_low=0.5, noise_high=0.5)  # threshold exactly w / 2
    assert a("BlockingFront", B, T) in atoms_of(drawer, gap_03)
    assert a("BlockingFront", B, T) not in atoms_of(tight, gap_03)
    # [0.5 w, w]: a 0.75 w gap blocks for some draws and not others; the draw is a function of the state
    noisy = ClutteredDrawerSystem(noise_low=0.5, noise_high=1.0, noise_seed=3)
    outcomes = []
    for k in range(40):
        st = _with_block(s, 1, (t[0] + 2 * BLOCK_HALF + 0.0375 + 1e-5 * k, t[1], BLOCK_Z))
        outcomes.append(a("BlockingFront", B, T) in atoms_of(noisy, st))
        assert outcomes[-1] == (a("BlockingFront", B, T) in atoms_of(noisy, st))
    assert 5 <= sum(outcomes) <= 35
    # the initial 1.75 cm gap is below 0.5 w: blocked for every draw
    assert a("BlockingFront", B, T) in atoms_of(noisy, s)
    # planners replan at every step on noisy abstractions only
    assert noisy.replan_every_step and tight.replan_every_step and not drawer.replan_every_step


def test_ready_pick_holding_and_on_table(drawer: ClutteredDrawerSystem, drawer_env: ClutteredDrawerEnv) -> None:
    s = initial_state(drawer, drawer_env, 0)
    b = s[13:16].copy()
    ready = atoms_of(drawer, _with_tcp_at(s, b + np.array([0.0, 0.0, 0.01]), width=0.08))
    assert a("ReadyPick", ROBOT, B) in ready and a("NotReadyPick", ROBOT, B) not in ready
    assert a("HandReadyPick", ROBOT) not in ready and a("GripperEmpty", ROBOT) in ready
    between = atoms_of(drawer, _with_tcp_at(s, b + np.array([0.0, 0.0, 0.03]), width=0.08))
    assert a("ReadyPick", ROBOT, B) not in between and a("HandReadyPick", ROBOT) not in between
    above = atoms_of(drawer, _with_tcp_at(s, b + np.array([0.0, 0.0, 0.05]), width=0.08))
    assert a("HandReadyPick", ROBOT) in above
    held = atoms_of(drawer, _with_tcp_at(_with_block(s, 1, b), b, width=0.05))
    assert a("Holding", ROBOT, B) in held and a("GripperEmpty", ROBOT) not in held
    # T on the table top (z = 0), away from the robot
    on_table = atoms_of(drawer, _with_block(s, 0, (0.13, 0.0, BLOCK_HALF)))
    assert a("On", T, TABLE) in on_table and a("On", T, DRAWER) not in on_table
    assert a("On", T, TABLE) not in atoms_of(drawer, _with_block(s, 0, (0.13, 0.0, BLOCK_HALF + 0.007)))
    drawer_env.set_state(_with_block(s, 0, (0.13, 0.0, BLOCK_HALF))[None])
    assert bool(drawer_env.evaluate()["success"][0])


def test_no_grasp_of_t_fits_until_two_sides_are_free(drawer: ClutteredDrawerSystem,
                                                     drawer_env: ClutteredDrawerEnv) -> None:
    s = initial_state(drawer, drawer_env, 1)
    sc = _Scene(drawer.state_from_array(s[None]))
    assert not fingers_fit(sc, 2, 0.0) and not fingers_fit(sc, 2, math.pi / 2)
    assert grasp_yaw(sc, 2) is None
    for i in range(3, 7):  # every blocker can be grasped along the axis that points away from T
        assert grasp_yaw(sc, i) is not None
    away = _with_block(_with_block(s, 3, (s[0] - 0.2, s[1] + 0.15, BLOCK_Z)), 4, (s[0] - 0.2, s[1] - 0.15, BLOCK_Z))
    yaw = grasp_yaw(_Scene(drawer.state_from_array(away[None])), 2)
    assert yaw is not None and abs(math.sin(yaw)) < 0.2  # D and E gone: fingers close along y


# ---- state save / restore ------------------------------------------------------------------------------
def test_restore_round_trip_and_repeatability(drawer: ClutteredDrawerSystem, drawer_env: ClutteredDrawerEnv) -> None:
    rng = np.random.default_rng(0)
    initial_state(drawer, drawer_env, 3)
    for _ in range(15):
        drawer_env.step(rng.uniform(-1, 1, (1, 8)).astype(np.float32))
    saved = drawer.get_state(drawer_env)
    assert saved.dtype == np.float64 and saved.shape == (1, 118)
    drawer.set_state(drawer_env, saved)
    assert np.abs(drawer.get_state(drawer_env) - saved).max() < 1e-7
    actions = rng.uniform(-1, 1, (20, 1, 8)).astype(np.float32)

    def replay(env: ClutteredDrawerEnv) -> np.ndarray:
        drawer.set_state(env, saved)
        for act in actions:
            env.step(act)
        return drawer.get_state(env)

    first = replay(drawer_env)
    initial_state(drawer, drawer_env, 4)
    assert run_op(drawer, drawer_env, "Reach(robot, B)").reached  # an unrelated history in the same env
    second = replay(drawer_env)
    other = drawer.make_env(1)
    drawer.reset(other, 9)
    third = replay(other)
    assert np.array_equal(first, second) and np.array_equal(first, third)
    assert not np.allclose(first[0, -7:], saved[0, -7:])  # the controller target is part of the state


# ---- skills -------------------------------------------------------------------------------------------
FRONT_BACK = ["Reach(robot, B)", "GraspNonTarget(robot, B, drawer)", "PlaceFrontObject(robot, B, T, drawer)",
              "Reach(robot, C)", "GraspNonTarget(robot, C, drawer)", "PlaceBackObject(robot, C, T, drawer)",
              "Reach(robot, T)", "GraspFrontBack(robot, T, D, E, drawer)", "PlaceTarget(robot, T, table)"]
LEFT_RIGHT = ["Reach(robot, D)", "GraspNonTarget(robot, D, drawer)", "PlaceLeftObject(robot, D, T, drawer)",
              "Reach(robot, E)", "GraspNonTarget(robot, E, drawer)", "PlaceRightObject(robot, E, T, drawer)",
              "Reach(robot, T)", "GraspLeftRight(robot, T, C, B, drawer)", "PlaceTarget(robot, T, table)"]


@pytest.mark.parametrize("seed, sequence", [(2, FRONT_BACK), (7, LEFT_RIGHT)])
def test_every_skill_from_typical_states(drawer: ClutteredDrawerSystem, drawer_env: ClutteredDrawerEnv, seed: int,
                                         sequence: list[str]) -> None:
    initial_state(drawer, drawer_env, seed)
    for name in sequence:
        rollout = run_op(drawer, drawer_env, name)
        assert rollout.reached, (name, rollout.steps, sorted(map(str, rollout.end_atoms or ())))
        assert rollout.steps <= 45, (name, rollout.steps)
        if name.startswith("Place") and name != "PlaceTarget(robot, T, table)":
            st = drawer.state_from_array(drawer.get_state(drawer_env))
            obj = Object(name.split(", ")[1], "obj")
            placed = np.array([float(st.get(obj, f)[0]) for f in "xy"])
            t_xy = np.array([float(st.get(T, f)[0]) for f in "xy"])
            assert np.linalg.norm(placed - t_xy) >= SPOT_T_DIST - 0.01
    assert bool(drawer_env.evaluate()["success"][0])


def test_reach_holds_still_when_the_fingers_do_not_fit(drawer: ClutteredDrawerSystem,
                                                      drawer_env: ClutteredDrawerEnv) -> None:
    initial_state(drawer, drawer_env, 0)
    rollout = run_op(drawer, drawer_env, "Reach(robot, T)", max_steps=10)
    assert not rollout.reached and rollout.steps == 10
    assert atoms_of(drawer, rollout.end_state) == atoms_of(drawer, initial_state(drawer, drawer_env, 0))


# ---- planning ------------------------------------------------------------------------------------------
def test_pure_planning_episode() -> None:
    system = ClutteredDrawerSystem()
    planner = AbstractPlanner(system, PlannerConfig(max_nodes=1300, t_eval=100, max_expansions_per_node=1))
    episode = planner.solve(system.make_env(1), 10_001)
    assert episode.success, episode.failure
    ops = [s.label.split("(")[0] for s in episode.segments]
    assert len(ops) == 9 and ops[-3:-1] == ["Reach", ops[-2]] and ops[-2].startswith("Grasp")
    assert ops[-1] == "PlaceTarget" and ops.count("GraspNonTarget") == 2
    assert 150 <= episode.plan_length <= 260


def test_forced_descent_around_t_lands_on_the_blockers(drawer: ClutteredDrawerSystem,
                                                       drawer_env: ClutteredDrawerEnv) -> None:
    """The physics agrees with the finger check: open fingers pushed down around T at either grasp axis
    land on the blockers and never reach ReadyPick(T)."""
    from slap_bench.tasks.cluttered_drawer.system import ReachSkill

    for yaw in (0.0, math.pi / 2):
        initial_state(drawer, drawer_env, 0)
        op = next(o for o in drawer.ground_operators if str(o) == "Reach(robot, T)")
        skill = ReachSkill("Reach")
        skill.reset(op, drawer.perceive(drawer_env))
        skill.yaw = yaw  # override the collision check
        for _ in range(60):
            drawer_env.step(skill.act(drawer.perceive(drawer_env))[None])
        st = drawer.get_state(drawer_env)[0]
        atoms = atoms_of(drawer, st)
        assert a("ReadyPick", ROBOT, T) not in atoms and a("BlockingFront", B, T) in atoms, yaw
        tcp_z = float(drawer.state_from_array(st[None]).get(ROBOT, "tcp_z")[0])
        assert tcp_z - st[2] > 0.025, yaw


def test_hrl_activations_only_for_statically_possible_skills(drawer: ClutteredDrawerSystem,
                                                             drawer_env: ClutteredDrawerEnv) -> None:
    """Hierarchical RL on the Drawer (``HRLConfig.skills = "static"``): of the 6,328 typed groundings only those
    whose static preconditions hold get an activation. Every dropped one fails a static atom (so it could never
    run), every kept one satisfies them all, and the order of ``ground_operators`` is kept."""
    from slap_bench.baselines.hierarchy import static_predicates, statically_possible
    from slap_bench.baselines.presets import baseline_presets

    drawer.reset(drawer_env, 0)
    atoms = drawer.abstract_state(drawer_env)
    static = static_predicates(drawer)
    assert {"IsMovable", "IsTargetObject", "IsDrawer", "IsTable"} <= static
    assert not static & {"Holding", "On", "ReadyPick", "BlockingLeft"}
    kept = statically_possible(drawer, atoms)
    assert len(drawer.ground_operators) == 6328 and len(kept) == 133
    assert list(kept) == [op for op in drawer.ground_operators if op in set(kept)]
    for op in drawer.ground_operators:
        fails = any(a not in atoms for a in op.preconditions if a.predicate in static)
        assert fails == (op not in kept)
    assert {"Reach", "PlaceTarget"} <= {op.name for op in kept}
    presets = baseline_presets("hrl", "cluttered_drawer")
    assert all(presets[p].config.skills == "static" and presets[p].config.ppo.max_log_std == 2.0
               for p in ("smoke", "default", "paper"))


def test_hrl_trains_and_evaluates_on_the_drawer(tmp_path) -> None:
    """The Drawer's ``hrl`` smoke run end to end: its policy has 8 + 133 action dimensions, and evaluation maps
    them back to the same skills (a real episode within the limit, every action recorded)."""
    import json

    from slap_bench.harness.results import decode_actions
    from slap_bench.run import main

    assert main(["--method", "hrl", "--env", "cluttered_drawer", "--preset", "smoke", "--no-progress",
                 "--workers", "1", "--task-seeds", "10000", "--out", str(tmp_path)]) == 0
    folder = tmp_path / "cluttered_drawer" / "hrl" / "smoke"
    [run] = json.loads((folder / "results_custom.json").read_text())["runs"]
    [episode] = run["episodes"]
    actions = decode_actions(episode["actions_b64"], 8)
    assert 0 < len(actions) == episode["executed_steps"] <= 500
    manifest = json.loads((folder / "seed0" / "model" / "manifest.json").read_text())
    assert len(manifest["meta"]["skills"]) == 133
    weights = torch.load(folder / "seed0" / "model" / "policy.pt", weights_only=True)
    assert weights["action_net.weight"].shape[0] == 8 + 133
