"""Tests for ``SlapObstacle2D-v1`` (slap_bench.tasks.obstacle2d.env)."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

from slap_bench.tasks.obstacle2d import env as o2d
from slap_bench.tasks.obstacle2d.env import (
    BLOCK_SIZE,
    CEILING_Y,
    COLLISION_TOL,
    FLOOR_REST_Y,
    FLOOR_Y,
    GRIPPER_SIZE,
    MAX_DELTA,
    MIN_GAP,
    REST_TOL_Y,
    TARGET_REGION_CENTER_X,
    TARGET_REGION_WIDTH,
    WALL_INNER_MAX,
    WALL_INNER_MIN,
    WORLD_MAX,
    WORLD_MIN,
    Obstacle2DEnv,
    block_slice,
)

REGION_LO = TARGET_REGION_CENTER_X - TARGET_REGION_WIDTH / 2
REGION_HI = TARGET_REGION_CENTER_X + TARGET_REGION_WIDTH / 2
GRASP_GY = FLOOR_REST_Y + BLOCK_SIZE / 2 + GRIPPER_SIZE / 2  # gripper y that touches a floor block's top
REACH = BLOCK_SIZE + MIN_GAP  # min centre distance of two floor blocks in sampled layouts
OFF_REGION = ((0.0, 0.3), (0.7, 1.0))  # centre x of a floor block fully off the region
FEASIBLE = [(1, 0), (1, 1), (1, 2), (2, 0), (2, 1)]  # (num_obstacles, num_distractors)


# -------------------------------------------------------------------------------------------------------
# Helpers
# -------------------------------------------------------------------------------------------------------
def make_state(env: Obstacle2DEnv, gripper: tuple[float, float], blocks: list[tuple[float, float]], held=-1):
    """A (1, state_dim) state with blocks at rest."""
    s = np.zeros((1, env.state_dim))
    s[0, o2d.GRIPPER_X_IDX], s[0, o2d.GRIPPER_Y_IDX] = gripper
    s[0, o2d.HELD_IDX] = held
    for i, (x, y) in enumerate(blocks):
        s[0, block_slice(i)] = (x, y, 0.0, 0.0)
    return s


def block_xy(env: Obstacle2DEnv, i: int, e: int = 0) -> np.ndarray:
    return env.get_state()[e, block_slice(i)][:2]


def step1(env: Obstacle2DEnv, dx=0.0, dy=0.0, grip=0.0):
    return env.step(np.array([dx, dy, grip], dtype=np.float32))


def fresh_env(**kwargs) -> Obstacle2DEnv:
    env = Obstacle2DEnv(**kwargs)
    env.reset(seed=0)
    return env


def _expert_queue(xs: list[float]) -> list[tuple[int, float]]:
    """(block, destination x) moves: each obstacle into its own free floor slot, then the target.

    Obstacles are the blocks overlapping the region. With two obstacles, the one moved first goes to a
    slot that the other one does not block.
    """
    obstacles = [i for i in range(1, len(xs)) if abs(xs[i] - 0.5) < 0.2]
    staying = [x for i, x in enumerate(xs) if i not in obstacles]
    slots = o2d._free_slots(staying)
    assert len(slots) >= len(obstacles), "the layout leaves too few free slots"
    if len(obstacles) == 1:
        return [(obstacles[0], slots[0]), (0, 0.5)]
    for first, second in (obstacles, obstacles[::-1]):
        for s_first in slots:
            if abs(s_first - xs[second]) < REACH:
                continue  # the obstacle that is still there blocks this slot
            s_second = next(s for s in slots if s != s_first)
            return [(first, s_first), (second, s_second), (0, 0.5)]
    raise AssertionError("no order moves both obstacles into free slots")


def expert_action(state: np.ndarray, plan: dict) -> np.ndarray:
    """A scripted solver: move each obstacle into a free floor slot, then place the target."""
    gx, gy, held = state[0], state[1], int(state[2])
    n = (len(state) - 4) // 4
    xs = [state[4 + 4 * i] for i in range(n)]
    ys = [state[5 + 4 * i] for i in range(n)]
    if "queue" not in plan:
        plan["queue"] = _expert_queue(xs)
        plan["stage"] = 0
    if not plan["queue"]:
        return np.zeros(3)
    block, dest_x = plan["queue"][0]
    travel_y = 0.8

    def toward(x, y, grip=0.0):
        return np.array(
            [np.clip(x - gx, -MAX_DELTA, MAX_DELTA), np.clip(y - gy, -MAX_DELTA, MAX_DELTA), grip]
        )

    stage = plan["stage"]
    if stage == 0:  # go up, then over the block
        if abs(gx - xs[block]) > 1e-9:
            return toward(xs[block], travel_y) if gy >= travel_y - 1e-9 else toward(gx, travel_y)
        plan["stage"] = 1
        stage = 1
    if stage == 1:  # descend and grasp
        top = ys[block] + BLOCK_SIZE / 2 + GRIPPER_SIZE / 2
        if held == block:
            plan["stage"] = 2
            stage = 2
        else:
            return toward(gx, top, grip=1.0 if abs(gy - top) < 0.011 else 0.0)
    if stage == 2:  # lift, carry, lower onto the floor (or whatever is below dest_x), release
        if abs(gx - dest_x) > 1e-9:
            return toward(dest_x, travel_y) if gy >= travel_y - 1e-9 else toward(gx, travel_y)
        below = [ys[i] + BLOCK_SIZE / 2 for i in range(n) if i != block and abs(xs[i] - dest_x) < BLOCK_SIZE]
        support = max(below, default=0.0)
        place_gy = support + BLOCK_SIZE + GRIPPER_SIZE / 2
        if gy - place_gy > 1e-9:
            return toward(gx, place_gy)
        plan["queue"].pop(0)
        plan["stage"] = 0
        return np.array([0.0, 0.0, -1.0])
    raise AssertionError("unreachable")


# -------------------------------------------------------------------------------------------------------
# Registration and API
# -------------------------------------------------------------------------------------------------------
def test_registered_with_gymnasium():
    env = gymnasium.make("SlapObstacle2D-v1", num_envs=2, num_obstacles=2)
    assert isinstance(env.unwrapped, Obstacle2DEnv)
    obs, info = env.reset(seed=3)
    assert obs.shape == (2, 3 + 2 * 3) and obs.dtype == np.float32
    assert env.unwrapped.block_names == ["target_block", "obstacle0", "obstacle1"]


def test_spaces_and_step_outputs():
    env = fresh_env(num_envs=2)
    assert env.single_action_space.shape == (3,)
    np.testing.assert_allclose(env.single_action_space.low, [-0.1, -0.1, -1])
    np.testing.assert_allclose(env.single_action_space.high, [0.1, 0.1, 1])
    assert env.action_space.shape == (2, 3)
    assert env.observation_space.shape == (2, env.obs_dim)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert obs.shape == (2, env.obs_dim) and obs.dtype == np.float32
    assert reward.dtype == np.float32 and np.all(reward == -1.0)
    assert terminated.dtype == bool and truncated.dtype == bool and terminated.shape == (2,)
    assert info["success"].shape == (2,) and info["collision"].dtype == bool
    np.testing.assert_array_equal(info["elapsed_steps"], [1, 1])
    assert env.get_state().shape == (2, env.state_dim) and env.get_state().dtype == np.float64


def test_observation_layout_matches_state():
    env = fresh_env(num_obstacles=2)
    s = env.get_state()[0]
    obs = env._get_obs()[0]
    np.testing.assert_allclose(obs[:3], [s[0], s[1], 0.0], atol=1e-6)
    for i in range(env.num_blocks):
        np.testing.assert_allclose(obs[3 + 2 * i : 5 + 2 * i], s[block_slice(i)][:2], atol=1e-6)


def test_truncation_and_no_autoreset():
    env = fresh_env(max_episode_steps=3)
    for k in range(5):
        _, _, _, truncated, info = step1(env)
        assert truncated[0] == (k + 1 >= 3)
        assert info["elapsed_steps"][0] == k + 1


def test_partial_reset_only_resets_selected_envs():
    env = Obstacle2DEnv(num_envs=3)
    env.reset(seed=10)
    for _ in range(3):
        env.step(np.tile([0.05, -0.05, 0.0], (3, 1)))
    before = env.get_state()
    env.reset(seed=10, options={"env_idx": [1]})
    after = env.get_state()
    np.testing.assert_array_equal(after[[0, 2]], before[[0, 2]])
    np.testing.assert_array_equal(env.elapsed_steps, [3, 0, 3])
    single = Obstacle2DEnv()
    single.reset(seed=11)  # env 1 of a seed-10 batch uses seed 11
    np.testing.assert_array_equal(after[1], single.get_state()[0])


def test_seed_sequence_gives_one_seed_per_env():
    env = Obstacle2DEnv(num_envs=2)
    env.reset(seed=[7, 7])
    s = env.get_state()
    np.testing.assert_array_equal(s[0], s[1])
    with pytest.raises(ValueError, match="length"):
        env.reset(seed=[1, 2, 3])


# -------------------------------------------------------------------------------------------------------
# Grasping
# -------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("offset_x", "offset_y", "expect"),
    [
        (0.0, 0.0, True),
        (0.01, 0.0, True),
        (-0.01, 0.0, True),
        (0.0, 0.01, True),
        (0.02, 0.0, False),
        (-0.02, 0.0, False),
        (0.0, 0.02, False),
    ],
)
def test_grasp_tolerance(offset_x, offset_y, expect):
    env = fresh_env()
    env.set_state(make_state(env, (0.2 + offset_x, GRASP_GY + offset_y), [(0.2, FLOOR_REST_Y), (0.6, 0.1)]))
    obs, *_, info = step1(env, grip=1.0)
    assert not info["collision"][0]
    assert bool(obs[0, 2]) == expect
    assert env.get_state()[0, o2d.HELD_IDX] == (0.0 if expect else -1.0)
    if expect:  # snapped exactly under the gripper
        g = env.get_state()[0, :2]
        np.testing.assert_array_equal(block_xy(env, 0), [g[0], g[1] - (GRIPPER_SIZE + BLOCK_SIZE) / 2])


def test_grasp_picks_lowest_index_and_requires_grip():
    env = fresh_env()
    env.set_state(make_state(env, (0.5, GRASP_GY), [(0.2, FLOOR_REST_Y), (0.5, FLOOR_REST_Y)]))
    step1(env, grip=0.5)  # not > 0.5: no grasp
    assert env.get_state()[0, o2d.HELD_IDX] == -1
    step1(env, grip=0.9)
    assert env.get_state()[0, o2d.HELD_IDX] == 1


def test_held_block_moves_with_gripper_and_grip_keeps_hold():
    env = fresh_env()
    env.set_state(make_state(env, (0.2, GRASP_GY), [(0.2, FLOOR_REST_Y), (0.6, FLOOR_REST_Y)]))
    step1(env, grip=1.0)
    for grip in (0.0, 0.5, -0.5, 1.0):  # anything in [-0.5, 0.5] (or > 0.5) keeps the hold
        obs, *_ = step1(env, dx=0.03, dy=0.1, grip=grip)
        s = env.get_state()[0]
        assert s[o2d.HELD_IDX] == 0 and obs[0, 2] == 1.0
        np.testing.assert_allclose(block_xy(env, 0), [s[0], s[1] - 0.2], atol=1e-12)
        np.testing.assert_array_equal(s[block_slice(0)][2:], [0.0, 0.0])
    assert s[0] == pytest.approx(0.32) and s[1] == pytest.approx(0.7)


@pytest.mark.parametrize("gripper_y", [GRASP_GY, 0.32, 0.55, 0.75, 0.9])
@pytest.mark.parametrize("onto_block", [False, True])
def test_release_falls_and_rests_within_two_steps(gripper_y, onto_block):
    env = fresh_env()
    if onto_block and gripper_y < 0.5:
        gripper_y += 0.2  # start at the grasp height of the supporting block's top (or above it)
    x = 0.5 if onto_block else 0.2
    other = (0.5, FLOOR_REST_Y) if onto_block else (0.8, FLOOR_REST_Y)
    env.set_state(make_state(env, (x, gripper_y), [(x, gripper_y - 0.2), other], held=0))
    rest_y = FLOOR_REST_Y + (BLOCK_SIZE if onto_block else 0.0)
    _, _, _, _, info = step1(env, grip=-1.0)
    assert env.get_state()[0, o2d.HELD_IDX] == -1
    for _ in range(2):
        _, _, _, _, info = step1(env)
        assert not info["collision"][0]
    s = env.get_state()[0]
    assert abs(s[block_slice(0)][1] - rest_y) < 0.005
    assert abs(s[block_slice(0)][3]) < 1e-3
    assert s[block_slice(0)][0] == pytest.approx(x, abs=1e-6)
    assert abs(s[block_slice(1)][1] - FLOOR_REST_Y) < 0.005  # the support is not pushed into the floor


def test_resting_blocks_stay_at_rest():
    env = fresh_env(num_obstacles=2)
    env.set_state(make_state(env, (0.2, 0.8), [(0.5, 0.1), (0.5, 0.3), (0.5, 0.5)]))
    for _ in range(100):
        _, _, _, _, info = step1(env)
        assert not info["collision"][0]
    for i, rest in enumerate((0.1, 0.3, 0.5)):
        x, y, vx, vy = env.get_state()[0, block_slice(i)]
        assert x == pytest.approx(0.5, abs=1e-9)
        assert abs(y - rest) < 0.005 and abs(vx) < 1e-3 and abs(vy) < 1e-3


# -------------------------------------------------------------------------------------------------------
# Pushing and collisions
# -------------------------------------------------------------------------------------------------------
def test_gripper_pushes_block_horizontally():
    env = fresh_env()
    env.set_state(make_state(env, (0.25, 0.11), [(0.02, FLOOR_REST_Y), (0.45, FLOOR_REST_Y)]))
    for _ in range(2):
        _, _, _, _, info = step1(env, dx=0.1)
        assert not info["collision"][0]
    gx = env.get_state()[0, 0]
    assert gx == pytest.approx(0.45)
    x1 = block_xy(env, 1)[0]
    assert x1 > 0.45 + 0.09  # pushed ahead of the gripper ...
    assert x1 - gx >= 0.2 - COLLISION_TOL  # ... without interpenetration
    assert block_xy(env, 0)[0] == pytest.approx(0.02, abs=1e-3)  # the other block is untouched


def test_chain_push():
    env = fresh_env(num_obstacles=2)
    env.set_state(make_state(env, (0.1, 0.11), [(0.32, 0.1), (0.53, 0.1), (0.9, 0.1)]))
    for _ in range(2):
        _, _, _, _, info = step1(env, dx=0.1)
        assert not info["collision"][0]
    assert env.get_state()[0, 0] == pytest.approx(0.3)
    assert block_xy(env, 0)[0] > 0.49
    assert block_xy(env, 1)[0] > 0.69  # pushed by block 0: the gripper (right edge 0.4) never reached it


def test_held_block_pushes_block():
    env = fresh_env()
    env.set_state(make_state(env, (0.1, 0.3), [(0.1, 0.1), (0.35, 0.1)], held=0))
    for _ in range(2):
        _, _, _, _, info = step1(env, dx=0.1)
        assert not info["collision"][0]
    assert block_xy(env, 0)[0] == pytest.approx(0.3)
    assert block_xy(env, 1)[0] > 0.49


def _assert_reverts(env: Obstacle2DEnv, action) -> None:
    before = env.get_state()
    _, _, _, _, info = step1(env, *action)
    assert info["collision"][0]
    np.testing.assert_array_equal(env.get_state(), before)


def test_descending_onto_block_reverts():
    env = fresh_env()
    env.set_state(make_state(env, (0.5, 0.35), [(0.5, 0.1), (0.8, 0.1)]))
    _assert_reverts(env, (0.0, -0.1, 0.0))
    step1(env, dy=-0.05)  # touching from above is fine
    assert env.get_state()[0, 1] == pytest.approx(0.3)


def test_pushing_block_into_wall_reverts():
    env = fresh_env()
    env.set_state(make_state(env, (0.78, 0.12), [(0.2, 0.1), (0.99, 0.1)]))
    _assert_reverts(env, (0.1, 0.0, 0.0))
    env.set_state(make_state(env, (0.22, 0.12), [(0.01, 0.1), (0.8, 0.1)]))
    _assert_reverts(env, (-0.1, 0.0, 0.0))


@pytest.mark.parametrize("direction", [-1.0, 1.0])
def test_block_pushed_against_wall_stops_with_centre_at_world_bound(direction):
    """The walls' inner faces are at -0.1 and 1.1: a block pushed against one has its centre at 0 or 1."""
    env = fresh_env()
    bound = WORLD_MIN if direction < 0 else WORLD_MAX
    x0 = 0.5 - direction * 0.2  # the gripper starts beside the block, on the side away from the wall
    env.set_state(make_state(env, (x0, 0.12), [(0.5, FLOOR_REST_Y), (1.0 - (0.5 + direction * 0.45), 0.1)]))
    for _ in range(6):  # 0.5 -> wall needs 5 steps of 0.1 (the 6th is reverted or a no-op)
        step1(env, dx=direction * 0.1)
    x, y = block_xy(env, 0)
    assert abs(x - bound) <= COLLISION_TOL
    assert abs(y - FLOOR_REST_Y) < REST_TOL_Y
    _assert_reverts(env, (direction * 0.1, 0.0, 0.0))  # further pushing presses it into the wall


def test_lowering_held_block_onto_block_reverts_and_keeps_hold():
    env = fresh_env()
    env.set_state(make_state(env, (0.5, 0.55), [(0.5, 0.35), (0.5, 0.1)], held=0))
    _assert_reverts(env, (0.0, -0.1, 1.0))
    assert env.get_state()[0, o2d.HELD_IDX] == 0


def test_chain_push_into_wall_reverts():
    env = fresh_env(num_obstacles=2)
    env.set_state(make_state(env, (0.36, 0.11), [(0.57, 0.1), (0.78, 0.1), (0.99, 0.1)]))
    _assert_reverts(env, (0.1, 0.0, 0.0))
    _, _, _, _, info = step1(env, dx=-0.1)  # moving away is allowed
    assert not info["collision"][0]


def test_world_bounds_constants():
    assert (WORLD_MIN, WORLD_MAX) == (0.0, 1.0)  # range of box centres
    assert WALL_INNER_MIN == pytest.approx(-0.1) and WALL_INNER_MAX == pytest.approx(1.1)
    assert FLOOR_Y == 0.0 and CEILING_Y == pytest.approx(1.1) and FLOOR_REST_Y == pytest.approx(0.1)


@pytest.mark.parametrize(
    ("gripper", "held", "action", "expect"),
    [
        ((0.05, 0.7), -1, (-0.1, 0.0), (0.0, 0.7)),  # left: centre x >= 0
        ((0.95, 0.7), -1, (0.1, 0.0), (1.0, 0.7)),  # right: centre x <= 1
        ((0.5, 0.95), -1, (0.0, 0.1), (0.5, 1.0)),  # ceiling: centre y <= 1
        ((0.5, 0.15), -1, (0.0, -0.1), (0.5, 0.1)),  # floor: gripper bottom >= 0
        ((0.5, 0.35), 0, (0.0, -0.1), (0.5, 0.3)),  # floor while holding: held block bottom >= 0
        ((0.0, 0.5), 0, (-0.1, 0.1), (0.0, 0.6)),  # holding against the left wall
        ((1.0, 0.95), 0, (0.1, 0.1), (1.0, 1.0)),  # holding in the top right corner
    ],
)
def test_gripper_target_clipped_to_centre_range(gripper, held, action, expect):
    env = fresh_env()
    gx, gy = gripper
    if held == 0:  # block 0 hangs below the gripper, block 1 rests far away
        blocks = [(gx, gy - 0.2), (0.8 if gx < 0.5 else 0.2, FLOOR_REST_Y)]
    else:
        blocks = [(0.25, FLOOR_REST_Y), (0.75, FLOOR_REST_Y)]
    env.set_state(make_state(env, gripper, blocks, held=held))
    _, _, _, _, info = step1(env, *action, grip=0.0)
    assert not info["collision"][0]
    s = env.get_state()[0]
    np.testing.assert_allclose(s[:2], expect, atol=1e-12)
    assert WORLD_MIN <= s[0] <= WORLD_MAX and WORLD_MIN <= s[1] <= WORLD_MAX
    if held == 0:
        np.testing.assert_allclose(block_xy(env, 0), [s[0], s[1] - 0.2], atol=1e-12)
        assert block_xy(env, 0)[1] - BLOCK_SIZE / 2 >= FLOOR_Y - 1e-12


@pytest.mark.parametrize(("num_obstacles", "num_distractors", "seed"), [(2, 0, 123), (1, 2, 321), (2, 1, 7)])
def test_nothing_leaves_world_under_random_actions(num_obstacles, num_distractors, seed):
    """No box centre leaves [0, 1]^2 (beyond the penetration tolerance) and no body enters a wall."""
    env = Obstacle2DEnv(num_obstacles=num_obstacles, num_distractors=num_distractors)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    start = env.get_state()
    moved = 0.0
    lo_x = hi_x = 0.5  # extreme box centre x seen
    tol = COLLISION_TOL + 1e-9
    for t in range(1500):
        action = rng.uniform(env.single_action_space.low, env.single_action_space.high)
        if t % 4 == 0:  # dive more often, so that blocks get pushed and grasped
            action[1] = -0.1
        if (t // 300) % 2 == 1:  # long drifts to each side, so that the walls get hit
            action[0] = 0.1 if (t // 600) % 2 == 0 else -0.1
        env.step(action)
        s = env.get_state()[0]
        gx, gy = s[0], s[1]
        # The gripper is kinematic and clipped: exactly inside its centre range.
        assert WORLD_MIN <= gx <= WORLD_MAX and FLOOR_Y + GRIPPER_SIZE / 2 <= gy <= WORLD_MAX
        boxes = [(gx, gy, GRIPPER_SIZE / 2)] + [
            (s[block_slice(i)][0], s[block_slice(i)][1], BLOCK_SIZE / 2) for i in range(env.num_blocks)
        ]
        for x, y, h in boxes:
            assert WORLD_MIN - tol <= x <= WORLD_MAX + tol and WORLD_MIN - tol <= y <= WORLD_MAX + tol
            assert WALL_INNER_MIN - tol <= x - h and x + h <= WALL_INNER_MAX + tol
            assert FLOOR_Y - tol <= y - h and y + h <= CEILING_Y + tol
        lo_x = min(lo_x, min(b[0] for b in boxes))
        hi_x = max(hi_x, max(b[0] for b in boxes))
        moved = max(moved, np.abs(s[4:] - start[0, 4:]).reshape(-1, 4)[:, 0].max())
    assert moved > 0.05  # the random policy did interact with the blocks
    assert lo_x < 0.05 and hi_x > 0.95  # and boxes came near both walls


# -------------------------------------------------------------------------------------------------------
# Determinism and exact restore
# -------------------------------------------------------------------------------------------------------
def _rollout(env: Obstacle2DEnv, actions: np.ndarray) -> np.ndarray:
    states = []
    for a in actions:
        env.step(a)
        states.append(env.get_state())
    return np.stack(states)


def _expert_actions(seed: int, num_obstacles: int, steps: int, num_distractors: int = 0) -> np.ndarray:
    """Actions of the scripted solver, recorded once (grasps, carries, drops)."""
    env = Obstacle2DEnv(num_obstacles=num_obstacles, num_distractors=num_distractors)
    env.reset(seed=seed)
    plan: dict = {}
    actions = []
    for _ in range(steps):
        a = expert_action(env.get_state()[0], plan)
        actions.append(a)
        env.step(a)
    return np.array(actions)


def _diving_random_actions(seed: int, steps: int) -> np.ndarray:
    """Random actions that often move down, so the gripper keeps pushing and pressing blocks."""
    actions = np.random.default_rng(seed).uniform([-0.1, -0.1, -1], [0.1, 0.1, 1], (steps, 3))
    actions[::3, 1] = -0.1
    return actions


@pytest.mark.parametrize(("num_obstacles", "num_distractors"), FEASIBLE)
def test_scripted_solution_succeeds(num_obstacles, num_distractors):
    """The free floor slots of every sampled layout are usable: the obstacles fit there, then the target."""
    for seed in range(3):
        env = Obstacle2DEnv(num_obstacles=num_obstacles, num_distractors=num_distractors)
        env.reset(seed=seed)
        plan: dict = {}
        success = False
        for _ in range(250):
            _, _, terminated, _, info = env.step(expert_action(env.get_state()[0], plan))
            assert not info["collision"][0]
            if terminated[0]:
                success = True
                break
        assert success, f"scripted solver failed for seed {seed}"
        assert info["success"][0] and env.evaluate()["success"][0]
        # the distractors were not moved and everything rests on the floor
        s = env.get_state()[0]
        assert np.all(np.abs(s[5::4] - FLOOR_REST_Y) < REST_TOL_Y)


def test_determinism_same_seed_same_actions():
    actions = _diving_random_actions(seed=5, steps=300)
    runs = []
    for _ in range(2):
        env = Obstacle2DEnv(num_obstacles=2)
        env.reset(seed=42)
        runs.append(_rollout(env, actions))
    np.testing.assert_array_equal(runs[0], runs[1])


@pytest.mark.parametrize(
    ("policy", "split"), [("expert", 20), ("expert", 45), ("expert", 70), ("random", 150)]
)
def test_exact_restore_mid_episode(policy, split):
    if policy == "expert":
        actions = _expert_actions(seed=1, num_obstacles=2, steps=140)
    else:
        actions = _diving_random_actions(seed=4, steps=400)
    env = Obstacle2DEnv(num_obstacles=2)
    env.reset(seed=1)
    full = _rollout(env, actions)

    env = Obstacle2DEnv(num_obstacles=2)
    env.reset(seed=1)
    _rollout(env, actions[:split])
    saved = env.get_state()
    _rollout(env, np.random.default_rng(0).uniform(-0.1, 0.1, (25, 3)))  # wander off with other actions
    other = Obstacle2DEnv(num_obstacles=2)
    other.reset(seed=99)
    for e in (env, other):  # restore into the same env and into a different one
        e.set_state(saved)
        tail = _rollout(e, actions[split:])
        assert np.array_equal(tail, full[split:]), "restored rollout is not bit-identical"
    # The tail is not trivial: blocks move (are pushed, carried or fall) after the split.
    assert np.abs(full[split:, 0, 4:] - saved[0, 4:]).max() > 0.05


def test_batched_equals_single_envs():
    actions = _diving_random_actions(seed=3, steps=600).reshape(200, 3, 3)
    batched = Obstacle2DEnv(num_envs=3, num_obstacles=2)
    batched.reset(seed=7)
    b_states = _rollout(batched, actions)
    for i in range(3):
        single = Obstacle2DEnv(num_obstacles=2)
        single.reset(seed=7 + i)
        s_states = _rollout(single, actions[:, i])
        np.testing.assert_array_equal(b_states[:, i], s_states[:, 0])


@pytest.mark.skipif(not o2d.CFFI_BACKEND_AVAILABLE, reason="pymunk's cffi binding changed")
def test_fast_backend_matches_pymunk_reference():
    """The cffi backend makes pymunk's exact Chipmunk calls: results must be bit-identical."""
    env = Obstacle2DEnv(num_obstacles=2)
    env.reset(seed=1)
    state = env.get_state()[0]
    actions = np.concatenate(
        [_expert_actions(seed=1, num_obstacles=2, steps=100), _diving_random_actions(2, 150)]
    )
    for a in actions:
        fast, fast_col = o2d.simulate_step(state, a, 1.0, 0.5, backend="cffi")
        ref, ref_col = o2d.simulate_step(state, a, 1.0, 0.5, backend="pymunk")
        assert fast_col == ref_col
        np.testing.assert_array_equal(fast, ref)
        state = fast
    # with distractors, and pushing blocks against both walls
    env = Obstacle2DEnv(num_obstacles=1, num_distractors=2)
    env.reset(seed=3)
    state = env.get_state()[0]
    actions = _diving_random_actions(5, 300)
    actions[:150, 0] = 0.1
    actions[150:, 0] = -0.1
    collisions = 0
    for a in actions:
        fast, fast_col = o2d.simulate_step(state, a, 2.0, 0.3, backend="cffi")
        ref, ref_col = o2d.simulate_step(state, a, 2.0, 0.3, backend="pymunk")
        assert fast_col == ref_col
        np.testing.assert_array_equal(fast, ref)
        collisions += fast_col
        state = fast
    assert collisions > 0


def test_stepped_states_never_interpenetrate():
    """Every state a step returns (including after drops and presses) keeps overlaps <= COLLISION_TOL."""
    env = Obstacle2DEnv(num_obstacles=2)
    env.reset(seed=8)
    for a in np.concatenate(
        [_expert_actions(seed=8, num_obstacles=2, steps=120), _diving_random_actions(9, 500)]
    ):
        env.step(a)
        s = env.get_state()[0]
        xs = list(s[4::4])
        ys = list(s[5::4])
        assert o2d._max_penetration(s[0], s[1], xs, ys, int(s[2])) <= COLLISION_TOL


# -------------------------------------------------------------------------------------------------------
# Task distribution
# -------------------------------------------------------------------------------------------------------
def _max_free_slots(staying: list[float], limit: int) -> int:
    """Independent brute force: most extra floor blocks (up to ``limit``) that fit off the region, keeping
    ``MIN_GAP`` to ``staying`` and to each other. Optimal packings can be shifted onto critical points."""
    critical = {x for lo, hi in OFF_REGION for x in (lo, hi)}
    critical |= {p + d for p in staying for d in (-REACH, REACH)}
    critical |= {c + d for c in list(critical) for d in (-REACH, REACH)}

    def free(c: float, others: list[float]) -> bool:
        in_range = any(lo - 1e-9 <= c <= hi + 1e-9 for lo, hi in OFF_REGION)
        return in_range and all(abs(c - p) >= REACH - 1e-9 for p in others)

    cands = sorted(c for c in critical if free(c, staying))
    best = 0
    for k in range(1, limit + 1):
        if k == 1 and cands:
            best = 1
        if k == 2 and any(free(c2, [*staying, c1]) for c1 in cands for c2 in cands):
            best = 2
    return best


@pytest.mark.parametrize(("num_obstacles", "num_distractors"), FEASIBLE)
def test_reset_distribution_invariants(num_obstacles, num_distractors):
    env = Obstacle2DEnv(num_obstacles=num_obstacles, num_distractors=num_distractors)
    assert env.block_names == o2d.block_names_for(num_obstacles, num_distractors)
    sides = set()
    distractor_sides = set()
    target_xs, gripper_xs = [], []
    need = max(1, num_obstacles)
    for seed in range(100):
        env.reset(seed=seed)
        s = env.get_state()[0]
        xs = np.array([s[block_slice(i)][0] for i in range(env.num_blocks)])
        ys = np.array([s[block_slice(i)][1] for i in range(env.num_blocks)])
        vel = np.array([s[block_slice(i)][2:] for i in range(env.num_blocks)])
        assert np.all(ys == FLOOR_REST_Y) and np.all(vel == 0.0)
        assert s[o2d.HELD_IDX] == -1
        assert 0.0 <= s[0] <= 1.0 and 0.6 <= s[1] <= 0.9
        assert np.all((xs >= WORLD_MIN) & (xs <= WORLD_MAX))
        # target and distractors fully off the region, centre in [0, 0.3] or [0.7, 1]
        for x in [xs[0], *xs[1 + num_obstacles :]]:
            assert x + BLOCK_SIZE / 2 <= REGION_LO + 1e-12 or x - BLOCK_SIZE / 2 >= REGION_HI - 1e-12
            assert any(lo <= x <= hi for lo, hi in OFF_REGION)
        sides.add(bool(xs[0] < 0.5))
        distractor_sides |= {bool(x < 0.5) for x in xs[1 + num_obstacles :]}
        # obstacles: centre in [0.35, 0.65], overlapping the region by at least 0.05
        for x in xs[1 : 1 + num_obstacles]:
            assert 0.35 <= x <= 0.65
            overlap = min(x + BLOCK_SIZE / 2, REGION_HI) - max(x - BLOCK_SIZE / 2, REGION_LO)
            assert overlap >= 0.05 - 1e-12
        # pairwise gaps and no overlap with the gripper
        for i in range(len(xs)):
            for j in range(i + 1, len(xs)):
                assert abs(xs[i] - xs[j]) >= REACH - 1e-12
        assert s[1] - GRIPPER_SIZE / 2 > 2 * FLOOR_REST_Y
        # enough free floor slots off the region for all obstacles (w.r.t. the blocks that stay put)
        staying = [xs[0], *xs[1 + num_obstacles :]]
        assert _max_free_slots(list(staying), need) >= need
        slots = o2d._free_slots(staying)
        assert len(slots) >= need
        for k, c in enumerate(slots):
            assert any(lo - 1e-12 <= c <= hi + 1e-12 for lo, hi in OFF_REGION)
            assert all(abs(c - p) >= REACH - 1e-12 for p in [*staying, *slots[:k]])
        assert not env.evaluate()["success"][0]
        target_xs.append(xs[0])
        gripper_xs.append(s[0])
    assert sides == {True, False}
    if num_distractors:
        assert distractor_sides == {True, False}
    # the widened ranges are used: targets and the gripper come near both walls
    if num_distractors == 0:
        assert min(target_xs) < 0.05 and max(target_xs) > 0.95
    assert min(gripper_xs) < 0.1 and max(gripper_xs) > 0.9


def test_all_combinations_checked_for_feasibility():
    """Every (num_obstacles, num_distractors) in the valid ranges is either sampled or rejected clearly.

    The floor off the region holds 4 blocks (two 0.5-wide strips, two blocks each). 2 obstacles with 2
    distractors would need 5 (target, 2 distractors, 2 free slots) and are rejected.
    """
    assert o2d._off_region_capacity() == 4
    for num_obstacles in o2d.VALID_NUM_OBSTACLES:
        for num_distractors in o2d.VALID_NUM_DISTRACTORS:
            if (num_obstacles, num_distractors) in FEASIBLE:
                o2d._check_layout_feasible(num_obstacles, num_distractors)
            else:
                with pytest.raises(ValueError, match="infeasible"):
                    o2d._check_layout_feasible(num_obstacles, num_distractors)


def test_infeasible_combination_raises():
    with pytest.raises(ValueError) as exc:
        Obstacle2DEnv(num_obstacles=2, num_distractors=2)
    msg = str(exc.value)
    assert "num_obstacles=2, num_distractors=2 is infeasible" in msg
    assert "holds at most 4 blocks" in msg and "need 5" in msg
    assert "valid range for num_obstacles=2: 0 <= num_distractors <= 1" in msg


def test_sampling_is_bounded_and_fails_clearly(monkeypatch):
    monkeypatch.setattr(o2d, "MAX_LAYOUT_TRIES", 3)
    monkeypatch.setattr(o2d, "_sample_block_xs", lambda *args: None)
    with pytest.raises(RuntimeError, match="could not sample a layout .* in 3 tries"):
        o2d.sample_initial_state(np.random.default_rng(0), 1, 2)


@pytest.mark.parametrize(
    ("kwargs", "fragment", "valid"),
    [
        ({"num_distractors": 3}, "num_distractors=3", "[0, 1, 2]"),
        ({"num_distractors": -1}, "num_distractors=-1", "[0, 1, 2]"),
        ({"num_obstacles": 0}, "num_obstacles=0", "[1, 2]"),
        ({"num_obstacles": 3}, "num_obstacles=3", "[1, 2]"),
    ],
)
def test_out_of_range_block_counts_raise(kwargs, fragment, valid):
    with pytest.raises(ValueError) as exc:
        Obstacle2DEnv(**kwargs)
    msg = str(exc.value)
    assert fragment in msg and valid in msg


def test_reset_does_not_use_global_rng():
    env = Obstacle2DEnv()
    np.random.seed(0)
    env.reset(seed=5)
    a = env.get_state()
    np.random.seed(1)
    env.reset(seed=5)
    np.testing.assert_array_equal(a, env.get_state())


def test_reset_without_seed_continues_generator():
    env = Obstacle2DEnv()
    env.reset(seed=5)
    first = env.get_state()
    env.reset()
    second = env.get_state()
    assert not np.array_equal(first, second)
    env2 = Obstacle2DEnv()
    env2.reset(seed=5)
    env2.reset()
    np.testing.assert_array_equal(env2.get_state(), second)


# -------------------------------------------------------------------------------------------------------
# Validation, success and rendering
# -------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [
        ({"num_envs": 0}, "num_envs=0"),
        ({"num_envs": 1.5}, "num_envs=1.5"),
        ({"num_obstacles": 3}, "num_obstacles=3"),
        ({"num_obstacles": 0}, "num_obstacles=0"),
        ({"num_distractors": 5}, "num_distractors=5"),
        ({"block_mass": -1.0}, "block_mass=-1.0"),
        ({"block_mass": 0.0}, "block_mass=0.0"),
        ({"friction": float("nan")}, "friction=nan"),
        ({"friction": -0.1}, "friction=-0.1"),
        ({"max_episode_steps": 0}, "max_episode_steps=0"),
        ({"render_mode": "human"}, "render_mode='human'"),
    ],
)
def test_bad_constructor_args_raise(kwargs, fragment):
    with pytest.raises(ValueError) as exc:
        Obstacle2DEnv(**kwargs)
    msg = str(exc.value)
    assert fragment in msg
    assert "valid range" in msg or "must be" in msg


def test_bad_step_and_state_inputs_raise():
    env = fresh_env(num_envs=2)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3))
    with pytest.raises(ValueError, match="non-finite"):
        env.step(np.full((2, 3), np.nan))
    with pytest.raises(ValueError, match="shape"):
        env.set_state(np.zeros((1, env.state_dim)))


def test_success_condition():
    env = fresh_env()
    env.set_state(make_state(env, (0.2, 0.8), [(0.5, FLOOR_REST_Y), (0.85, FLOOR_REST_Y)]))
    assert env.evaluate()["success"][0]
    for x, y, held in [(0.515, FLOOR_REST_Y, -1), (0.5, FLOOR_REST_Y + 2 * REST_TOL_Y, -1), (0.5, 0.1, 1)]:
        s = make_state(
            env, (0.5, 0.8) if held < 0 else (0.85, 0.3), [(x, y), (0.85, FLOOR_REST_Y)], held=held
        )
        env.set_state(s)
        assert not env.evaluate()["success"][0]
    # Placing the target on the region and releasing terminates the episode.
    env.set_state(make_state(env, (0.5, 0.3), [(0.5, 0.1), (0.85, 0.1)], held=0))
    _, _, terminated, _, info = step1(env, grip=-1.0)
    assert terminated[0] and info["success"][0]


def test_render_rgb_array():
    env = Obstacle2DEnv(num_envs=2, render_mode="rgb_array")
    env.reset(seed=0)
    img = env.render()
    assert img.shape == (256, 256, 3) and img.dtype == np.uint8
    from slap_bench.tasks.obstacle2d.render import GRIPPER_COLOR, OBSTACLE_COLOR, TARGET_COLOR

    for color in (TARGET_COLOR, OBSTACLE_COLOR, GRIPPER_COLOR):
        assert np.any(np.all(img == color, axis=-1)), color
    # the target block's centre pixel is green
    from slap_bench.tasks.obstacle2d.render import _Canvas

    tx, ty = block_xy(env, 0)
    px, py = _Canvas(256).to_px(tx, ty)
    assert tuple(img[int(py), int(px)]) == TARGET_COLOR
    all_imgs = env.render_all()
    assert all_imgs.shape == (2, 256, 256, 3)
    np.testing.assert_array_equal(all_imgs[0], img)


def test_render_shows_whole_physical_world():
    """Blocks touching the walls and the gripper at the ceiling are fully drawn, walls around them."""
    from slap_bench.tasks.obstacle2d.render import (
        DISTRACTOR_COLOR,
        GRIPPER_COLOR,
        MARGIN,
        OBSTACLE_COLOR,
        TARGET_COLOR,
        WALL_COLOR,
        _Canvas,
        render_state,
    )

    env = fresh_env(num_obstacles=1, num_distractors=1)
    state = make_state(env, (1.0, 1.0), [(0.0, FLOOR_REST_Y), (0.5, FLOOR_REST_Y), (1.0, FLOOR_REST_Y)])[0]
    size = 240
    img = render_state(state, 1, 1, size)
    canvas = _Canvas(size)

    def color_at(x: float, y: float) -> tuple[int, ...]:
        px, py = canvas.to_px(x, y)
        return tuple(img[int(py), int(px)])

    h = BLOCK_SIZE / 2 - 0.02  # just inside each box
    for (cx, cy), color in [
        ((0.0, FLOOR_REST_Y), TARGET_COLOR),
        ((0.5, FLOOR_REST_Y), OBSTACLE_COLOR),
        ((1.0, FLOOR_REST_Y), DISTRACTOR_COLOR),
        ((1.0, 1.0), GRIPPER_COLOR),
    ]:
        for dx in (-h, 0.0, h):
            for dy in (-h, 0.0, h):
                assert color_at(cx + dx, cy + dy) == color, (cx + dx, cy + dy)
    for x, y in [
        (WALL_INNER_MIN - MARGIN / 2, 0.5),
        (WALL_INNER_MAX + MARGIN / 2, 0.5),
        (0.2, FLOOR_Y - MARGIN / 2),
        (0.2, CEILING_Y + MARGIN / 2),
    ]:
        assert color_at(x, y) == WALL_COLOR, (x, y)


# -------------------------------------------------------------------------------------------------------
# Stochastic dynamics and goal variants (generalization splits test_stochastic / test_new_goal)
# -------------------------------------------------------------------------------------------------------
NOISY = {"action_noise_std": 0.01 * MAX_DELTA, "drop_prob": 0.01, "physics_variation": 0.2}


def _noisy_run(seed: int, steps: int = 40, **kwargs) -> np.ndarray:
    env = Obstacle2DEnv(**kwargs)
    env.reset(seed=seed)
    rng = np.random.default_rng(123)
    states = [env.get_state()[0]]
    for _ in range(steps):
        env.step(rng.uniform(-1.0, 1.0, 3) * np.array([MAX_DELTA, MAX_DELTA, 1.0]))
        states.append(env.get_state()[0])
    return np.stack(states)


def test_default_stochastic_kwargs_give_the_deterministic_env_bit_for_bit():
    rng = np.random.default_rng(5)
    actions = rng.uniform(-1.0, 1.0, (80, 2, 3)) * np.array([MAX_DELTA, MAX_DELTA, 1.0])
    plain = Obstacle2DEnv(num_envs=2)
    zero = Obstacle2DEnv(num_envs=2, action_noise_std=0.0, drop_prob=0.0, physics_variation=0.0,
                         goal="target_on_region")
    plain.reset(seed=11)
    zero.reset(seed=11)
    # the env's step before the stochastic kwargs existed: simulate_step with the nominal physics
    ref = np.stack([o2d.sample_initial_state(np.random.default_rng(11 + i), 1, 0) for i in range(2)])
    assert not zero.stochastic
    for a in actions:
        plain.step(a)
        zero.step(a)
        ref = np.stack([o2d.simulate_step(ref[i], a[i], 1.0, 0.5)[0] for i in range(2)])
        assert np.array_equal(plain.get_state(), ref) and np.array_equal(zero.get_state(), ref)
    assert zero.physics_params == [(1.0, 0.5)] * 2


def test_noise_is_deterministic_per_seed_and_differs_between_seeds():
    a, b = _noisy_run(3, **NOISY), _noisy_run(3, **NOISY)
    assert np.array_equal(a, b)
    c = _noisy_run(4, **NOISY)
    assert not np.array_equal(a[1:, :2] - a[:-1, :2], c[1:, :2] - c[:-1, :2])
    plain = _noisy_run(3)
    assert np.array_equal(a[0], plain[0])  # same initial state with or without noise
    assert not np.array_equal(a, plain)
    noise = a[1:, :2] - a[:-1, :2] - (plain[1:, :2] - plain[:-1, :2])
    assert np.abs(noise[np.abs(noise) > 0]).max() < 10 * NOISY["action_noise_std"]


def test_physics_variation_is_per_task_and_bounded():
    env = Obstacle2DEnv(num_envs=4, physics_variation=0.2)
    env.reset(seed=0)
    params = env.physics_params
    assert len(set(params)) == 4
    for mass, friction in params:
        assert 0.8 <= mass <= 1.2 and 0.4 <= friction <= 0.6
    env.reset(seed=0)
    assert env.physics_params == params


def test_noise_is_not_restored_by_set_state():
    env = Obstacle2DEnv(action_noise_std=0.001)
    env.reset(seed=2)
    start = env.get_state()
    action = np.array([0.05, 0.0, 0.0])
    env.step(action)
    first = env.get_state()
    env.set_state(start)
    env.step(action)
    assert not np.array_equal(env.get_state(), first)  # the generator went on
    det = Obstacle2DEnv()
    det.reset(seed=2)
    det.set_state(start)
    det.step(action)
    d1 = det.get_state()
    det.set_state(start)
    det.step(action)
    assert np.array_equal(det.get_state(), d1)


def _hold_block(env: Obstacle2DEnv) -> None:
    """Put env 0's gripper on the target block, holding it, 0.3 above the floor."""
    s = env.get_state()
    s[0, o2d.GRIPPER_X_IDX], s[0, o2d.GRIPPER_Y_IDX] = 0.5, 0.7
    s[0, o2d.HELD_IDX], s[0, o2d.GRIP_IDX] = 0.0, 1.0
    s[0, o2d.BLOCK_OFFSET : o2d.BLOCK_OFFSET + 4] = (0.5, 0.7 - GRIPPER_SIZE / 2 - BLOCK_SIZE / 2, 0.0, 0.0)
    s[0, o2d.BLOCK_OFFSET + 4 : o2d.BLOCK_OFFSET + 6] = (0.9, FLOOR_REST_Y)
    env.set_state(s)


def test_drops_happen_at_the_configured_rate():
    p, trials = 0.05, 1000
    env = Obstacle2DEnv(drop_prob=p)
    env.reset(seed=0)
    drops = 0
    for _ in range(trials):
        _hold_block(env)
        env.step(np.zeros(3))
        s = env.get_state()[0]
        if s[o2d.HELD_IDX] < 0:
            drops += 1
            assert s[o2d.BLOCK_OFFSET + 2] == 0.0 and s[o2d.BLOCK_OFFSET + 3] == 0.0  # released at rest
    assert 0.02 * trials <= drops <= 0.09 * trials  # mean 50, sd ~7
    env0 = Obstacle2DEnv()
    env0.reset(seed=0)
    _hold_block(env0)
    for _ in range(50):
        env0.step(np.zeros(3))
    assert env0.get_state()[0, o2d.HELD_IDX] == 0.0


@pytest.mark.parametrize(
    "kwargs",
    [{"action_noise_std": -0.1}, {"drop_prob": 1.5}, {"drop_prob": float("nan")}, {"physics_variation": 1.0},
     {"physics_variation": "x"}, {"goal": "nope"}],
)
def test_invalid_stochastic_and_goal_kwargs_raise(kwargs):
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        Obstacle2DEnv(**kwargs)


def test_goal_error_lists_the_valid_goals():
    with pytest.raises(ValueError, match="region_clear") as exc:
        Obstacle2DEnv(goal="stack")
    assert "target_on_region" in str(exc.value)


def test_region_clear_success():
    env = Obstacle2DEnv(goal="region_clear")
    env.reset(seed=0)
    assert not env.evaluate()["success"][0]  # an obstacle overlaps the region
    s = env.get_state()
    s[0, o2d.BLOCK_OFFSET + 4] = 0.85  # move the obstacle off the region (target block is off it already)
    s[0, o2d.BLOCK_OFFSET] = 0.1
    env.set_state(s)
    assert env.evaluate()["success"][0]
    s[0, o2d.BLOCK_OFFSET + 4] = 0.5 + 0.2 - o2d.CLEAR_OVERLAP_MARGIN + 1e-4  # within the contact margin
    env.set_state(s)
    assert env.evaluate()["success"][0]
    s[0, o2d.BLOCK_OFFSET + 4] = 0.69
    env.set_state(s)
    assert not env.evaluate()["success"][0]
