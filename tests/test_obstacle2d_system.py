"""The Obstacle 2D TAMP system: predicates, skills, free floor spots and Pure Planning end to end."""

from __future__ import annotations

import numpy as np
import pytest

from slap_bench.abstractions.skills import SkillController
from slap_bench.abstractions.structs import GroundAtom, Object
from slap_bench.planning.planner import AbstractPlanner, PlannerConfig
from slap_bench.planning.simulation import run_controller
from slap_bench.tasks.obstacle2d.env import BLOCK_SIZE, GRIPPER_SIZE, WORLD_MAX, WORLD_MIN, state_dim
from slap_bench.tasks.obstacle2d.system import ROBOT, TABLE, TARGET_REGION, Obstacle2DSystem, free_floor_spot

TB, O0, O1 = Object("target_block", "block"), Object("obstacle0", "block"), Object("obstacle1", "block")
STATIC = {
    GroundAtom("Clear", (TABLE,)),
    GroundAtom("IsTarget", (TARGET_REGION,)),
    GroundAtom("NotIsTarget", (TABLE,)),
}
EMPTY = GroundAtom("GripperEmpty", (ROBOT,))


def vec(gripper=(0.2, 0.8), blocks=((0.15, 0.1), (0.85, 0.1)), held=-1, grip=0.0) -> np.ndarray:
    s = np.zeros(state_dim(len(blocks)))
    s[:4] = (*gripper, held, grip)
    for i, b in enumerate(blocks):
        s[4 + 4 * i : 4 + 4 * i + len(b)] = b
    return s


def atoms_of(system: Obstacle2DSystem, state: np.ndarray) -> frozenset:
    return system.abstract(system.state_from_array(state[None]))[0]


def a(pred: str, *objs: Object) -> GroundAtom:
    return GroundAtom(pred, objs)


def initial(system, seed: int) -> tuple[object, np.ndarray]:
    env = system.make_env(1)
    system.reset(env, seed)
    return env, system.get_state(env)[0]


# ---- the system's declarations -----------------------------------------------------------------------
def test_objects_goal_and_ground_operators(o2d_system):
    assert o2d_system.objects == (ROBOT, TB, O0, TABLE, TARGET_REGION)
    assert o2d_system.goal() == {a("On", TB, TARGET_REGION), EMPTY}
    o2d_system.domain.check_predicates(o2d_system.predicates)
    counts: dict[str, int] = {}
    for op in o2d_system.ground_operators:
        counts[op.name] = counts.get(op.name, 0) + 1
    # robot x block x surface, and robot x block x block x surface for the shared pick
    assert counts == {"Pick": 4, "PickFromTarget": 4, "PickFromSharedTarget": 8, "Place": 4, "PlaceInTarget": 4}
    with pytest.raises(KeyError, match="Fly"):
        o2d_system.skill("Fly")
    pick = next(op for op in o2d_system.ground_operators if op.name == "Pick")
    with pytest.raises(ValueError, match="cannot run"):
        SkillController(o2d_system.skill("Place"), pick)


def test_state_from_array_features(o2d_system):
    s = vec(gripper=(0.3, 0.6), blocks=((0.3, 0.4, 0.0, 0.0), (0.7, 0.1, 0.5, -0.25)), held=0, grip=1.0)
    st = o2d_system.state_from_array(s[None])
    assert np.allclose(st.vector(ROBOT)[0], [0.3, 0.6, 1.0, 1.0])
    assert np.allclose(st.vector(TB)[0], [0.3, 0.4, 0.0, 0.0, 1.0])
    assert np.allclose(st.vector(O0)[0], [0.7, 0.1, 0.5, -0.25, 0.0])
    assert st.features["surface"].shape == (1, 2, 0)


# ---- predicates on hand-written state vectors --------------------------------------------------------------
def test_block_resting_inside_region(o2d_system):
    got = atoms_of(o2d_system, vec(blocks=((0.5, 0.1), (0.85, 0.1))))
    assert got == STATIC | {
        EMPTY,
        a("On", TB, TARGET_REGION),
        a("Overlap", TB, TARGET_REGION),
        a("OnlyOverlap", TB, TARGET_REGION),
        a("On", O0, TABLE),
    }
    assert a("Clear", TARGET_REGION) not in got and a("On", TB, TABLE) not in got
    assert o2d_system.goal() <= got


def test_block_partially_overlapping_region(o2d_system):
    got = atoms_of(o2d_system, vec(blocks=((0.15, 0.1), (0.35, 0.1))))
    assert got == STATIC | {
        EMPTY,
        a("On", TB, TABLE),
        a("Overlap", O0, TARGET_REGION),
        a("OnlyOverlap", O0, TARGET_REGION),
    }  # neither On(obstacle0, region) nor On(obstacle0, table), and the region is not clear


@pytest.mark.parametrize(
    "x, overlaps",
    [(0.5 + 0.197, True), (0.5 - 0.197, True), (0.5 + 0.199, False), (0.5 - 0.199, False), (0.52, True)],
)
def test_overlap_margin(o2d_system, x, overlaps):
    got = atoms_of(o2d_system, vec(blocks=((0.15, 0.1), (x, 0.1))))
    assert (a("Overlap", O0, TARGET_REGION) in got) is overlaps
    assert (a("On", O0, TABLE) in got) is not overlaps
    assert (a("Clear", TARGET_REGION) in got) is not overlaps
    assert a("On", O0, TARGET_REGION) not in got  # |x - 0.5| > 0.01 everywhere here


@pytest.mark.parametrize("y, rests", [(0.1, True), (0.104, True), (0.096, True), (0.106, False), (0.094, False)])
def test_rest_tolerance(o2d_system, y, rests):
    got = atoms_of(o2d_system, vec(blocks=((0.5, y), (0.85, 0.1))))
    assert (a("On", TB, TARGET_REGION) in got) is rests
    assert (a("Overlap", TB, TARGET_REGION) in got) is rests


def test_two_blocks_overlapping_region_share_it(o2d_system2):
    got = atoms_of(o2d_system2, vec(blocks=((0.15, 0.1), (0.39, 0.1), (0.61, 0.1))))
    assert got == STATIC | {
        EMPTY,
        a("On", TB, TABLE),
        a("Overlap", O0, TARGET_REGION),
        a("Overlap", O1, TARGET_REGION),
        a("SharedOverlap", O0, TARGET_REGION),
        a("SharedOverlap", O1, TARGET_REGION),
    }


def test_held_block(o2d_system):
    hang = 0.6 - GRIPPER_SIZE / 2 - BLOCK_SIZE / 2
    got = atoms_of(o2d_system, vec(gripper=(0.3, 0.6), blocks=((0.3, hang), (0.5, 0.1)), held=0, grip=1.0))
    assert got == STATIC | {
        a("Holding", ROBOT, TB),
        a("On", O0, TARGET_REGION),
        a("Overlap", O0, TARGET_REGION),
        a("OnlyOverlap", O0, TARGET_REGION),
    }
    # A held block above the region does not block it, even low down.
    got = atoms_of(o2d_system, vec(gripper=(0.5, 0.3), blocks=((0.5, 0.1), (0.85, 0.1)), held=0, grip=1.0))
    assert got == STATIC | {a("Holding", ROBOT, TB), a("On", O0, TABLE), a("Clear", TARGET_REGION)}


def test_falling_block_is_on_nothing(o2d_system):
    got = atoms_of(o2d_system, vec(blocks=((0.5, 0.3, 0.0, -2.0), (0.85, 0.1))))
    assert got == STATIC | {EMPTY, a("On", O0, TABLE)}  # a free block above the region keeps it unclear
    got = atoms_of(o2d_system, vec(blocks=((0.15, 0.3, 0.0, -2.0), (0.85, 0.1))))
    assert got == STATIC | {EMPTY, a("On", O0, TABLE), a("Clear", TARGET_REGION)}


def test_predicates_are_batched(o2d_system):
    states = np.stack([vec(blocks=((0.5, 0.1), (0.85, 0.1))), vec(blocks=((0.15, 0.1), (0.35, 0.1)))])
    batched = o2d_system.abstract(o2d_system.state_from_array(states))
    assert batched == [atoms_of(o2d_system, s) for s in states]
    assert batched[0] != batched[1]


# ---- skills ---------------------------------------------------------------------------------------------------
def run_chain(system, seed: int, names: list[str]) -> None:
    env, start = initial(system, seed)
    atoms = atoms_of(system, start)
    ops = {str(op): op for op in system.ground_operators}
    for name in names:
        op = ops[name]
        assert op.applicable(atoms), (seed, name)
        target = op.apply(atoms)
        rollout = run_controller(system, env, SkillController(system.skill(op.name), op), target, 50)
        assert rollout.reached, (seed, name, sorted(map(str, rollout.end_atoms)))
        assert rollout.end_atoms == target and 0 < rollout.steps < 50
        atoms = target


@pytest.mark.parametrize("seed", [0, 1, 2, 5])
def test_every_single_obstacle_skill_reaches_its_target(o2d_system, seed):
    run_chain(o2d_system, seed, [
        "PickFromTarget(robot, obstacle0, target_region)",
        "Place(robot, obstacle0, table)",
        "Pick(robot, obstacle0, table)",
        "Place(robot, obstacle0, table)",
        "Pick(robot, target_block, table)",
        "PlaceInTarget(robot, target_block, target_region)",
        "PickFromTarget(robot, target_block, target_region)",
        "PlaceInTarget(robot, target_block, target_region)",
    ])


@pytest.mark.parametrize("seed, first, second", [(0, "obstacle0", "obstacle1"), (1, "obstacle1", "obstacle0")])
def test_shared_target_pick_reaches_its_target(o2d_system2, seed, first, second):
    run_chain(o2d_system2, seed, [
        f"PickFromSharedTarget(robot, {first}, {second}, target_region)",
        f"Place(robot, {first}, table)",
        f"PickFromTarget(robot, {second}, target_region)",
    ])


# ---- free floor spots -------------------------------------------------------------------------------------
def spot(system, gripper_x: float, held_x: float, other_x: float) -> float | None:
    state = system.state_from_array(vec(gripper=(gripper_x, 0.6), blocks=((other_x, 0.1), (held_x, 0.4)),
                                        held=1, grip=1.0)[None])
    return free_floor_spot(state, O0)


def test_free_floor_spot_known_answers(o2d_system):
    assert spot(o2d_system, 0.5, 0.5, 0.85) == pytest.approx(0.3)  # left of the region, touching its edge
    assert spot(o2d_system, 0.15, 0.15, 0.85) == pytest.approx(0.15)  # right below the gripper
    assert spot(o2d_system, 0.5, 0.5, 0.2) == pytest.approx(0.7)  # left side taken by the other block
    assert spot(o2d_system, 0.5, 0.5, 0.19) == pytest.approx(0.7)
    assert spot(o2d_system, 0.2, 0.2, 0.3) == pytest.approx(0.09)  # squeezed between the wall and a block
    assert spot(o2d_system, WORLD_MAX + 0.05, 0.5, 0.2) == pytest.approx(WORLD_MAX)  # clipped to the world
    assert spot(o2d_system, 0.49, 0.49, 0.5) == pytest.approx(0.29)  # a block on the region: keep the gap
    assert spot(o2d_system, 0.52, 0.52, 0.5) == pytest.approx(0.71)


def test_free_floor_spot_avoids_region_and_blocks(o2d_system2):
    rng = np.random.default_rng(0)
    grid = np.linspace(WORLD_MIN, WORLD_MAX, 10001)
    nones = 0
    for _ in range(300):
        gx, ox, o1x = rng.uniform(WORLD_MIN, WORLD_MAX, size=3)
        state = o2d_system2.state_from_array(
            vec(gripper=(gx, 0.6), blocks=((ox, 0.1), (gx, 0.4), (o1x, 0.1)), held=1, grip=1.0)[None]
        )
        x = free_floor_spot(state, O0)
        ok = (np.abs(grid - 0.5) >= 0.2) & (np.abs(grid - ox) >= 0.21) & (np.abs(grid - o1x) >= 0.21)
        if x is None:
            assert not ok.any()
            nones += 1
            continue
        assert WORLD_MIN <= x <= WORLD_MAX
        assert abs(x - 0.5) >= 0.2 - 1e-9 and abs(x - ox) >= 0.21 - 1e-9 and abs(x - o1x) >= 0.21 - 1e-9
        assert abs(x - gx) <= np.abs(grid[ok] - gx).min() + 1e-3  # nearest to the gripper
    assert nones < 300


# ---- Pure Planning end to end -------------------------------------------------------------------------------
def goal_holds(system, env) -> bool:
    return system.goal() <= system.abstract_state(env)


@pytest.mark.parametrize("seed", range(3))
def test_replanning_every_step_on_an_exact_abstraction_executes_the_same_plan(seed):
    # The per-step replanner (for noisy abstractions) follows the plan while the perceived states stay on it.
    episodes = []
    for replan in (False, True):
        system = Obstacle2DSystem()
        system.replan_every_step = replan
        episodes.append(AbstractPlanner(system, PlannerConfig(t_eval=50)).solve(system.make_env(1), seed))
    plain, replanned = episodes
    assert replanned.success and replanned.replans == 0 and replanned.failure is None
    assert [(s.label, s.steps, s.reached) for s in replanned.segments] == [
        (s.label, s.steps, s.reached) for s in plain.segments]
    assert np.array_equal(np.stack(replanned.actions), np.stack(plain.actions))


@pytest.mark.parametrize("seed", range(5))
def test_pure_planning_solves_single_obstacle(o2d_system, seed):
    env = o2d_system.make_env(1)
    episode = AbstractPlanner(o2d_system, PlannerConfig(t_eval=50)).solve(env, seed)
    assert episode.success and episode.failure is None and episode.replans == 0
    assert episode.plan_length == episode.executed_steps == sum(s.steps for s in episode.segments)
    assert len(episode.actions) == episode.executed_steps
    assert [s.label.split("(")[0] for s in episode.segments] == ["PickFromTarget", "Place", "Pick", "PlaceInTarget"]
    for seg in episode.segments:
        assert seg.reached and not seg.is_shortcut and seg.steps == seg.planned_steps  # exact restore
    assert episode.graph_nodes == 8 and episode.shortcut_edges == 0 and episode.planning_env_steps > 0
    assert goal_holds(o2d_system, env) and bool(env.evaluate()["success"][0])

    # Replaying the actions reproduces the episode; goal atoms and env success agree at every step.
    replay = o2d_system.make_env(1)
    o2d_system.reset(replay, seed)
    agree = [goal_holds(o2d_system, replay) == bool(replay.evaluate()["success"][0])]
    for action in episode.actions:
        replay.step(action[None])
        agree.append(goal_holds(o2d_system, replay) == bool(replay.evaluate()["success"][0]))
    assert all(agree)
    assert np.array_equal(replay.get_state(), env.get_state())
    fresh = o2d_system.make_env(1)
    o2d_system.reset(fresh, seed)
    assert not goal_holds(o2d_system, fresh) and not bool(fresh.evaluate()["success"][0])


def test_two_obstacle_graph_has_goal_nodes(o2d_system2):
    env, start = initial(o2d_system2, 0)
    graph, _ = AbstractPlanner(o2d_system2, PlannerConfig(t_eval=50)).plan(start, atoms_of(o2d_system2, start))
    assert graph.goal_nodes and all(o2d_system2.goal() <= graph.nodes[g] for g in graph.goal_nodes)


@pytest.mark.parametrize("seed", range(4))
def test_pure_planning_solves_two_obstacles(o2d_system2, seed):
    env = o2d_system2.make_env(1)
    episode = AbstractPlanner(o2d_system2, PlannerConfig(t_eval=50)).solve(env, seed)
    assert episode.success, episode.failure
    assert episode.plan_length == episode.executed_steps == sum(s.steps for s in episode.segments)
    assert all(seg.reached and seg.steps == seg.planned_steps for seg in episode.segments)
    names = [s.label.split("(")[0] for s in episode.segments]
    assert names[0] == "PickFromSharedTarget" and names[-2:] == ["Pick", "PlaceInTarget"]
    assert goal_holds(o2d_system2, env) and bool(env.evaluate()["success"][0])


@pytest.mark.parametrize("x, y", [(0.51, 0.1), (0.49, 0.1), (0.5, 0.095), (0.5, 0.1050000005)])
def test_goal_atoms_agree_with_env_success_at_tolerance_boundary(o2d_system, x, y):
    env = o2d_system.make_env(1)
    o2d_system.reset(env, 0)
    env.set_state(vec(gripper=(0.85, 0.8), blocks=((x, y), (0.15, 0.1)))[None])
    assert bool(env.evaluate()["success"][0]) == goal_holds(o2d_system, env)


def test_sampled_distractor_tasks_leave_a_place_spot_for_the_obstacle():
    system = Obstacle2DSystem(num_distractors=1)
    env = system.make_env(1)
    missing = []
    for seed in range(30):
        system.reset(env, seed)
        state = system.get_state(env)[0]
        state[2] = 1.0  # lift obstacle0 into the gripper
        state[8:12] = (state[0], state[1] - GRIPPER_SIZE / 2 - BLOCK_SIZE / 2, 0.0, 0.0)
        if free_floor_spot(system.state_from_array(state[None]), O0) is None:
            missing.append(seed)
    assert missing == []


def test_task_exports_as_a_pddl_problem(o2d_system):
    from pddl.parser.problem import ProblemParser

    env = o2d_system.make_env(1)
    o2d_system.reset(env, 3)
    text = o2d_system.pddl_problem(env, "seed3")
    problem = ProblemParser()(text)
    assert str(problem.name) == "seed3" and str(problem.domain_name) == "obstacle2d"
    assert "(GripperEmpty robot)" in text and "(On target_block target_region)" in text
    assert {str(o) for o in problem.objects} == {o.name for o in o2d_system.objects}


# ---- generalization splits: stochastic dynamics, occlusion, new goals ------------------------------------
def split_system(name: str) -> Obstacle2DSystem:
    from slap_bench.harness.envs import ENVS
    from slap_bench.harness.splits import get_split

    return ENVS["obstacle2d"].system_factory(**dict(get_split("obstacle2d", name).env_kwargs))()


def split_seeds(name: str) -> tuple[int, ...]:
    from slap_bench.harness.splits import get_split

    return get_split("obstacle2d", name).task_seeds


def test_stochastic_system_passes_kwargs_to_the_env_and_loosens_alignment():
    system = split_system("test_stochastic")
    env = system.make_env(1)
    assert env.stochastic and env.action_noise_std == 0.001 and env.drop_prob == 0.01
    assert env.physics_variation == 0.2
    assert system.skill("Pick").align_tol == pytest.approx(0.003)
    assert Obstacle2DSystem().skill("Pick").align_tol == 1e-5


# Not every test_stochastic task is solved: drops in the planner's own (noisy) simulations can leave no plan,
# and a drop during execution costs the rest of the edge's t_eval budget (see the split's report).
@pytest.mark.parametrize("seed", [50_000, 50_005])
def test_pure_planning_solves_stochastic_tasks(seed):
    system = split_system("test_stochastic")
    env = system.make_env(1)
    episode = AbstractPlanner(system, PlannerConfig(t_eval=50)).solve(env, seed)
    assert episode.success and goal_holds(system, env)
    replay = system.make_env(1)  # deterministic given the seed and the actions
    system.reset(replay, seed)
    for action in episode.actions:
        replay.step(action[None])
    assert np.array_equal(replay.get_state(), env.get_state())


def test_pure_planning_handles_action_noise_and_physics_variation():
    system = Obstacle2DSystem(action_noise_std=0.001, physics_variation=0.2)
    env = system.make_env(1)
    planner = AbstractPlanner(system, PlannerConfig(t_eval=50))
    assert all(planner.solve(env, seed).success for seed in split_seeds("test_stochastic")[:4])


def test_occluded_blocks_are_simulated_but_not_perceived():
    system = split_system("test_occluded")
    d0 = Object("distractor0", "block")
    assert system.occluded == ("distractor0",) and d0 not in system.objects
    assert system.block_names == ["target_block", "obstacle0"]
    env = system.make_env(1)
    assert env.block_names == ["target_block", "obstacle0", "distractor0"]
    system.reset(env, split_seeds("test_occluded")[0])
    state = system.perceive(env)
    assert state.features["block"].shape == (1, 2, 5) and d0 not in state.objects_of("block")
    atoms = system.abstract(state)[0]
    assert all(d0 not in atom.objects for atom in atoms)
    assert all(d0 not in op.objects for op in system.ground_operators)
    visible = Obstacle2DSystem(num_distractors=1)
    full_atoms = visible.abstract_state(env)
    assert {x for x in full_atoms if d0 not in x.objects} == atoms
    assert any(d0 in x.objects for x in full_atoms)


@pytest.mark.parametrize("occluded", ["target_block", "distractor1", ("obstacle0", "obstacle0"), 3])
def test_invalid_occluded_names_raise(occluded):
    with pytest.raises(ValueError, match="obstacle0") as exc:
        Obstacle2DSystem(num_distractors=1, occluded=occluded)
    assert "distractor0" in str(exc.value)


def test_occluded_tuple_and_pure_planning():
    system = Obstacle2DSystem(num_distractors=2, occluded=("distractor1", "distractor0"))
    assert system.occluded == ("distractor0", "distractor1") and len(system.block_names) == 2
    occ = split_system("test_occluded")
    env = occ.make_env(1)
    planner = AbstractPlanner(occ, PlannerConfig(t_eval=50))
    assert planner.solve(env, split_seeds("test_occluded")[0]).success


def test_region_clear_goal_atoms_and_env_success_agree():
    system = split_system("test_new_goal")
    assert system.goal() == frozenset({a("Clear", TARGET_REGION), EMPTY})
    with pytest.raises(ValueError, match="target_on_region"):
        Obstacle2DSystem(goal="bad")
    env = system.make_env(1)
    rng = np.random.default_rng(0)
    agree = []
    for x in np.concatenate([rng.uniform(0.0, 1.0, 200), [0.302, 0.3021, 0.698, 0.6979]]):
        for held in (-1, 1):
            s = vec(gripper=(float(x), 0.8), blocks=((0.1, 0.1), (float(x), 0.1 if held < 0 else 0.6)), held=held)
            env.set_state(s)
            agree.append(goal_holds(system, env) == bool(env.evaluate()["success"][0]))
    assert all(agree)
    default = Obstacle2DSystem()
    assert default.goal() == frozenset({a("On", TB, TARGET_REGION), EMPTY})


@pytest.mark.parametrize("seed", split_seeds("test_new_goal")[:3])
def test_pure_planning_clears_the_region(seed):
    system = split_system("test_new_goal")
    env = system.make_env(1)
    episode = AbstractPlanner(system, PlannerConfig(t_eval=50)).solve(env, seed)
    assert episode.success and goal_holds(system, env) and bool(env.evaluate()["success"][0])
    assert [s.label.split("(")[0] for s in episode.segments] == ["PickFromTarget", "Place"]


def test_stochastic_episodes_do_not_depend_on_earlier_episodes():
    system = split_system("test_stochastic")
    env = system.make_env(1)
    fresh = AbstractPlanner(system, PlannerConfig(t_eval=50)).solve(env, 50_005)
    planner = AbstractPlanner(system, PlannerConfig(t_eval=50))
    planner.solve(env, 50_000)
    after = planner.solve(env, 50_005)
    assert fresh.success == after.success and fresh.planning_env_steps == after.planning_env_steps
    assert len(fresh.actions) == len(after.actions)
    assert all(np.array_equal(x, y) for x, y in zip(fresh.actions, after.actions, strict=True))
