"""Unit tests of the baselines' pieces: SOL's per-policy returns and its reduction to flat PPO, HER reward
vectorization, HRL action decoding and masking, skills as macro-actions, the model store, learning curves."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from slap_bench.baselines.abstract_goals import abstract_goal_reward
from slap_bench.baselines.common import CurveLogger, EpisodeRunner, ModelStore, SaveSchedule, hold_action
from slap_bench.baselines.hierarchy import decode_hrl_action, feasible_mask, noop_label, run_skill
from slap_bench.baselines.hrl import (
    LOW_LEVEL,
    HRLConfig,
    HRLEnv,
    HybridActorCritic,
    decision_mask,
    hrl_action_space,
)
from slap_bench.baselines.sac_her import GoalSpec, HerTaskEnv, goal_reward
from slap_bench.baselines.sb3_utils import SB3PPOConfig
from slap_bench.baselines.sol import SOLBuffer, SOLConfig, SOLNetwork, sol_advantages, sol_loss
from slap_bench.baselines.torch_ppo import chain_gae, flat_next_index, normalize_per_group
from slap_bench.harness.envs import ENVS
from slap_bench.io import CorruptFileError
from slap_bench.tasks.obstacle2d.system import Obstacle2DSystem

FACTORY = ENVS["obstacle2d"].system_factory()


# ---- SOL --------------------------------------------------------------------------------------------
def _toy_sol_buffer() -> SOLBuffer:
    """c0 -> option 0 (2 steps, reaches) | c1 -> a skill (3 env steps) | c2 -> option 1 (1 step, cut by its
    length limit) | c3 -> option 1 again (1 step, reaches; the task is solved)."""
    obs = np.zeros(2, np.float32)
    a = np.zeros(1, np.float32)
    buf = SOLBuffer(n_options=2, obs_dim=2, act_dim=1, n_choices=3)
    c0 = buf.controller(obs, 1, 0.0, 0.0, option=0)
    buf.option_step(0, obs, a, 0.0, 0.0, -1.0, obs, False)
    buf.option_step(0, obs, a, 0.0, 0.0, -1.0, obs, True)
    buf.end_call(0, continuable=False)
    buf.controller_result(c0, -2.0, obs, False)
    c1 = buf.controller(obs, 0, 0.0, 0.0, option=None)
    buf.controller_result(c1, -3.0, obs, False)
    c2 = buf.controller(obs, 2, 0.0, 0.0, option=1)
    buf.option_step(1, obs, a, 0.0, 0.0, -1.0, obs, False)
    buf.end_call(1, continuable=True)
    buf.controller_result(c2, -1.0, obs, False)
    c3 = buf.controller(obs, 2, 0.0, 0.0, option=1)
    buf.option_step(1, obs, a, 0.0, 0.0, -1.0, obs, True)
    buf.end_call(1, continuable=False)
    buf.controller_result(c3, -1.0, obs, True)
    buf.end_episode()
    return buf


def test_sol_chains_and_per_policy_returns_on_a_toy_trajectory() -> None:
    buf = _toy_sol_buffer()
    batch = buf.arrays()
    # rows: 0 c0, 1 o0, 2 o0, 3 c1, 4 c2, 5 o1, 6 c3, 7 o1
    assert batch["policy"].tolist() == [2, 0, 0, 2, 2, 1, 2, 1]
    assert batch["next_index"].tolist() == [3, 2, -1, 4, 6, 7, -1, -1]  # option 1's two calls are one chain
    assert batch["reward"].tolist() == [-2, -1, -1, -3, -1, -1, -1, -1]
    rng = np.random.default_rng(0)
    batch["value"] = rng.normal(size=8)
    nxt = batch["next_index"]
    next_values = np.where(nxt >= 0, batch["value"][np.maximum(nxt, 0)], rng.normal(size=8))  # consistent bootstraps
    # lambda = 1: each policy's return is its own discounted reward sum (one discount per own step)
    _, ret = sol_advantages(batch, next_values, gamma=0.5, lam=1.0)
    expected = {0: -3.875, 3: -3.75, 4: -1.5, 6: -1.0, 1: -1.5, 2: -1.0, 5: -1.5, 7: -1.0}
    for i, value in expected.items():
        assert ret[i] == pytest.approx(value)
    # lambda = 0: one-step TD errors against each policy's own next value
    adv, _ = sol_advantages(batch, next_values, gamma=0.5, lam=0.0)
    terminal = batch["terminal"].astype(float)
    np.testing.assert_allclose(adv, batch["reward"] + 0.5 * (1 - terminal) * next_values - batch["value"])


def test_option_chain_breaks_when_another_policy_acts_between_calls() -> None:
    obs, a = np.zeros(2, np.float32), np.zeros(1, np.float32)
    buf = SOLBuffer(n_options=2, obs_dim=2, act_dim=1, n_choices=2)
    c = buf.controller(obs, 0, 0.0, 0.0, option=0)
    buf.option_step(0, obs, a, 0.0, 0.0, -1.0, obs, False)
    buf.end_call(0, continuable=True)
    buf.controller_result(c, -1.0, obs, False)
    c = buf.controller(obs, 1, 0.0, 0.0, option=1)  # another option in between
    buf.option_step(1, obs, a, 0.0, 0.0, -1.0, obs, False)
    buf.end_call(1, continuable=True)
    buf.controller_result(c, -1.0, obs, False)
    c = buf.controller(obs, 0, 0.0, 0.0, option=0)
    buf.option_step(0, obs, a, 0.0, 0.0, -1.0, obs, False)
    assert buf.next_index == [2, -1, 4, -1, -1, -1]


def _flat_gae(rewards, values, next_values, terminal, episode_end, gamma, lam):
    """Textbook GAE over one flat trajectory (independent of slap_bench's chain code)."""
    adv = np.zeros(len(rewards))
    running = 0.0
    for t in range(len(rewards) - 1, -1, -1):
        if episode_end[t] or t == len(rewards) - 1:
            nv, running = (0.0 if terminal[t] else next_values[t]), 0.0
        else:
            nv = values[t + 1]
        running = rewards[t] + gamma * nv - values[t] + gamma * lam * running
        adv[t] = running
    return adv


def test_sol_with_one_option_of_length_one_is_flat_ppo() -> None:
    torch.manual_seed(0)
    rng = np.random.default_rng(1)
    cfg = SOLConfig(1, gamma=0.9, gae_lambda=0.8, controller_ent_coef=0.0, option_ent_coef=0.05)
    net = SOLNetwork(obs_dim=3, n_options=1, n_choices=1, act_dim=2, hidden=(8,))
    T = 9
    obs = rng.normal(size=(T + 1, 3)).astype(np.float32)
    actions = rng.normal(size=(T, 2)).astype(np.float32)
    rewards = rng.normal(size=T)
    terminal = np.zeros(T, bool)
    terminal[3] = True  # an episode ends (solved) after step 3; the rollout ends after step 8
    buf = SOLBuffer(n_options=1, obs_dim=3, act_dim=2, n_choices=1)
    for t in range(T):
        with torch.no_grad():
            _, _, v = net(torch.as_tensor(obs[t : t + 1]), torch.tensor([0]))
        c = buf.controller(obs[t], 0, 0.0, 0.0, option=0)
        buf.option_step(0, obs[t], actions[t], 0.0, float(v[0]), float(rewards[t]), obs[t + 1], bool(terminal[t]))
        buf.end_call(0, continuable=not terminal[t])
        buf.controller_result(c, float(rewards[t]), obs[t + 1], bool(terminal[t]))
        if terminal[t]:
            buf.end_episode()
    batch = buf.arrays()
    policy = torch.as_tensor(batch["policy"])
    with torch.no_grad():
        _, _, next_values = net(torch.as_tensor(batch["next_obs"]), policy)
    adv, ret = sol_advantages(batch, next_values.numpy(), cfg.gamma, cfg.gae_lambda)
    rows = batch["policy"] == 0
    values = batch["value"][rows]
    flat = _flat_gae(rewards, values, next_values.numpy()[rows], terminal, terminal, cfg.gamma, cfg.gae_lambda)
    np.testing.assert_allclose(adv[rows], flat, rtol=1e-6, atol=1e-6)

    # the loss on the option's samples is flat PPO's loss (SB3/CleanRL formula written out here)
    old_logp = rng.normal(scale=0.3, size=T).astype(np.float32) - 2.0
    sel = np.flatnonzero(rows)
    tensors = {
        "obs": torch.as_tensor(batch["obs"][sel]), "policy": policy[sel],
        "choice": torch.zeros(T, dtype=torch.int64), "action": torch.as_tensor(actions),
        "logp": torch.as_tensor(old_logp), "mask": torch.ones(T, 1, dtype=torch.bool),
        "adv": torch.as_tensor(adv[sel], dtype=torch.float32), "ret": torch.as_tensor(ret[sel], dtype=torch.float32),
    }
    loss, _ = sol_loss(net, tensors, cfg)
    _, dist, value = net(tensors["obs"], tensors["policy"])
    logp = dist.log_prob(tensors["action"]).sum(-1)
    a = (tensors["adv"] - tensors["adv"].mean()) / (tensors["adv"].std() + 1e-8)
    ratio = torch.exp(logp - tensors["logp"])
    pg = torch.max(-a * ratio, -a * torch.clamp(ratio, 0.8, 1.2)).mean()
    flat_loss = pg + cfg.vf_coef * ((value - tensors["ret"]) ** 2).mean() - 0.05 * dist.entropy().sum(-1).mean()
    assert loss.item() == pytest.approx(flat_loss.item(), rel=1e-6)

    # ... and the controller, with a single choice, adds no policy gradient (only its value loss)
    csel = np.flatnonzero(~rows)
    ctrl = {**tensors, "obs": torch.as_tensor(batch["obs"][csel]), "policy": policy[csel],
            "logp": torch.zeros(T), "adv": torch.as_tensor(adv[csel], dtype=torch.float32),
            "ret": torch.as_tensor(ret[csel], dtype=torch.float32)}
    loss_c, parts = sol_loss(net, ctrl, cfg)
    assert parts["entropy"] == pytest.approx(0.0, abs=1e-7)
    assert loss_c.item() == pytest.approx(cfg.vf_coef * parts["value"], abs=1e-6)


def test_chain_gae_reduces_to_flat_gae_and_rejects_backward_links() -> None:
    rng = np.random.default_rng(2)
    r, v, nv = rng.normal(size=7), rng.normal(size=7), rng.normal(size=7)
    done = np.array([0, 0, 1, 0, 0, 0, 0], bool)
    nv_consistent = np.where(done, nv, np.r_[v[1:], nv[-1]])
    adv, ret = chain_gae(r, v, nv_consistent, done, flat_next_index(done), 0.99, 0.95)
    np.testing.assert_allclose(adv, _flat_gae(r, v, nv, done, done, 0.99, 0.95))
    np.testing.assert_allclose(ret, adv + v)
    with pytest.raises(ValueError):
        chain_gae(r[:2], v[:2], nv[:2], done[:2], np.array([0, -1]), 0.99, 0.95)


def test_advantages_are_normalized_per_policy() -> None:
    adv = torch.tensor([1.0, 2.0, 3.0, 100.0, 300.0, 7.0])
    groups = torch.tensor([0, 0, 0, 1, 1, 2])
    out = normalize_per_group(adv, groups)
    for g in (0, 1):
        assert float(out[groups == g].mean()) == pytest.approx(0.0, abs=1e-6)
        assert float(out[groups == g].std()) == pytest.approx(1.0, abs=1e-4)
    assert float(out[5]) == 0.0


# ---- HER rewards ------------------------------------------------------------------------------------
def test_her_compute_reward_batched_equals_per_sample() -> None:
    rng = np.random.default_rng(3)
    desired = np.tile([0.5, 0.1], (200, 1)) + rng.normal(scale=0.01, size=(200, 2))
    achieved = np.tile([0.5, 0.1], (200, 1)) + rng.normal(scale=0.01, size=(200, 2))
    batched = goal_reward(achieved, desired, 0.01)
    single = np.array([goal_reward(a, d, 0.01) for a, d in zip(achieved, desired, strict=True)])
    assert batched.shape == (200,) and np.array_equal(batched, single)
    assert 0 < (batched == 0).sum() < 200  # both outcomes occur
    env = HerTaskEnv(FACTORY, [0], GoalSpec((("target_block", "x"), ("target_block", "y")), (0.5, 0.1)))
    assert np.array_equal(env.compute_reward(achieved, desired, [{}] * 200), batched)
    obs, _ = env.reset(seed=0)
    assert set(obs) == {"observation", "achieved_goal", "desired_goal"}
    # abstract (multi-hot) goals: equality of the whole abstract state
    goals = (rng.random((50, 25)) < 0.3).astype(np.float32)
    reached = goals.copy()
    reached[::2, 3] = 1 - reached[::2, 3]
    batched = abstract_goal_reward(reached, goals)
    assert np.array_equal(batched, [abstract_goal_reward(a, g) for a, g in zip(reached, goals, strict=True)])
    assert batched.tolist() == [-1.0, 0.0] * 25


# ---- HRL --------------------------------------------------------------------------------------------
def test_hrl_action_decoding() -> None:
    low = np.array([0.3, -0.2, 0.9])
    assert decode_hrl_action(np.r_[low, [0.1, 0.5, 0.2]], 3)[0] == "low"  # 0.5 is not above the threshold
    kind, arg = decode_hrl_action(np.r_[low, [0.1, 0.5, 0.2]], 3)
    np.testing.assert_allclose(arg, low)
    assert decode_hrl_action(np.r_[low, [0.6, 0.1, 0.7]], 3) == ("skill", 2)
    assert decode_hrl_action(low, 3)[0] == "low"  # no skills at all


def test_hrl_unbounded_activations_reach_the_decode_unclipped() -> None:
    # SB3 clips a sampled action to the Box before env.step. In the unit box saturated activations tie at
    # 1.0 and the arg-max takes the first; unbounded, the largest activation decides.
    action = np.array([2.0, -3.0, 0.0, 1.2, 0.4, 7.5], np.float32)  # 3 low-level dims, 3 activations
    unit, unbounded = hrl_action_space(3, 3, "unit"), hrl_action_space(3, 3, "unbounded")
    assert decode_hrl_action(np.clip(action, unit.low, unit.high), 3) == ("skill", 0)
    assert decode_hrl_action(np.clip(action, unbounded.low, unbounded.high), 3) == ("skill", 2)
    np.testing.assert_array_equal(unbounded.low[:3], -1.0)  # the low-level action stays in [-1, 1]
    np.testing.assert_array_equal(unbounded.high[:3], 1.0)
    kind, low = decode_hrl_action(np.clip(np.r_[action[:3], -2.0, 0.3, 0.5], unbounded.low, unbounded.high), 3)
    assert kind == "low"
    np.testing.assert_array_equal(low, [1.0, -1.0, 0.0])
    with pytest.raises(ValueError, match="activations must be one of"):
        HRLConfig(SB3PPOConfig(100), activations="clipped")
    with pytest.raises(ValueError, match="activations must be one of"):
        hrl_action_space(3, 3, "clipped")


def test_hrl_env_runs_skills_to_completion_and_infeasible_ones_as_noops() -> None:
    env = HRLEnv(FACTORY, [0], skill_max_steps=50)
    env.reset(seed=0, options={"task_seed": 0})
    system = env.system
    atoms = system.abstract(env.state)[0]
    ops = list(system.ground_operators)
    feasible = feasible_mask(system, atoms)
    bad, good = int(np.flatnonzero(~feasible)[0]), int(np.flatnonzero(feasible)[0])
    act = np.zeros(3 + len(ops), np.float32)
    act[3 + bad] = 1.0
    before = system.get_state(env.env)
    _, reward, terminated, truncated, info = env.step(act)
    assert (reward, info["env_steps"], terminated, truncated) == (-1.0, 1, False, False)
    np.testing.assert_allclose(system.get_state(env.env)[0, :2], before[0, :2])  # the hold action: no motion
    act[:] = 0.0
    act[3 + good] = 1.0
    _, reward, _, _, info = env.step(act)
    assert info["env_steps"] > 1 and reward == -info["env_steps"]
    assert system.abstract(env.state)[0] == ops[good].apply(atoms)  # ran to its operator's target atoms


def test_run_skill_noop_is_one_recorded_hold_step() -> None:
    system = Obstacle2DSystem()
    env = system.make_env(1)
    runner = EpisodeRunner(system, env, 10000)
    atoms = system.abstract(runner.state)[0]
    op = next(o for o in system.ground_operators if not o.applicable(atoms))

    def step(a, label):
        return runner.step(a, label), runner.success, runner.done

    outcome = run_skill(system, op, runner.state, step, 50)
    assert (outcome.steps, outcome.feasible, outcome.reached) == (1, False, False)
    np.testing.assert_array_equal(runner.actions[0], hold_action(system))
    assert runner.segments[0].label == noop_label(op)
    episode = runner.finish()
    assert not episode.success and episode.plan_length == 100 and episode.executed_steps == 1


def test_hrl_masked_never_chooses_a_skill_whose_preconditions_fail() -> None:
    system = Obstacle2DSystem()
    env = system.make_env(1)
    system.reset(env, 0)
    state = system.perceive(env)
    mask = decision_mask(system, state)
    atoms = system.abstract(state)[0]
    assert mask[LOW_LEVEL] and mask[1:].tolist() == [op.applicable(atoms) for op in system.ground_operators]
    assert 0 < mask[1:].sum() < len(system.ground_operators)
    torch.manual_seed(0)
    net = HybridActorCritic(14, len(system.ground_operators), 3, (16,))
    with torch.no_grad():
        net.logits.weight.normal_(0, 5.0)  # strongly peaked, arbitrary preferences
        obs = torch.randn(500, 14)
        choices = net(obs, torch.as_tensor(mask).expand(500, -1))[0].sample()
    assert mask[choices.numpy()].all()


# ---- model store and learning curves ----------------------------------------------------------------
def test_model_store_resumes_refuses_and_detects_tampering(tmp_path: Path) -> None:
    store = ModelStore(tmp_path / "model", "ppo", "abc")
    assert not store.finished()
    net = torch.nn.Linear(2, 2)
    store.save({"policy.pt": net}, {"env_steps": {"train": 5}}, {"obs_dim": 2})
    again = ModelStore(tmp_path / "model", "ppo", "abc")
    assert again.finished() and again.manifest["report"]["env_steps"] == {"train": 5}
    state = again.load_state("policy.pt")
    assert torch.equal(state["weight"], net.weight.detach())
    with pytest.raises(FileExistsError, match="other settings"):
        ModelStore(tmp_path / "model", "ppo", "other").finished()
    (tmp_path / "model" / "policy.pt").write_bytes(b"junk")
    with pytest.raises(CorruptFileError, match="sha256"):
        ModelStore(tmp_path / "model", "ppo", "abc").finished()
    assert json.loads((tmp_path / "model" / "manifest.json").read_text())["status"] == "done"


def test_curve_logger_rows_csv_and_png(tmp_path: Path) -> None:
    curves = CurveLogger(tmp_path, every=100, fail_length=50)
    curves.episode(True, 10)
    curves.episode(False, 7)  # a failure counts the limit
    curves.steps(60)
    assert curves.rows == []
    curves.steps(120)
    curves.episode(True, 20)
    curves.close(150)
    assert [(r["env_steps"], r["episodes"], r["success_rate"], r["plan_length_mean"]) for r in curves.rows] == [
        (120, 2, 0.5, 30.0), (150, 3, 1.0, 20.0)]
    assert (tmp_path / "curves.csv").read_text().splitlines()[1].startswith("120,2,0.5,30.0,")
    assert (tmp_path / "curves.png").read_bytes()[:4] == b"\x89PNG"


def test_save_schedule_is_due_once_per_interval_and_never_at_the_budget() -> None:
    schedule = SaveSchedule(100)
    checks = [0, 64, 128, 192, 256, 320, 384, 448, 512]  # rollouts of 64 env steps
    assert [s for s in checks if schedule.due(s, budget=500)] == [128, 256, 320, 448]
    assert not schedule.due(512, budget=500)  # the finished model is saved instead
    resumed = SaveSchedule(100)
    resumed.skip_to(256)  # a run resumed from its checkpoint at 256 saves next at 300 or later
    assert not resumed.due(299, budget=10**6) and resumed.due(300, budget=10**6)
    assert SaveSchedule(0).due(1, budget=2)  # an interval below 1 saves at every check


def test_max_log_std_bounds_the_gaussian_after_every_update() -> None:
    """``SB3PPOConfig.max_log_std``: with a large entropy bonus and learning rate the log std climbs past the
    bound without it and stays at or below it with it (clamped after every optimizer step)."""
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv

    from slap_bench.baselines.sb3_utils import SB3PPOConfig, ppo_model

    def final_log_std(bound: float | None) -> float:
        cfg = SB3PPOConfig(256, n_steps=64, batch_size=32, n_epochs=2, learning_rate=0.05, ent_coef=1.0,
                           max_log_std=bound)
        model = ppo_model(DummyVecEnv([lambda: gym.make("Pendulum-v1")]), cfg, 0)
        model.learn(total_timesteps=256)
        return float(model.policy.log_std.detach().max())

    assert final_log_std(None) > 0.5
    assert final_log_std(0.25) <= 0.25  # exact in float32
