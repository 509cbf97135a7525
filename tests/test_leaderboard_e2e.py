"""End to end on real runs: ``python -m slap_bench.run`` writes valid submissions; certify, convert, stats and
render work on them; hand-edited copies are caught."""

from __future__ import annotations

import base64
import copy
import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from slap_bench.leaderboard.__main__ import main as lb
from slap_bench.leaderboard.certificate import certify, sample_episodes, with_certificate
from slap_bench.leaderboard.convert import ConversionError, convert_legacy
from slap_bench.leaderboard.schema import Submission
from slap_bench.leaderboard.validate import validate_data, validate_file
from slap_bench.run import main as run_main

DATA = Path(__file__).with_name("data")
SMOKE = ["--env", "obstacle2d", "--preset", "smoke", "--workers", "1", "--no-progress"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """SLAP and Pure Planning on two custom task seeds, and Pure Planning on the whole frozen test split."""
    out = tmp_path_factory.mktemp("lb_smoke")
    assert (
        run_main(
            [
                "--method",
                "slap",
                "pure_planning",
                *SMOKE,
                "--task-seeds",
                "10000",
                "10001",
                "--out",
                str(out / "custom"),
            ]
        )
        == 0
    )
    assert run_main(["--method", "pure_planning", *SMOKE, "--out", str(out / "test")]) == 0
    return {
        "slap": out / "custom" / "obstacle2d" / "slap" / "smoke" / "results_custom.json",
        "pure_planning": out / "custom" / "obstacle2d" / "pure_planning" / "smoke" / "results_custom.json",
        "pure_planning_test": out / "test" / "obstacle2d" / "pure_planning" / "smoke" / "results.json",
        "library": out / "custom" / "obstacle2d" / "slap" / "smoke" / "seed0" / "shortcuts" / "manifest.json",
    }


def _load(path: Path) -> dict:
    return json.loads(path.read_text())


def test_run_writes_valid_submissions(runs: dict[str, Path]) -> None:
    report = validate_file(runs["pure_planning_test"])
    assert report.valid, [str(e) for e in report.errors]
    for name in ("slap", "pure_planning"):  # custom task seeds: schema-valid, but not a leaderboard split
        report = validate_file(runs[name])
        assert report.submission is not None
        assert [(e.path, e.rule) for e in report.errors] == [("protocol.eval_split", "split-known")]
    slap = _load(runs["slap"])
    assert slap["schema_version"] == "1.0"
    assert slap["runs"][0]["checkpoint_sha256"] == hashlib.sha256(runs["library"].read_bytes()).hexdigest()
    assert slap["runs"][0]["train_env_steps"] == sum(slap["runs"][0]["train"]["env_steps"].values()) > 0
    assert (
        slap["method"]["uses"]["shortcut_data"]
        and not _load(runs["pure_planning"])["method"]["uses"]["shortcut_data"]
    )


@pytest.mark.parametrize("name", ["slap", "pure_planning", "pure_planning_test"])
def test_certificate_passes_on_real_runs(runs: dict[str, Path], name: str) -> None:
    data = _load(runs[name])
    cert = certify(data, sample=0)
    assert cert.passed and cert.sample_size == cert.population == sum(
        len(r["episodes"]) for r in data["runs"]
    )
    assert all(e.replayed_success and not e.failed_checks for e in cert.episodes)
    assert cert.software["pymunk"]


def test_certificate_catches_an_edited_plan_length(runs: dict[str, Path]) -> None:
    data = _load(runs["slap"])
    data["runs"][0]["episodes"][1]["plan_length"] -= 3
    cert = certify(data, sample=0)
    assert not cert.passed
    assert [(e.episode_index, e.failed_checks) for e in cert.episodes if not e.passed] == [
        (1, ["plan-length"])
    ]


def test_certificate_catches_tampered_actions(runs: dict[str, Path]) -> None:
    data = _load(runs["pure_planning"])
    ep = data["runs"][0]["episodes"][0]
    raw = bytearray(base64.b64decode(ep["actions_b64"]))
    raw[-12:] = np.zeros(3, "<f4").tobytes()  # the last action does nothing: the block is never released
    ep["actions_b64"] = base64.b64encode(bytes(raw)).decode()
    cert = certify(copy.deepcopy(data), sample=0)
    assert [(e.episode_index, e.failed_checks) for e in cert.episodes if not e.passed] == [
        (0, ["actions-sha256", "success"])
    ]
    ep["actions_sha256"] = hashlib.sha256(
        bytes(raw)
    ).hexdigest()  # a consistent hash: only the replay can tell
    cert = certify(data, sample=0)
    assert [(e.episode_index, e.failed_checks) for e in cert.episodes if not e.passed] == [(0, ["success"])]
    assert cert.episodes[0].replayed_success is False


def test_sampling_is_seeded(runs: dict[str, Path]) -> None:
    sub = Submission.model_validate(_load(runs["pure_planning_test"]))
    assert sample_episodes(sub, 3, seed=0) == sample_episodes(sub, 3, seed=0)
    assert len(sample_episodes(sub, 3, seed=0)) == 3 and len(sample_episodes(sub, 0)) == 10
    assert sample_episodes(sub, 3, seed=0) != sample_episodes(sub, 3, seed=1)


def test_certify_cli_writes_new_files_and_never_overwrites(
    runs: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    src = tmp_path / "sub.json"
    src.write_bytes(runs["pure_planning_test"].read_bytes())
    before = src.read_bytes()
    out = tmp_path / "certified.json"
    assert lb(["certify", str(src), "--sample", "3", "-o", str(out)]) == 0
    assert src.read_bytes() == before  # the input is untouched
    certified = _load(out)
    assert certified["certificate"]["passed"] and certified["certificate"]["sample_size"] == 3
    assert validate_file(out).valid and not any(w.rule == "certificate" for w in validate_file(out).warnings)
    assert lb(["certify", str(src), "-o", str(out)]) == 2  # exists
    assert "not overwriting" in capsys.readouterr().err
    assert lb(["certify", str(src), "--sample", "2"]) == 0 and src.read_bytes() == before  # dry run
    assert lb(["certify", str(src), "--sample", "2", "--in-place"]) == 0
    assert _load(src)["certificate"]["sample_size"] == 2
    edited = _load(out)
    edited["runs"][0]["episodes"][0]["planning_time_s"] = 0.0
    assert ("certificate.content_sha256", "certificate") in {
        (e.path, e.rule) for e in validate_data(edited).errors
    }


def test_certify_cli_fails_on_a_tampered_copy(runs: dict[str, Path], tmp_path: Path) -> None:
    data = _load(runs["pure_planning_test"])
    data["runs"][0]["episodes"][4]["plan_length"] += 1
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    out = tmp_path / "bad.certified.json"
    assert lb(["certify", str(bad), "--sample", "0", "-o", str(out)]) == 2
    report = validate_file(out)  # the failed certificate is kept as evidence and fails validation
    assert ("certificate.passed", "certificate") in {(e.path, e.rule) for e in report.errors}


def test_convert_legacy_smoke_files(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    for name in ("slap", "pure_planning"):
        old = DATA / f"legacy_results_{name}_smoke.json"
        new = convert_legacy(_load(old))
        report = validate_data(new)
        assert report.submission is not None, [str(e) for e in report.errors]
        assert [e.rule for e in report.errors] == ["split-known"]  # recorded with custom task seeds
        sub = report.submission
        legacy = _load(old)
        assert sub.method.name == name and sub.protocol.task_seeds == legacy["protocol"]["task_seeds"]
        assert [e.actions_sha256 for e in sub.runs[0].episodes] == [
            e["actions_sha256"] for e in legacy["runs"][0]["episodes"]
        ]
        assert (
            sub.runs[0].checkpoint_sha256 is None and sub.method.code_commit == legacy["provenance"]["commit"]
        )
    out = tmp_path / "new.json"
    assert lb(["convert", str(DATA / "legacy_results_slap_smoke.json"), "-o", str(out)]) == 0
    assert _load(out)["runs"][0]["train_env_steps"] == 98 + 34671 + 14688
    assert (
        lb(["convert", str(DATA / "legacy_results_slap_smoke.json"), "-o", str(out)]) == 2
    )  # never overwrite
    assert lb(["convert", str(out), "-o", str(tmp_path / "again.json")]) == 2  # already converted
    with pytest.raises(ConversionError):
        convert_legacy({"schema": "something/else"})
    capsys.readouterr()


def test_stats_cli(runs: dict[str, Path], capsys: pytest.CaptureFixture) -> None:
    assert lb(["stats", str(runs["slap"]), "--reference", str(runs["pure_planning"])]) == 2  # custom split
    stats = json.loads(capsys.readouterr().out)[0]
    assert stats["episodes"] == 2 and stats["relative_path_length_vs_reference"] is not None
    assert lb(["stats", str(runs["pure_planning_test"])]) == 0
    assert json.loads(capsys.readouterr().out)[0]["success_rate"]["successes"] <= 10


def test_render(runs: dict[str, Path], tmp_path: Path) -> None:
    root = tmp_path / "leaderboards"
    (root / "obstacle2d").mkdir(parents=True)
    (root / "obstacle2d" / "pure_planning-smoke.json").write_bytes(runs["pure_planning_test"].read_bytes())
    (root / "obstacle2d" / "slap-custom.json").write_bytes(runs["slap"].read_bytes())
    assert lb(["render", "--root", str(root)]) == 0
    readme = (root / "README.md").read_text()
    assert "| [Pure Planning](obstacle2d/pure_planning-smoke.json) | smoke | planning-with-skills |" in readme
    assert "reference" in readme
    assert "`obstacle2d/slap-custom.json`" in readme and "split-known" in readme  # listed as rejected
    plots = sorted(p.name for p in (root / "obstacle2d" / "plots").iterdir())
    assert plots == ["test_plan_length.png", "test_plan_length_vs_steps.png"]
    assert all((root / "obstacle2d" / "plots" / p).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in plots)
    first = {p: p.read_bytes() for p in root.rglob("*") if p.is_file()}
    assert lb(["render", "--root", str(root)]) == 0
    assert first == {p: p.read_bytes() for p in root.rglob("*") if p.is_file()}  # deterministic output


def test_render_shows_slap_relative_to_pure_planning(tmp_path: Path) -> None:
    from test_leaderboard_validate import make_submission_dict

    root = tmp_path / "lb"
    (root / "obstacle2d").mkdir(parents=True)
    (root / "obstacle2d" / "pp.json").write_text(
        json.dumps(make_submission_dict("pure_planning", (None,), lambda r, t: 40))
    )
    (root / "obstacle2d" / "slap.json").write_text(
        json.dumps(make_submission_dict("slap", (0, 1, 2, 3, 4), lambda r, t: 30))
    )
    (root / "obstacle2d" / "slap-few.json").write_text(
        json.dumps(make_submission_dict("slap", (0, 1), lambda r, t: 10))
    )
    assert lb(["render", "--root", str(root)]) == 0
    lines = [line for line in (root / "README.md").read_text().splitlines() if line.startswith("| [")]
    assert lines[0].startswith(
        "| [SLAP](obstacle2d/slap.json) | default | planning-with-skills | 5 | 100 % [93, 100] |"
    )
    assert "| 30.0 [30.0, 30.0] | 30.0 ± 0.0 | ↓25 % [25, 25] |" in lines[0]
    assert lines[1].startswith("| [Pure Planning](obstacle2d/pp.json)") and "| reference |" in lines[1]
    assert "2 (unranked, < 5)" in lines[2]  # unranked rows come after the ranked ones of their track
    assert (root / "obstacle2d" / "plots" / "test_shortcut_funnel.png").is_file()
    overview = [line for line in (root / "README.md").read_text().splitlines() if line.startswith("|")][:4]
    assert overview == [  # methods in the harness's order; a method's submissions in one cell
        "| method | Obstacle 2D |",
        "|---|---|",
        "| SLAP | [100 % · 30.0](obstacle2d/slap.json) (default, 5 seeds)"
        "<br>[100 % · 10.0](obstacle2d/slap-few.json) (default, 2 seeds) |",
        "| Pure Planning | [100 % · 40.0](obstacle2d/pp.json) (default) |",
    ]
    with_cert = with_certificate(
        _load(root / "obstacle2d" / "pp.json"), certify(_load(root / "obstacle2d" / "pp.json"), 1)
    )
    assert with_cert["certificate"]["passed"] is False  # synthetic actions do not solve the task
