"""Make docs/images/melt_roof.png and docs/images/melt_day.gif: a house with a gable roof and a
garden wall after a sunny February day at Davos (46.8° N), snow in the morning, then sun.

The south roof faces the low sun and goes bare; the north roof keeps its snow; the wall's and
the house's shadows keep theirs while the open ground thins. The sun is placed by date
(weather.py), the melt is Pellicciotti et al.'s enhanced temperature index (melt.py).

Run from the repository root:  .venv/bin/python docs/melt_figure.py
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import trimesh
from PIL import Image, ImageDraw

from snowcover import Camera, Mesh, Renderer, Scene, SnowParams
from snowcover.geometry.refine import subdivide
from snowcover.snowfall.fall import Snowfall
from snowcover.snowfall.timeline import Timeline
from snowcover.video import animate

IMAGES = Path(__file__).parent / "images"
#: The house: walls (x, y, z) metres, the roof's pitch (degrees) and its overhang (metres);
#: the garden wall south-east of it, east-west: its length, height and its centre's x and z.
WALLS_M, PITCH_DEG, OVERHANG_M = (8.0, 3.0, 6.0), 35.0, 0.5
GARDEN_WALL_M = (8.0, 2.0, 7.5, 7.0)
GROUND_HALF_M, GROUND_EDGE_M, ROOF_EDGE_M = 15.0, 0.4, 0.3
PLACE = {"date": "2026-02-20", "latitude_deg": 46.8, "longitude_deg": 9.8}
#: Hours after 07:00 local solar time: air °C, global radiation W/m².
DAY = [(0.0, -4.0, 0.0), (1.0, -3.0, 60.0), (5.0, 5.0, 620.0), (9.0, 3.0, 220.0), (10.5, 0.0, 0.0)]
TIMELINE = {
    "duration_h": 10.5, "cover_h": 0.5, "step_h": 0.1,
    "snowfall": {"keys": [{"t_h": 0.0, "rate_m_per_h": 0.05}, {"t_h": 1.0, "rate_m_per_h": 0.05},
                          {"t_h": 1.05, "rate_m_per_h": 0.0}]},
    "weather": {"keys": [{"t_h": t, "air_c": air, "shortwave_w_m2": g, "time": f"{7 + int(t):02d}:{int(t % 1 * 60):02d}",
                          **PLACE} for t, air, g in DAY]},
    "melt": {"model": "etim"},
}


def quad(corners, name, color):
    return Mesh(np.asarray(corners, float), np.array([[0, 2, 1], [0, 3, 2]]), colors=color, name=name)


def scene() -> Scene:
    """Ground, the house's walls, its two roof planes (ridge east-west) and the garden wall."""
    wx, wy, wz = WALLS_M
    half = wz / 2 + OVERHANG_M
    ridge = wy + (wz / 2) * math.tan(math.radians(PITCH_DEG))
    eave = ridge - half * math.tan(math.radians(PITCH_DEG))
    x = wx / 2 + OVERHANG_M
    roof = (0.45, 0.2, 0.15, 1.0)
    south = quad([[-x, ridge, 0], [x, ridge, 0], [x, eave, half], [-x, eave, half]], "roof_south", roof)
    north = quad([[x, ridge, 0], [-x, ridge, 0], [-x, eave, -half], [x, eave, -half]], "roof_north", roof)
    g = GROUND_HALF_M
    ground = quad([[-g, 0, -g], [g, 0, -g], [g, 0, g], [-g, 0, g]], "ground", (0.33, 0.4, 0.26, 1.0))
    walls = trimesh.creation.box(extents=(wx, wy, wz))
    walls.apply_translation([0, wy / 2, 0])
    gable = trimesh.Trimesh([[-wx / 2, wy, wz / 2], [-wx / 2, wy, -wz / 2], [-wx / 2, ridge, 0],
                             [wx / 2, wy, wz / 2], [wx / 2, wy, -wz / 2], [wx / 2, ridge, 0]],
                            [[0, 2, 1], [3, 4, 5]])
    length, height, wall_x, wall_z = GARDEN_WALL_M
    wall = trimesh.creation.box(extents=(length, height, 0.3))
    wall.apply_translation([wall_x, height / 2, wall_z])
    light = (0.82, 0.78, 0.7, 1.0)
    meshes = [subdivide(Scene([ground]), GROUND_EDGE_M).meshes[0],
              Mesh(walls.vertices, walls.faces, colors=light, name="walls"),
              Mesh(gable.vertices, gable.faces, colors=light, name="gables", double_sided=True),
              *subdivide(Scene([south, north]), ROOF_EDGE_M).meshes,
              subdivide(Scene([Mesh(wall.vertices, wall.faces, colors=(0.5, 0.48, 0.45, 1.0), name="garden_wall")]),
                        0.5).meshes[0]]
    return Scene(meshes, source="<gable house>")


def main():
    s = scene()
    timeline = Timeline.from_dict(TIMELINE)
    params = SnowParams()
    r = Renderer((480, 320))
    fall = Snowfall(s, timeline, params)
    fall.run(r.engine, timeline.duration_h)
    panels = []
    # (Camera.orbit's azimuth is the eye's, from +z, the south, towards +x, the east)
    for azimuth, label in ((-35.0, "from the south-west"), (150.0, "from the north-east")):
        im = Image.fromarray(r.image(s, Camera.orbit(s, azimuth=azimuth, elevation=32), params, instant=fall.instant()))
        ImageDraw.Draw(im).text((10, 8), f"17:30, {label}", fill=(20, 20, 30))
        panels.append(np.asarray(im))
    IMAGES.mkdir(exist_ok=True)
    Image.fromarray(np.hstack(panels)).save(IMAGES / "melt_roof.png")
    r.resize((320, 220))
    animate(s, IMAGES / "melt_day.gif", r, params, timeline, frames=22, fps=6,
            orbit={"azimuth": -35.0, "elevation": 32.0})  # from the south-west: the south roof goes bare
    depth = [float(d.mean()) for d in fall.depth()]
    print("mean depth left, m: " + ", ".join(f"{m.name} {d:.3f}" for m, d in zip(s.meshes, depth)))
    r.release()


if __name__ == "__main__":
    main()
