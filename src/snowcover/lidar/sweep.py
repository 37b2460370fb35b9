"""One revolution of a LiDAR over the snowy scene, cast with Embree.

The snowy meshes (``export.snowy_meshes``: displaced by their snow, posed where a
snowfall has them) are merged into one triangle mesh, a :class:`Target`, whose Embree
scene (trimesh's ray module through ``embreex``) is built once and reused by every sweep
of that instant. :func:`sweep` casts every ray of a sensor's revolution at once and keeps
each ray's first hit that lies within the sensor's range window.

Per return:

- **label**: accumulated snow (WADS' 111) where the snow coverage f_p at the hit,
  interpolated over its triangle from the vertices, reaches SNOW_LABEL_THRESHOLD, else the
  label of the mesh it hit (labels.py).
- **snow_depth**: the snow's depth there, world units, interpolated the same way.
- **range**: the distance to the hit plus normal noise of the sensor's sigma (seeded), the
  point placed at that range along the ray; returns outside [min, max] range are dropped.
- **intensity**: reflectivity times the cosine of the angle between the ray and the
  surface's normal (a Lambertian surface: the laser light is scattered evenly, so the share
  sent back falls with the cosine of the incidence), in [0, 1]. The reflectivity blends
  SURFACE_REFLECTIVITY and SNOW_REFLECTIVITY by f_p. No fall-off with range: the sensors
  report a calibrated reflectivity ("independent of laser power and distances involved",
  the VLP-16 manual 63-9243 Rev D, section 6.1: 0-100 for diffuse targets of 0-100 %).

Axes: the sensor's frame is KITTI's Velodyne frame (x forward, y left, z up), put into
snowcover's y-up world as ``--up z`` puts a z-up file (x stays x, the sensor's z is world
+y, its y is world -z), then turned by the yaw about +y (counter-clockwise seen from above:
yaw 90 faces world -z) and moved to the origin (:func:`sensor_pose`). No GL here.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import ParamError
from ..scene import Z_UP_TO_Y_UP
from .labels import ACCUMULATED_SNOW, SNOW_LABEL_THRESHOLD, UNLABELED
from .sensors import Sensor

#: Near-infrared reflectance of snow (the sensors fire at 850-905 nm), in [0, 1]. Fresh
#: natural snow reflects nearly all visible light, and its reflectance falls beyond 0.8 um
#: as ice begins to absorb (O'Brien & Munis 1975, "Red and near-infrared spectral
#: reflectance of snow", CRREL Research Report 332); Wiscombe & Warren's model of snow's
#: spectral albedo (1980, J. Atmos. Sci. 37) puts it at about 0.8-0.9 at 0.85-0.9 um for
#: fresh to ageing grains. 0.85 lies within that span; it is not a measurement of its own.
SNOW_REFLECTIVITY = 0.85
#: Reflectance of every other surface, in [0, 1]: a mid-dark diffuse grey between the 10 %
#: and 80 % Lambertian targets sensor data sheets range against (Ouster's OS1), darker
#: than snow as asphalt, bark, soil and most walls are in the near infrared. A default
#: chosen, not measured: what matters here is that snow returns far brighter.
SURFACE_REFLECTIVITY = 0.25
#: A ray meeting its triangle at a cosine below this is taken as missing it (grazing).
GRAZING_COS = 1e-9
#: Share of a sweep's returns from the back of their faces (excluding double-sided meshes)
#: at which the sensor is taken to stand inside a mesh.
INSIDE_BACK_FACE_SHARE = 0.5


def sensor_pose(origin, yaw_deg: float = 0.0) -> np.ndarray:
    """(4, 4) float64 sensor-to-world matrix of a sensor at ``origin`` (3 world units,
    y up) turned ``yaw_deg`` degrees about +y (see the module's axes). A NaN or infinite
    origin or yaw is a ParamError."""
    o = np.asarray(origin, dtype=np.float64).reshape(-1)
    if o.shape != (3,) or not np.all(np.isfinite(o)):
        raise ParamError(f"--origin must be three finite numbers X,Y,Z, not {','.join(f'{v:g}' for v in o)}")
    if not np.isfinite(yaw_deg):
        raise ParamError(f"--yaw must be a finite angle in degrees, not {yaw_deg}")
    c, s = np.cos(np.radians(yaw_deg)), np.sin(np.radians(yaw_deg))
    yaw = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    pose = np.eye(4)
    pose[:3, :3] = yaw @ Z_UP_TO_Y_UP
    pose[:3, 3] = o
    return pose


class Target:
    """The surface a sweep is cast against: ``meshes`` (SnowyMesh, export/snowy.py) merged into
    one trimesh ``mesh`` (vertices float64 world, y up), its Embree intersector built once.

    face_mesh (F,) int32: each face's mesh; snow, depth (V,) float32: f_p in [0, 1] and snow
    depth (world units) per merged vertex (0 where a mesh has none); normals (F, 3) float64
    unit face normals (0 for a degenerate face); names, double_sided: per mesh;
    surface_label (k,) uint32 per mesh (``labels``, default all UNLABELED)."""

    def __init__(self, meshes, labels=None):
        import trimesh

        from ..extras import require

        RayMeshIntersector = require("lidar").RayMeshIntersector
        meshes = list(meshes)
        if not sum(len(m.faces) for m in meshes):
            raise ParamError("the scene has no triangles for the LiDAR to see")
        starts = np.cumsum([0] + [len(m.positions) for m in meshes[:-1]])
        positions = np.concatenate([np.asarray(m.positions, np.float64) for m in meshes])
        faces = np.concatenate([np.asarray(m.faces, np.int64) + s for m, s in zip(meshes, starts)])
        self.face_mesh = np.repeat(np.arange(len(meshes), dtype=np.int32), [len(m.faces) for m in meshes])
        self.snow = np.concatenate([np.asarray(m.snow, np.float32) for m in meshes])
        self.depth = np.concatenate([np.zeros(len(m.positions), np.float32) if m.depth is None
                                     else np.asarray(m.depth, np.float32) for m in meshes])
        self.names = tuple(m.name for m in meshes)
        self.double_sided = np.array([m.double_sided for m in meshes], bool)
        labels = [UNLABELED] * len(meshes) if labels is None else list(labels)
        if len(labels) != len(meshes):
            raise ParamError(f"{len(labels)} labels for {len(meshes)} meshes")
        self.surface_label = np.asarray(labels, np.uint32)
        corner = positions[faces[:, 0]]
        cross = np.cross(positions[faces[:, 1]] - corner, positions[faces[:, 2]] - corner)
        length = np.linalg.norm(cross, axis=1, keepdims=True)
        self.normals = np.where(length > 0, cross / np.where(length > 0, length, 1.0), 0.0)
        self.mesh = trimesh.Trimesh(positions, faces, process=False)
        self.intersector = RayMeshIntersector(self.mesh)
        self.intersector.intersects_first(positions[:1] + 1.0, np.array([[0.0, -1.0, 0.0]]))  # builds the BVH

    def __repr__(self) -> str:
        snowy = float(np.mean(self.snow >= SNOW_LABEL_THRESHOLD)) if len(self.snow) else 0.0
        return (f"<Target of {len(self.names)} mesh{'es' if len(self.names) != 1 else ''}, "
                f"{len(self.mesh.faces):,} triangles, snow on {snowy:.0%} of its vertices>")

    @classmethod
    def bare(cls, scene, transforms=None, labels=None) -> "Target":
        """The undisplaced scene, without snow (``--no-snow``): each mesh of ``scene`` where
        ``transforms`` (per mesh a (4, 4) rigid matrix or None, a timeline's pose) puts it."""
        from ..export import SnowyMesh

        transforms = transforms or [None] * len(scene.meshes)
        meshes = []
        for m, t in zip(scene.meshes, transforms):
            p = np.asarray(m.positions, np.float64)
            if t is not None:
                t = np.asarray(t, np.float64)
                p = p @ t[:3, :3].T + t[:3, 3]
            n = len(p)
            meshes.append(SnowyMesh(p, np.asarray(m.faces, np.int64), np.zeros(n, np.float32), m.colors, m.name,
                                    m.double_sided, depth=np.zeros(n, np.float32)))
        return cls(meshes, labels)

    def cast(self, origins: np.ndarray, directions: np.ndarray):
        """First hits of rays (r, 3) float64 (unit directions): ((r,) int64 face index or
        -1, seconds the cast took)."""
        t0 = time.perf_counter()
        tri = self.intersector.intersects_first(origins, directions)
        return np.asarray(tri, np.int64), time.perf_counter() - t0


@dataclass
class Sweep:
    """One revolution's returns, N of them, in the order the beams fired.

    points (N, 3) float32 world (y up); range (N,) float32 metres; ring (N,) uint16 (index
    into sensor.elevations_deg); azimuth (N,) float32 degrees in [0, 360) in the sensor's
    frame; intensity (N,) float32 in [0, 1]; label (N,) uint32 SemanticKITTI/WADS class;
    snow_depth (N,) float32 world units; mesh (N,) int32 index into mesh_names;
    back_face (N,) bool: the ray met the back of its face; sensor_to_world (4, 4) float64;
    sensor; rays: how many were cast; cast_s: seconds Embree took to cast them."""

    points: np.ndarray
    range: np.ndarray
    ring: np.ndarray
    azimuth: np.ndarray
    intensity: np.ndarray
    label: np.ndarray
    snow_depth: np.ndarray
    mesh: np.ndarray
    sensor_to_world: np.ndarray
    sensor: Sensor
    mesh_names: tuple = ()
    back_face: np.ndarray = field(default=None, repr=False)
    rays: int = 0
    cast_s: float = 0.0

    def __len__(self) -> int:
        return len(self.range)

    def __repr__(self) -> str:
        snow = int(np.sum(self.label == ACCUMULATED_SNOW))
        return f"<Sweep {self.sensor.name}: {len(self):,} returns of {self.rays:,} rays, {snow:,} on accumulated snow>"

    def sensor_points(self) -> np.ndarray:
        """(N, 3) float32 points in the sensor's frame (x forward, y left, z up)."""
        pose = np.asarray(self.sensor_to_world, np.float64)
        return ((self.points.astype(np.float64) - pose[:3, 3]) @ pose[:3, :3]).astype(np.float32)

    @property
    def rays_per_s(self) -> float:
        return self.rays / self.cast_s if self.cast_s > 0 else float("inf")


def sweep(target, sensor: Sensor, sensor_to_world, seed: int = 0) -> Sweep:
    """Cast one revolution of ``sensor`` at ``target`` (a Target, or SnowyMeshes to make one)
    from the pose ``sensor_to_world`` (4, 4, see :func:`sensor_pose`); ``seed`` seeds the
    range noise. Returns the Sweep of the first hits within the sensor's range window."""
    if not isinstance(target, Target):
        target = Target(target)
    pose = np.asarray(sensor_to_world, np.float64)
    local, ring, azimuth = sensor.rays_in_sensor_frame()
    d = local @ pose[:3, :3].T
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    o = pose[:3, 3]
    tri, cast_s = target.cast(np.broadcast_to(o, d.shape), d)
    hit = np.flatnonzero(tri >= 0)
    tri, d = tri[hit], d[hit]
    t, facing = plane_hits(target, o, d, tri)
    ok = (np.abs(facing) > GRAZING_COS) & (t > 0.0)
    rng = np.random.default_rng(seed)
    measured = t + (rng.normal(0.0, sensor.range_sigma_m, len(t)) if sensor.range_sigma_m > 0 else 0.0)
    ok &= (measured >= sensor.min_range_m) & (measured <= sensor.max_range_m)
    tri, d, t, facing, measured, hit = tri[ok], d[ok], t[ok], facing[ok], measured[ok], hit[ok]
    fp, depth, mesh, label = snow_at(target, tri, o + d * t[:, None])
    reflectivity = (1.0 - fp) * SURFACE_REFLECTIVITY + fp * SNOW_REFLECTIVITY
    return Sweep(points=(o + d * measured[:, None]).astype(np.float32), range=measured.astype(np.float32),
                 ring=ring[hit], azimuth=azimuth[hit], intensity=(reflectivity * np.abs(facing)).astype(np.float32),
                 label=label.astype(np.uint32), snow_depth=depth.astype(np.float32), mesh=mesh.astype(np.int32),
                 sensor_to_world=pose, sensor=sensor, mesh_names=target.names,
                 back_face=(facing > 0.0) & ~target.double_sided[mesh], rays=len(local), cast_s=cast_s)


def plane_hits(target: Target, origins: np.ndarray, directions: np.ndarray, tri: np.ndarray):
    """Rays from ``origins`` ((3,) or (k, 3)) along unit ``directions`` (k, 3) that met
    faces ``tri`` (k,): ((k,) distance along each ray to its face's plane, (k,) cosine of
    the ray against the face's normal: negative on its front)."""
    n = target.normals[tri]
    facing = np.einsum("ij,ij->i", directions, n)
    corner = target.mesh.vertices[target.mesh.faces[tri, 0]]
    t = np.einsum("ij,ij->i", corner - origins, n) / np.where(facing == 0.0, 1.0, facing)
    return t, facing


def snow_at(target: Target, tri: np.ndarray, points: np.ndarray):
    """What the target says at ``points`` (k, 3) on its faces ``tri`` (k,): ((k,) f_p in
    [0, 1] and snow depth, world units, interpolated from the face's corners, (k,) the mesh,
    (k,) the label: ACCUMULATED_SNOW where f_p reaches SNOW_LABEL_THRESHOLD, else the
    mesh's)."""
    bary = _barycentric(target, tri, points)
    corners = target.mesh.faces[tri]
    fp = np.clip(np.einsum("ij,ij->i", bary, target.snow[corners]), 0.0, 1.0)
    depth = np.einsum("ij,ij->i", bary, target.depth[corners])
    mesh = target.face_mesh[tri]
    return fp, depth, mesh, np.where(fp >= SNOW_LABEL_THRESHOLD, ACCUMULATED_SNOW, target.surface_label[mesh])


def _barycentric(target: Target, tri: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(n, 3) float64 barycentric weights of ``points`` on the faces ``tri``, clipped into
    the triangle (a hit computed on the face's plane may lie a rounding error outside)."""
    from trimesh.triangles import points_to_barycentric

    if not len(tri):
        return np.zeros((0, 3))
    b = np.clip(np.nan_to_num(points_to_barycentric(target.mesh.triangles[tri], points)), 0.0, 1.0)
    total = b.sum(axis=1, keepdims=True)
    return np.where(total > 0, b / np.where(total > 0, total, 1.0), 1.0 / 3.0)


def inside(sweep: Sweep) -> str | None:
    """The mesh the sensor seems to stand inside, or None: where at least
    INSIDE_BACK_FACE_SHARE of the sweep's returns met the back of their faces (from inside a
    closed mesh, or under a terrain, every ray does), the mesh most of them met."""
    back = sweep.back_face
    if back is None or not len(back) or back.mean() < INSIDE_BACK_FACE_SHARE:
        return None
    return sweep.mesh_names[int(np.bincount(sweep.mesh[back]).argmax())]
