"""``scripts/compare_entries.py``: two entries of one env compared training seed by training seed."""

from __future__ import annotations

import copy
import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("compare_entries", ROOT / "scripts" / "compare_entries.py")
compare_entries = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(compare_entries)

DRAWER = ROOT / "leaderboards" / "cluttered_drawer"


def _entry(name: str = "slap-default-test.json") -> dict:
    return json.loads((DRAWER / name).read_text())


def test_an_entry_against_itself_is_the_same_in_every_episode() -> None:
    entry = _entry()
    result = compare_entries.compare(entry, entry)
    assert [row["train_seed"] for row in result["per_seed"]] == [run["train_seed"] for run in entry["runs"]]
    for row, run in zip(result["per_seed"], entry["runs"], strict=True):
        n = len(run["episodes"])
        assert row["same_actions"] == row["same_plan_length"] == n and row["same_policies"]
        assert row["old"] == row["new"]
        assert row["new"]["mean_plan_length"] == pytest.approx(run["summary"]["plan_length_mean"], abs=0.01)
        assert sum(row["new"]["routes"].values()) == n
        assert row["new"]["plan_lengths"] == {str(e["task_seed"]): e["plan_length"] for e in run["episodes"]}
    # The Drawer's shortcut routes start with a Reach and then the learned edge.
    assert all(r.startswith("Reach -> shortcut") for r in result["per_seed"][0]["new"]["routes"])


def test_changed_episodes_and_missing_seeds_are_counted() -> None:
    old = _entry()
    new = copy.deepcopy(old)
    changed = new["runs"][0]["episodes"][3]
    changed["actions_sha256"] = "0" * 64
    changed["plan_length"] += 1
    new["runs"][1]["episodes"][0]["actions_sha256"] = "f" * 64  # other actions, same length
    new["runs"][1]["train"]["shortcuts"][0]["policy_sha256"] = "e" * 64
    old["runs"] = old["runs"][:2]
    result = compare_entries.compare(old, new)
    first, second, third = result["per_seed"][:3]
    n = len(new["runs"][0]["episodes"])
    assert (first["same_actions"], first["same_plan_length"]) == (n - 1, n - 1)
    assert (second["same_actions"], second["same_plan_length"]) == (n - 1, n)
    assert first["same_policies"] and not second["same_policies"]
    assert "old" not in third and "same_actions" not in third and third["new"]["episodes"] == n


def test_pure_planning_routes_have_no_shortcut() -> None:
    result = compare_entries.compare(_entry(), _entry("pure_planning-default-test.json"))
    new = result["per_seed"][0]["new"]  # the untrained run (train_seed None) sorts first
    assert new["episodes_using_shortcuts"] == 0
    assert not any("shortcut" in r for r in new["routes"])
    assert result["old"]["method"] == "slap" and result["new"]["method"] == "pure_planning"
    planning = _entry("pure_planning-default-test.json")
    assert compare_entries.compare(planning, planning)["per_seed"][0]["same_policies"] is None  # no policies


def test_the_cli_writes_a_new_file_and_refuses_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    entry = DRAWER / "slap-default-test.json"
    out = tmp_path / "cmp.json"
    assert compare_entries.main([str(entry), str(entry), "--out", str(out)]) == 0
    assert json.loads(out.read_text())["env"] == "cluttered_drawer"
    with pytest.raises(SystemExit, match="exists; not overwriting"):
        compare_entries.main([str(entry), str(entry), "--out", str(out)])
    other = ROOT / "leaderboards" / "obstacle2d" / "slap-default-test.json"
    with pytest.raises(SystemExit, match="differ in env: 'obstacle2d' against 'cluttered_drawer'"):
        compare_entries.main([str(other), str(entry)])
    with pytest.raises(SystemExit, match="cannot read entry .*nope.json"):
        compare_entries.main([str(entry), str(tmp_path / "nope.json")])
    bare = tmp_path / "bare.json"
    bare.write_text('{"runs": []}')
    with pytest.raises(SystemExit, match="missing 'benchmark'"):
        compare_entries.main([str(bare), str(bare)])


def test_a_failed_episode_counts_in_the_mean_as_the_leaderboard_counts_it() -> None:
    entry = _entry()
    failed = copy.deepcopy(entry)
    episode = failed["runs"][0]["episodes"][0]
    episode["success"], episode["plan_length"] = False, 500
    row = compare_entries.compare(entry, failed)["per_seed"][0]
    lengths = [e["plan_length"] for e in failed["runs"][0]["episodes"]]
    assert row["new"]["successes"] == row["old"]["successes"] - 1
    assert row["new"]["mean_plan_length"] == pytest.approx(sum(lengths) / len(lengths), abs=0.01)
