"""``scripts/probe_goal_distance.py``: replays a SAC+HER entry's episodes and measures the goal distance."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "probe_goal_distance.py"
BOARD = ROOT / "leaderboards" / "obstacle2d"


def _probe(entry: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), str(entry), *args], capture_output=True, text=True,
                          timeout=300)


def test_the_distances_follow_the_replayed_episodes() -> None:
    entry = BOARD / "sac_her-default-test.json"
    done = _probe(entry)
    assert done.returncode == 0, done.stderr
    *lines, total = [json.loads(line) for line in done.stdout.splitlines()]
    record = json.loads(entry.read_text())
    episodes = [(run["train_seed"], e["task_seed"], e["success"]) for run in record["runs"] for e in run["episodes"]]
    assert [(x["train_seed"], x["task_seed"], x["success"]) for x in lines] == episodes
    for x in lines:
        assert x["min"] <= min(x["start"], x["end"]) and x["max_moved"] >= 0
    # Its successes (10 of 50) push the target block onto the region's centre: within the goal's 0.01.
    successes = [x for x in lines if x["success"]]
    assert len(successes) == 10
    assert all(x["end"] <= 0.01 < x["start"] and x["max_moved"] > 0.2 for x in successes)
    assert total == {"min_over_episodes": min(x["min"] for x in lines), "tolerance": 0.01}


def test_zero_actions_leave_the_objects_where_they_are() -> None:
    done = _probe(BOARD / "sac_her-default-test.json", "--zero-actions")
    assert done.returncode == 0, done.stderr
    *lines, total = [json.loads(line) for line in done.stdout.splitlines()]
    assert len(lines) == 50 and all(x["max_moved"] == 0 and x["min"] == x["start"] == x["end"] for x in lines)
    assert total["min_over_episodes"] > 0.01


def test_an_entry_without_a_goal_is_refused() -> None:
    done = _probe(BOARD / "pure_planning-default-test.json")
    assert done.returncode != 0 and "records no goal" in done.stderr and "sac_her" in done.stderr


def test_bad_input_names_the_problem(tmp_path: Path) -> None:
    missing = _probe(tmp_path / "nope.json")
    assert missing.returncode != 0 and "cannot read results file" in missing.stderr
    unknown = tmp_path / "unknown.json"
    unknown.write_text(json.dumps({"benchmark": {"env": "moon"}, "runs": []}))
    done = _probe(unknown)
    assert done.returncode != 0 and "unknown env 'moon'" in done.stderr and "obstacle2d" in done.stderr
