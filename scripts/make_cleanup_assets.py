"""Generate the shipped Cleanup Table meshes (toys and the wiper) and convexify them with coacd.

    python scripts/make_cleanup_assets.py            # writes assets/cleanup_table/ (about 2 minutes)

The toys are unions of low-poly primitives (nothing is downloaded; the SLAP reference fetches Objaverse
meshes at env construction), irregular enough that one convex hull would be wrong (the duck's neck, the
dinosaur's legs and tail). Local frame of every toy: +x is its "front", y is the axis the gripper closes
along by default (at most 5 cm after scaling), z up; ``slap_bench.assets`` centres the bounding box and
scales the largest extent to 6.5 cm. The wiper is kept at its metric size, with its origin at the grasp
point on the handle (1.5 cm below the handle's top). Every mesh is built deterministically, so its hash,
and therefore its cache key, is stable: rerunning only re-registers.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import sys

import numpy as np
import trimesh

from slap_bench.assets import SHIPPED_DIR, CoacdParams, register_mesh

# colours (RGBA 0-255) for the visual meshes
YELLOW, ORANGE, GREEN, DARK_GREEN, GREY, BLUE, RED, BROWN, BLACK = (
    (240, 200, 40, 255),
    (240, 120, 30, 255),
    (70, 170, 70, 255),
    (40, 110, 50, 255),
    (150, 150, 160, 255),
    (50, 90, 200, 255),
    (200, 50, 50, 255),
    (140, 90, 50, 255),
    (30, 30, 30, 255),
)


def _paint(mesh: trimesh.Trimesh, color: tuple[int, int, int, int]) -> trimesh.Trimesh:
    mesh.visual.face_colors = np.tile(np.asarray(color, dtype=np.uint8), (len(mesh.faces), 1))
    return mesh


def ellipsoid(radii, center, color, subdivisions: int = 1) -> trimesh.Trimesh:
    m = trimesh.creation.icosphere(subdivisions=subdivisions)
    m.apply_scale(radii)
    m.apply_translation(center)
    return _paint(m, color)


def box(extents, center, color, yaw: float = 0.0) -> trimesh.Trimesh:
    m = trimesh.creation.box(extents=extents)
    if yaw:
        m.apply_transform(trimesh.transformations.rotation_matrix(yaw, (0, 0, 1)))
    m.apply_translation(center)
    return _paint(m, color)


def cylinder(radius, height, center, color, axis: str = "z", sections: int = 10) -> trimesh.Trimesh:
    m = trimesh.creation.cylinder(radius=radius, height=height, sections=sections)
    if axis != "z":
        m.apply_transform(
            trimesh.transformations.rotation_matrix(np.pi / 2, (1, 0, 0) if axis == "y" else (0, 1, 0))
        )
    m.apply_translation(center)
    return _paint(m, color)


def cone(radius, height, center, color, direction=(0, 0, 1), sections: int = 10) -> trimesh.Trimesh:
    m = trimesh.creation.cone(radius=radius, height=height, sections=sections)
    m.apply_transform(trimesh.geometry.align_vectors((0, 0, 1), direction))
    m.apply_translation(center)
    return _paint(m, color)


def duck() -> trimesh.Trimesh:
    return trimesh.util.concatenate(
        [
            box((0.05, 0.03, 0.008), (0.0, 0.0, 0.004), ORANGE),  # flat base (a bath duck's)
            ellipsoid((0.032, 0.021, 0.017), (0.0, 0.0, 0.02), YELLOW),
            ellipsoid((0.014, 0.013, 0.014), (0.02, 0.0, 0.045), YELLOW),
            cylinder(0.008, 0.02, (0.016, 0.0, 0.033), YELLOW),  # neck
            box((0.016, 0.01, 0.005), (0.038, 0.0, 0.043), ORANGE),  # beak
            cone(0.008, 0.016, (-0.03, 0.0, 0.028), YELLOW, direction=(-1, 0, 0.6)),  # tail
        ]
    )


def dinosaur() -> trimesh.Trimesh:
    legs = [
        box((0.01, 0.008, 0.02), (x, y, 0.01), DARK_GREEN) for x in (-0.016, 0.016) for y in (-0.009, 0.009)
    ]
    return trimesh.util.concatenate(
        [
            *legs,
            ellipsoid((0.03, 0.017, 0.016), (0.0, 0.0, 0.03), GREEN),
            cylinder(0.007, 0.03, (0.03, 0.0, 0.045), GREEN, axis="x"),
            ellipsoid((0.014, 0.009, 0.009), (0.045, 0.0, 0.06), GREEN),  # head
            cone(0.012, 0.045, (-0.026, 0.0, 0.03), GREEN, direction=(-1, 0, -0.15)),  # tail
            box((0.03, 0.004, 0.01), (0.0, 0.0, 0.048), DARK_GREEN),  # back plates
        ]
    )


def robot_toy() -> trimesh.Trimesh:
    return trimesh.util.concatenate(
        [
            box((0.014, 0.02, 0.022), (0.0, -0.011, 0.011), GREY),  # legs
            box((0.014, 0.02, 0.022), (0.0, 0.011, 0.011), GREY),
            box((0.026, 0.046, 0.032), (0.0, 0.0, 0.038), BLUE),  # torso
            box((0.008, 0.008, 0.026), (0.0, -0.028, 0.036), GREY),  # arms
            box((0.008, 0.008, 0.026), (0.0, 0.028, 0.036), GREY),
            box((0.022, 0.026, 0.02), (0.0, 0.0, 0.064), BLUE),  # head
            cylinder(0.002, 0.012, (0.0, 0.0, 0.08), RED),  # antenna
            box((0.004, 0.014, 0.005), (0.012, 0.0, 0.066), BLACK),  # visor
        ]
    )


def car() -> trimesh.Trimesh:  # spare (generalization split)
    wheels = [
        cylinder(0.008, 0.006, (x, y, 0.008), BLACK, axis="y")
        for x in (-0.018, 0.018)
        for y in (-0.015, 0.015)
    ]
    return trimesh.util.concatenate(
        [
            *wheels,
            box((0.06, 0.026, 0.014), (0.0, 0.0, 0.014), RED),
            box((0.03, 0.022, 0.014), (-0.004, 0.0, 0.028), RED),
        ]
    )


def bear() -> trimesh.Trimesh:  # spare (generalization split)
    return trimesh.util.concatenate(
        [
            ellipsoid((0.018, 0.02, 0.02), (0.0, 0.0, 0.02), BROWN),
            ellipsoid((0.013, 0.014, 0.013), (0.0, 0.0, 0.05), BROWN),
            ellipsoid((0.005, 0.005, 0.005), (0.0, -0.011, 0.062), BROWN, subdivisions=0),
            ellipsoid((0.005, 0.005, 0.005), (0.0, 0.011, 0.062), BROWN, subdivisions=0),
            ellipsoid((0.005, 0.005, 0.004), (0.013, 0.0, 0.047), BLACK, subdivisions=0),  # snout
            ellipsoid((0.012, 0.007, 0.007), (0.012, -0.012, 0.007), BROWN, subdivisions=0),  # feet
            ellipsoid((0.012, 0.007, 0.007), (0.012, 0.012, 0.007), BROWN, subdivisions=0),
        ]
    )


def wiper() -> trimesh.Trimesh:
    """Blade 18 x 3 x 3 cm with a rubber lip, handle 2.2 x 2.2 x 7 cm; origin 1.5 cm below the handle's
    top."""
    return trimesh.util.concatenate(
        [
            box((0.18, 0.03, 0.024), (0.0, 0.0, -0.067), BLUE),
            box((0.18, 0.012, 0.006), (0.0, 0.0, -0.082), BLACK),
            box((0.022, 0.022, 0.07), (0.0, 0.0, -0.02), GREY),
        ]
    )


TOYS = {"duck": duck, "dinosaur": dinosaur, "robot_toy": robot_toy, "car": car, "bear": bear}


def _sha(mesh: trimesh.Trimesh) -> str:
    return hashlib.sha256(mesh.export(file_type="ply")).hexdigest()


def main() -> int:
    params = CoacdParams()
    for name, make in TOYS.items():
        mesh = make()
        asset, ran = register_mesh(
            mesh, name, "toy", f"builtin:{name}", _sha(mesh), SHIPPED_DIR, params, force=True
        )
        print(
            f"{name}: {asset.num_parts} parts, extents {np.round(asset.extents, 4).tolist()}, "
            f"coacd ran: {ran}"
        )
    mesh = wiper()
    asset, ran = register_mesh(
        mesh,
        "wiper",
        "wiper",
        "builtin:wiper",
        _sha(mesh),
        SHIPPED_DIR,
        CoacdParams(max_convex_hull=3),
        size=None,
        force=True,
    )
    print(f"wiper: {asset.num_parts} parts, extents {np.round(asset.extents, 4).tolist()}, coacd ran: {ran}")
    _drop_stale_cache()
    return 0


def _drop_stale_cache() -> None:
    """Remove cache entries no registered name uses any more (older versions of the shipped meshes)."""
    keys = {e["key"] for e in json.loads((SHIPPED_DIR / "registry.json").read_text())["meshes"].values()}
    for folder in (SHIPPED_DIR / "cache").iterdir():
        if folder.is_dir() and folder.name not in keys:
            shutil.rmtree(folder)
            print(f"removed stale cache entry {folder.name}")


if __name__ == "__main__":
    sys.exit(main())
