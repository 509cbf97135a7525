"""End to end: every learning baseline trains and evaluates on its ``smoke`` preset through the harness CLI,
writes a valid results file, records actions that replay, resumes instead of retraining, and refuses a model
made with other settings or a tampered checkpoint."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from slap_bench.baselines.common import replay_actions
from slap_bench.harness.results import decode_actions
from slap_bench.leaderboard.validate import validate_data
from slap_bench.run import main
from slap_bench.tasks.obstacle2d.system import Obstacle2DSystem

BASELINES = ["ppo", "sac_her", "hrl", "hrl_masked", "sol", "abstract_subgoals", "abstract_her"]
SMOKE = ["--env", "obstacle2d", "--preset", "smoke", "--no-progress", "--workers", "1"]
TASKS = ["--task-seeds", "10000", "10001"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("baselines")
    assert main(["--method", *BASELINES, *SMOKE, *TASKS, "--out", str(out)]) == 0
    return out


def _results(out: Path, method: str, name: str = "results_custom.json") -> dict:
    return json.loads((out / "obstacle2d" / method / "smoke" / name).read_text())


@pytest.mark.parametrize("method", BASELINES)
def test_smoke_run_writes_valid_episodes_that_replay(runs: Path, method: str) -> None:
    res = _results(runs, method)
    assert res["method"]["name"] == method and res["method"]["preset"] == "smoke"
    assert res["method"]["config"]["method"] == method and res["method"]["config"]["baseline"]
    assert res["benchmark"]["max_episode_steps"] == 100
    run = res["runs"][0]
    assert run["train_env_steps"] > 0 and run["checkpoint_sha256"]
    system = Obstacle2DSystem()
    episodes = run["episodes"]
    assert [e["task_seed"] for e in episodes] == [10000, 10001]
    # a leaderboard submission as it is, apart from its custom task seeds (not a frozen split)
    errors = [str(i) for i in validate_data(res).errors if not i.path.startswith("protocol.")]
    assert not errors, errors
    flat = not res["method"]["uses"]["abstractions"]
    for e in episodes:
        actions = decode_actions(e["actions_b64"], 3)
        assert len(actions) == e["executed_steps"]
        assert e["abstract_plan"] == [] if flat else sum(s["steps"] for s in e["abstract_plan"]) == len(actions)
        assert e["executed_steps"] <= 100
        assert e["plan_length"] == (e["executed_steps"] if e["success"] else 100)
        success, _ = replay_actions(system, e["task_seed"], actions)
        assert success == e["success"]  # the recorded actions reproduce the episode
    seed_dir = runs / "obstacle2d" / method / "smoke" / "seed0"
    assert (seed_dir / "model" / "manifest.json").is_file()
    curves = (seed_dir / "curves.csv").read_text().splitlines()
    assert curves[0] == "env_steps,episodes,success_rate,plan_length_mean,wall_clock_s" and len(curves) > 1
    assert (seed_dir / "curves.png").stat().st_size > 1000


def test_shortcut_baselines_record_their_shortcut_data(runs: Path) -> None:
    for method in ("sol", "abstract_subgoals", "abstract_her"):
        run = _results(runs, method)["runs"][0]
        counts = run["shortcut_counts"]
        assert counts["candidates"] >= counts["pruned"] >= counts["learned"] > 0
        assert run["train"]["env_steps"]["prune"] > 0 and run["train"]["env_steps"]["train"] > 0
        assert run["train"]["shortcut_data_sha256"]
    for method in ("abstract_subgoals", "abstract_her"):  # planner-based: the given options still solve
        for e in _results(runs, method)["runs"][0]["episodes"]:
            assert e["success"] and e["graph"]["shortcut_edges"] > 0


def test_rerun_loads_the_finished_model(runs: Path) -> None:
    policy = runs / "obstacle2d" / "hrl_masked" / "smoke" / "seed0" / "model" / "policy.pt"
    stamp = policy.stat().st_mtime_ns
    assert main(["--method", "hrl_masked", *SMOKE, *TASKS, "--out", str(runs)]) == 0
    assert policy.stat().st_mtime_ns == stamp
    first, second = _results(runs, "hrl_masked"), _results(runs, "hrl_masked", "results_custom.1.json")
    assert second["runs"][0]["train"]["resumed"] is True
    assert [e["actions_sha256"] for e in first["runs"][0]["episodes"]] == \
        [e["actions_sha256"] for e in second["runs"][0]["episodes"]]


@pytest.mark.parametrize("method", ["ppo", "sol"])
def test_training_is_deterministic(runs: Path, tmp_path: Path, method: str) -> None:
    assert main(["--method", method, *SMOKE, *TASKS, "--out", str(tmp_path)]) == 0
    a = json.loads((runs / "obstacle2d" / method / "smoke" / "seed0" / "model" / "manifest.json").read_text())
    b = json.loads((tmp_path / "obstacle2d" / method / "smoke" / "seed0" / "model" / "manifest.json").read_text())
    assert a["files"] == b["files"]  # the same weights, bit for bit
    assert [e["actions_sha256"] for e in _results(runs, method)["runs"][0]["episodes"]] == \
        [e["actions_sha256"] for e in _results(tmp_path, method)["runs"][0]["episodes"]]


def test_model_from_other_settings_or_tampered_is_refused(runs: Path, tmp_path: Path,
                                                          capsys: pytest.CaptureFixture[str]) -> None:
    import shutil

    shutil.copytree(runs / "obstacle2d" / "ppo", tmp_path / "obstacle2d" / "ppo")
    model = tmp_path / "obstacle2d" / "ppo" / "smoke" / "seed0" / "model"
    manifest = json.loads((model / "manifest.json").read_text())
    (model / "manifest.json").write_text(json.dumps({**manifest, "fingerprint": "something-else"}))
    assert main(["--method", "ppo", *SMOKE, *TASKS, "--out", str(tmp_path)]) == 2
    assert "other settings" in capsys.readouterr().err
    (model / "manifest.json").write_text(json.dumps(manifest))
    (model / "policy.pt").write_bytes(b"not a checkpoint")
    assert main(["--method", "ppo", *SMOKE, *TASKS, "--out", str(tmp_path)]) == 2
    assert "sha256" in capsys.readouterr().err
    assert (model / "policy.pt").read_bytes() == b"not a checkpoint"


def test_unknown_baseline_preset_lists_valid_ones(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["--method", "ppo", "--env", "obstacle2d", "--preset", "huge", "--out", str(tmp_path)])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "unknown preset 'huge'" in err and "paper" in err and "smoke" in err
    assert not any(tmp_path.iterdir())


def test_ppo_with_parallel_envs_uses_subprocesses(tmp_path: Path) -> None:
    from dataclasses import replace

    from slap_bench.baselines.ppo import PPOBaseline
    from slap_bench.baselines.presets import baseline_presets
    from slap_bench.harness.envs import ENVS
    from slap_bench.harness.method import RunContext

    smoke = baseline_presets("ppo", "obstacle2d")["smoke"]
    preset = replace(smoke, config=replace(smoke.config, ppo=replace(smoke.config.ppo, total_env_steps=400, n_envs=2)))
    factory = ENVS["obstacle2d"].system_factory()
    ctx = RunContext("obstacle2d", preset, factory, [0, 1], 0, tmp_path / "seed0", progress=False)
    method = PPOBaseline()
    report = method.train(ctx)
    assert report["env_steps"]["train"] >= 400 and not report["resumed"]
    episodes = method.evaluate(ctx, [10000])
    assert episodes[0].executed_steps == len(episodes[0].actions) <= 100


def test_flat_policy_on_an_env_with_other_objects_fails_with_the_reason(runs: Path) -> None:
    from slap_bench.baselines.presets import baseline_presets
    from slap_bench.harness.envs import ENVS
    from slap_bench.harness.method import RunContext
    from slap_bench.harness.methods import METHODS

    spec = ENVS["obstacle2d"]
    ctx = RunContext("obstacle2d", baseline_presets("ppo", "obstacle2d")["smoke"], spec.system_factory(), [0, 1], 0,
                     runs / "obstacle2d" / "ppo" / "smoke" / "seed0", progress=False,
                     eval_system_factory=spec.system_factory(num_distractors=2))
    episodes = METHODS["ppo"].evaluate(ctx, [20000])
    assert not episodes[0].success and episodes[0].plan_length == 100 and "features" in episodes[0].failure


def _budget(config) -> int:
    if hasattr(config, "total_env_steps"):  # sol
        return config.total_env_steps
    return (config.sac if hasattr(config, "sac") else config.ppo).total_env_steps


# method -> (checkpoint interval, env steps at which the process is killed); None: a sixth and two thirds of
# the budget. The Abstract baselines' budget depends on how many shortcuts the smoke data has (>= 1).
RESUME_CASES = {"ppo": None, "hrl": None, "sac_her": None, "hrl_masked": None, "sol": None,
                "abstract_subgoals": (200, 700), "abstract_her": (100, 250)}


@pytest.mark.parametrize("method_name", sorted(RESUME_CASES))
def test_stopped_training_resumes_from_its_checkpoint(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                      method_name: str) -> None:
    from slap_bench.baselines import sb3_utils
    from slap_bench.baselines.abstract_goals import MultiShortcutEnv
    from slap_bench.baselines.common import TaskEnv
    from slap_bench.baselines.presets import baseline_presets
    from slap_bench.harness.envs import ENVS
    from slap_bench.harness.method import RunContext
    from slap_bench.harness.methods import METHODS

    preset = baseline_presets(method_name, "obstacle2d")["smoke"]
    budget = _budget(preset.config)
    every, stop = RESUME_CASES[method_name] or (budget // 6, budget * 2 // 3)
    monkeypatch.setattr(sb3_utils, "CHECKPOINT_EVERY", every)
    ctx = RunContext("obstacle2d", preset, ENVS["obstacle2d"].system_factory(), [0, 1], 0, tmp_path / "seed0",
                     progress=False)
    method = METHODS[method_name]
    abstract = method_name.startswith("abstract")
    env_class, attr = (MultiShortcutEnv, "step") if abstract else (TaskEnv, "step_env")
    step = getattr(env_class, attr)

    def stop_late(self, action):  # the process is killed part of the way through the budget
        if self.env_steps >= stop:
            raise KeyboardInterrupt
        return step(self, action)

    monkeypatch.setattr(env_class, attr, stop_late)
    with pytest.raises(KeyboardInterrupt):
        method.train(ctx)
    checkpoint = method.checkpoint(ctx)
    saved = checkpoint.load()
    assert saved is not None and every <= saved["env_steps"] <= stop
    assert not method.store(ctx).finished()
    if "replay_buffer" in saved or method_name.endswith("her"):  # SAC: the replay buffer travels along
        assert saved["replay_buffer"]["rows"] == saved["env_steps"] and "ent_coef" in saved["optimizers"]
    monkeypatch.setattr(env_class, attr, step)
    assert saved["curves"]["wall_clock_s"] > 0  # the checkpoint keeps the stopped process's clock
    saved["curves"]["wall_clock_s"] = 1e4  # as if the stopped process had trained for hours
    checkpoint.save(saved)
    started = time.perf_counter()
    report = method.train(ctx)
    resumed_process_s = time.perf_counter() - started
    assert report["resumed_from_env_steps"] == saved["env_steps"]
    assert report["resumed_from_wall_clock_s"] == 1e4
    assert 1e4 < report["wall_clock_s"]["train"] <= 1e4 + resumed_process_s + 0.01  # both processes' time
    trained = report["env_steps"]["train"]
    assert trained > stop and (abstract or trained >= budget)
    assert not checkpoint.path.exists() and method.store(ctx).finished()
    rows = (ctx.out_dir / "curves.csv").read_text().splitlines()[1:]
    steps = [int(r.split(",")[0]) for r in rows]
    assert steps == sorted(set(steps)) and steps[-1] >= trained
    assert int(rows[-1].split(",")[1]) > saved["episodes"]  # the episode count carries on


def test_a_checkpoint_of_other_settings_is_refused(tmp_path: Path) -> None:
    from slap_bench.baselines.common import TrainingCheckpoint

    TrainingCheckpoint(tmp_path / "in_progress.pt", "aaaa").save({"env_steps": 5})
    with pytest.raises(FileExistsError, match="other settings"):
        TrainingCheckpoint(tmp_path / "in_progress.pt", "bbbb").load()
    (tmp_path / "in_progress.pt").write_bytes(b"not a torch file")
    with pytest.raises(Exception, match="delete it"):
        TrainingCheckpoint(tmp_path / "in_progress.pt", "aaaa").load()


def test_hrl_exploration_probe_counts_every_decision() -> None:
    """``scripts/probe_hrl_exploration.py`` (the evidence for HRL's 0 % in docs/baselines.md): the shares
    cover every decision, and a bad preset fails with the valid choices."""
    script = Path(__file__).resolve().parents[1] / "scripts" / "probe_hrl_exploration.py"
    out = subprocess.run([sys.executable, str(script), "--preset", "smoke", "--episodes", "2"], capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    row = json.loads(out.stdout)
    assert row["grounded_skills"] == 24 and 0.0 <= row["goal_rate"] <= 1.0
    assert row["decisions_per_episode"] >= 1
    assert abs(sum(row["decision_shares"].values()) - 1.0) < 1e-3
    bad = subprocess.run([sys.executable, str(script), "--preset", "nope"], capture_output=True, text=True, timeout=300)
    assert bad.returncode != 0 and "valid presets" in bad.stderr


def test_obstacle2d_success_probe_tells_pushes_from_grasps() -> None:
    """``scripts/probe_obstacle2d_successes.py`` (docs/baselines.md's evidence that SAC+HER's successes are
    pushes): every replay ends in success, every Pure Planning episode grasps, no SAC+HER success does, and
    a submission for another env or a file that is no submission is refused with the reason named."""
    root = Path(__file__).resolve().parents[1]
    script, boards = root / "scripts" / "probe_obstacle2d_successes.py", root / "leaderboards"

    def probe(submission: Path) -> list[dict]:
        out = subprocess.run([sys.executable, str(script), str(submission)], capture_output=True, text=True,
                             timeout=300)
        assert out.returncode == 0, out.stderr
        return [json.loads(line) for line in out.stdout.splitlines()]

    planned = [r for r in probe(boards / "obstacle2d" / "pure_planning-default-test.json") if "ever_holding" in r]
    assert len(planned) == 10 and all(r["ever_holding"] for r in planned)
    rows = probe(boards / "obstacle2d" / "sac_her-default-test.json")
    pushes = [r for r in rows if "ever_holding" in r]
    assert len(pushes) == 10 and not any(r["ever_holding"] for r in pushes)
    assert all(r["replayed_success"] for r in planned + pushes)
    assert {r["task_seed"] for r in pushes} == {10002, 10003, 10006}
    assert len([r for r in rows if "target_distance_to_region" in r]) == 10
    bad = subprocess.run([sys.executable, str(script), str(boards / "obstacle_tower" / "ppo-default-test.json")],
                         capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and "'obstacle_tower'" in bad.stderr
    not_json = subprocess.run([sys.executable, str(script), str(script)], capture_output=True, text=True, timeout=300)
    assert not_json.returncode == 2 and "file-type" in not_json.stderr


def test_sol_controller_probe_reads_finished_and_training_runs(runs: Path, tmp_path: Path) -> None:
    """``scripts/probe_sol_controller.py`` (docs/baselines.md's evidence for SOL seeds whose controller settled on
    no-ops): the kinds cover every decision and env step, a training checkpoint with the same weights gives the
    same tallies as the finished model (its options rebuilt from the run's shortcut data in training's order),
    a folder that is no SOL run is refused with the layout named, and a tampered or unreadable model, manifest or
    checkpoint is refused with the file named, not a traceback."""
    import shutil

    import torch

    script = Path(__file__).resolve().parents[1] / "scripts" / "probe_sol_controller.py"

    def probe(run: Path, *extra: str) -> dict:
        out = subprocess.run([sys.executable, str(script), str(run), "--episodes", "2", *extra], capture_output=True,
                             text=True, timeout=300)
        assert out.returncode == 0, out.stderr
        return json.loads(out.stdout)

    finished = runs / "obstacle2d" / "sol" / "smoke" / "seed0"
    row = probe(finished)
    assert row["model"] == "final" and row["trained_env_steps"] >= 3_000
    assert 0 <= row["train_successes"] <= row["train_episodes"] > 0
    assert abs(sum(row["decision_shares"].values()) - 1) < 1e-3 and abs(sum(row["env_step_shares"].values()) - 1) < 1e-3
    assert 1 <= row["decisions_per_episode"] <= row["env_steps_per_episode"] <= 200
    assert sum(row["decision_counts"].values()) == round(2 * row["decisions_per_episode"])
    assert -row["env_steps_per_episode"] <= row["controller_return_mean"] < 0
    training = tmp_path / "obstacle2d" / "sol" / "smoke" / "seed0"
    shutil.copytree(finished / "shortcut_data", training / "shortcut_data")
    (training / "model").mkdir()
    net = torch.load(finished / "model" / "policy.pt", weights_only=True)
    torch.save({"net": net, "env_steps": 1_234, "counters": {"episodes": 7, "successes": 3}, "fingerprint": "test"},
               training / "model" / "in_progress.pt")
    again = probe(training, "--out", str(tmp_path / "probe.json"))
    assert again["model"] == "in_progress" and again["trained_env_steps"] == 1_234
    assert (again["train_episodes"], again["train_successes"]) == (7, 3)
    saved = json.loads((tmp_path / "probe.json").read_text())
    assert saved["measurements"] == [again] and "scripts/probe_sol_controller.py" in saved["provenance"]["command"]
    drop = ("run", "model", "model_sha256", "trained_env_steps", "train_episodes", "train_successes")
    assert {k: v for k, v in again.items() if k not in drop} == {k: v for k, v in row.items() if k not in drop}
    bad = subprocess.run([sys.executable, str(script), str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert bad.returncode != 0 and "OUT/<env>/sol/<preset>/seed<S>" in bad.stderr
    kept = subprocess.run([sys.executable, str(script), str(training), "--out", str(tmp_path / "probe.json")],
                          capture_output=True, text=True, timeout=300)
    assert kept.returncode == 2 and "exists" in kept.stderr and json.loads((tmp_path / "probe.json").read_text()) == saved
    tampered = tmp_path / "tampered" / "obstacle2d" / "sol" / "smoke" / "seed0"
    shutil.copytree(finished, tampered)
    (tampered / "model" / "policy.pt").write_bytes(b"not the recorded weights")
    refused = subprocess.run([sys.executable, str(script), str(tampered)], capture_output=True, text=True, timeout=300)
    assert refused.returncode != 0 and "does not match the sha256" in refused.stderr
    (tampered / "model" / "manifest.json").write_text("{not json")
    refused = subprocess.run([sys.executable, str(script), str(tampered)], capture_output=True, text=True, timeout=300)
    assert refused.returncode == 1 and "is not a SOL model manifest (JSONDecodeError" in refused.stderr
    assert "Traceback" not in refused.stderr
    (training / "model" / "in_progress.pt").write_bytes(b"not a checkpoint")
    refused = subprocess.run([sys.executable, str(script), str(training)], capture_output=True, text=True, timeout=300)
    assert refused.returncode == 1 and "cannot read the training checkpoint" in refused.stderr
    assert "Traceback" not in refused.stderr


def test_sol_controller_probe_tells_decision_kinds_from_step_labels() -> None:
    """The probe's kinds come from the labels ``SOLAgent`` gives its env steps: a no-op of a skill, a no-op of an
    option called off its source, an option's own steps, and any other (a skill that runs)."""
    import importlib.util

    import numpy as np

    from slap_bench.baselines.hierarchy import noop_label
    from slap_bench.baselines.sol import OptionSpec

    path = Path(__file__).resolve().parents[1] / "scripts" / "probe_sol_controller.py"
    spec = importlib.util.spec_from_file_location("probe_sol_controller", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    system = Obstacle2DSystem()
    op = system.ground_operators[0]
    option = OptionSpec("abc", frozenset(), frozenset(), np.zeros(1, bool))
    assert module.decision_kind([noop_label(op)]) == "infeasible skill (no-op)"
    assert module.decision_kind([f"noop[{option.label}]"]) == "option off its source (no-op)"
    assert module.decision_kind([option.label] * 3) == "option at its source"
    assert module.decision_kind([str(op)] * 7) == "feasible skill"


def test_sac_her_model_state_round_trips(tmp_path: Path) -> None:
    """A SAC+HER checkpoint restores the networks, optimizers, entropy coefficient and the HER replay
    buffer into a fresh model, which then trains on (the unfinished episode is closed for HER)."""
    import functools

    import numpy as np
    import torch

    from slap_bench.baselines.presets import baseline_presets
    from slap_bench.baselines.sac_her import HerTaskEnv, derive_goal_spec, sac_model
    from slap_bench.baselines.sb3_utils import make_vec_env, model_state, restore_model_state
    from slap_bench.harness.envs import ENVS
    from slap_bench.harness.presets import PRESETS

    cfg = baseline_presets("sac_her", "obstacle2d")["smoke"].config.sac
    factory = ENVS["obstacle2d"].system_factory()
    goal = derive_goal_spec(factory(), 0, PRESETS["obstacle2d"]["smoke"].slap.planner)

    def build():
        return sac_model(make_vec_env([functools.partial(HerTaskEnv, factory, [0, 1], goal)]), cfg, 0)

    trained = build()
    trained.learn(total_timesteps=250)
    state = model_state(trained)
    fresh = build()
    restore_model_state(fresh, state)
    old, new = trained.replay_buffer, fresh.replay_buffer
    assert new.pos == old.pos == 250
    for key in old.observations:
        assert np.array_equal(new.observations[key][:250], old.observations[key][:250])
    assert np.array_equal(new.actions[:250], old.actions[:250])
    assert (old.ep_length[:200] == 100).all() and (old.ep_length[200:250] == 0).all()  # 2 episodes + an open one
    assert np.array_equal(new.ep_length[:200], old.ep_length[:200])
    assert (new.ep_length[200:250] == 50).all() and (new._current_ep_start == 250).all()  # the open one, closed
    for (name, a), b in zip(trained.policy.state_dict().items(), fresh.policy.state_dict().values(), strict=True):
        assert torch.equal(a, b), name
    assert torch.equal(trained.log_ent_coef, fresh.log_ent_coef) and fresh.num_timesteps == 250
    fresh.learn(total_timesteps=60, reset_num_timesteps=False)  # samples from the restored buffer
    assert fresh.replay_buffer.pos == 310


def test_ppo_checkpoint_of_the_first_format_still_restores() -> None:
    """Checkpoints written before SAC's support kept PPO's one optimizer under ``optimizer``."""
    import torch

    from slap_bench.baselines.common import TaskEnv
    from slap_bench.baselines.presets import baseline_presets
    from slap_bench.baselines.sb3_utils import make_vec_env, model_state, ppo_model, restore_model_state
    from slap_bench.harness.envs import ENVS

    cfg = baseline_presets("ppo", "obstacle2d")["smoke"].config.ppo
    factory = ENVS["obstacle2d"].system_factory()

    def build():
        return ppo_model(make_vec_env([lambda: TaskEnv(factory, [0])]), cfg, 0)

    trained = build()
    trained.learn(total_timesteps=cfg.n_steps)
    state = model_state(trained)
    state["optimizer"] = state.pop("optimizers")["policy"]
    fresh = build()
    restore_model_state(fresh, state)
    assert fresh.policy.optimizer.state_dict()["state"].keys() == trained.policy.optimizer.state_dict()["state"].keys()
    first = next(iter(trained.policy.optimizer.state_dict()["state"]))
    assert torch.equal(fresh.policy.optimizer.state_dict()["state"][first]["exp_avg"],
                       trained.policy.optimizer.state_dict()["state"][first]["exp_avg"])
    assert fresh.num_timesteps == trained.num_timesteps > 0


def test_hrl_log_ratio_probe() -> None:
    """``scripts/probe_hrl_log_ratios.py`` (the evidence for the Drawer's statically possible skill set): one JSON
    line per PPO update with the action size of the chosen skill set (Obstacle 2D: 3 low-level dimensions + 24
    typed groundings, 12 of them statically possible) and finite log-ratios; bad arguments name the choices."""
    import math

    script = Path(__file__).resolve().parents[1] / "scripts" / "probe_hrl_log_ratios.py"
    for skills, dims in (("all", 27), ("static", 15)):
        out = subprocess.run([sys.executable, str(script), "--skills", skills, "--updates", "1"],
                             capture_output=True, text=True, timeout=300)
        assert out.returncode == 0, out.stderr
        [row] = [json.loads(line) for line in out.stdout.splitlines()]
        assert row["skills"] == skills and row["action_dims"] == dims and row["decisions"] > 0
        assert row["activations"] == "unbounded"  # the preset's
        assert math.isfinite(row["log_ratio_max"]) and row["log_ratio_min"] <= row["log_ratio_max"]
    out = subprocess.run([sys.executable, str(script), "--activations", "unit", "--updates", "1"],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0 and json.loads(out.stdout)["activations"] == "unit", out.stderr
    bad = subprocess.run([sys.executable, str(script), "--skills", "some"], capture_output=True, text=True, timeout=300)
    assert bad.returncode != 0 and "'some'" in bad.stderr and "static" in bad.stderr
