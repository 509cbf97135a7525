"""End-to-end harness tests: smoke runs of both methods, resume, and every bad-input path."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from slap_bench.harness.results import decode_actions
from slap_bench.io import sha256_file
from slap_bench.run import main

SMOKE = ["--env", "obstacle2d", "--preset", "smoke", "--no-progress", "--workers", "1"]


def _run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "slap_bench.run", *args], capture_output=True, text=True,
                          timeout=300)


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("smoke")
    assert main(["--method", "slap", "pure_planning", *SMOKE, "--out", str(out), "--task-seeds", "10000", "10001",
                 "10002"]) == 0
    return out


def _results(out: Path, method: str, name: str = "results_custom.json") -> dict:
    return json.loads((out / "obstacle2d" / method / "smoke" / name).read_text())


def test_pure_planning_solves_and_counts_env_steps(smoke_run: Path) -> None:
    res = _results(smoke_run, "pure_planning")
    episodes = res["runs"][0]["episodes"]
    assert [e["task_seed"] for e in episodes] == [10000, 10001, 10002]
    for e in episodes:
        assert e["success"]
        steps = sum(s["steps"] for s in e["abstract_plan"])
        assert e["plan_length"] == e["executed_steps"] == steps
        assert len(decode_actions(e["actions_b64"], 3)) == steps  # every executed action is recorded
        assert [s["edge"].split("(")[0] for s in e["abstract_plan"]] == [
            "PickFromTarget", "Place", "Pick", "PlaceInTarget"]
    assert res["summary"]["success_rate"] == 1.0


def test_pure_planning_in_worker_processes_gives_the_serial_episodes(smoke_run: Path, tmp_path: Path) -> None:
    assert SMOKE[-2:] == ["--workers", "1"]
    args = [*SMOKE[:-2], "--workers", "2"]  # each worker process builds its own planner
    assert main(["--method", "pure_planning", *args, "--out", str(tmp_path), "--task-seeds", "10000", "10001",
                 "10002"]) == 0
    serial = _results(smoke_run, "pure_planning")["runs"][0]["episodes"]
    parallel = json.loads((tmp_path / "obstacle2d" / "pure_planning" / "smoke" / "results_custom.json").read_text())
    parallel = parallel["runs"][0]["episodes"]
    assert [e["task_seed"] for e in parallel] == [10000, 10001, 10002]
    for a, b in zip(serial, parallel, strict=True):
        assert (a["success"], a["plan_length"], a["actions_b64"]) == (b["success"], b["plan_length"], b["actions_b64"])


def test_slap_smoke_run_records_shortcut_pipeline(smoke_run: Path) -> None:
    res = _results(smoke_run, "slap")
    run = res["runs"][0]
    counts = run["shortcut_counts"]
    assert counts["candidates"] >= counts["pruned"] >= counts["learned"] >= counts["used"] >= 0
    assert counts["pruned"] > 0
    assert run["train"]["env_steps"]["prune"] > 0 and run["train"]["env_steps"]["train"] > 0
    for e in run["episodes"]:
        assert e["success"]  # shortcuts may fail; the planner falls back on the given options
        assert e["plan_length"] == sum(s["steps"] for s in e["abstract_plan"])
    assert res["provenance"]["versions"]["torch"]
    assert res["protocol"]["task_seeds"] == [10000, 10001, 10002]


def test_rerun_resumes_and_never_overwrites(smoke_run: Path) -> None:
    library = smoke_run / "obstacle2d" / "slap" / "smoke" / "seed0" / "shortcuts"
    manifest = json.loads((library / "manifest.json").read_text())
    before = {sid: (library / e["policy"]).stat().st_mtime_ns for sid, e in manifest["shortcuts"].items()}
    assert main(["--method", "slap", *SMOKE, "--out", str(smoke_run), "--task-seeds", "10000"]) == 0
    after = {sid: (library / e["policy"]).stat().st_mtime_ns for sid, e in manifest["shortcuts"].items()}
    assert before == after  # finished shortcuts were not retrained
    second = _results(smoke_run, "slap", "results_custom.1.json")
    assert second["runs"][0]["train"]["resumed"] is True
    assert _results(smoke_run, "slap")["protocol"]["task_seeds"] == [10000, 10001, 10002]  # first file intact


def test_a_task_seeds_run_is_never_filed_as_the_test_split(tmp_path: Path) -> None:
    # scripts/certify_results.sh takes the highest results.N.json as the test split's latest rerun
    assert main(["--method", "pure_planning", *SMOKE, "--out", str(tmp_path), "--task-seeds", "10000"]) == 0
    assert main(["--method", "pure_planning", *SMOKE, "--out", str(tmp_path)]) == 0
    folder = tmp_path / "obstacle2d" / "pure_planning" / "smoke"
    assert sorted(p.name for p in folder.glob("results*.json")) == ["results.json", "results_custom.json"]
    assert _results(tmp_path, "pure_planning")["protocol"]["eval_split"] == "custom"
    test = _results(tmp_path, "pure_planning", "results.json")["protocol"]
    assert (test["eval_split"], len(test["task_seeds"])) == ("test", 10)


def test_interrupted_training_resumes_missing_shortcuts(smoke_run: Path, tmp_path: Path) -> None:
    import shutil

    src = smoke_run / "obstacle2d" / "slap" / "smoke" / "seed0"
    dst = tmp_path / "obstacle2d" / "slap" / "smoke" / "seed0"
    shutil.copytree(src, dst)
    manifest_path = dst / "shortcuts" / "manifest.json"
    manifest = json.loads(manifest_path.read_text())
    victim, kept = sorted(manifest["shortcuts"])[0], sorted(manifest["shortcuts"])[1:]
    del manifest["shortcuts"][victim]  # as if the run had been killed while training it
    manifest_path.write_text(json.dumps(manifest))
    report_path = dst / "shortcuts" / "train_report.json"
    report = json.loads(report_path.read_text())
    report["wall_clock_s"]["train"] = 1000.0  # training time spent before the kill
    report_path.write_text(json.dumps(report))
    stamps = {k: (dst / "shortcuts" / k / "policy.pt").stat().st_mtime_ns for k in kept}
    assert main(["--method", "slap", *SMOKE, "--out", str(tmp_path), "--task-seeds", "10000"]) == 0
    manifest = json.loads(manifest_path.read_text())
    assert victim in manifest["shortcuts"] and manifest["shortcuts"][victim]["status"] == "done"
    assert stamps == {k: (dst / "shortcuts" / k / "policy.pt").stat().st_mtime_ns for k in kept}
    assert json.loads(report_path.read_text())["wall_clock_s"]["train"] > 1000.0  # accumulated, not reset


def test_corrupt_checkpoint_is_reported_and_kept(smoke_run: Path, tmp_path: Path) -> None:
    import shutil

    shutil.copytree(smoke_run / "obstacle2d", tmp_path / "obstacle2d")
    library = tmp_path / "obstacle2d" / "slap" / "smoke" / "seed0" / "shortcuts"
    entry = sorted(json.loads((library / "manifest.json").read_text())["shortcuts"].items())[0]
    policy = library / entry[1]["policy"]
    policy.write_bytes(b"not a checkpoint")
    proc = _run_cli("--method", "slap", *SMOKE, "--out", str(tmp_path), "--task-seeds", "10000")
    assert proc.returncode == 2
    assert str(policy) in proc.stderr and "sha256" in proc.stderr
    assert policy.read_bytes() == b"not a checkpoint"  # nothing overwritten


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--method", "nope", "--env", "obstacle2d"], "unknown method 'nope'; valid methods: "),
        (["--method", "slap", "--env", "mars"], "invalid choice: 'mars'"),
        (["--method", "slap", "--env", "obstacle2d", "--preset", "huge"], "unknown preset 'huge'"),
        (["--method", "slap", "--env", "obstacle2d", "--seed", "-1"], "invalid seed -1"),
        (["--method", "slap", "--env", "obstacle2d", "--seed", "x"], "invalid seed 'x'"),
        (["--method", "slap", "--env", "obstacle2d", "--seed", "1", "1"], "duplicate training seeds"),
        (["--method", "slap", "--env", "obstacle2d", "--split", "mystery"], "unknown split 'mystery'"),
        (["--method", "slap", "--env", "obstacle2d", "--task-seeds", "0"], "are training tasks"),
        (["--method", "slap", "--env", "obstacle2d", "--workers", "0"], "expected a positive integer"),
        (["--env", "obstacle2d"], "the following arguments are required: --method (--list shows the choices)"),
        (["--method", "slap"], "the following arguments are required: --env"),
        (["--method", "slap", "slap", "--env", "obstacle2d"], "method 'slap' is given twice"),
        (["--method", "slap", "--env", "obstacle2d", "--planner", "cap=2"], "bad planner override 'cap=2'"),
        (["--method", "slap", "ppo", "--env", "obstacle2d", "--planner", "compare_options=true"],
         "method ppo does not plan; it applies to: abstract_her, abstract_subgoals, pure_planning, slap"),
    ],
)
def test_bad_input_exits_2_with_a_clear_message(args: list[str], message: str, tmp_path: Path) -> None:
    proc = _run_cli(*args, "--out", str(tmp_path))
    assert proc.returncode == 2, proc.stderr
    assert message in proc.stderr
    assert not any(tmp_path.iterdir())  # nothing written


def test_list_shows_methods_tracks_envs_splits_and_presets(capsys: pytest.CaptureFixture) -> None:
    from slap_bench.harness.envs import ENVS
    from slap_bench.harness.methods import METHODS

    assert main(["--list"]) == 0
    out = capsys.readouterr().out
    assert all(f"  {name} " in out for name in [*METHODS, *ENVS])
    assert "  slap               SLAP (planning-with-skills)" in out and "PPO (no-abstractions)" in out
    assert "test_two_obstacles: 10" in out and "module:ClassName" in out
    assert "presets: smoke, default, paper for every method; besides:" in out
    assert "paper_batched on obstacle2d" in out and "gpu on cleanup_table, cluttered_drawer, obstacle_tower" in out
    assert main(["--list", "--env", "obstacle2d"]) == 0
    out = capsys.readouterr().out
    assert "obstacle_tower" not in out and "  ppo                paper_batched on obstacle2d" in out
    assert "  sol                paper_1e7 on obstacle2d" in out


def test_bad_choice_lists_valid_choices(tmp_path: Path) -> None:
    proc = _run_cli("--method", "nope", "--env", "obstacle2d", "--out", str(tmp_path))
    assert "pure_planning" in proc.stderr and "slap" in proc.stderr
    proc = _run_cli("--method", "slap", "--env", "obstacle2d", "--preset", "huge", "--out", str(tmp_path))
    assert "default" in proc.stderr and "paper" in proc.stderr and "smoke" in proc.stderr


def test_output_made_with_other_settings_is_refused(smoke_run: Path, tmp_path: Path) -> None:
    import shutil

    shutil.copytree(smoke_run / "obstacle2d", tmp_path / "obstacle2d")
    # the library of seed 0 lives in seed0/: point seed 0's run at it but change the data fingerprint
    data = tmp_path / "obstacle2d" / "slap" / "smoke" / "seed0" / "shortcuts" / "data.json"
    content = json.loads(data.read_text())
    content["fingerprint"] = "something-else"
    data.write_text(json.dumps(content))
    proc = _run_cli("--method", "slap", *SMOKE, "--out", str(tmp_path), "--task-seeds", "10000")
    assert proc.returncode == 2
    assert "other settings" in proc.stderr


def test_video_is_recorded_with_one_frame_per_step(tmp_path: Path) -> None:
    import imageio.v2 as imageio

    assert main(["--method", "pure_planning", *SMOKE, "--out", str(tmp_path), "--task-seeds", "10003",
                 "--video", "1"]) == 0
    res = _results(tmp_path, "pure_planning")
    video = tmp_path / "obstacle2d" / "pure_planning" / "smoke" / "seed0" / "videos" / "pure_planning_task10003.mp4"
    frames = list(imageio.get_reader(video).iter_data())  # (its len() is inf for mp4)
    assert len(frames) == res["runs"][0]["episodes"][0]["executed_steps"] + 1  # the start frame plus every step
    assert frames[0].shape == (256, 256, 3)


def test_throughput_reports_positive_rates(capsys: pytest.CaptureFixture[str]) -> None:
    from slap_bench.harness.throughput import main as throughput

    assert throughput(["--env", "obstacle2d", "--num-envs", "1", "4", "--steps", "200", "--json"]) == 0
    rows = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [(r["num_envs"], r["predicates"]) for r in rows] == [(1, False), (1, True), (4, False), (4, True)]
    assert all(r["steps_per_s"] > 100 for r in rows)


def test_same_seed_same_results(smoke_run: Path, tmp_path: Path) -> None:
    """Training and evaluation are deterministic on the CPU: a second run reproduces every policy and action."""
    assert main(["--method", "slap", *SMOKE, "--out", str(tmp_path), "--task-seeds", "10000", "10001",
                 "10002"]) == 0
    first, second = _results(smoke_run, "slap"), _results(tmp_path, "slap")
    key = [(e["task_seed"], e["plan_length"], e["actions_sha256"]) for e in first["runs"][0]["episodes"]]
    assert key == [(e["task_seed"], e["plan_length"], e["actions_sha256"]) for e in second["runs"][0]["episodes"]]
    lib = Path("obstacle2d") / "slap" / "smoke" / "seed0" / "shortcuts" / "manifest.json"
    hashes = [{k: v["policy_sha256"] for k, v in json.loads((root / lib).read_text())["shortcuts"].items()}
              for root in (smoke_run, tmp_path)]
    assert hashes[0] == hashes[1] and hashes[0]


def test_budget_curve_evaluates_value_ordered_prefixes(smoke_run: Path, tmp_path: Path) -> None:
    import csv

    from slap_bench.harness import budget_curve

    library = smoke_run / "obstacle2d" / "slap" / "smoke" / "seed0" / "shortcuts"
    out = tmp_path / "curve.csv"
    args = ["--env", "obstacle2d", "--preset", "smoke", "--library", str(library), "--budgets", "0", "100000000",
            "--task-seeds", "10000", "--out", str(out), "--workers", "1", "--no-progress"]
    assert budget_curve.main(args) == 0
    rows = list(csv.DictReader(out.read_text().splitlines()))
    assert [int(r["budget"]) for r in rows] == [0, 100000000]
    assert rows[0]["shortcuts"] == "0" and int(rows[0]["rl_env_steps"]) == 0
    pp = _results(smoke_run, "pure_planning")["runs"][0]["episodes"][0]["plan_length"]
    assert float(rows[0]["plan_length_mean"]) == pp  # no shortcuts: Pure Planning
    assert int(rows[1]["shortcuts"]) >= 1 and int(rows[1]["rl_env_steps"]) > 0
    assert out.with_suffix(".png").stat().st_size > 0
    assert budget_curve.main(args) == 2  # never overwrites


def test_throughput_rejects_batches_the_cpu_sim_cannot_hold(capsys: pytest.CaptureFixture[str]) -> None:
    from slap_bench.harness.throughput import main as throughput

    with pytest.raises(SystemExit) as exc:
        throughput(["--env", "obstacle_tower", "--num-envs", "4", "--steps", "10"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "--num-envs 4" in err and "1 to 1 envs" in err


def test_budget_curve_axis_labels_are_short() -> None:
    from slap_bench.harness.budget_curve import _steps_label

    assert [_steps_label(v) for v in (0, 500, 50_000, 150_000, 1_500_000)] == ["0", "500", "50k", "150k", "1.5M"]


def test_stopped_evaluation_resumes_from_the_episode_log(smoke_run: Path, tmp_path: Path,
                                                         capsys: pytest.CaptureFixture[str]) -> None:
    """Episodes are logged as they end; a rerun skips them, and a line cut short by a kill is run again."""
    args = ["--method", "pure_planning", *SMOKE, "--out", str(tmp_path), "--task-seeds"]
    assert main([*args, "10000", "10001"]) == 0
    (log,) = (tmp_path / "obstacle2d" / "pure_planning" / "smoke" / "seed0" / "episodes").glob("*.jsonl")
    first, second = log.read_text().splitlines()
    log.write_text(first + "\n" + second[: len(second) // 2])  # killed while writing the second episode
    capsys.readouterr()
    assert main([*args, "10000", "10001", "10002"]) == 0
    assert "1 of 3 episodes resumed" in capsys.readouterr().out
    resumed = _results(tmp_path, "pure_planning", "results_custom.1.json")["runs"][0]["episodes"]
    assert resumed[0] == json.loads(first)  # taken from the log, not run again
    reference = _results(smoke_run, "pure_planning")["runs"][0]["episodes"]
    assert [(e["task_seed"], e["actions_sha256"]) for e in resumed] == [
        (e["task_seed"], e["actions_sha256"]) for e in reference]
    assert [json.loads(line)["task_seed"] for line in log.read_text().splitlines()] == [10000, 10001, 10002]


def test_episode_log_is_keyed_by_everything_the_episodes_depend_on(tmp_path: Path) -> None:
    from slap_bench.harness.presets import PRESETS
    from slap_bench.run import _config, _episode_log

    preset, other = PRESETS["obstacle2d"]["smoke"], PRESETS["obstacle2d"]["default"]
    base = dict(seed_dir=tmp_path, split="test", method="slap", preset=preset, config=_config(preset, {}),
                env="obstacle2d", env_kwargs={}, train_seeds=[0], seed=0,
                report={"env_steps": 5, "resumed": False, "wall_clock_s": 1.0}, checkpoint="abc", code=("c0", False))
    path = _episode_log(**base).path
    # A resumed training report (other wall clock, resumed flag) trained the same thing: same log.
    assert _episode_log(**{**base, "report": {"env_steps": 5, "resumed": True, "wall_clock_s": 9.0}}).path == path
    for change in ({"checkpoint": "abd"}, {"code": ("c1", False)}, {"env_kwargs": {"num_obstacles": 2}},
                   {"preset": other, "config": _config(other, {})}, {"seed": 1}, {"report": {"env_steps": 6}},
                   {"config": _config(preset, {"compare_options": True})}):
        assert _episode_log(**{**base, **change}).path != path, change


def test_episode_log_rejects_a_corrupt_line(tmp_path: Path) -> None:
    from slap_bench.harness.episode_log import EpisodeLog
    from slap_bench.io import CorruptFileError

    log = EpisodeLog(tmp_path / "e.jsonl")
    log.append({"task_seed": 1})
    log.append({"task_seed": 2})
    assert sorted(log.load()) == [1, 2]
    log.path.write_text('{"task_seed": 1}\nnot json\n{"task_seed": 2}\n')
    with pytest.raises(CorruptFileError, match="line 2"):
        log.load()


def test_planning_profile_matches_the_harness_and_applies_overrides(smoke_run: Path, tmp_path: Path) -> None:
    """``scripts/profile_planning.py`` (the figures of docs/planning.md) plans as the harness does: same plan
    lengths and planning env steps as the recorded SLAP episodes, every simulated step counted once, and a
    shortcut step limit caps every shortcut simulation; ``--graph-only`` counts the same graphs' edges without
    simulating. Bad values exit 2 naming them."""
    import shutil

    script = Path(__file__).resolve().parents[1] / "scripts" / "profile_planning.py"
    library = smoke_run / "obstacle2d" / "slap" / "smoke" / "seed0" / "shortcuts"

    def profile(library: Path, *extra: str) -> list[dict]:
        out = subprocess.run([sys.executable, str(script), "--env", "obstacle2d", "--preset", "smoke", "--library",
                              str(library), "--task-seeds", "10000", "10001", "10002", *extra],
                             capture_output=True, text=True, timeout=300)
        assert out.returncode == 0, out.stderr
        return [json.loads(line) for line in out.stdout.splitlines()]

    recorded = {e["task_seed"]: e for e in _results(smoke_run, "slap")["runs"][0]["episodes"]}
    saved = tmp_path / "profile.json"
    rows = profile(library, "--out", str(saved))
    for row in rows:
        episode = recorded[row["task_seed"]]
        assert (row["plan_length"], row["planning_env_steps"]) == (episode["plan_length"], episode["planning_env_steps"])
        assert sum(row["simulated_steps"].values()) == row["planning_env_steps"]
    written = json.loads(saved.read_text())  # --out: the same rows, with provenance and the library's hash
    assert written["rows"] == rows and written["provenance"]["command"].endswith(f"--out {saved}")
    assert written["library_manifest_sha256"] == sha256_file(library / "manifest.json")
    # The smoke policies never reach their targets, so the planner skips them; marked usable in a copy, they
    # give shortcut edges whose (failing) simulations the step limit must cut.
    usable = tmp_path / "shortcuts"
    shutil.copytree(library, usable)
    manifest = json.loads((usable / "manifest.json").read_text())
    for entry in manifest["shortcuts"].values():
        entry["eval_success"] = 0.5
    (usable / "manifest.json").write_text(json.dumps(manifest))
    capped = profile(usable, "--shortcut-max-steps", "3")
    assert any(k.startswith("shortcut") for r in capped for k in r["simulations"])
    for row in capped:
        assert sum(row["simulated_steps"].values()) == row["planning_env_steps"]
        assert row["overrides"] == {"shortcut_max_steps": 3}
        for kind, n in row["simulations"].items():
            if kind.startswith("shortcut"):
                assert row["simulated_steps"][kind] <= 3 * n
    # --graph-only sizes the same graphs without simulating (step limit total: every shortcut edge at t_eval)
    t_eval = 50  # the Obstacle 2D planner's
    for row, sized in zip(capped, profile(usable, "--graph-only"), strict=True):
        assert sized["task_seed"] == row["task_seed"] and sized["nodes"] == row["graph"]["nodes"]
        assert sized["shortcut_edges"] == row["graph"]["shortcut_edges"] > 0
        assert sized["option_edges"] == row["graph"]["edges"] - row["graph"]["shortcut_edges"]
        assert sized["shortcut_step_limit_total"] == t_eval * sized["shortcut_edges"]
        assert 0 < sized["shortcut_sources"] <= sized["shortcut_pairs"] <= sized["shortcut_edges"]
    base = [sys.executable, str(script), "--env", "obstacle2d", "--library", str(library)]
    bad = subprocess.run([*base, "--shortcut-max-steps", "0"], capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and "--shortcut-max-steps must be at least 1, got 0" in bad.stderr
    bad = subprocess.run([*base, "--planner", "t_eval=0"], capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and "--planner: PlannerConfig.t_eval must be at least 1, got 0" in bad.stderr
    one = profile(usable, "--graph-only", "--planner", "max_nodes=1")[0]  # one expansion: start + successors
    assert 1 < one["nodes"] <= 1 + one["option_edges"] and one["nodes"] < capped[0]["graph"]["nodes"]
    bad = subprocess.run([*base, "--split", "nope"], capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and "'nope'" in bad.stderr and "test_two_obstacles" in bad.stderr
    bad = subprocess.run([*base, "--out", str(saved)], capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and f"--out {saved} exists" in bad.stderr


def test_throughput_times_edges_and_writes_them_once(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from slap_bench.harness.throughput import main as throughput

    out = tmp_path / "throughput.json"
    args = ["--env", "obstacle2d", "--num-envs", "1", "--steps", "100", "--edges", "--repeats", "2", "--out", str(out)]
    assert throughput(args) == 0
    data = json.loads(out.read_text())
    assert [r["predicates"] for r in data["throughput"]] == [False, True]
    assert data["edges"] and all(e["seconds"] > 0 and e["steps"] > 0 for e in data["edges"])
    assert any(e["reached"] for e in data["edges"])
    assert data["provenance"]["command"].endswith(f"--out {out}")
    before = out.read_bytes()
    capsys.readouterr()
    with pytest.raises(SystemExit) as exc:  # never overwrites
        throughput(args)
    assert exc.value.code == 2
    assert out.read_bytes() == before and f"--out {out} exists" in capsys.readouterr().err


def test_planner_overrides_apply_at_evaluation_only(smoke_run: Path, tmp_path: Path) -> None:
    """``--planner`` evaluates the trained model with changed PlannerConfig fields: nothing is retrained, the
    episodes follow the changed planner (an edge limit of one step fails every option, so no plan exists),
    and the results record the change (the leaderboard shows it beside the preset)."""
    import shutil

    from slap_bench.leaderboard.render import preset_label
    from slap_bench.leaderboard.schema import Submission

    shutil.copytree(smoke_run / "obstacle2d", tmp_path / "obstacle2d")
    library = tmp_path / "obstacle2d" / "slap" / "smoke" / "seed0" / "shortcuts"
    earlier = set(tmp_path.rglob("results*.json"))  # other tests may have added results_custom.1.json

    def stamps() -> dict[Path, int]:  # the data and policies (a rerun rewrites train_report.json only)
        return {p: p.stat().st_mtime_ns for p in library.rglob("*") if p.is_file() and p.name != "train_report.json"}

    before = stamps()
    assert main(["--method", "slap", "pure_planning", *SMOKE, "--out", str(tmp_path), "--task-seeds", "10000",
                 "--planner", "t_eval=1"]) == 0
    assert len(before) > 3 and stamps() == before
    for method in ("slap", "pure_planning"):
        (new,) = set((tmp_path / "obstacle2d" / method).rglob("results*.json")) - earlier
        plain_run, changed = _results(tmp_path, method), json.loads(new.read_text())
        assert changed["method"]["config"] == {**plain_run["method"]["config"], "planner_overrides": {"t_eval": 1}}
        assert changed["provenance"]["command"].endswith("--planner t_eval=1")
        (episode,) = changed["runs"][0]["episodes"]
        assert not episode["success"] and episode["failure"] == "no plan found"
        assert plain_run["runs"][0]["episodes"][0]["success"]
        assert preset_label(Submission.model_validate(changed).method) == "smoke + planner t_eval=1"
        assert preset_label(Submission.model_validate(plain_run).method) == "smoke"
        assert method == "pure_planning" or changed["runs"][0]["train"]["resumed"] is True
