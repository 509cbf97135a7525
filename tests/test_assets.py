"""Mesh assets: the shipped toys load without coacd; ``add-mesh`` normalizes, decomposes, caches and
registers a user's mesh, and refuses missing, corrupt, degenerate and clashing input."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import sapien
import trimesh

from slap_bench import assets
from slap_bench.assets import SHIPPED_DIR, AssetError, CoacdParams, main

FAST = ["--max-hulls", "2", "--resolution", "300", "--mcts-iterations", "20"]
SHIPPED = ("bear", "car", "dinosaur", "duck", "robot_toy", "wiper")


@pytest.fixture()
def no_coacd(monkeypatch: pytest.MonkeyPatch) -> None:
    def boom(*args: object, **kwargs: object) -> None:
        raise AssertionError("coacd must not run here")

    monkeypatch.setattr(assets, "convexify", boom)


def _l_shape() -> trimesh.Trimesh:
    """A small non-convex mesh (an L of two boxes): one convex hull would fill its corner."""
    a = trimesh.creation.box((0.04, 0.01, 0.01))
    b = trimesh.creation.box((0.01, 0.01, 0.03))
    b.apply_translation((-0.015, 0.0, 0.02))
    return trimesh.util.concatenate([a, b])


# ---- shipped assets -------------------------------------------------------------------------------------
def test_shipped_meshes_load_without_coacd(no_coacd: None) -> None:
    assert set(SHIPPED) <= set(assets.available(None))
    assert {"duck", "dinosaur", "robot_toy"} <= set(assets.available("toy"))
    assert assets.available("wiper") == ["wiper"]
    material = sapien.physx.PhysxMaterial(0.5, 0.5, 0.0)
    for name in SHIPPED:
        mesh = assets.get_mesh(name)
        shapes = sapien.physx.PhysxCollisionShapeConvexMesh.load_multiple(
            str(mesh.collision_path), [1, 1, 1], material
        )
        assert len(shapes) == mesh.num_parts >= 2, name  # irregular: more than one convex part
        meta = json.loads((mesh.directory / "meta.json").read_text())
        assert meta["visual_faces"] <= 1000 and meta["collision_faces"] <= 8 * 44, name  # low-poly
        points = mesh.collision_points()
        assert np.allclose(points.max(0) - points.min(0), mesh.extents, atol=1e-6)
        if mesh.kind == "toy":  # normalized: largest extent ~6.5 cm, narrow enough for the open gripper
            assert 0.05 < max(mesh.extents) < 0.07 and min(mesh.extents[:2]) < 0.05, name
    total = sum(f.stat().st_size for f in SHIPPED_DIR.rglob("*") if f.is_file())
    assert total < 2_000_000


def test_env_builds_from_cached_parts(no_coacd: None) -> None:
    from slap_bench.tasks.cleanup_table.env import CleanupTableEnv

    env = CleanupTableEnv(num_envs=1, obs_mode="none", sim_backend="physx_cpu")
    for slot, name in zip(env.toy_slots, env.env0_toys, strict=True):
        assert len(slot._bodies[0].collision_shapes) == assets.get_mesh(name).num_parts
        assert abs(slot._bodies[0].mass - env.toy_mass) < 0.2 * env.toy_mass  # density from the parts' volume
    env.close()


def test_unknown_mesh_names_the_choices() -> None:
    with pytest.raises(AssetError, match=r"unknown mesh 'teapot'; registered meshes: \[.*'duck'"):
        assets.get_mesh("teapot")


# ---- add-mesh -------------------------------------------------------------------------------------------
def test_add_mesh_normalizes_decomposes_caches(
    tmp_path: Path, capsys: pytest.CaptureFixture, monkeypatch: pytest.MonkeyPatch
) -> None:
    src = tmp_path / "ell.stl"
    _l_shape().apply_scale(10.0).export(src)  # in decimetres: normalization must undo it
    out = tmp_path / "assets"
    assert main(["add-mesh", str(src), "--name", "ell", "--asset-dir", str(out), *FAST]) == 0
    assert "decomposed with coacd" in capsys.readouterr().out
    reg = json.loads((out / "registry.json").read_text())
    entry = reg["meshes"]["ell"]
    assert entry["kind"] == "toy" and entry["source"] == "file:ell.stl"
    folder = out / "cache" / entry["key"]
    assert {p.name for p in folder.iterdir()} == {"visual.glb", "collision.ply", "meta.json"}
    meta = json.loads((folder / "meta.json").read_text())
    assert abs(max(meta["extents"]) - assets.DEFAULT_SIZE) < 0.005 and meta["num_parts"] == 2
    visual = trimesh.load(folder / "visual.glb", force="mesh")
    assert np.allclose(visual.bounds.mean(axis=0), 0.0, atol=1e-6)  # bounding box centred at the origin
    # the same file again: the cached decomposition is reused (coacd would raise)
    monkeypatch.setattr(
        assets, "convexify", lambda *a, **k: (_ for _ in ()).throw(AssertionError("coacd ran"))
    )
    assert main(["add-mesh", str(src), "--name", "ell", "--asset-dir", str(out), *FAST]) == 0
    assert "reused the cached decomposition" in capsys.readouterr().out
    # ... also under a second name (the key is the mesh hash plus the parameters, not the name)
    assert main(["add-mesh", str(src), "--name", "ell_copy", "--asset-dir", str(out), *FAST]) == 0
    assert len([p for p in (out / "cache").iterdir() if not p.name.startswith(".")]) == 1
    # other parameters are another cache entry (coacd would have to run)
    with pytest.raises(AssertionError, match="coacd ran"):
        main(["add-mesh", str(src), "--name", "ell_fine", "--asset-dir", str(out), "--max-hulls", "3"])
    # the task sees it through $SLAP_BENCH_ASSET_DIR
    monkeypatch.setenv(assets.ENV_VAR, str(out))
    assets._ASSET_CACHE.clear()
    assert "ell" in assets.available("toy") and assets.get_mesh("ell").num_parts == 2
    assets._ASSET_CACHE.clear()


def test_add_mesh_never_overwrites_silently(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "assets"
    first, second = tmp_path / "a.obj", tmp_path / "b.obj"
    _l_shape().export(first)
    trimesh.creation.box((0.02, 0.03, 0.04)).export(second)
    assert main(["add-mesh", str(first), "--name", "thing", "--asset-dir", str(out), *FAST]) == 0
    before = (out / "registry.json").read_text()
    assert main(["add-mesh", str(second), "--name", "thing", "--asset-dir", str(out), *FAST]) == 2
    assert "already registered" in capsys.readouterr().err
    assert (out / "registry.json").read_text() == before
    assert (
        main(["add-mesh", str(first), "--name", "duck", "--asset-dir", str(out), *FAST]) == 2
    )  # a shipped name
    assert "already registered in" in capsys.readouterr().err
    assert main(["add-mesh", str(second), "--name", "thing", "--asset-dir", str(out), "--force", *FAST]) == 0
    assert json.loads((out / "registry.json").read_text())["meshes"]["thing"]["source"] == "file:b.obj"
    leftovers = [p.name for p in out.rglob(".*") if p.name != ".registry.lock"]
    assert leftovers == []  # atomic writes leave no temp files behind


@pytest.mark.parametrize(
    "name, content, match",
    [
        ("missing.obj", None, "mesh file not found"),
        ("garbage.glb", b"this is not a glTF file" * 10, "could not read"),
        ("garbage.stl", b"\x00\x01\x02 not an stl", "could not read|contains no triangles"),
        ("empty.obj", b"# nothing here\n", "could not read|contains no triangles"),
        ("flat.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 3\n", "degenerate"),
        ("model.fbx", b"fbx", "unsupported mesh format"),
    ],
)
def test_add_mesh_rejects_bad_files(
    tmp_path: Path, capsys: pytest.CaptureFixture, name: str, content: bytes | None, match: str
) -> None:
    path = tmp_path / name
    if content is not None:
        path.write_bytes(content)
    out = tmp_path / "assets"
    assert main(["add-mesh", str(path), "--name", "bad", "--asset-dir", str(out), *FAST]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and re.search(match, err), err
    assert not (out / "registry.json").exists()


def test_add_mesh_rejects_bad_names_and_sizes(tmp_path: Path) -> None:
    src = tmp_path / "ell.stl"
    _l_shape().export(src)
    with pytest.raises(AssetError, match="invalid mesh name 'Bad Name'"):
        assets.add_mesh(src, "Bad Name", tmp_path / "a", CoacdParams(max_convex_hull=2))
    with pytest.raises(AssetError, match=r"size must be in \[0.01, 0.07\]"):
        assets.add_mesh(src, "ok", tmp_path / "a", size=0.5)


def test_cli_exit_code_and_message() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "slap_bench.assets", "add-mesh", "/nonexistent/toy.glb", "--name", "toy"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2 and "mesh file not found: /nonexistent/toy.glb" in proc.stderr
