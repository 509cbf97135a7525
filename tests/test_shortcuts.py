"""Shortcut candidates, random-rollout pruning, the shortcut MDP and the policy controller, on Obstacle 2D."""

from __future__ import annotations

import copy
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from slap_bench.abstractions.skills import SkillController
from slap_bench.abstractions.structs import GroundAtom, Object
from slap_bench.planning.planner import AbstractPlanner, PlannerConfig
from slap_bench.planning.simulation import run_controller
from slap_bench.shortcuts.candidates import ShortcutCandidate, collect_candidates, shortcut_id
from slap_bench.shortcuts.mdp import (
    PolicyController,
    ShortcutEnv,
    grip_command,
    observe,
    scale_action,
    state_seed,
)
from slap_bench.shortcuts.pruning import PruningConfig, prune, rollout_hits, total_rollouts
from slap_bench.tasks.obstacle2d.env import GRIP_IDX, HELD_IDX, MAX_DELTA
from slap_bench.tasks.obstacle2d.system import Obstacle2DSystem

ROBOT = Object("robot", "robot")
TARGET_BLOCK = Object("target_block", "block")
OBSTACLE = Object("obstacle0", "block")
TABLE = Object("table", "surface")


def initial_state(system, seed: int) -> np.ndarray:
    env = system.make_env(1)
    system.reset(env, seed)
    return system.get_state(env)[0]


def abstract_of(system, state: np.ndarray) -> frozenset:
    return system.abstract(system.state_from_array(state[None]))[0]


def normalize(system, action: np.ndarray) -> np.ndarray:
    low, high = system.action_space.low.astype(np.float64), system.action_space.high.astype(np.float64)
    return 2.0 * (np.asarray(action, dtype=np.float64) - low) / (high - low) - 1.0


def pick_demo(system, seed: int = 0):
    """Start state, Pick(target_block) target atoms and the Pick skill's actions reaching them."""
    start = initial_state(system, seed)
    atoms = abstract_of(system, start)
    op = next(o for o in system.ground_operators if str(o) == "Pick(robot, target_block, table)")
    assert op.applicable(atoms)
    target = op.apply(atoms)
    env = system.make_env(1)
    system.reset(env, seed)
    rollout = run_controller(system, env, SkillController(system.skill("Pick"), op), target, 50)
    assert rollout.reached and rollout.steps > 3
    return start, target, rollout.actions


# ---- candidates ----------------------------------------------------------------------------------------
def test_candidates_ids_are_stable_and_unique(o2d_system, collected):
    ids = [c.id for c in collected.candidates]
    assert ids == sorted(ids) and len(set(ids)) == len(ids) > 0
    for c in collected.candidates:
        assert c.id == shortcut_id(c.source, c.target)
        assert c.add_effects == c.target - c.source and c.delete_effects == c.source - c.target
    again = collect_candidates(o2d_system, [0, 1], t_eval=50)
    assert [c.id for c in again.candidates] == ids
    for a, b in zip(again.candidates, collected.candidates, strict=True):
        assert np.array_equal(a.start_states, b.start_states) and a.option_cost == b.option_cost
    assert again.env_steps == collected.env_steps > 0


def test_candidates_collected_in_parallel_processes_are_the_serial_ones(o2d_system, collected):
    parallel = collect_candidates(o2d_system, [0, 1], t_eval=50, workers=2, system_factory=Obstacle2DSystem)
    assert [c.id for c in parallel.candidates] == [c.id for c in collected.candidates]
    for a, b in zip(parallel.candidates, collected.candidates, strict=True):
        assert np.array_equal(a.start_states, b.start_states)
        assert (a.option_cost, a.max_saving, a.task_seeds) == (b.option_cost, b.max_saving, b.task_seeds)
    assert parallel.env_steps == collected.env_steps and parallel.pure_plan_costs == collected.pure_plan_costs


def test_candidates_are_non_adjacent_forward_node_pairs(collected):
    expected = set()
    for g in collected.graphs.values():
        expected |= {shortcut_id(g.nodes[s], g.nodes[t]) for s, t in g.shortcut_pairs()}
    assert {c.id for c in collected.candidates} == expected
    for c in collected.candidates:
        assert c.task_seeds == [0, 1]
        for seed in c.task_seeds:
            g = collected.graphs[seed]
            s, t = g.node_ids[c.source], g.node_ids[c.target]
            assert s < t
            assert not g.has_option_edge(s, t)


def test_candidates_deduplicate_start_states_over_tasks(o2d_system, collected):
    once = collect_candidates(o2d_system, [0], t_eval=50)
    twice = collect_candidates(o2d_system, [0, 0], t_eval=50)
    assert [c.id for c in twice.candidates] == [c.id for c in once.candidates]
    for a, b in zip(once.candidates, twice.candidates, strict=True):
        assert np.array_equal(a.start_states, b.start_states)  # the repeated task adds no state
        assert b.task_seeds == [0, 0] and a.option_cost == b.option_cost
    by_id = {c.id: c for c in collected.candidates}
    for c in once.candidates:  # a second task adds its own states
        assert len(by_id[c.id].start_states) > len(c.start_states)


def test_candidate_start_states_are_distinct_and_perceived_as_source(o2d_system, collected):
    for c in collected.candidates:
        assert c.start_states.ndim == 2 and len(c.start_states) >= 1
        assert len(np.unique(c.start_states, axis=0)) == len(c.start_states)
        perceived = o2d_system.abstract(o2d_system.state_from_array(c.start_states))
        assert all(p == c.source for p in perceived)


def test_candidate_option_costs_match_pure_planning(o2d_system, collected):
    planner = AbstractPlanner(o2d_system, PlannerConfig(t_eval=50))
    for seed in (0, 1):
        g = collected.graphs[seed]
        goal = next(iter(g.goal_nodes))
        start = initial_state(o2d_system, seed)
        _, plan = planner.plan(start, g.nodes[0])
        assert plan is not None
        assert collected.pure_plan_costs[seed] <= plan.cost
        cand = next(c for c in collected.candidates if c.source == g.nodes[0] and c.target == g.nodes[goal])
        assert cand.option_cost == min(collected.pure_plan_costs.values())


# ---- pruning ---------------------------------------------------------------------------------------------
CFG = PruningConfig(n_rollout=20, t_rollout=30, k_rollout=1)


def rollouts_per_source(candidates, n_rollout: int) -> dict[frozenset, int]:
    pooled: dict[frozenset, list] = {}
    for c in candidates:
        pooled.setdefault(c.source, []).append(c.start_states)
    out = {}
    for source, arrays in pooled.items():
        n = len(np.unique(np.concatenate(arrays), axis=0))
        out[source] = max(1, n_rollout // n) * n
    return out


def test_rollout_hits_deterministic_and_bounded(o2d_system, collected):
    cands = copy.deepcopy(collected.candidates)
    calls: list[int] = []
    hits, steps = rollout_hits(o2d_system, cands, CFG, seed=0, progress=calls.append)
    again, steps_again = rollout_hits(o2d_system, cands, CFG, seed=0)
    assert hits == again and steps == steps_again
    assert set(hits) == {c.id for c in cands}
    per_source = rollouts_per_source(cands, CFG.n_rollout)
    for c in cands:
        assert 0 <= hits[c.id] <= per_source[c.source]
    assert sum(calls) == sum(per_source.values()) == total_rollouts(cands, CFG.n_rollout)
    assert 0 < steps <= sum(per_source.values()) * CFG.t_rollout
    kept = prune(cands, hits, k_rollout=1)
    assert [c.id for c in kept] == [c.id for c in cands if hits[c.id] >= 1]
    assert all(c.rollout_hits == hits[c.id] for c in cands)
    assert prune(cands, hits, k_rollout=max(hits.values()) + 1) == []
    assert len(prune(cands, hits, k_rollout=0)) == len(cands)


def known_candidates(system, n_starts: int = 3):
    """A source reached by several seeds; one candidate that random rollouts must hit, one they cannot."""
    src = abstract_of(system, initial_state(system, 0))
    starts = [s for s in (initial_state(system, seed) for seed in range(8)) if abstract_of(system, s) == src]
    starts = np.stack(starts[:n_starts])
    assert len(starts) == n_starts
    # From a start state the gripper hangs >= 0.6 high: one random step changes no atom, so a target
    # equal to the source is hit at step 1 of every rollout. No state makes every atom false.
    same = ShortcutCandidate(shortcut_id(src, src), src, src, starts)
    never = ShortcutCandidate(shortcut_id(src, frozenset()), src, frozenset(), starts)
    return same, never


@pytest.mark.parametrize("n_rollout, batch_size, expected", [(6, 100, 6), (6, 4, 6), (2, 100, 3), (7, 5, 6)])
def test_rollout_hits_known_outcomes(o2d_system, n_rollout, batch_size, expected):
    same, never = known_candidates(o2d_system)
    cfg = PruningConfig(n_rollout=n_rollout, t_rollout=2, k_rollout=1, batch_size=batch_size)
    hits, steps = rollout_hits(o2d_system, [same, never], cfg, seed=3)
    assert hits == {same.id: expected, never.id: 0}
    assert steps == expected * cfg.t_rollout  # nothing terminates: the target block never reaches the region
    assert total_rollouts([same, never], n_rollout) == expected
    kept = prune([same, never], hits, cfg.k_rollout)
    assert kept == [same] and same.rollout_hits == expected and never.rollout_hits == 0


def test_rollout_hits_with_ou_noise(o2d_system):
    """OU noise in the env's box: seeded, same known outcomes; an unknown noise names the valid ones; the
    new fields join the data fingerprint only when set, so candidate data made before them still matches."""
    same, never = known_candidates(o2d_system)
    cfg = PruningConfig(n_rollout=6, t_rollout=2, k_rollout=1, noise="ou")
    hits, steps = rollout_hits(o2d_system, [same, never], cfg, seed=3)
    assert hits == {same.id: 6, never.id: 0} and steps == 12
    assert rollout_hits(o2d_system, [same, never], cfg, seed=3) == (hits, steps)
    with pytest.raises(ValueError, match="unknown pruning noise 'pink'; valid: iid, ou"):
        PruningConfig(n_rollout=6, t_rollout=2, k_rollout=1, noise="pink")
    iid = PruningConfig(n_rollout=6, t_rollout=2, k_rollout=1)
    assert iid.fingerprint_fields() == {"n_rollout": 6, "t_rollout": 2, "k_rollout": 1, "batch_size": 100,
                                        "keep_grip": False}
    assert cfg.fingerprint_fields()["noise"] == "ou"


def test_rollout_hit_counts_a_target_seen_only_mid_rollout(o2d_system):
    # The target block hangs in the air far from the gripper: after one step it is still falling (the
    # start's abstract state), from the second step on it rests on the table. A target equal to the
    # falling state is therefore matched at step 1 only, and must still count as a hit.
    start = np.array([0.85, 0.8, -1.0, 0.0, 0.15, 0.9, 0.0, 0.0, 0.5, 0.1, 0.0, 0.0])
    falling = abstract_of(o2d_system, start)
    landed = falling | {GroundAtom("On", (TARGET_BLOCK, TABLE))}
    assert GroundAtom("On", (TARGET_BLOCK, TABLE)) not in falling
    cands = [ShortcutCandidate(shortcut_id(falling, t), falling, t, start[None]) for t in (falling, landed)]
    cfg = PruningConfig(n_rollout=5, t_rollout=4, k_rollout=1)
    hits, steps = rollout_hits(o2d_system, cands, cfg, seed=0)
    assert hits == {cands[0].id: 5, cands[1].id: 5}
    assert steps == 5 * 4


# ---- the shortcut MDP ----------------------------------------------------------------------------------
def test_scale_action_maps_unit_box_to_env_box(o2d_system):
    space = o2d_system.action_space
    assert np.allclose(scale_action(o2d_system, -np.ones(3)), space.low)
    assert np.allclose(scale_action(o2d_system, np.ones(3)), space.high)
    assert np.allclose(scale_action(o2d_system, np.zeros(3)), 0.0)
    assert np.allclose(scale_action(o2d_system, [0.5, -0.5, 0.25]), [MAX_DELTA / 2, -MAX_DELTA / 2, 0.25])
    clipped = scale_action(o2d_system, [2.0, -3.0, 0.5])
    assert clipped.dtype == np.float32 and np.allclose(clipped, [MAX_DELTA, -MAX_DELTA, 0.5])
    assert np.allclose(normalize(o2d_system, scale_action(o2d_system, [0.3, -0.7, 0.9])), [0.3, -0.7, 0.9])


def test_shortcut_env_reset_round_robin_and_observation(o2d_system):
    s0, s1 = initial_state(o2d_system, 0), initial_state(o2d_system, 1)
    objects = o2d_system.policy_objects({TARGET_BLOCK, OBSTACLE, TABLE, ROBOT})
    assert objects == [ROBOT, OBSTACLE, TARGET_BLOCK]  # robot first, then (type, name); no featureless table
    env = ShortcutEnv(o2d_system, abstract_of(o2d_system, s0), np.stack([s0, s1]), objects, horizon=10)
    assert env.observation_space.shape == (4 + 5 + 5,) and env.action_space.shape == (3,)
    assert np.all(env.action_space.low == -1) and np.all(env.action_space.high == 1)
    for expected in (s0, s1, s0):
        obs, info = env.reset()
        assert info == {}
        assert np.array_equal(o2d_system.get_state(env.env)[0], expected)
        robot = [expected[0], expected[1], 0.0, expected[GRIP_IDX]]
        obstacle = [*expected[8:12], 0.0]
        target = [*expected[4:8], 0.0]
        assert obs.dtype == np.float32
        assert np.allclose(obs, np.array(robot + obstacle + target, dtype=np.float32))
        env.step(np.array([1.0, -1.0, 0.0]))  # moving away must not leak into the next reset
    with pytest.raises(ValueError, match="start state"):
        ShortcutEnv(o2d_system, frozenset(), np.zeros((0, len(s0))), objects, horizon=10)


def test_shortcut_env_terminates_exactly_at_target(o2d_system):
    start, target, actions = pick_demo(o2d_system)
    objects = o2d_system.policy_objects(o2d_system.relevant_objects(target ^ abstract_of(o2d_system, start)))
    assert objects == [ROBOT, TARGET_BLOCK]
    env = ShortcutEnv(o2d_system, target, start[None], objects, horizon=len(actions))
    env.reset()
    for i, action in enumerate(actions):
        obs, reward, terminated, truncated, info = env.step(normalize(o2d_system, action))
        last = i == len(actions) - 1
        assert reward == -1.0
        assert terminated is last and info["is_success"] is last
        assert truncated is False  # reaching the target at the horizon is success, not truncation
    assert abstract_of(o2d_system, o2d_system.get_state(env.env)[0]) == target
    assert obs[2] == 1.0 and obs[4 + 4] == 1.0  # robot holding, block held
    assert env.env_steps == len(actions)


def test_shortcut_env_truncates_at_horizon(o2d_system):
    start, target, _ = pick_demo(o2d_system)
    env = ShortcutEnv(o2d_system, target, start[None], [ROBOT, TARGET_BLOCK], horizon=3)
    obs0, _ = env.reset()
    flags = [env.step(np.zeros(3))[2:4] for _ in range(3)]
    assert flags == [(False, False), (False, False), (False, True)]
    assert np.array_equal(o2d_system.get_state(env.env)[0], start)  # the zero action is a no-op
    env.reset()
    assert env.step(np.zeros(3))[3] is False  # the step counter restarts on reset


def test_shortcut_env_keep_grip(o2d_system):
    start = initial_state(o2d_system, 0)
    assert start[GRIP_IDX] == 0.0
    free = ShortcutEnv(o2d_system, frozenset(), start[None], [ROBOT], horizon=5)
    free.reset()
    free.step(np.array([0.0, 0.0, 1.0]))
    assert o2d_system.get_state(free.env)[0, GRIP_IDX] == 1.0
    kept = ShortcutEnv(o2d_system, frozenset(), start[None], [ROBOT], horizon=5, keep_grip=True, grip_index=2)
    kept.reset()
    kept.step(np.array([0.0, 0.0, 1.0]))
    assert o2d_system.get_state(kept.env)[0, GRIP_IDX] == 0.0
    with pytest.raises(ValueError, match="'tool_plane' for obstacle2d; valid: joint"):
        ShortcutEnv(o2d_system, frozenset(), start[None], [ROBOT], horizon=5, actions="tool_plane")


# ---- the policy controller --------------------------------------------------------------------------------
class GaussianPolicy:
    """Stands in for an SB3 actor-critic: ``get_distribution(obs)`` with a fixed (or scripted) mean."""

    def __init__(self, means: list[np.ndarray], std: float = 0.0) -> None:
        self.means = [np.asarray(m, dtype=np.float32) for m in means]
        self.std = std
        self.calls: list[np.ndarray] = []

    def get_distribution(self, obs: torch.Tensor):
        self.calls.append(obs.numpy().copy())
        mean = torch.as_tensor(self.means[min(len(self.calls), len(self.means)) - 1])[None]
        return SimpleNamespace(distribution=SimpleNamespace(mean=mean, stddev=torch.full_like(mean, self.std)))


def test_policy_controller_observes_and_scales_the_mean(o2d_system):
    start = initial_state(o2d_system, 0)
    state = o2d_system.state_from_array(start[None])
    policy = GaussianPolicy([np.array([1.0, -1.0, 0.5])], std=0.3)
    ctrl = PolicyController(o2d_system, policy, [ROBOT, OBSTACLE], "shortcut[x]", stochastic=False)
    assert ctrl.label == "shortcut[x]"
    ctrl.reset(state)
    action = ctrl.act(state)
    assert action.dtype == np.float32 and np.allclose(action, [MAX_DELTA, -MAX_DELTA, 0.5])
    (obs,) = policy.calls
    assert obs.shape == (1, 4 + 5)
    assert np.array_equal(obs[0], observe(state, [ROBOT, OBSTACLE]))
    assert np.allclose(obs[0], [start[0], start[1], 0.0, 0.0, *start[8:12], 0.0])


def test_policy_controller_stochastic_draws_are_seeded_by_the_start_state(o2d_system):
    s0, s1 = initial_state(o2d_system, 0), initial_state(o2d_system, 1)
    mean = np.array([0.0, 0.0, 0.0])

    def actions(start: np.ndarray, n: int = 3) -> np.ndarray:
        state = o2d_system.state_from_array(start[None])
        ctrl = PolicyController(o2d_system, GaussianPolicy([mean], std=0.2), [ROBOT], "s")
        ctrl.reset(state)
        return np.stack([ctrl.act(state) for _ in range(n)])

    first = actions(s0)
    assert np.array_equal(first, actions(s0))  # same start state, same draws
    assert not np.allclose(first[0], first[1])  # fresh draws each step
    assert not np.allclose(first, actions(s1))
    obs = observe(o2d_system.state_from_array(s0[None]), [ROBOT])
    noise = np.random.default_rng(state_seed(obs)).standard_normal(3)
    assert np.allclose(first[0], scale_action(o2d_system, mean + 0.2 * noise), atol=1e-6)


def test_policy_controller_edge_seeded_draws_ignore_the_start_state(o2d_system):
    # For PhysX, where the planner's simulated start and the real start differ in the last digits.
    s0, s1 = initial_state(o2d_system, 0), initial_state(o2d_system, 1)
    mean = np.array([0.0, 0.0, 0.0])

    def noise(start: np.ndarray, label: str, attempt: int = 0) -> np.ndarray:
        state = o2d_system.state_from_array(start[None])
        ctrl = PolicyController(o2d_system, GaussianPolicy([mean], std=0.2), [ROBOT], label, attempt=attempt,
                                seed_from_state=False)
        ctrl.reset(state)
        return np.stack([ctrl.act(state) for _ in range(3)])

    first = noise(s0, "shortcut[a]")
    assert np.array_equal(first, noise(s1, "shortcut[a]"))  # other start state, same draws
    assert not np.allclose(first, noise(s0, "shortcut[b]"))  # other edge, other draws
    assert not np.allclose(first, noise(s0, "shortcut[a]", attempt=1))


def test_policy_controller_keep_grip(o2d_system):
    start = initial_state(o2d_system, 0)
    start[GRIP_IDX] = -1.0
    state = o2d_system.state_from_array(start[None])
    assert grip_command(o2d_system, state) == -1.0
    policy = GaussianPolicy([np.array([0.0, 0.0, 1.0])])
    ctrl = PolicyController(o2d_system, policy, [ROBOT], "s", keep_grip=True, grip_index=2, stochastic=False)
    ctrl.reset(state)
    assert np.allclose(ctrl.act(state), [0.0, 0.0, -1.0])
    free = PolicyController(o2d_system, policy, [ROBOT], "s", stochastic=False)
    free.reset(state)
    assert np.allclose(free.act(state), [0.0, 0.0, 1.0])


def test_policy_controller_replaying_a_skill_reaches_its_target(o2d_system):
    start, target, actions = pick_demo(o2d_system)
    policy = GaussianPolicy([normalize(o2d_system, a) for a in actions])
    ctrl = PolicyController(o2d_system, policy, [ROBOT, TARGET_BLOCK], "s", stochastic=False)
    env = o2d_system.make_env(1)
    o2d_system.reset(env, 0)
    rollout = run_controller(o2d_system, env, ctrl, target, 50)
    assert rollout.reached and rollout.steps == len(actions)
    assert rollout.end_atoms == target
    assert o2d_system.get_state(env)[0, HELD_IDX] == 0.0  # holds block 0, the target block


def test_valuable_sources_keeps_whole_groups_of_the_best_sources():
    from slap_bench.slap import valuable_sources

    def cand(cid: str, source: str, saving: int) -> ShortcutCandidate:
        atom = GroundAtom("P", (Object(source, "t"),))
        return ShortcutCandidate(cid, frozenset({atom}), frozenset(), np.zeros((1, 1)), max_saving=saving)

    cands = [cand("a1", "a", 0), cand("a2", "a", 9), cand("b1", "b", 5), cand("c1", "c", 0), cand("d1", "d", 5)]
    assert valuable_sources(cands, None) == cands
    # Source a (best saving 9) first, then b and d tie at 5 (b has the smaller id); c can save nothing.
    assert [c.id for c in valuable_sources(cands, 2)] == ["a1", "a2", "b1"]
    assert [c.id for c in valuable_sources(cands, 10)] == ["a1", "a2", "b1", "d1"]


def test_trained_within_is_the_value_ordered_prefix_that_fits(tmp_path):
    from slap_bench.io import sha256_file
    from slap_bench.shortcuts.library import Manifest, trained_within

    manifest = Manifest(tmp_path)
    for sid, value, steps in (("a", 5.0, 100), ("b", 9.0, 300), ("c", 1.0, 50), ("d", 2.0, 10)):
        (tmp_path / sid).mkdir()
        (tmp_path / sid / "policy.pt").write_bytes(sid.encode())
        manifest.record(sid, {"status": "done", "policy": f"{sid}/policy.pt", "value": value, "env_steps": steps,
                              "policy_sha256": sha256_file(tmp_path / sid / "policy.pt")})
    assert trained_within(manifest, None) == {"a", "b", "c", "d"}
    assert trained_within(manifest, 0) == set()
    assert trained_within(manifest, 399) == {"b"}  # b (value 9) then a (5) needs 400
    # The prefix stops at the first shortcut that does not fit, as a smaller budget would have.
    assert trained_within(manifest, 405) == {"b", "a"}
    assert trained_within(manifest, 459) == {"b", "a", "d"}
    assert trained_within(manifest, 460) == {"a", "b", "c", "d"}


def test_gaussian_mean_std_matches_sb3_distribution_bit_for_bit() -> None:
    """The direct actor pass that planning uses gives exactly SB3's ``get_distribution`` mean and std (so
    plans, and their recorded actions, do not depend on which one ran), for a trained-looking policy with
    non-trivial weights and log-std."""
    from slap_bench.shortcuts.mdp import gaussian_mean_std
    from slap_bench.shortcuts.training import build_policy

    torch.manual_seed(3)
    policy = build_policy(7, 3, (64, 64))
    with torch.no_grad():
        for param in policy.parameters():
            param.add_(0.5 * torch.randn_like(param))
    for obs in np.random.default_rng(0).normal(size=(5, 7)).astype(np.float32):
        mean, std = gaussian_mean_std(policy, obs)
        with torch.no_grad():
            dist = policy.get_distribution(torch.as_tensor(obs[None])).distribution
        assert mean.dtype == np.float32 and mean.shape == (3,) and std.shape == (3,)
        assert np.array_equal(mean, dist.mean[0].numpy()) and np.array_equal(std, dist.stddev[0].numpy())
        assert not np.allclose(std, 1.0)  # the log-std was perturbed: a constant std would not test it


def test_slap_train_rejects_an_unknown_action_kind_before_collecting(tmp_path):
    from dataclasses import replace

    from slap_bench.harness.presets import PRESETS
    from slap_bench.slap import train

    config = replace(PRESETS["obstacle2d"]["smoke"].slap, shortcut_actions="tool_plane")
    with pytest.raises(ValueError, match="'tool_plane' for obstacle2d; valid: joint"):
        train(Obstacle2DSystem, config, [0], tmp_path / "lib", seed=0)
    assert not (tmp_path / "lib").exists()
