"""A drive's static scene: every sweep's range image a surface, fused by the poses.

Each sweep is put on its sensor's grid of beams (``range_image``: a ring for each of the
sensor's elevations, a column for each firing), where neighbouring returns are joined by
the test a depth map's are (photo/edges.surface_edges: in inverse range, affine along any
plane, so a road seen at grazing angles stays whole and a car's edge against the wall
behind it is cut). That surface is seen from the sensor's centre by VIEWS virtual pinhole
cameras around it (``RingCameras``: the surface's inverse range interpolated over each
grid triangle a pixel's ray crosses), and each such depth image is integrated into
Open3D's TSDF (``VoxelBlockGrid``, as photo/fuse.py does for a capture's depth maps) at
that camera's pose in the drive's world. Marching cubes gives the mesh, put in an order of
its own (``canonical``), whose vertices Open3D's vertex clustering merges in cells until it
has at most ``max_triangles``; the snow refines it again where the snow changes (the
adaptive snow surface).

Returns of moving things (SemanticKITTI's moving-* classes, and people, where a drive has
labels: ``MOVING_CLASSES``) are left out: they are not there a frame later, and would
shelter the road they passed over. Returns beyond ``max_range`` are left out too: a
LiDAR's far rings are metres apart, and what lies there is seen again, nearer, later.
No GL here.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..errors import InputError
from ..photo.edges import surface_edges
from ..scene import Mesh
from .kitti import CLASS_MASK, read_label_file, read_sweep

#: Classes left out of the static scene: SemanticKITTI's moving-car ... moving-other-vehicle
#: (252-259) and person, bicyclist, motorcyclist (30-32), who rarely stand still.
MOVING_CLASSES = (30, 31, 32, 252, 253, 254, 255, 256, 257, 258, 259)
#: Default voxel edge of the fusion, metres: a tenth of a metre keeps a curb (12 cm) and a
#: car's roof, and is what the sky map of a street resolves anyway.
DEFAULT_VOXEL_M = 0.1
#: Truncation of the signed distance, voxels (photo/fuse.py's reasoning: the band must pass
#: the LiDAR's 2-3 cm range noise and not bulge edges much).
SDF_TRUNC_VOXELS = 8.0
#: Returns farther than this are not fused, metres (see the module).
DEFAULT_MAX_RANGE_M = 60.0
#: Default most triangles of the fused surface (count): the decimation's target.
DEFAULT_MAX_TRIANGLES = 300_000
#: The range image's edge test (photo/edges.surface_edges), as shares of the inverse range:
#: a LiDAR's 2-3 cm noise is 0.5 % of a return's range at 6 m, and the second difference the
#: test takes of three of them 2.5 times that; 5 % is three such sigmas at 4 m, where a
#: car's edge against the wall behind it steps by a third. Steps under 2 % always join.
RANGE_SLOPE_RESIDUAL, RANGE_SMALL_STEP = 0.05, 0.02
#: Where the surface has more than max_triangles, its vertices are merged in cells of the
#: voxel's edge times this, again and again, until it has not (Open3D's vertex clustering:
#: each cell's vertices averaged, which keeps a plane a plane; quadric decimation keeps more
#: of a curve but took 25 s for a street's 1.4 M triangles where this takes 1).
CLUSTER_GROWTH = 1.5
#: Virtual cameras around the sensor (count); each sees 360 / VIEWS degrees.
VIEWS = 8
#: Their pixels: this many a firing's azimuth step across, this many a ring's smallest gap
#: down (counts): finer than the grid, so no triangle of it falls between pixels.
PIXELS_PER_COLUMN, PIXELS_PER_RING = 1.0, 8.0
#: Open3D's voxel blocks (voxels a side) and how many its hash map starts with.
BLOCK_RESOLUTION, INITIAL_BLOCK_COUNT = 16, 4000
#: Weight threshold of the extraction: keep what one view of one sweep saw (photo/fuse.py).
MIN_WEIGHT = 0.5
#: Holes of the extracted surface up to this radius are closed, metres (FILL_HOLES_M = 0: none).
FILL_HOLES_M = 0.0
#: Open3D reads pixel (int(u), int(v)): its centres at +0.5 (photo/fuse.py).
OPEN3D_PIXEL_OFFSET = 0.5


def range_image(points: np.ndarray, sensor, max_range: float) -> np.ndarray:
    """(beams, columns) float64 ranges, metres, NaN where no return: each of ``points``
    ((n, 3) sensor frame) put at the sensor's ring nearest its elevation and column
    nearest its azimuth, the nearest return where two meet; rows by rising elevation."""
    elevations = np.sort(np.asarray(sensor.elevations_deg, np.float64))
    r = np.linalg.norm(points, axis=1)
    keep = (r >= sensor.min_range_m) & (r <= max_range)
    p, r = points[keep].astype(np.float64), r[keep]
    az = np.degrees(np.arctan2(p[:, 1], p[:, 0])) % 360.0
    el = np.degrees(np.arcsin(np.clip(p[:, 2] / r, -1.0, 1.0)))
    col = np.rint(az / sensor.horizontal_resolution_deg).astype(np.int64) % sensor.columns
    upper = np.clip(np.searchsorted(elevations, el), 1, len(elevations) - 1)
    ring = np.where(el - elevations[upper - 1] < elevations[upper] - el, upper - 1, upper)
    image = np.full((len(elevations), sensor.columns), np.inf)
    np.minimum.at(image, (ring, col), r)
    image[~np.isfinite(image)] = np.nan
    return image


@dataclass(frozen=True)
class RingCameras:
    """The VIEWS virtual pinhole cameras around a sensor, and where each pixel's ray
    crosses the sensor's grid. K: (3, 3) px; size (w, h); sensor_to_view: (VIEWS, 4, 4)
    each camera's pose in the sensor frame (OpenCV axes)."""

    sensor: object

    @cached_property
    def _layout(self):
        s = self.sensor
        elevations = np.sort(np.asarray(s.elevations_deg, np.float64))
        half = math.radians(180.0 / VIEWS)
        w = int(math.ceil(360.0 / VIEWS / s.horizontal_resolution_deg * PIXELS_PER_COLUMN))
        fx = (w / 2.0) / math.tan(half)
        gap = float(np.min(np.diff(elevations))) if len(elevations) > 1 else 1.0
        fy = PIXELS_PER_RING / math.tan(math.radians(gap))
        top = -math.tan(math.radians(elevations[-1])) / math.cos(half)   # y/z of the highest ray at the edge
        bottom = -math.tan(math.radians(elevations[0])) / math.cos(half)
        h = int(math.ceil((bottom - top) * fy)) + 1
        K = np.array([[fx, 0.0, (w - 1) / 2.0], [0.0, fy, -top * fy], [0.0, 0.0, 1.0]])
        u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
        rays = np.stack([(u - K[0, 2]) / fx, (v - K[1, 2]) / fy, np.ones_like(u)], axis=-1)  # camera axes, z = 1
        length = np.linalg.norm(rays, axis=-1)
        poses, rows, cols = [], [], []
        for k in range(VIEWS):
            a = 2.0 * half * k
            fwd, right, down = (math.cos(a), math.sin(a), 0.0), (math.sin(a), -math.cos(a), 0.0), (0.0, 0.0, -1.0)
            m = np.eye(4)
            m[:3, :3] = np.column_stack([right, down, fwd])
            poses.append(m)
            d = rays @ m[:3, :3].T
            az = np.degrees(np.arctan2(d[..., 1], d[..., 0])) % 360.0
            el = np.degrees(np.arctan2(d[..., 2], np.hypot(d[..., 0], d[..., 1])))
            rows.append(np.interp(el, elevations, np.arange(len(elevations)), left=np.nan, right=np.nan))
            cols.append(az / s.horizontal_resolution_deg)
        return K, (w, h), np.array(poses), np.array(rows), np.array(cols), length

    @property
    def K(self) -> np.ndarray:
        return self._layout[0]

    @property
    def size(self) -> tuple[int, int]:
        return self._layout[1]

    @property
    def sensor_to_view(self) -> np.ndarray:
        return self._layout[2]

    def depths(self, ranges: np.ndarray) -> np.ndarray:
        """(VIEWS, h, w) float32 z depth, metres, 0 where no surface: the surface of the
        range image ``ranges`` (range_image) seen by each camera."""
        _, (w, h), _, rows, cols, length = self._layout
        beams, columns = ranges.shape
        q = 1.0 / np.concatenate([ranges, ranges[:, :1]], axis=1)      # the first column again, past 360°
        across, down = surface_edges(q, RANGE_SLOPE_RESIDUAL, RANGE_SMALL_STEP)
        ok = np.isfinite(rows)
        r = np.where(ok, rows, 0.0)
        i0 = np.clip(np.floor(r).astype(np.int64), 0, beams - 2)
        j0 = np.floor(cols).astype(np.int64) % columns
        a, b = r - i0, cols - np.floor(cols)
        lower = a + b <= 1.0
        # the grid cell's two triangles: (i0, j0) (i0+1, j0) (i0, j0+1), and (i0+1, j0+1) (i0, j0+1) (i0+1, j0)
        q00, q10, q01, q11 = q[i0, j0], q[i0 + 1, j0], q[i0, j0 + 1], q[i0 + 1, j0 + 1]
        first = across[i0, j0] & down[i0, j0]
        second = across[i0 + 1, j0] & down[i0, j0 + 1]
        inv = np.where(lower, (1.0 - a - b) * q00 + a * q10 + b * q01, (a + b - 1.0) * q11 + (1.0 - a) * q01
                       + (1.0 - b) * q10)
        valid = ok & np.where(lower, first, second) & np.isfinite(inv) & (inv > 0)
        z = np.where(valid, 1.0 / np.where(valid, inv, 1.0) / length, 0.0)
        return z.astype(np.float32)


def canonical(positions: np.ndarray, faces: np.ndarray):
    """The same mesh in an order of its own: vertices at one position made one and sorted by
    position, each face turned to start at its least vertex (its winding kept), faces
    sorted, faces left with a repeated vertex dropped. Open3D's grid fills its hash map from
    many threads, so the order it extracts a surface in differs from run to run, and the
    decimation, which follows the order, with it; sorted, the same sweeps give the same
    surface. ((V, 3) float32, (F, 3) int64)."""
    p, at = np.unique(np.asarray(positions, np.float32), axis=0, return_inverse=True)
    f = at.reshape(-1)[np.asarray(faces, np.int64)]
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 2] != f[:, 0])]
    turn = np.argmin(f, axis=1)
    f = np.take_along_axis(f, (turn[:, None] + np.arange(3)) % 3, axis=1)
    f = np.unique(f, axis=0)
    return p, f


def frame_points(frame, exclude=MOVING_CLASSES) -> np.ndarray:
    """(n, 3) float32 the frame's returns in its sensor frame, without the classes ``exclude``
    where the frame has labels."""
    xyzi = read_sweep(frame.sweep)
    if frame.labels is None or not len(exclude):
        return xyzi[:, :3]
    classes = read_label_file(frame.labels, len(xyzi)) & CLASS_MASK
    return xyzi[~np.isin(classes, np.asarray(exclude, np.uint32)), :3]


def fuse_drive(drive, sensor, voxel: float = DEFAULT_VOXEL_M, max_range: float = DEFAULT_MAX_RANGE_M,
               max_triangles: int = DEFAULT_MAX_TRIANGLES, exclude=MOVING_CLASSES, progress=None):
    """The static scene of ``drive`` (log.Drive): (Mesh in the drive's world (float32
    positions, metres), report dict: seconds per stage, triangles before and after the
    decimation, returns fused and left out). sensor: the lidar.Sensor whose grid the
    sweeps are put on; voxel, max_range: metres; exclude: classes left out; progress: a
    callable after each frame. InputError where the fusion finds no surface."""
    from ..extras import require

    o3d = require("drive", drive.root)
    import open3d.core as o3c

    cams = RingCameras(sensor)
    K = cams.K.copy()
    K[:2, 2] += OPEN3D_PIXEL_OFFSET
    intrinsic = o3c.Tensor(K, o3c.float64)
    grid = o3d.t.geometry.VoxelBlockGrid(attr_names=("tsdf", "weight"), attr_dtypes=(o3c.float32, o3c.float32),
                                         attr_channels=((1,), (1,)), voxel_size=float(voxel),
                                         block_resolution=BLOCK_RESOLUTION, block_count=INITIAL_BLOCK_COUNT,
                                         device=o3c.Device("CPU:0"))
    seconds = {"range images": 0.0, "integration": 0.0}
    fused = left_out = 0
    for frame, returns in zip(drive.frames, drive.points):
        t0 = time.perf_counter()
        points = frame_points(frame, exclude)
        left_out += int(returns) - len(points)
        fused += len(points)
        depths = cams.depths(range_image(points, sensor, max_range))
        t1 = time.perf_counter()
        for view, z in zip(cams.sensor_to_view, depths):
            if not (z > 0).any():
                continue
            extrinsic = o3c.Tensor(np.linalg.inv(np.asarray(frame.sensor_to_world) @ view), o3c.float64)
            depth = o3d.t.geometry.Image(o3c.Tensor(np.ascontiguousarray(z)))
            blocks = grid.compute_unique_block_coordinates(depth, intrinsic, extrinsic, 1.0, max_range * 2.0,
                                                           SDF_TRUNC_VOXELS)
            grid.integrate(blocks, depth, intrinsic, extrinsic, 1.0, max_range * 2.0, SDF_TRUNC_VOXELS)
        seconds["range images"] += t1 - t0
        seconds["integration"] += time.perf_counter() - t1
        if progress is not None:
            progress()
    t0 = time.perf_counter()
    mesh = grid.extract_triangle_mesh(weight_threshold=MIN_WEIGHT)
    faces = mesh.triangle.indices.numpy().astype(np.int64) if "indices" in mesh.triangle else np.zeros((0, 3))
    if len(faces) == 0:
        raise InputError(drive.root, f"the fusion of the {len(drive)} sweeps found no surface (voxel {voxel:g} m, "
                                     f"returns within {max_range:g} m)")
    positions, faces = canonical(mesh.vertex.positions.numpy(), faces)
    extracted = len(faces)
    legacy = full = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(positions.astype(np.float64)),
                                              o3d.utility.Vector3iVector(faces.astype(np.int32)))
    seconds["marching cubes"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    # triangles go as the cell's area: start where that says they will be few enough
    cell = float(voxel) * max(1.0, math.sqrt(extracted / max_triangles)) / CLUSTER_GROWTH
    while len(legacy.triangles) > max_triangles:  # coarser cells until few enough
        cell *= CLUSTER_GROWTH
        legacy = full.simplify_vertex_clustering(cell, o3d.geometry.SimplificationContraction.Average)
        legacy.remove_degenerate_triangles()
        legacy.remove_unreferenced_vertices()
    seconds["decimation"] = time.perf_counter() - t0
    positions = np.asarray(legacy.vertices, dtype=np.float32)
    faces = np.asarray(legacy.triangles, dtype=np.int64)
    report = {"seconds": seconds, "voxel_m": float(voxel), "max_range_m": float(max_range),
              "triangles_extracted": int(extracted), "triangles": int(len(faces)), "vertices": int(len(positions)),
              "returns_fused": int(fused), "returns_left_out": int(left_out), "left_out_classes": list(exclude)}
    return Mesh(positions=positions, faces=faces, name="fused"), report


#: Share of a sweep's returns whose elevations bound what the sweep sees (each end), ratio.
ELEVATION_QUANTILE = 0.001
#: A sensor that sees no more than this above its horizon, degrees, sees no roof overhead.
OVERHEAD_DEG = 5.0


def sweep_elevations(drive) -> tuple[float, float]:
    """(lowest, highest) elevation, degrees, of the first sweep with returns (ELEVATION_QUANTILE
    in); InputError where no sweep has any."""
    for frame, count in zip(drive.frames, drive.points):
        if count:
            break
    else:
        raise InputError(drive.root, f"none of the {len(drive)} sweeps holds a return")
    p = read_sweep(frame.sweep)[:, :3].astype(np.float64)
    r = np.linalg.norm(p, axis=1)
    p, r = p[r > 0], r[r > 0]
    el = np.degrees(np.arcsin(np.clip(p[:, 2] / r, -1.0, 1.0)))
    return float(np.quantile(el, ELEVATION_QUANTILE)), float(np.quantile(el, 1.0 - ELEVATION_QUANTILE))


def guess_sensor(drive):
    """(the built-in lidar.Sensor whose elevations best bound the first sweep's with returns,
    what was said of it): the sum of the two ends' differences, least."""
    from ..lidar.sensors import SENSORS

    lo, hi = sweep_elevations(drive)
    name, sensor = min(SENSORS.items(), key=lambda kv: abs(min(kv[1].elevations_deg) - lo)
                       + abs(max(kv[1].elevations_deg) - hi))
    e = sensor.elevations_deg
    return sensor, (f"its elevations ({min(e):+.1f}° to {max(e):+.1f}°) fit the sweeps' ({lo:+.1f}° to "
                    f"{hi:+.1f}°); --sensor names another")


def overhead_warning(drive, sensor) -> str | None:
    """A line where the sweeps see nothing overhead (a KITTI HDL-64E's +2°): roofs and
    bridges above the sensor are then not in the fused surface."""
    _, hi = sweep_elevations(drive)
    if hi > OVERHEAD_DEG:
        return None
    return (f"{drive.root}: the sweeps reach only {hi:+.1f}° above the sensor's horizon ({sensor.name}), so roofs, "
            "bridges and canopies over the road are not in the fused surface, and the snow falls under them")
