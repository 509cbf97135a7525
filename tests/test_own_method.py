"""A method of your own under the harness (docs/adding_a_method.md): the documented example, copied from the
page, runs through ``python -m slap_bench.run --method module:ClassName``, writes a valid submission in its
track that certifies and resumes; bad ``--method`` values exit 2 with a message naming them."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from slap_bench.leaderboard.__main__ import main as lb
from slap_bench.leaderboard.certificate import certify
from slap_bench.leaderboard.registry import derive_track
from slap_bench.leaderboard.validate import validate_file
from slap_bench.run import main as run_main

DOC = Path(__file__).parents[1] / "docs" / "adding_a_method.md"

# Broken variants of the documented method, each missing one thing the harness requires.
BAD_METHODS = '''
import dataclasses

from my_method import RandomActions


class NoCard(RandomActions):
    name = "no_card"
    card = None


class Shadow(RandomActions):
    name = "slap"
    card = dataclasses.replace(RandomActions.card, name="slap")


class BadName(RandomActions):
    name = "My Method"


class MissingFlag(RandomActions):
    name = "missing_flag"
    card = dataclasses.replace(RandomActions.card, name="missing_flag",
                               uses={k: v for k, v in RandomActions.card.uses.items() if k != "demonstrations"})


class PlannerWithoutAbstractions(RandomActions):
    name = "planner_only"
    card = dataclasses.replace(RandomActions.card, name="planner_only",
                               uses={**RandomActions.card.uses, "planner": True})


class NotAMethod:
    name = "not_a_method"
'''


@pytest.fixture
def plugins(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A folder holding the page's two examples, verbatim, and ``bad_methods.py``, on sys.path."""
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)
    assert len(blocks) == 2, f"{DOC} should have two python code blocks (the two examples)"
    folder = tmp_path / "plugins"
    folder.mkdir()
    (folder / "my_method.py").write_text(blocks[0])
    (folder / "planner_cloning.py").write_text(blocks[1])
    (folder / "bad_methods.py").write_text(BAD_METHODS)
    monkeypatch.syspath_prepend(str(folder))
    for module in ("my_method", "planner_cloning", "bad_methods"):
        monkeypatch.delitem(sys.modules, module, raising=False)
    return folder


def test_documented_method_writes_a_valid_certified_submission(plugins: Path, tmp_path: Path,
                                                               capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "runs"
    argv = ["--method", "my_method:RandomActions", "--env", "obstacle2d", "--out", str(out), "--no-progress"]
    assert run_main(argv) == 0
    path = out / "obstacle2d" / "random_actions" / "default" / "results.json"
    report = validate_file(path)
    assert report.valid, [str(e) for e in report.errors]
    data = json.loads(path.read_text())
    method = data["method"]
    assert (method["name"], method["display_name"], method["variant"]) == ("random_actions", "Random actions",
                                                                           "uniform")
    assert derive_track(method["uses"]) == "no-abstractions"
    assert method["config"] == {"num_train_tasks": 0, "distribution": "uniform"}
    [run] = data["runs"]
    assert run["train_seed"] is None and len(run["episodes"]) == 10
    for episode in run["episodes"]:
        assert episode["plan_length"] == (episode["executed_steps"] if episode["success"] else 100)
    cert = certify(data, sample=3)
    assert cert.passed and cert.sample_size == 3
    root = tmp_path / "leaderboards"  # rendered beside the registered methods, in its own track
    (root / "obstacle2d").mkdir(parents=True)
    (root / "obstacle2d" / "random_actions-default.json").write_bytes(path.read_bytes())
    assert lb(["render", "--root", str(root)]) == 0
    readme = (root / "README.md").read_text()
    assert "| [Random actions](obstacle2d/random_actions-default.json) | default | no-abstractions |" in readme

    # A rerun resumes every episode from the episode log and writes a new file with the same actions.
    capsys.readouterr()
    assert run_main(argv) == 0
    assert "10 of 10 episodes resumed" in capsys.readouterr().out
    again = json.loads(path.with_name("results.1.json").read_text())
    assert [e["actions_sha256"] for e in again["runs"][0]["episodes"]] == [
        e["actions_sha256"] for e in run["episodes"]]


def test_documented_trained_method_trains_resumes_and_refuses_other_settings(
        plugins: Path, tmp_path: Path, capsys: pytest.CaptureFixture, monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "runs"
    argv = ["--method", "planner_cloning:PlannerCloning", "--env", "obstacle2d", "--preset", "smoke",
            "--seed", "0", "1", "--out", str(out), "--no-progress"]
    assert run_main(argv) == 0
    path = out / "obstacle2d" / "planner_cloning" / "smoke" / "results.json"
    report = validate_file(path)
    assert report.valid, [str(e) for e in report.errors]
    data = json.loads(path.read_text())
    assert derive_track(data["method"]["uses"]) == "demonstrations"
    assert data["method"]["config"] == {"num_train_tasks": 2, "gradient_steps": 1000, "hidden": 64, "lr": 1e-3}
    assert [r["train_seed"] for r in data["runs"]] == [0, 1]
    for run in data["runs"]:
        train = run["train"]
        assert train["resumed"] is False and run["checkpoint_sha256"] is not None
        # the planner's simulation and the two executed demonstrations (about 30 steps each on Obstacle 2D)
        assert run["train_env_steps"] == train["env_steps"] > train["demonstration_steps"] > 40
        assert train["loss"]["last"] < 0.5 * train["loss"]["first"]
    assert data["runs"][0]["checkpoint_sha256"] != data["runs"][1]["checkpoint_sha256"]  # seeded inits
    assert certify(data, sample=4).passed

    # A rerun loads both models (no training) and plays the same episodes.
    capsys.readouterr()
    assert run_main(argv) == 0
    again = json.loads(path.with_name("results.1.json").read_text())
    assert [r["train"]["resumed"] for r in again["runs"]] == [True, True]
    assert [r["checkpoint_sha256"] for r in again["runs"]] == [r["checkpoint_sha256"] for r in data["runs"]]

    # Other settings in the same folder: refused, naming the folder; the trained model is left as it was.
    model = out / "obstacle2d" / "planner_cloning" / "smoke" / "seed0" / "model"
    before = {f: f.read_bytes() for f in model.iterdir()}
    from planner_cloning import MethodPreset, PlannerCloning

    changed = {"smoke": MethodPreset("smoke", "fewer steps", 2, {"gradient_steps": 100, "hidden": 64, "lr": 1e-3})}
    monkeypatch.setattr(PlannerCloning, "presets", lambda self, env: changed)
    capsys.readouterr()
    assert run_main(argv) == 2
    assert f"{model} holds a planner_cloning model made with other settings" in capsys.readouterr().err
    assert before == {f: f.read_bytes() for f in model.iterdir()}


def test_documented_command_imports_from_the_current_folder(plugins: Path, tmp_path: Path) -> None:
    out = tmp_path / "runs"
    cmd = [sys.executable, "-m", "slap_bench.run", "--method", "pure_planning", "my_method:RandomActions",
           "--env", "obstacle2d", "--task-seeds", "10000", "--out", str(out), "--no-progress"]
    done = subprocess.run(cmd, cwd=plugins, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert (out / "obstacle2d" / "random_actions" / "default" / "results_custom.json").is_file()
    assert (out / "obstacle2d" / "pure_planning" / "default" / "results_custom.json").is_file()


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("nope", "unknown method 'nope'; valid methods: abstract_her, "),
        ("no_such_module_xyz:Method", "cannot import module 'no_such_module_xyz'"),
        ("my_method:Missing", "module 'my_method' has no attribute 'Missing'"),
        ("bad_methods:NoCard", "'bad_methods:NoCard' has no leaderboard card"),
        ("bad_methods:Shadow", "is named 'slap', a registered method"),
        ("bad_methods:BadName", "name 'My Method' must match"),
        ("bad_methods:MissingFlag", "missing ['demonstrations']"),
        ("bad_methods:PlannerWithoutAbstractions", "uses.planner requires uses.abstractions"),
        ("bad_methods:NotAMethod", "'bad_methods:NotAMethod' is not a slap_bench.harness.method.Method"),
    ],
)
def test_bad_method_exits_2_naming_it(plugins: Path, tmp_path: Path, capsys: pytest.CaptureFixture, spec: str,
                                      message: str) -> None:
    with pytest.raises(SystemExit) as exc:
        run_main(["--method", spec, "--env", "obstacle2d", "--out", str(tmp_path / "runs")])
    assert exc.value.code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "runs").exists()


def test_own_method_presets_and_duplicates_are_checked(plugins: Path, tmp_path: Path,
                                                       capsys: pytest.CaptureFixture) -> None:
    base = ["--env", "obstacle2d", "--out", str(tmp_path / "runs")]
    with pytest.raises(SystemExit) as exc:
        run_main(["--method", "my_method:RandomActions", "--preset", "smoke", *base])
    assert exc.value.code == 2
    assert "unknown preset 'smoke' for env obstacle2d of method random_actions; valid presets: ['default']" in (
        capsys.readouterr().err)
    with pytest.raises(SystemExit) as exc:
        run_main(["--method", "my_method:RandomActions", "my_method:RandomActions", *base])
    assert exc.value.code == 2
    assert "method 'random_actions' is given twice" in capsys.readouterr().err
