"""Big scenes: peak memory for a 2M-triangle scene at 900², and a 10 km scene's occlusion map.

Run from the repository root:  .venv/bin/python docs/big_scene.py
Prints the figures that docs/big_scenes.md quotes. Not a test: it measures.
"""

from __future__ import annotations

import resource
import time

import numpy as np

from snowcover import Camera, Mesh, Renderer, Scene, SnowParams

SIDE_CELLS_2M = 1000          # 1000 x 1000 cells x 2 triangles = 2,000,000 triangles
TERRAIN_SIZE_M = 1000.0
KM10_M = 10_000.0
HOUSE_SIZE_M = 20.0


def grid(size_m: float, cells: int, height) -> Mesh:
    """A square heightfield of cells x cells quads, centred on the origin."""
    t = np.linspace(-size_m / 2, size_m / 2, cells + 1)
    x, z = np.meshgrid(t, t)
    y = height(x, z)
    pos = np.stack([x, y, z], -1).reshape(-1, 3)
    i = np.arange(cells)
    a = (i[:, None] * (cells + 1) + i[None, :]).ravel()
    b, c, d = a + 1, a + cells + 1, a + cells + 2
    faces = np.concatenate([np.stack([a, c, b], 1), np.stack([b, c, d], 1)])
    return Mesh(pos, faces, colors=(0.35, 0.45, 0.25, 1.0), name="terrain")


def box(center, size) -> Mesh:
    import trimesh

    b = trimesh.creation.box(size)
    b.apply_translation(center)
    b.unmerge_vertices()
    return Mesh(b.vertices, b.faces, colors=(0.6, 0.3, 0.2, 1.0), name="house")


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def two_million():
    hills = lambda x, z: 20.0 * np.sin(x / 70.0) * np.cos(z / 90.0)
    t0 = time.perf_counter()
    scene = Scene([grid(TERRAIN_SIZE_M, SIDE_CELLS_2M, hills)])
    made = time.perf_counter() - t0
    r = Renderer((900, 900))
    t0 = time.perf_counter()
    frame = r.render(scene, Camera.orbit(scene, aspect=1.0), SnowParams())
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    r.render(scene, Camera.orbit(scene, azimuth=60, aspect=1.0), SnowParams())
    again = time.perf_counter() - t0
    print(f"2M triangles at 900x900: scene built in {made:.1f} s, first frame (upload, sky map, "
          f"vertex snow, read-back of every AOV) {first:.2f} s, next frame {again:.2f} s, "
          f"peak RSS {peak_rss_mb():.0f} MB, snow on {np.mean(frame.snow[frame.mask] > 0.5):.0%} of pixels")


def ten_km():
    flat = lambda x, z: 0.0 * x
    houses = [box((x, HOUSE_SIZE_M / 2, z), (HOUSE_SIZE_M, HOUSE_SIZE_M, HOUSE_SIZE_M))
              for x in (-3000.0, 0.0, 3000.0) for z in (-3000.0, 0.0, 3000.0)]
    roof = box((0.0, HOUSE_SIZE_M * 1.5, 0.0), (HOUSE_SIZE_M * 2, 1.0, HOUSE_SIZE_M * 2))  # overhang
    scene = Scene([grid(KM10_M, 200, flat), *houses, roof])
    for size in (2048, 8192):
        r = Renderer((400, 400))
        params = SnowParams(map_size=size, ring_radius=5.0, displacement="off")
        cam = Camera((60.0, 8.0, 60.0), (0.0, 0.0, 0.0), fov=60.0, near=1.0, far=500.0)
        f = r.render(scene, cam, params)
        ground = f.mask & (f.position[..., 1] < 1.0)
        xz = np.abs(f.position[..., [0, 2]]).max(axis=-1)
        under = ground & (xz > HOUSE_SIZE_M / 2 + 1.0) & (xz < HOUSE_SIZE_M - 7.0)  # under the overhang
        open_ = ground & (xz > HOUSE_SIZE_M + 8.0)
        texel = max(r.engine.sky_map(scene, params).view.extent) / size
        print(f"10 km scene, map {size}²: texel {texel:.2f} m; ground under a 40 m roof: "
              f"{np.mean(f.exposure[under] == 0):.1%} bare; open ground: "
              f"{np.mean(f.exposure[open_] == 1):.1%} fully exposed")
        r.release()


if __name__ == "__main__":
    ten_km()
    import sys
    if "--skip-2m" not in sys.argv:
        two_million()
