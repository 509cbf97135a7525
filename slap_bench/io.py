"""Small file helpers: atomic writes and hashes, so an interrupted run never leaves a half file; and the
plain-data form of configs that records and fingerprints are made from."""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from dataclasses import fields, is_dataclass
from pathlib import Path
from typing import Any

import numpy as np


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp creates 0600; give the file the usual permissions
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_json(path: str | Path, obj: Any) -> None:
    atomic_write_bytes(path, (json.dumps(obj, indent=2, sort_keys=False) + "\n").encode())


def atomic_save_npz(path: str | Path, **arrays: np.ndarray) -> None:
    import io

    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    atomic_write_bytes(path, buffer.getvalue())


def sha256_file(path: str | Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


class CorruptFileError(ValueError):
    """A file on disk is unreadable or does not match its recorded hash."""


# Marks a config field added after results were published: left out of records and fingerprints while it
# has its default, so earlier models and results files stay valid (as SlapConfig.data_fingerprint does).
OMIT_IF_DEFAULT = {"omit_if_default": True}


def plain(obj: Any) -> Any:
    """JSON-ready copy of a (nested) dataclass config."""
    if is_dataclass(obj) and not isinstance(obj, type):
        skip = {f.name for f in fields(obj) if f.metadata.get("omit_if_default") and getattr(obj, f.name) == f.default}
        return {f.name: plain(getattr(obj, f.name)) for f in fields(obj) if f.name not in skip}
    if isinstance(obj, dict):
        return {str(k): plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [plain(v) for v in obj]
    return obj
