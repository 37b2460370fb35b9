"""Snow per vertex, on the CPU, from the read-back occlusion map (§4.1.1, method 1).

The vertex shader of 2004 could not read textures, so the paper reads the map back,
finds each vertex in it and streams the result as a vertex attribute. This module is
that pre-processing step, in numpy: the same comparisons, biases and noise as
``gl/shaders/exposure.glsl`` and ``snow.glsl`` (with the receiver's slope taken from the
vertex normal, as a vertex has no screen-space derivatives). It knows no GL.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from .noise import SECOND_LOOKUP_OFFSET, octave_noise, scalar_noise
from .scene import weld  # noqa: F401  (where it used to live)

#: Largest receiver slope honoured, depth units per uv unit (as in exposure.glsl).
MAX_SLOPE_DEPTH_PER_UV = 64.0
#: Smallest |n.z| of a normal in sky space used for the slope (as in exposure.glsl).
MIN_SKY_NORMAL_Z = 1e-3
#: One step of the 24-bit occlusion map's depth, depth units.
DEPTH_STEP = 2.0 ** -24
#: Depth epsilon added to every comparison, in depth steps (rounding of the rasteriser).
DEPTH_EPSILON_STEPS = 64


@dataclass
class SkyData:
    """What the CPU needs of an occlusion map.

    depth: (size, size) float32 in [0, 1], indexed [v_texel, u_texel] (GL order: row 0
    is the map's bottom, world +z). matrix/rotation/extent/depth_range: as SkyView.
    """

    depth: np.ndarray
    matrix: np.ndarray
    rotation: np.ndarray
    extent: tuple
    depth_range: float


@dataclass
class VertexSnow:
    """Per-vertex snow of one mesh. All (n,) float32 except offset (n, 3) float32.

    exposure f_e in [0, 1]; inclination f_inc in [0, 1 + noise]; snow f_p in [0, 1];
    offset: displacement for a thickness of one world unit (f_p times a direction of
    unit length, shared by vertices at the same position so hard edges do not crack).
    """

    exposure: np.ndarray
    inclination: np.ndarray
    snow: np.ndarray
    offset: np.ndarray


def sky_coordinates(sky: SkyData, positions: np.ndarray) -> np.ndarray:
    """(n, 3) float64 map coordinates (u, v, depth), each in [0, 1] inside the map."""
    p = np.asarray(positions, dtype=np.float64)
    clip = p @ sky.matrix[:3, :3].T + sky.matrix[:3, 3]
    return clip * 0.5 + 0.5


def exposure_share(sky: SkyData, coords: np.ndarray, normals: np.ndarray, ring: np.ndarray,
                   params, ring_radius: float) -> np.ndarray:
    """(n,) float64: share of open samples (centre + ring) as exposure.glsl computes it,
    the receiver's slope from the normal."""
    size = sky.depth.shape[0]
    texel_uv = 1.0 / size
    n = np.asarray(normals, dtype=np.float64) @ sky.rotation.T
    nz = np.maximum(np.abs(n[:, 2]), MIN_SKY_NORMAL_Z) * np.sign(n[:, 2] + 1e-9)
    per_view = np.array(sky.extent) / sky.depth_range
    g = np.clip(n[:, :2] * per_view / nz[:, None], -MAX_SLOPE_DEPTH_PER_UV, MAX_SLOPE_DEPTH_PER_UV)
    bias = params.depth_bias * np.abs(g).sum(axis=1) * texel_uv + DEPTH_EPSILON_STEPS * DEPTH_STEP
    texel = np.clip((coords[:, :2] * size).astype(np.int64), 0, size - 1)
    d = coords[:, 2]
    open_ = (sky.depth[texel[:, 1], texel[:, 0]] >= d - bias).astype(np.float64)
    ring_bias = bias + params.curvature_bias * ring_radius / sky.depth_range
    for o in ring:
        t = np.clip(texel + o, 0, size - 1)
        receiver = d + (g @ (o * texel_uv)) - ring_bias
        open_ += sky.depth[t[:, 1], t[:, 0]] >= receiver
    return open_ / (len(ring) + 1)


def sample_control(control: np.ndarray | None, coords: np.ndarray) -> np.ndarray:
    """(n,) control-map values in [0, 1] at map coordinates, bilinear (row 0 = north = v 1)."""
    if control is None:
        return np.ones(len(coords))
    c = np.clip(np.asarray(control, dtype=np.float64), 0.0, 1.0)
    h, w = c.shape
    rows = (1.0 - coords[:, 1]) * h - 0.5
    cols = coords[:, 0] * w - 0.5
    return ndimage.map_coordinates(c, [rows, cols], order=1, mode="nearest")


def weld_offsets(positions: np.ndarray, normals: np.ndarray, snow: np.ndarray, group=None) -> np.ndarray:
    """(n, 3) float32 unit-thickness offsets: vertices at one position move together, by the
    largest f_p among them, along their normals weighted by their f_p. ``group``: the
    vertices' weld groups when known (``Mesh.weld_group``)."""
    if group is None:
        _, group = weld(positions)
    count = group.max() + 1 if len(group) else 0
    amount = np.zeros(count)
    np.maximum.at(amount, group, snow)
    weighted = normals * snow[:, None]
    direction = np.stack([np.bincount(group, weighted[:, k], minlength=count) for k in range(3)], axis=1)
    length = np.linalg.norm(direction, axis=1, keepdims=True)
    direction = np.where(length > 1e-12, direction / np.maximum(length, 1e-12), 0.0)
    return (direction * amount[:, None])[group].astype(np.float32)


def vertex_snow(mesh, sky: SkyData, params, ring: np.ndarray, ring_radius: float,
                noise_volume: np.ndarray, noise_frequency: float, control=None, model=None) -> VertexSnow:
    """f_e, f_inc, f_p and the displacement offset of every vertex of ``mesh``; ``model``:
    its (4, 4) object-to-world pose (None: where the file put it). The noise is read in the
    mesh's own space, the offset is in it too."""
    world, normals = mesh.positions.astype(np.float64), mesh.normals.astype(np.float64)
    if model is not None:
        model = np.asarray(model, dtype=np.float64)
        world = world @ model[:3, :3].T + model[:3, 3]
        normals = normals @ np.linalg.inv(model[:3, :3])
        normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-30)
    coords = sky_coordinates(sky, world)
    p = mesh.positions.astype(np.float64) * noise_frequency
    up = -np.asarray(params.direction, dtype=np.float64)
    c = normals @ up
    share = exposure_share(sky, coords, normals, ring, params, ring_radius)
    # the noise is only looked up where it can matter (the shader computes it everywhere)
    lit, open_ = c > 0, share > 0
    noise_a, noise_b = np.zeros(len(p)), np.zeros(len(p))
    noise_a[lit] = scalar_noise(octave_noise(noise_volume, p[lit], params.noise_octaves))
    if params.noise_lookups == 2:
        noise_b[open_] = scalar_noise(octave_noise(noise_volume, p[open_] + SECOND_LOOKUP_OFFSET,
                                                   params.noise_octaves))
    else:  # the paper's one noise vector serves f_e too
        noise_b[open_] = scalar_noise(octave_noise(noise_volume, p[open_], params.noise_octaves))
    fe = np.where(open_, np.clip(share + params.exposure_noise * noise_b, 0.0, 1.0), 0.0)
    fe = fe * sample_control(control, coords)
    finc = np.where(lit, c + params.inclination_noise * noise_a, 0.0)
    fp = np.clip(fe * finc, 0.0, 1.0)
    return VertexSnow(fe.astype(np.float32), finc.astype(np.float32), fp.astype(np.float32),
                      weld_offsets(mesh.positions, mesh.normals.astype(np.float64), fp, mesh.weld_group))


def from_values(mesh, values: np.ndarray) -> VertexSnow:
    """VertexSnow from (n, 3) float32 (f_e, f_inc, f_p) computed elsewhere (the GPU)."""
    fe, finc, fp = (np.ascontiguousarray(values[:, k]) for k in range(3))
    return VertexSnow(fe, finc, fp, weld_offsets(mesh.positions, mesh.normals.astype(np.float64),
                                                  fp.astype(np.float64), mesh.weld_group))
