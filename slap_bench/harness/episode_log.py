"""Finished evaluation episodes, appended to disk as they end, so a stopped evaluation resumes where it was.

Planner evaluations on the ManiSkill tasks take minutes per task; without this a run stopped after nine of
ten tasks would lose all nine. The log is one JSON line per episode record (``results.episode_record``),
in a file whose name carries a fingerprint of everything the episodes depend on (method, preset config,
env kwargs, trained checkpoint, code commit): a rerun with the same inputs skips the logged tasks, and
a changed input starts a fresh file instead of mixing episodes of two configurations. Lines are written
whole and fsynced; a line cut short by a kill is ignored on load (that task is simply run again).
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any

from slap_bench.io import CorruptFileError


def fingerprint(**inputs: Any) -> str:
    """Short hash of the JSON-serializable ``inputs`` (key order does not matter)."""
    text = json.dumps(inputs, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


class EpisodeLog:
    """Append-only JSONL of episode records, keyed by ``task_seed``."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)

    def load(self) -> dict[int, dict[str, Any]]:
        """Logged records by task seed. A truncated last line is skipped; any other bad line is an error."""
        if not self.path.is_file():
            return {}
        lines = self.path.read_text().splitlines()
        records: dict[int, dict[str, Any]] = {}
        for number, line in enumerate(lines, start=1):
            if not line.strip():
                continue
            try:
                record = json.loads(line)
            except json.JSONDecodeError as exc:
                if number == len(lines):  # cut short by a kill: run that task again
                    break
                raise CorruptFileError(f"{self.path}: line {number} is not JSON ({exc.msg})") from exc
            if not isinstance(record, dict) or not isinstance(record.get("task_seed"), int):
                raise CorruptFileError(f"{self.path}: line {number} is not an episode record with a task_seed")
            records[record["task_seed"]] = record
        return records

    def append(self, record: dict[str, Any]) -> None:
        """Append one record as a single line and fsync it."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._drop_partial_tail()
        with open(self.path, "ab") as f:
            f.write((json.dumps(record, separators=(",", ":")) + "\n").encode())
            f.flush()
            os.fsync(f.fileno())

    def _drop_partial_tail(self) -> None:
        """Cut a last line that a kill left without its newline, so that the next record starts clean."""
        if not self.path.is_file() or self.path.stat().st_size == 0:
            return
        with open(self.path, "r+b") as f:
            f.seek(-1, os.SEEK_END)
            if f.read(1) == b"\n":  # the usual case: only the last byte is read
                return
            f.seek(0)
            f.truncate(f.read().rfind(b"\n") + 1)
