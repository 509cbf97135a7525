"""The batched vector env of the flat RL baselines (``baselines/vec_env.py``) against one ``TaskEnv`` per env,
and ``System.reset_envs`` (partial resets). Obstacle 2D batches on the CPU; the ManiSkill tasks' batched path
(``physx_cuda``) is checked on a GPU by ``scripts/check_gpu.py``."""

from __future__ import annotations

import functools

import numpy as np
import pytest
import torch
from stable_baselines3.common.vec_env import DummyVecEnv

from slap_bench.baselines.common import TaskEnv
from slap_bench.baselines.sac_her import BatchedHerVecEnv, GoalSpec, HerTaskEnv
from slap_bench.baselines.sb3_utils import SB3PPOConfig, SB3SACConfig, ppo_model
from slap_bench.baselines.vec_env import BatchedTaskVecEnv, batched_system
from slap_bench.harness.envs import ENVS

FACTORY = ENVS["obstacle2d"].system_factory()
TASKS = [3, 11, 27, 40, 52]
GOAL = GoalSpec((("target_block", "x"), ("target_block", "y")), (0.0, 0.05), tolerance=0.3)


def _assert_same(a, b) -> None:
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for k in a:
            _assert_same(a[k], b[k])
    else:
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def _drive_both(batched, reference, steps: int, seed: int = 7) -> int:
    """Same seed, same random actions; every transition must be identical. Returns the episodes that ended."""
    batched.seed(seed)
    reference.seed(seed)
    _assert_same(batched.reset(), reference.reset())
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(steps):
        actions = rng.uniform(-1, 1, size=(batched.num_envs, 3)).astype(np.float32)
        obs, rewards, dones, infos = batched.step(actions)
        ref_obs, ref_rewards, ref_dones, ref_infos = reference.step(actions)
        _assert_same(obs, ref_obs)
        _assert_same(rewards, ref_rewards)
        _assert_same(dones, ref_dones)
        for info, ref in zip(infos, ref_infos, strict=True):
            assert info.keys() == ref.keys()
            for key in info:
                _assert_same(info[key], ref[key])
        ended += int(dones.sum())
    return ended


def test_batched_env_reproduces_one_task_env_per_env() -> None:
    """Short episodes (12 steps) so envs finish and restart at different times: the partial resets, task
    draws, terminal observations and time-limit flags must all match the per-process envs."""
    n = 3
    batched = BatchedTaskVecEnv(FACTORY(), TASKS, n, max_steps=12)
    reference = DummyVecEnv([functools.partial(TaskEnv, FACTORY, TASKS, 12)] * n)
    assert _drive_both(batched, reference, steps=40) >= 9
    assert set(batched.tasks.tolist()) <= set(TASKS)


def test_batched_her_env_reproduces_one_her_env_per_env() -> None:
    n = 2
    batched = BatchedHerVecEnv(FACTORY(), TASKS, GOAL, n, max_steps=10)
    reference = DummyVecEnv([functools.partial(HerTaskEnv, FACTORY, TASKS, GOAL, 10)] * n)
    _drive_both(batched, reference, steps=25)
    achieved = np.stack([batched.reset()["achieved_goal"]] * 2)
    assert batched.env_method("compute_reward", achieved, achieved, {}, indices=[0])[0].tolist() == [[0.0, 0.0]] * 2


def test_ppo_trains_identically_on_batched_and_process_envs() -> None:
    """The whole SB3 loop (seeding, rollouts, auto-resets, updates) gives the same weights either way."""
    cfg = SB3PPOConfig(240, n_envs=2, n_steps=40, batch_size=20, n_epochs=2)
    weights = []
    for vec in (BatchedTaskVecEnv(FACTORY(), TASKS, 2, max_steps=30),
                DummyVecEnv([functools.partial(TaskEnv, FACTORY, TASKS, 30)] * 2)):
        torch.manual_seed(0)
        model = ppo_model(vec, cfg, seed=5)
        model.learn(total_timesteps=cfg.total_env_steps)
        weights.append(model.policy.state_dict())
    for key in weights[0]:
        torch.testing.assert_close(weights[0][key], weights[1][key], rtol=0, atol=0)


def test_partial_reset_restarts_only_the_named_envs() -> None:
    system = FACTORY()
    env = system.make_env(3)
    system.reset(env, [1, 2, 3])
    env.step(np.tile(system.action_space.high, (3, 1)))
    before = system.get_state(env)
    system.reset_envs(env, [9], [1])
    after = system.get_state(env)
    np.testing.assert_array_equal(after[[0, 2]], before[[0, 2]])
    fresh = system.make_env(1)
    system.reset(fresh, 9)
    np.testing.assert_array_equal(after[1], system.get_state(fresh)[0])
    system.reset_envs(env, [4, 5, 6], [2, 0, 1])  # all envs, in any order: a full reset
    for i, task in enumerate([5, 6, 4]):
        system.reset(fresh, task)
        np.testing.assert_array_equal(system.get_state(env)[i], system.get_state(fresh)[0])
    with pytest.raises(ValueError, match="2 seeds for 1 envs"):
        system.reset_envs(env, [1, 2], [0])

    rows = system.get_state(env)
    system.set_state(env, rows[[0]], [2])  # restore env 0's state into env 2 alone
    np.testing.assert_array_equal(system.get_state(env), rows[[0, 1, 0]])
    system.set_state(env, rows, [1, 2, 0])  # all envs, rows in env_idx order
    np.testing.assert_array_equal(system.get_state(env), rows[[2, 0, 1]])


def test_bad_vector_env_settings_are_refused_by_name() -> None:
    with pytest.raises(ValueError, match=r"vec_env='gpu' is not one of \['subproc', 'batched'\]"):
        SB3PPOConfig(100, vec_env="gpu")
    with pytest.raises(ValueError, match="sim_backend='physx_cuda' needs vec_env='batched'"):
        SB3SACConfig(100, sim_backend="physx_cuda")
    with pytest.raises(ValueError, match="sim_backend='physx_cpu': this env has one simulator backend"):
        batched_system(FACTORY, 4, "physx_cpu")
    with pytest.raises(ValueError, match="n_envs=2 envs in one simulator: obstacle_tower on physx_cpu holds at most 1"):
        batched_system(ENVS["obstacle_tower"].system_factory(), 2, None)
    with pytest.raises(ValueError, match="no training task seeds"):
        BatchedTaskVecEnv(FACTORY(), [], 2)


@pytest.mark.parametrize("method_name", ["ppo", "sac_her", "abstract_subgoals", "abstract_her"])
def test_batched_training_through_the_method_matches_process_envs(tmp_path, method_name: str) -> None:
    """Each baseline with a batched vector env trains (checkpoints, learning curve, stored policy) the same
    with ``vec_env="batched"`` as with one process per env, and evaluates."""
    from dataclasses import replace

    from slap_bench.baselines.presets import baseline_presets
    from slap_bench.harness.method import RunContext
    from slap_bench.harness.methods import METHODS

    smoke = baseline_presets(method_name, "obstacle2d")["smoke"]
    key = "sac" if method_name.endswith("her") else "ppo"
    policies, curves = [], []
    for kind in ("batched", "subproc"):
        algo = replace(getattr(smoke.config, key), total_env_steps=400, n_envs=2, vec_env=kind)
        preset = replace(smoke, config=replace(smoke.config, **{key: algo}))
        ctx = RunContext("obstacle2d", preset, FACTORY, [0, 1, 2], 0, tmp_path / kind, progress=False)
        method = METHODS[method_name]
        report = method.train(ctx)
        assert report["env_steps"]["train"] >= 400
        policies.append(method.store(ctx).load_state("policy.pt"))
        curves.append((ctx.out_dir / "curves.csv").read_text().splitlines()[1:])
        episode = method.evaluate(ctx, [10000])[0]
        assert episode.executed_steps == len(episode.actions) <= 100
    assert policies[0].keys() == policies[1].keys()
    for name in policies[0]:
        torch.testing.assert_close(policies[0][name], policies[1][name], rtol=0, atol=0)
    assert [row.split(",")[:3] for row in curves[0]] == [row.split(",")[:3] for row in curves[1]]


def test_gpu_preset_without_a_gpu_is_refused_before_any_work(tmp_path, monkeypatch, capsys) -> None:
    from slap_bench import run

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    with pytest.raises(SystemExit) as exit_info:
        run.main(["--method", "ppo", "--env", "obstacle_tower", "--preset", "gpu", "--out", str(tmp_path / "out")])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "preset 'gpu' of method ppo cannot run here: sim_backend='physx_cuda' needs an NVIDIA GPU" in err
    assert not (tmp_path / "out").exists()


def _shortcuts():
    """Two shortcuts of Obstacle 2D: back to the start states' own abstract state (reached at once, so envs
    restart often) and one atom short of it (never equal, so episodes run to the horizon)."""
    from slap_bench.abstractions.structs import format_atoms

    system = FACTORY()
    env = system.make_env(1)
    starts = []
    for task in (1, 2, 3):
        system.reset(env, task)
        starts.append(system.get_state(env)[0])
    own = format_atoms(system.abstract(system.perceive(env))[0])
    types = {o.name: o.type for o in system.objects}
    return [(own, np.stack(starts)), (own[:-1], np.stack(starts[::-1]))], types


@pytest.mark.parametrize("goal_env", [False, True])
def test_batched_shortcut_env_reproduces_one_shortcut_env_per_env(goal_env: bool) -> None:
    """The Abstract baselines' MDP: restarts from the shortcuts' start states restored into single envs."""
    from slap_bench.baselines.abstract_goals import BatchedMultiShortcutVecEnv, MultiShortcutEnv

    shortcuts, types = _shortcuts()
    n = 3
    batched = BatchedMultiShortcutVecEnv(FACTORY(), shortcuts, types, 6, n, goal_env=goal_env)
    reference = DummyVecEnv([functools.partial(MultiShortcutEnv, FACTORY, shortcuts, types, 6, goal_env)] * n)
    ended = _drive_both(batched, reference, steps=30)
    assert ended >= 15  # every env restarts several times
    assert batched._next.sum() == ended + n  # each restart takes the next start state of its shortcut



def test_vec_env_benchmark_writes_its_figures_once(tmp_path) -> None:
    import json
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "scripts" / "bench_vec_env.py"
    out = tmp_path / "vec_env.json"
    args = [sys.executable, str(script), "--num-envs", "2", "--steps", "40", "--ppo-steps", "0", "--out", str(out)]
    done = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    data = json.loads(out.read_text())
    assert [(r["vec_env"], r["num_envs"]) for r in data["measurements"]] == [("batched", 2), ("dummy", 2), ("subproc", 2)]
    assert all(r["env_steps_per_s"] > 0 for r in data["measurements"]) and data["provenance"]["command"]
    again = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert again.returncode == 2 and "exists" in again.stderr
    bad = subprocess.run([sys.executable, str(script), "--num-envs", "0"], capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and "--num-envs 0 is not valid" in bad.stderr
