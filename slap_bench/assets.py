"""Mesh assets of the Cleanup Table task: a registry of toys (and the wiper) with visual meshes and
pre-computed convex collision parts, and the ``add-mesh`` command that adds a user's own mesh.

Layout of an asset directory (the shipped one is ``<repo>/assets/cleanup_table``)::

    registry.json                 {"version": 1, "meshes": {name: {"kind", "key", "source", ...}}}
    cache/<key>/visual.glb        normalized visual mesh (what renders)
    cache/<key>/collision.ply     the convex parts, one connected component each (what PhysX loads)
    cache/<key>/meta.json         extents, volume, part count, the coacd parameters and source hash

``key`` is a hash of the source mesh's bytes, the normalization and the coacd parameters, so the same
file added twice with the same parameters reuses the cached decomposition (coacd is slow: ~20 s per toy).
Nothing is decomposed at run time: the env loads ``collision.ply`` with ``decomposition="none"``, and
SAPIEN's convex loader splits it into its connected components, i.e. exactly the coacd parts.

``python -m slap_bench.assets add-mesh PATH --name NAME`` loads ``PATH`` (.glb/.gltf/.obj/.stl/.ply),
centres its bounding box at the origin, scales its largest extent to ``--size`` metres, decomposes it with
coacd, caches the result and registers ``NAME`` as a toy. Missing, unreadable or degenerate files and name
clashes exit with code 2 and a message; every file is written atomically (temp file + ``os.replace``).
``--asset-dir`` (default ``$SLAP_BENCH_ASSET_DIR`` or the shipped directory) picks where it goes; the task
reads the shipped registry plus ``$SLAP_BENCH_ASSET_DIR``'s.
"""

from __future__ import annotations

import argparse
import contextlib
import fcntl
import hashlib
import io
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Iterator, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

__all__ = [
    "AssetError",
    "CoacdParams",
    "MeshAsset",
    "SHIPPED_DIR",
    "add_mesh",
    "asset_dirs",
    "available",
    "cache_key",
    "get_mesh",
    "load_source_mesh",
    "normalize",
    "register_mesh",
]

SHIPPED_DIR = Path(__file__).resolve().parents[1] / "assets" / "cleanup_table"
ENV_VAR = "SLAP_BENCH_ASSET_DIR"
REGISTRY_VERSION = 1
SUPPORTED_SUFFIXES = (".glb", ".gltf", ".obj", ".stl", ".ply", ".off")
DEFAULT_SIZE = (
    0.065  # m: largest extent of a normalized toy (its narrow axis stays well inside the 8 cm grasp)
)
WELD_DIST = 5e-4  # m: coacd hull vertices closer than this are merged
MIN_PART_VOLUME = 1e-10  # m^3: smaller convex parts are dropped
MIN_EXTENT = 1e-4  # relative to the largest extent: flatter than this is a degenerate (planar) mesh
MAX_SOURCE_FACES = 200_000
NAME_RE = re.compile(r"^[a-z][a-z0-9_]{0,31}$")
KINDS = ("toy", "wiper")


class AssetError(ValueError):
    """A mesh file or registry request that cannot be honoured (the message says why)."""


@dataclass(frozen=True)
class CoacdParams:
    """The coacd settings that go into every cache key (defaults: what the shipped toys use)."""

    threshold: float = 0.05
    max_convex_hull: int = 8
    preprocess_mode: str = "on"  # toys are unions of overlapping primitives: make them manifold first
    preprocess_resolution: int = 30
    resolution: int = 1000
    mcts_iterations: int = 100
    max_ch_vertex: int = 24  # low-poly parts (<= 44 faces each): small files, fast PhysX cooking
    seed: int = 0


@dataclass(frozen=True)
class MeshAsset:
    """A registered mesh: files and the metadata the task needs (no mesh is loaded to build this)."""

    name: str
    kind: str
    key: str
    directory: Path
    extents: tuple[float, float, float]
    volume: float  # m^3, sum of the convex parts (sets the density for a given mass)
    num_parts: int

    @property
    def visual_path(self) -> Path:
        return self.directory / "visual.glb"

    @property
    def collision_path(self) -> Path:
        return self.directory / "collision.ply"

    def collision_points(self) -> np.ndarray:
        """(V, 3) vertices of all convex parts in the object frame (for bottom heights and footprints)."""
        mesh = trimesh.load(self.collision_path, force="mesh", process=False)
        return np.asarray(mesh.vertices, dtype=np.float64)


# ---- hashing, loading, normalizing ---------------------------------------------------------------------
def cache_key(source_sha256: str, params: CoacdParams, size: float | None) -> str:
    payload = json.dumps({"source": source_sha256, "coacd": asdict(params), "size": size}, sort_keys=True)
    return hashlib.sha256(payload.encode()).hexdigest()[:20]


def load_source_mesh(path: str | Path) -> tuple[trimesh.Trimesh, str]:
    """The mesh in ``path`` (scenes flattened) and the sha256 of the file; AssetError when unusable."""
    path = Path(path)
    if not path.is_file():
        raise AssetError(f"mesh file not found: {path}")
    suffix = path.suffix.lower()
    if suffix not in SUPPORTED_SUFFIXES:
        raise AssetError(
            f"unsupported mesh format {suffix!r} ({path}); supported: {', '.join(SUPPORTED_SUFFIXES)}"
        )
    data = path.read_bytes()
    try:
        loaded = trimesh.load(io.BytesIO(data), file_type=suffix[1:], force="mesh", process=True)
    except Exception as exc:  # trimesh raises many types on corrupt input
        raise AssetError(f"could not read {path} as {suffix[1:]}: {type(exc).__name__}: {exc}") from None
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise AssetError(f"{path} contains no triangles")
    check_mesh(loaded, str(path))
    return loaded, hashlib.sha256(data).hexdigest()


def check_mesh(mesh: trimesh.Trimesh, label: str) -> None:
    if len(mesh.faces) > MAX_SOURCE_FACES:
        raise AssetError(
            f"{label} has {len(mesh.faces)} faces; at most {MAX_SOURCE_FACES} (decimate it first)"
        )
    if not np.isfinite(mesh.vertices).all():
        raise AssetError(f"{label} has non-finite vertex coordinates")
    extents = mesh.extents
    if extents.max() <= 0 or extents.min() < MIN_EXTENT * extents.max():
        raise AssetError(f"{label} is degenerate (flat or a point): bounding-box extents {extents.tolist()}")
    if mesh.convex_hull.volume <= (MIN_EXTENT * extents.max()) ** 3:
        raise AssetError(f"{label} is degenerate: it encloses no volume")


def normalize(mesh: trimesh.Trimesh, size: float) -> trimesh.Trimesh:
    """A copy with its bounding box centred at the origin and its largest extent ``size`` metres."""
    out = mesh.copy()
    out.apply_translation(-out.bounds.mean(axis=0))
    out.apply_scale(size / float(out.extents.max()))
    return out


def convexify(mesh: trimesh.Trimesh, params: CoacdParams) -> list[trimesh.Trimesh]:
    """coacd's convex parts of ``mesh`` (deterministic for a fixed seed)."""
    import coacd  # imported lazily: loading assets never needs it

    coacd.set_log_level("error")
    parts = coacd.run_coacd(
        coacd.Mesh(np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)),
        threshold=params.threshold,
        max_convex_hull=params.max_convex_hull,
        preprocess_mode=params.preprocess_mode,
        preprocess_resolution=params.preprocess_resolution,
        resolution=params.resolution,
        mcts_iterations=params.mcts_iterations,
        decimate=True,
        max_ch_vertex=params.max_ch_vertex,
        seed=params.seed,
    )
    hulls = [_weld_hull(np.asarray(v, dtype=np.float64)) for v, _ in parts]
    hulls = [h for h in hulls if h is not None]
    if not hulls:
        raise AssetError("coacd returned no convex part with volume")
    return hulls


def _weld_hull(points: np.ndarray) -> trimesh.Trimesh | None:
    """Convex hull of ``points`` after merging vertices closer than ``WELD_DIST`` (PhysX's convex cooking
    crashes on some hulls with near-duplicate vertices; measured on a coacd part of the car toy)."""
    kept: list[np.ndarray] = []
    for p in points:
        if all(np.linalg.norm(p - q) >= WELD_DIST for q in kept):
            kept.append(p)
    if len(kept) < 4:
        return None
    try:
        hull = trimesh.Trimesh(np.array(kept)).convex_hull
    except Exception:  # qhull: coplanar points
        return None
    return hull if hull.volume > MIN_PART_VOLUME else None


def check_cooks(collision_path: Path) -> None:
    """Load the convex parts with SAPIEN in a child process (a bad hull segfaults PhysX, which must not
    take the caller down); AssetError if that fails or yields no part."""
    code = (
        "import sys, sapien; m = sapien.physx.PhysxMaterial(0.5, 0.5, 0.0); "
        "print(len(sapien.physx.PhysxCollisionShapeConvexMesh.load_multiple(sys.argv[1], [1, 1, 1], m)))"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code, str(collision_path)], capture_output=True, text=True, timeout=120
    )
    lines = proc.stdout.strip().splitlines()
    if proc.returncode != 0 or not lines or not lines[-1].isdigit() or int(lines[-1]) == 0:
        raise AssetError(
            f"PhysX could not load the convex parts {collision_path} (exit code {proc.returncode})"
        )


# ---- atomic files ----------------------------------------------------------------------------------------
def _atomic_write(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)  # mkstemp creates 0600
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


@contextlib.contextmanager
def _locked(directory: Path) -> Iterator[None]:
    """An exclusive lock on the registry of ``directory`` (concurrent add-mesh calls serialize)."""
    directory.mkdir(parents=True, exist_ok=True)
    with open(directory / ".registry.lock", "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def _read_registry(directory: Path) -> dict[str, Any]:
    path = directory / "registry.json"
    if not path.exists():
        return {"version": REGISTRY_VERSION, "meshes": {}}
    try:
        reg = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise AssetError(f"corrupt registry {path}: {exc}") from None
    if reg.get("version") != REGISTRY_VERSION or not isinstance(reg.get("meshes"), dict):
        raise AssetError(f"registry {path} has an unknown format (version {reg.get('version')!r})")
    return reg


def _write_cache_entry(
    directory: Path, key: str, visual: trimesh.Trimesh, hulls: list[trimesh.Trimesh], meta: dict[str, Any]
) -> Path:
    """Write ``cache/<key>/`` atomically: built in a temp dir, then renamed into place."""
    final = directory / "cache" / key
    if final.is_dir():
        return final
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{key}.", dir=final.parent))
    try:
        (tmp / "visual.glb").write_bytes(visual.export(file_type="glb"))
        # separate vertex sets per part, so that the PLY's connected components are the parts; ASCII
        # because SAPIEN's loader crashed on one binary PLY of the car toy that loads fine as ASCII
        collision = trimesh.util.concatenate(hulls).export(file_type="ply", encoding="ascii")
        (tmp / "collision.ply").write_bytes(collision if isinstance(collision, bytes) else collision.encode())
        (tmp / "meta.json").write_text(json.dumps(meta, indent=1, sort_keys=True) + "\n")
        check_cooks(tmp / "collision.ply")
        os.chmod(tmp, 0o755)  # mkdtemp creates 0700
        try:
            os.rename(tmp, final)
        except OSError:  # someone else finished the same key first: theirs is identical
            if not final.is_dir():
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return final


def register_mesh(
    mesh: trimesh.Trimesh,
    name: str,
    kind: str,
    source: str,
    source_sha256: str,
    directory: Path,
    params: CoacdParams = CoacdParams(),
    size: float | None = DEFAULT_SIZE,
    force: bool = False,
) -> tuple[MeshAsset, bool]:
    """Normalize (unless ``size`` is None), decompose (unless cached) and register ``mesh`` as ``name``.

    Returns the asset and whether coacd ran. A name already registered for other content raises unless
    ``force``; the same content under the same name is a no-op."""
    if not NAME_RE.match(name):
        raise AssetError(
            f"invalid mesh name {name!r}: lowercase letters, digits and '_', starting with a letter"
        )
    if kind not in KINDS:
        raise AssetError(f"invalid kind {kind!r}; valid kinds: {list(KINDS)}")
    key = cache_key(source_sha256, params, size)
    with _locked(directory):
        reg = _read_registry(directory)
        old = reg["meshes"].get(name)
        if old is not None and old["key"] != key and not force:
            raise AssetError(
                f"mesh name {name!r} is already registered in {directory} for other content "
                f"(source {old.get('source')!r}); choose another --name or pass --force"
            )
        clash = [
            d
            for d in asset_dirs()
            if d.resolve() != directory.resolve() and name in _read_registry(d)["meshes"]
        ]
        if clash:
            raise AssetError(f"mesh name {name!r} is already registered in {clash[0]}; choose another --name")
        ran = not (directory / "cache" / key).is_dir()
        if ran:
            visual = normalize(mesh, size) if size is not None else mesh.copy()
            hulls = convexify(visual, params)
            meta = {
                "key": key,
                "source_sha256": source_sha256,
                "size": size,
                "coacd": asdict(params),
                "extents": [float(e) for e in trimesh.util.concatenate(hulls).extents],
                "volume": float(sum(h.volume for h in hulls)),
                "num_parts": len(hulls),
                "visual_faces": len(visual.faces),
                "collision_faces": int(sum(len(h.faces) for h in hulls)),
            }
            _write_cache_entry(directory, key, visual, hulls, meta)
        reg["meshes"][name] = {"kind": kind, "key": key, "source": source}
        _atomic_write(
            directory / "registry.json", (json.dumps(reg, indent=1, sort_keys=True) + "\n").encode()
        )
    _ASSET_CACHE.clear()
    return _asset_from(directory, name, reg["meshes"][name]), ran


def add_mesh(
    path: str | Path,
    name: str,
    directory: Path | None = None,
    params: CoacdParams = CoacdParams(),
    size: float = DEFAULT_SIZE,
    force: bool = False,
) -> tuple[MeshAsset, bool]:
    """Add a user's mesh file as toy ``name`` (see the module docstring)."""
    if not (isinstance(size, (int, float)) and 0.01 <= size <= 0.07):
        raise AssetError(f"size must be in [0.01, 0.07] m (the gripper opens 8 cm), got {size!r}")
    mesh, sha = load_source_mesh(path)
    return register_mesh(
        mesh,
        name,
        "toy",
        f"file:{Path(path).name}",
        sha,
        directory or default_write_dir(),
        params,
        size,
        force,
    )


# ---- lookup ------------------------------------------------------------------------------------------
def default_write_dir() -> Path:
    return Path(os.environ[ENV_VAR]) if os.environ.get(ENV_VAR) else SHIPPED_DIR


def asset_dirs() -> list[Path]:
    """Registries the task reads: the shipped one, then ``$SLAP_BENCH_ASSET_DIR`` if set."""
    dirs = [SHIPPED_DIR]
    extra = os.environ.get(ENV_VAR)
    if extra and Path(extra).resolve() != SHIPPED_DIR.resolve():
        dirs.append(Path(extra))
    return dirs


_ASSET_CACHE: dict[str, MeshAsset] = {}


def _entries() -> dict[str, tuple[Path, dict[str, Any]]]:
    out: dict[str, tuple[Path, dict[str, Any]]] = {}
    for d in asset_dirs():
        for name, entry in _read_registry(d)["meshes"].items():
            out.setdefault(name, (d, entry))
    return out


def available(kind: str | None = "toy") -> list[str]:
    """Registered mesh names (of ``kind``; None: all), sorted."""
    return sorted(n for n, (_, e) in _entries().items() if kind is None or e["kind"] == kind)


def get_mesh(name: str) -> MeshAsset:
    if name in _ASSET_CACHE:
        return _ASSET_CACHE[name]
    entries = _entries()
    if name not in entries:
        raise AssetError(f"unknown mesh {name!r}; registered meshes: {sorted(entries)}")
    directory, entry = entries[name]
    asset = _asset_from(directory, name, entry)
    _ASSET_CACHE[name] = asset
    return asset


def _asset_from(directory: Path, name: str, entry: dict[str, Any]) -> MeshAsset:
    folder = directory / "cache" / entry["key"]
    try:
        meta = json.loads((folder / "meta.json").read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise AssetError(f"mesh {name!r}: cache entry {folder} is missing or corrupt ({exc})") from None
    for f in ("visual.glb", "collision.ply"):
        if not (folder / f).is_file():
            raise AssetError(f"mesh {name!r}: {folder / f} is missing")
    return MeshAsset(
        name,
        entry["kind"],
        entry["key"],
        folder,
        tuple(meta["extents"]),
        float(meta["volume"]),
        int(meta["num_parts"]),
    )


# ---- CLI ---------------------------------------------------------------------------------------------
def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m slap_bench.assets", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    add = sub.add_parser("add-mesh", help="normalize, convexify (coacd), cache and register a mesh as a toy")
    add.add_argument("path")
    add.add_argument("--name", required=True)
    add.add_argument("--asset-dir", type=Path, default=None, help=f"default: ${ENV_VAR} or {SHIPPED_DIR}")
    add.add_argument("--size", type=float, default=DEFAULT_SIZE, help="largest extent after scaling (m)")
    add.add_argument("--force", action="store_true", help="re-register a name that holds other content")
    defaults = CoacdParams()
    add.add_argument("--threshold", type=float, default=defaults.threshold)
    add.add_argument("--max-hulls", type=int, default=defaults.max_convex_hull)
    add.add_argument("--resolution", type=int, default=defaults.resolution)
    add.add_argument("--mcts-iterations", type=int, default=defaults.mcts_iterations)
    sub.add_parser("list", help="registered meshes")
    args = parser.parse_args(argv)
    try:
        if args.command == "list":
            for name in available(None):
                m = get_mesh(name)
                print(
                    f"{name:16s} {m.kind:6s} parts={m.num_parts:2d} "
                    f"extents={[round(e, 3) for e in m.extents]} "
                    f"{m.directory}"
                )
            return 0
        params = CoacdParams(
            threshold=args.threshold,
            max_convex_hull=args.max_hulls,
            resolution=args.resolution,
            mcts_iterations=args.mcts_iterations,
        )
        asset, ran = add_mesh(args.path, args.name, args.asset_dir, params, args.size, args.force)
    except AssetError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    how = "decomposed with coacd" if ran else "reused the cached decomposition"
    print(
        f"registered {asset.name!r}: {asset.num_parts} convex parts, extents "
        f"{[round(e, 4) for e in asset.extents]} m ({how}; {asset.directory})"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
