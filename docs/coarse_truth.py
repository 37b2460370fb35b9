"""Issue 34: what the products made per vertex say on coarse meshes, against rays to the sky.

Run from the repository root; the same with another checkout's code through PYTHONPATH:

    .venv/bin/python docs/coarse_truth.py > after.json     # (docs/coarse_truth.txt holds both)
    PYTHONPATH=/tmp/base34/src .venv/bin/python docs/coarse_truth.py > before.json

The scenes are snowcover.demo.coarse's (the courtyard with a floor of 12 triangles, the
carport over two triangles, the gable whose ridge both slopes share, the boxes of eight
vertices). For each floor, points every FLOOR_STEP_M are judged by rays to the sky
(snow.truth.reference_exposure, the fall cone, 64 rays): sheltered where no ray gets
through (f_e <= 0.05), open where all do (>= 0.95). Then, at those points:

- export: the exported mesh's per-vertex snow (snowy_meshes), interpolated where a
  vertical ray meets the snowy floor, counted snowy above 0.5;
- lidar: the returns of a sweep from inside the scene that land on the floor, counted snowy
  when labelled 111 (accumulated snow);
- picture: the render's per-pixel snow seen from above at those points, for comparison.

The gable is snowed 4 h, then melted by a sunny afternoon from the south: the south slope
is bare; the figure is how far the exported south slope still stands above the roof (mm).
The boxes: their tops' exported depth over the open ground's.
"""

from __future__ import annotations

import json
import sys

import numpy as np

FLOOR_STEP_M = 0.25
RAYS = 64
SHELTERED, OPEN = 0.05, 0.95
SENSOR = {"atrium": (0.0, 1.8, 0.0), "carport": (0.0, 1.8, 6.0)}


def _floor_points(mesh, step):
    """(k, 3) points every ``step`` over the floor mesh's xz bounds, at its height."""
    lo, hi = mesh.bounds
    xs = np.arange(lo[0] + step / 2, hi[0], step)
    zs = np.arange(lo[2] + step / 2, hi[2], step)
    x, z = np.meshgrid(xs, zs, indexing="ij")
    return np.stack([x.ravel(), np.full(x.size, lo[1]), z.ravel()], axis=1)


def _down_hits(positions, faces, values, points):
    """``values`` (per vertex) interpolated where vertical rays down through ``points`` meet
    the triangles (positions, faces); NaN where none does."""
    import trimesh
    from trimesh.ray.ray_pyembree import RayMeshIntersector

    tm = trimesh.Trimesh(positions, faces, process=False)
    origins = points + np.array([0.0, 50.0, 0.0])
    dirs = np.tile([0.0, -1.0, 0.0], (len(points), 1))
    tri, ray, loc = RayMeshIntersector(tm).intersects_id(origins, dirs, multiple_hits=False, return_locations=True)
    out = np.full(len(points), np.nan)
    bary = trimesh.triangles.points_to_barycentric(tm.triangles[tri], loc)
    out[ray] = np.einsum("ij,ij->i", bary, np.asarray(values, np.float64)[faces[tri]])
    return out


def floor_figures(name, scene, params, floor_index=0):
    from snowcover import Camera, Engine, Renderer
    from snowcover.export import snowy_meshes
    from snowcover.lidar import SENSORS, Target, sensor_pose, sweep
    from snowcover.snow.truth import reference_exposure

    floor = scene.meshes[floor_index]
    points = _floor_points(floor, FLOOR_STEP_M)
    truth = reference_exposure(scene, points, np.tile([0.0, 1.0, 0.0], (len(points), 1)), params.direction,
                               params.fall_spread_deg, RAYS)
    sheltered, open_ = truth <= SHELTERED, truth >= OPEN
    out = {"floor_points": int(len(points)), "sheltered": int(sheltered.sum()), "open": int(open_.sum())}
    with Engine() as engine:
        meshes = snowy_meshes(engine, scene, params)
        m = meshes[floor_index]
        snow = _down_hits(m.positions, m.faces, m.snow, points)
        out["export_triangles"] = int(len(m.faces))
        out["export_sheltered_snowy"] = float(np.nanmean(snow[sheltered] > 0.5))
        out["export_open_snowy"] = float(np.nanmean(snow[open_] > 0.5))
        if name in SENSOR:
            s = sweep(Target(meshes), SENSORS["hdl64"], sensor_pose(SENSOR[name]), seed=0)
            on = s.mesh == floor_index
            xz = s.points[on][:, [0, 2]]
            at = reference_exposure(scene, np.c_[xz[:, 0], np.full(len(xz), floor.bounds[0][1]), xz[:, 1]],
                                    np.tile([0.0, 1.0, 0.0], (len(xz), 1)), params.direction,
                                    params.fall_spread_deg, RAYS)
            snowy = s.label[on] == 111
            out["lidar_floor_returns"] = int(on.sum())
            out["lidar_sheltered_snowy"] = float(np.mean(snowy[at <= SHELTERED])) if np.any(at <= SHELTERED) else None
            out["lidar_open_snowy"] = float(np.mean(snowy[at >= OPEN])) if np.any(at >= OPEN) else None
        renderer = Renderer((480, 480), engine=engine)
        lo, hi = scene.bounds
        centre = (lo + hi) / 2
        cam = Camera(eye=tuple(centre + [0.0, 60.0, 1e-3]), target=tuple(centre), fov=30.0)
        frame = renderer.render(scene, cam, params)
        seen = frame.mask & (frame.instance == floor_index)
        px = frame.snow[seen]
        pos = frame.position[seen]
        pt = reference_exposure(scene, pos, np.tile([0.0, 1.0, 0.0], (len(pos), 1)), params.direction,
                                params.fall_spread_deg, 16)
        out["picture_sheltered_snowy"] = float(np.mean(px[pt <= SHELTERED] > 0.5)) if np.any(pt <= SHELTERED) else None
        out["picture_open_snowy"] = float(np.mean(px[pt >= OPEN] > 0.5)) if np.any(pt >= OPEN) else None
        renderer.release()
    return out


def gable_figures(params):
    from snowcover import Engine, Snowfall, Timeline
    from snowcover.demo.coarse import gable_scene
    from snowcover.export import snowy_meshes

    scene = gable_scene()
    timeline = Timeline.from_dict({
        "duration_h": 12.0, "cover_h": 1.0, "step_h": 0.5,
        "snowfall": {"keys": [{"t_h": 0.0, "rate_m_per_h": 0.02}, {"t_h": 4.0, "rate_m_per_h": 0.02},
                              {"t_h": 4.01, "rate_m_per_h": 0.0}]},
        "weather": {"keys": [{"t_h": 0.0, "air_c": -2.0, "shortwave_w_m2": 0.0, "sun_azimuth_deg": 180.0,
                              "sun_elevation_deg": 35.0},
                             {"t_h": 4.0, "air_c": -2.0, "shortwave_w_m2": 0.0, "sun_azimuth_deg": 180.0,
                              "sun_elevation_deg": 35.0},
                             {"t_h": 4.01, "air_c": 1.2, "shortwave_w_m2": 800.0, "sun_azimuth_deg": 180.0,
                              "sun_elevation_deg": 35.0}]},
        "melt": {}})
    with Engine() as engine:
        fall = Snowfall(scene, timeline, params)
        fall.run(engine, timeline.duration_h)
        instant = fall.instant()
        meshes = snowy_meshes(engine, scene, params, instant=instant)
    roof = next(m for m in meshes if m.name == "roof")
    # the exported depth on each slope, where vertical rays meet the roof, metres; away from
    # the eaves and the ridge by RIM_M (the rim there is the snow's own edge)
    rim_m = 0.5
    hz = 3.5
    xs, zs = np.meshgrid(np.arange(-4.0, 4.01, 0.25), np.arange(-hz, hz + 0.01, 0.05), indexing="ij")
    points = np.stack([xs.ravel(), np.full(xs.size, 3.0), zs.ravel()], axis=1)
    depth = _down_hits(roof.positions, roof.faces, roof.depth, points)
    south = (points[:, 2] > rim_m) & (points[:, 2] < hz - rim_m)
    north = (points[:, 2] < -rim_m) & (points[:, 2] > -hz + rim_m)
    return {"south_slope_lifted_mm": float(1000.0 * np.nanmax(depth[south])),
            "north_slope_min_mm": float(1000.0 * np.nanmin(depth[north])),
            "north_slope_median_mm": float(1000.0 * np.nanmedian(depth[north])),
            "fallen_mm": 80.0}


def boxes_figures(params):
    from snowcover import Engine
    from snowcover.demo.coarse import boxes_scene
    from snowcover.export import snowy_meshes

    scene = boxes_scene()
    with Engine() as engine:
        meshes = snowy_meshes(engine, scene, params)
    ground = meshes[0].depth.max()
    out = {"open_ground_depth_m": float(ground)}
    for m, src in zip(meshes[1:], scene.meshes[1:]):
        top = src.positions[:, 1] >= src.positions[:, 1].max() - 1e-6 if len(m.positions) == len(src.positions) \
            else m.positions[:, 1] >= np.percentile(m.positions[:, 1], 90)
        out[f"{m.name}_top_share"] = float(np.min(m.depth[top]) / ground)
    return out


def main() -> None:
    from snowcover import SnowParams
    from snowcover.demo.coarse import atrium_scene, carport_scene

    params = SnowParams()
    report = {"atrium": floor_figures("atrium", atrium_scene(), params),
              "carport": floor_figures("carport", carport_scene(), params),
              "gable": gable_figures(params), "boxes": boxes_figures(params)}
    json.dump(report, sys.stdout, indent=1)
    print()


if __name__ == "__main__":
    main()
