"""``python -m slap_bench.leaderboard merge``: seeds trained apart become one entry, and only such seeds."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest

from slap_bench.leaderboard.__main__ import main as lb
from slap_bench.leaderboard.loading import content_sha256

ROOT = Path(__file__).resolve().parents[1]
ENTRY = ROOT / "leaderboards" / "obstacle2d" / "sac_her-paper-test.json"  # 3 training seeds, certified


def _split(tmp_path: Path) -> tuple[dict, list[Path]]:
    """The committed entry as one uncertified submission per training seed, as separate runs would write."""
    entry = json.loads(ENTRY.read_text())
    paths = []
    for run in entry["runs"]:
        one = copy.deepcopy(entry)
        del one["certificate"]
        one["runs"], one["compute"]["train_env_steps"] = [run], run["train_env_steps"]
        path = tmp_path / f"seed{run['train_seed']}.json"
        path.write_text(json.dumps(one))
        paths.append(path)
    return entry, paths


def test_merge_rebuilds_the_entry_from_its_seeds(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    entry, paths = _split(tmp_path)
    out = tmp_path / "merged.json"
    assert lb(["merge", str(paths[2]), str(paths[0]), str(paths[1]), "-o", str(out)]) == 0
    merged = json.loads(out.read_text())
    assert merged["runs"] == entry["runs"]  # in seed order, whatever the order given
    assert merged["summary"] == entry["summary"]
    assert merged["method"] == entry["method"] and merged["protocol"] == entry["protocol"]
    assert merged["compute"]["train_env_steps"] == entry["compute"]["train_env_steps"]
    sources = merged["provenance"]["merged_from"]
    assert [s["train_seeds"] for s in sources] == [[2], [0], [1]]
    assert [s["content_sha256"] for s in sources] == [content_sha256(json.loads(p.read_text())) for p in
                                                      (paths[2], paths[0], paths[1])]
    assert "certificate" not in merged and "merge" in merged["provenance"]["command"]
    assert lb(["validate", str(out)]) == 0
    capsys.readouterr()
    assert lb(["certify", str(out), "--sample", "2", "--in-place"]) == 0
    assert "certificate PASSED (2 of 30 episodes" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d["method"]["config"]["baseline"]["sac"].update(batch_size=256), "differ in method"),
        (lambda d: d["benchmark"]["software"].update(torch="2.12.0+cpu"), "differ in benchmark"),
        (lambda d: d["compute"]["hardware"].update(cpu_cores=64), "differ in compute.hardware"),
        (lambda d: d["runs"][0].update(train_seed=0), "training seeds [0] are in more than one source"),
    ],
)
def test_merge_refuses_sources_of_different_experiments(
    tmp_path: Path, capsys: pytest.CaptureFixture, edit, message: str
) -> None:
    _, paths = _split(tmp_path)
    data = json.loads(paths[1].read_text())
    edit(data)
    paths[1].write_text(json.dumps(data))
    out = tmp_path / "merged.json"
    assert lb(["merge", *map(str, paths), "-o", str(out)]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_merge_refuses_dirty_code_and_invalid_files_and_never_overwrites(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    _, paths = _split(tmp_path)
    out = tmp_path / "merged.json"
    for path in paths:
        data = json.loads(path.read_text())
        data["method"]["code_dirty"] = True
        path.write_text(json.dumps(data))
    assert lb(["merge", *map(str, paths), "-o", str(out)]) == 2
    assert "only runs of a clean commit can be merged" in capsys.readouterr().err
    paths[0].write_text(json.dumps({**json.loads(paths[0].read_text()), "runs": []}))
    assert lb(["merge", *map(str, paths), "-o", str(out)]) == 2
    assert f"{paths[0]}: not a valid submission" in capsys.readouterr().err
    assert lb(["merge", str(paths[1]), "-o", str(out)]) == 2
    assert "at least two submissions" in capsys.readouterr().err
    out.write_text("keep me")
    assert lb(["merge", *map(str, paths[1:]), "-o", str(out)]) == 2
    assert "exists; not overwriting" in capsys.readouterr().err and out.read_text() == "keep me"
