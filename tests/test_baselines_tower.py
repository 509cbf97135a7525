"""The learning baselines on Obstacle Tower (ManiSkill3, Panda, 8-D joint-delta actions, 500-step episodes)
through the harness CLI with their ``smoke`` presets: real episodes within the env's limit, every env step
counted and recorded, actions that replay, the env's one action box, and presets derived from SLAP's."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from slap_bench.baselines.common import replay_actions
from slap_bench.harness.results import decode_actions
from slap_bench.run import main

LIMIT = 500  # Obstacle Tower's max_episode_steps
FAST = ["ppo", "hrl_masked"]
SLOW = ["sac_her", "hrl", "sol", "abstract_subgoals", "abstract_her"]
SMOKE = ["--env", "obstacle_tower", "--preset", "smoke", "--no-progress", "--workers", "1", "--task-seeds", "10000"]


@pytest.fixture(scope="module")
def out(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("tower_baselines")


@pytest.fixture(scope="module")
def system():
    from slap_bench.tasks.obstacle_tower.system import ObstacleTowerSystem

    return ObstacleTowerSystem()


def _run(out: Path, methods: list[str]) -> None:
    assert main(["--method", *methods, *SMOKE, "--out", str(out)]) == 0


def _check(out: Path, method: str, system, replay: bool) -> dict:
    res = json.loads((out / "obstacle_tower" / method / "smoke" / "results_custom.json").read_text())
    assert res["method"]["name"] == method and res["method"]["preset"] == "smoke"
    assert res["method"]["config"]["method"] == method and res["method"]["config"]["baseline"]
    assert res["benchmark"]["max_episode_steps"] == LIMIT
    run = res["runs"][0]
    assert run["train_env_steps"] >= 2 * LIMIT and run["checkpoint_sha256"]  # the smoke budget, all counted
    [e] = run["episodes"]
    assert e["task_seed"] == 10000
    actions = decode_actions(e["actions_b64"], 8)
    assert len(actions) == e["executed_steps"] > 0
    if res["method"]["uses"]["abstractions"]:
        assert sum(s["steps"] for s in e["abstract_plan"]) == len(actions)
    else:
        assert e["abstract_plan"] == []  # a flat policy has no abstract plan
    assert e["executed_steps"] <= LIMIT
    assert e["plan_length"] == (e["executed_steps"] if e["success"] else LIMIT)
    assert np.all(np.abs(actions) <= 1.0 + 1e-6)  # the env's one action box (networks are scaled into it)
    if not e["success"]:
        assert e["executed_steps"] == LIMIT or method in ("abstract_subgoals", "abstract_her")
    if replay:
        success, _ = replay_actions(system, e["task_seed"], actions)
        assert success == e["success"]  # the recorded actions reproduce the episode
    seed_dir = out / "obstacle_tower" / method / "smoke" / "seed0"
    assert (seed_dir / "model" / "manifest.json").is_file()
    curves = (seed_dir / "curves.csv").read_text().splitlines()
    assert curves[0] == "env_steps,episodes,success_rate,plan_length_mean,wall_clock_s" and len(curves) > 1
    return res


def test_presets_are_derived_for_every_env_with_slap_presets() -> None:
    from slap_bench.baselines.presets import baseline_presets
    from slap_bench.harness.presets import PRESETS

    for method in FAST + SLOW:
        presets = baseline_presets(method, "obstacle_tower")
        gpu = {"gpu"} if method in ("ppo", "sac_her") else set()  # the flat RL baselines batch on physx_cuda
        assert set(presets) == {"smoke", "default", "paper"} | gpu
        for name, preset in presets.items():
            like = "paper" if name == "gpu" else name
            assert preset.method == method and preset.slap == PRESETS["obstacle_tower"][like].slap
    for method, key in (("ppo", "ppo"), ("sac_her", "sac")):
        gpu = getattr(baseline_presets(method, "obstacle_tower")["gpu"].config, key)
        paper = getattr(baseline_presets(method, "obstacle_tower")["paper"].config, key)
        assert (gpu.vec_env, gpu.sim_backend, gpu.n_envs, gpu.total_env_steps) == ("batched", "physx_cuda", 32, 1_000_000)
        assert gpu.learning_rate == paper.learning_rate and gpu.batch_size == paper.batch_size
    assert baseline_presets("sac_her", "obstacle_tower")["gpu"].config.sac.gradient_steps == 32  # 1 per env step
    paper = {m: baseline_presets(m, "obstacle_tower")["paper"].config for m in FAST + SLOW}
    assert paper["ppo"].ppo.total_env_steps == paper["hrl"].ppo.total_env_steps == 1_000_000
    assert paper["sac_her"].sac.total_env_steps == 1_000_000 and paper["sol"].total_env_steps == 50_000_000
    assert paper["ppo"].ppo.n_steps == LIMIT  # a rollout is one episode per env, as in the paper
    smoke = baseline_presets("sol", "obstacle_tower")["smoke"]
    assert smoke.num_train_tasks == 1 and smoke.slap.max_path_simulations == 300  # SLAP's CI-sized data
    assert baseline_presets("ppo", "no_such_env") == {}


def test_noops_keep_the_grip_and_obstacle2d_configs_are_unchanged(system) -> None:
    from slap_bench.baselines.common import hold_action
    from slap_bench.baselines.presets import baseline_presets
    from slap_bench.io import plain

    env = system.make_env(1)
    system.reset(env, 10000)
    state = system.perceive(env)
    assert hold_action(system)[-1] == 0.0  # the box's centre: a half-closed ManiSkill gripper
    assert hold_action(system, state)[-1] == 1.0 and not hold_action(system, state)[:7].any()  # open, arm still
    tower = baseline_presets("hrl", "obstacle_tower")["smoke"].config
    assert tower.noop_keeps_grip and plain(tower)["noop_keeps_grip"] is True
    for method in ("hrl", "hrl_masked", "sol"):  # the new field is left out while at its default
        assert "noop_keeps_grip" not in baseline_presets(method, "obstacle2d")["smoke"].record()["baseline"]


def test_fast_baselines_train_and_evaluate_real_episodes(out: Path, system) -> None:
    _run(out, FAST)
    for method in FAST:
        _check(out, method, system, replay=True)
    # hrl_masked ran skills in the real env: its segments name grounded operators, not only low-level steps
    res = json.loads((out / "obstacle_tower" / "hrl_masked" / "smoke" / "results_custom.json").read_text())
    labels = {s["edge"] for s in res["runs"][0]["episodes"][0]["abstract_plan"]}
    assert labels - {"low-level"}, labels


# Tiny budgets for the slow methods (one parametrized test): SLAP's Tower smoke shortcut data takes ~15 min
# to make here (pruning rolls out from all 144 sources), so SOL and the Abstract baselines read a copy of it
# restricted to its pruned candidates (tests/data/tower_smoke_shortcut_data, see its data.json "note").
DATA = str(Path(__file__).parent / "data" / "tower_smoke_shortcut_data")


def _tiny(method: str, config):
    from dataclasses import replace

    if method == "sac_her":
        return replace(config, sac=replace(config.sac, total_env_steps=LIMIT + 100))  # learning starts after one episode
    if method == "hrl":
        return replace(config, ppo=replace(config.ppo, total_env_steps=LIMIT))
    if method == "sol":  # one training episode of the env's limit
        return replace(config, total_env_steps=LIMIT, train_episode_factor=1, slap_data=DATA)
    if method == "abstract_subgoals":
        return replace(config, ppo=replace(config.ppo, total_env_steps=2 * 100, n_steps=50), steps_per_shortcut=100,
                       slap_data=DATA)
    return replace(config, sac=replace(config.sac, total_env_steps=2 * 100), steps_per_shortcut=100,
                   slap_data=DATA)  # learning starts after one shortcut episode (SB3's HER needs one)


@pytest.mark.slow
@pytest.mark.parametrize("method", SLOW)
def test_other_baselines_train_and_evaluate_real_episodes(method: str, tmp_path: Path, system) -> None:
    from dataclasses import replace

    from slap_bench.baselines.presets import baseline_presets
    from slap_bench.harness.envs import ENVS
    from slap_bench.harness.method import RunContext
    from slap_bench.harness.methods import METHODS
    from slap_bench.harness.results import episode_record

    smoke = baseline_presets(method, "obstacle_tower")["smoke"]
    preset = replace(smoke, config=_tiny(method, smoke.config))
    ctx = RunContext("obstacle_tower", preset, ENVS["obstacle_tower"].system_factory(), [0], 0, tmp_path / "seed0",
                     progress=False)
    report = METHODS[method].train(ctx)
    assert report["env_steps"]["train"] > 0 and not report["resumed"]
    if method in ("sol", "abstract_subgoals", "abstract_her"):
        assert report["selected"] == 2 and report["learned"] >= 1 and report["shortcut_data"] == DATA
    [episode] = METHODS[method].evaluate(ctx, [10000])
    e = episode_record(episode)
    actions = decode_actions(e["actions_b64"], 8)
    assert len(actions) == e["executed_steps"] == sum(s["steps"] for s in e["abstract_plan"]) > 0
    assert e["executed_steps"] <= LIMIT and e["plan_length"] == (e["executed_steps"] if e["success"] else LIMIT)
    assert np.all(np.abs(actions) <= 1.0 + 1e-6)
    if method in ("abstract_subgoals", "abstract_her"):  # planner-based: the given options still solve the task
        assert e["success"] and e["graph"]["shortcut_edges"] > 0
    else:
        success, _ = replay_actions(system, 10000, actions)
        assert success == e["success"]
    if method == "sac_her":  # the goal is T's position relative to the pad, which moves between tasks
        goal = report["goal"]
        assert [o for o, _ in goal["features"]] == ["T"] * 3 and goal["reference"] == ["target"] * 3
    assert (tmp_path / "seed0" / "curves.csv").is_file()
