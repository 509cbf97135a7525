"""``scripts/probe_skill_from_episode.py``: replays a committed episode's actions, then runs a skill from there."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "probe_skill_from_episode.py"
ENTRY = ROOT / "leaderboards" / "obstacle2d" / "pure_planning-default-test.json"


def _probe(*args: str) -> tuple[int, list[dict]]:
    done = subprocess.run([sys.executable, str(SCRIPT), str(ENTRY), "--task", "10000", *args],
                          capture_output=True, text=True, timeout=300)
    lines = [json.loads(line) for line in done.stdout.splitlines() if line.startswith("{")]
    return done.returncode, lines


def test_a_skill_runs_from_the_state_a_recorded_plan_reached() -> None:
    # Pure Planning's plan for task 10000 starts PickFromTarget (6 steps), then Place of the same obstacle.
    rc, lines = _probe("--after", "6", "--skill", "Place(robot, obstacle0, table)", "--steps", "50")
    assert rc == 0, lines
    assert lines[0]["applicable"] is True
    assert lines[-1]["reached"] is True and lines[-1]["missing"] == [] and lines[-1]["extra"] == []
    assert lines[-1]["steps"] <= 50


def test_a_skill_whose_preconditions_fail_is_reported() -> None:
    rc, lines = _probe("--skill", "Place(robot, obstacle0, table)")  # at the reset nothing is held
    assert rc == 1 and lines == [{"start_robot": lines[0]["start_robot"], "applicable": False}]


def test_bad_input_names_the_choices() -> None:
    done = subprocess.run([sys.executable, str(SCRIPT), str(ENTRY), "--task", "7", "--skill", "x"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode != 0 and "task 7 is not in" in done.stderr and "10000" in done.stderr
