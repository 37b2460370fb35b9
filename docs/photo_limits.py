"""What a single view costs: the photo path against the mesh path on whole scenes.

Run from the repository root:  .venv/bin/python docs/photo_limits.py
For the demo scene and the arcade scene (snowcover.demo), from four cameras around each:
the mesh path draws the scene with a PhotoCamera (its depth along the axis is the RGB-D
photo's depth, its plain picture the photo); the photo path makes a Shot of that RGB-D,
with the true up, and draws it. Printed: on the pixels both see whose normal is within 45°
of up, the share where snow/no snow (coverage >= 0.5) agrees, and the share the photo
path snows where the mesh path does not (what the camera did not see blocks no sky).
Displacement is off and the noise too, so the two paths compare the occlusion alone.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

from snowcover import SnowParams
from snowcover.demo import arcade_scene, demo_scene
from snowcover.renderer import Renderer

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from helpers import mesh_and_photo_paths  # noqa: E402  (the tests' own two-path drawing)

SIZE = (480, 320)
FOCAL_PX = 380.0
#: Cameras: azimuths around the scene (degrees), at this elevation and distance (radii).
AZIMUTHS_DEG, ELEVATION_DEG, DISTANCE_RADII = (20, 110, 200, 290), 30.0, 1.5
UP_FACING_COS = math.cos(math.radians(45.0))
QUIET = dict(displacement="off", inclination_noise=0.0, exposure_noise=0.0, diffuse_distortion=0.0,
             specular_distortion=0.0)


def poses(scene):
    """(4, 4) camera-to-world matrices, OpenCV axes, looking at the scene's centre."""
    out = []
    for az in AZIMUTHS_DEG:
        a, e = math.radians(az), math.radians(ELEVATION_DEG)
        eye = scene.center + DISTANCE_RADII * scene.radius * np.array(
            [math.cos(e) * math.sin(a), math.sin(e), math.cos(e) * math.cos(a)])
        z = scene.center - eye
        z /= np.linalg.norm(z)
        x = np.cross(z, (0.0, 1.0, 0.0))
        x /= np.linalg.norm(x)
        m = np.eye(4)
        m[:3, :3], m[:3, 3] = np.stack([x, np.cross(z, x), z], axis=1), eye
        out.append(m)
    return out


def compare(renderer, scene, pose, params):
    w, h = SIZE
    K = np.array([[FOCAL_PX, 0.0, (w - 1) / 2], [0.0, FOCAL_PX, (h - 1) / 2], [0.0, 0.0, 1.0]])
    truth, got = mesh_and_photo_paths(renderer, scene, pose, K, SIZE, params)
    seen = truth.mask & got.mask & (truth.normal[..., 1] > UP_FACING_COS)
    a, b = truth.snow[seen] >= 0.5, got.snow[seen] >= 0.5
    return float(np.mean(a == b)), float(np.mean(b & ~a)), int(seen.sum())


def main() -> None:
    params = SnowParams(**QUIET)
    with Renderer(SIZE) as r:
        for name, scene in (("demo", demo_scene()), ("arcade", arcade_scene())):
            for az, pose in zip(AZIMUTHS_DEG, poses(scene)):
                agree, extra, n = compare(r, scene, pose, params)
                print(f"{name:7s} azimuth {az:3d}°: agree {agree:6.1%}, snow where the mesh has none "
                      f"{extra:5.1%} of {n:,} up-facing pixels")


if __name__ == "__main__":
    main()
