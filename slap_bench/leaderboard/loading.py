"""Reading submissions safely: JSON only (never pickle), a size limit, no duplicate keys, no NaN/Infinity."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

MAX_BYTES = 32 * 1024 * 1024


class LoadError(ValueError):
    """A file that is not a readable JSON submission; ``rule`` names the violated rule."""

    def __init__(self, rule: str, message: str) -> None:
        super().__init__(message)
        self.rule = rule
        self.message = message


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise LoadError("json-duplicate-key", f"duplicate key {key!r} in an object")
        out[key] = value
    return out


def _no_constants(name: str) -> Any:
    raise LoadError("json-number", f"{name} is not valid JSON")


def parse_json(raw: bytes) -> dict[str, Any]:
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise LoadError("json-encoding", f"not UTF-8: {exc}") from None
    try:
        data = json.loads(text, object_pairs_hook=_no_duplicates, parse_constant=_no_constants)
    except json.JSONDecodeError as exc:
        raise LoadError("json-syntax", f"not valid JSON: {exc}") from None
    except RecursionError:
        raise LoadError("json-syntax", "JSON nested too deeply") from None
    if not isinstance(data, dict):
        raise LoadError("json-syntax", f"the top level must be a JSON object, got {type(data).__name__}")
    return data


def load_json(path: str | Path, max_bytes: int | None = None) -> dict[str, Any]:
    """The JSON object in ``path``: a ``.json`` regular file of at most ``max_bytes`` (default
    :data:`MAX_BYTES`)."""
    path = Path(path)
    max_bytes = MAX_BYTES if max_bytes is None else max_bytes
    if path.suffix != ".json":
        raise LoadError("file-type", "a submission is a .json file (nothing else is read)")
    if not path.is_file():
        raise LoadError("file-missing", "no such file" if not path.exists() else "not a regular file")
    size = path.stat().st_size
    if size > max_bytes:
        raise LoadError("file-size", f"{size} bytes exceeds the limit of {max_bytes} bytes")
    with open(path, "rb") as f:
        raw = f.read(max_bytes + 1)
    if len(raw) > max_bytes:
        raise LoadError("file-size", f"more than the limit of {max_bytes} bytes")
    return parse_json(raw)


def canonical_bytes(data: dict[str, Any]) -> bytes:
    """Canonical JSON of a submission without its certificate (what a certificate is bound to)."""
    body = {k: v for k, v in data.items() if k != "certificate"}
    return json.dumps(body, sort_keys=True, separators=(",", ":"), ensure_ascii=False).encode()


def content_sha256(data: dict[str, Any]) -> str:
    return hashlib.sha256(canonical_bytes(data)).hexdigest()
