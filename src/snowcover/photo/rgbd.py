"""Depth map -> mesh on the pixel grid, in the camera's OpenCV axes.

Conventions: the camera sits at the origin looking along +z; x is right, y is down,
z is forward (OpenCV), in metres (or whatever unit the depth is in). Depth is z along
the optical axis, not the distance along the ray. Pixel (row r, column c) has its centre
at image coordinates (u, v) = (c, r), the convention of OpenCV and COLMAP's intrinsics,
so a point back-projects as x = (c - cx) z / fx, y = (r - cy) z / fy.

No GL here: numpy only.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError, ParamError
from ..scene import Mesh
from .edges import MAX_SLOPE_RESIDUAL, DepthSteps, support_normals, surface_edges

#: How a depth map becomes a surface: "surface" (the cut follows the surface's own slope and
#: the normals span the support the depth's precision calls for: photo/edges.py), or "grid"
#: (every cell within MAX_DEPTH_JUMP of its corners, normals of the grid's own cells).
DEPTH_MODELS = ("surface", "grid")

MAX_DEPTH_JUMP = 0.05
"""Default largest relative depth step, |z1 - z2| / min(z1, z2) (a ratio, unitless), between
two pixels of one grid cell that still belong to one surface.

Why relative: depth sensors' and stereo's error grows with depth (stereo's as z²), so a
fixed step in metres is either too tight far away or too loose nearby. Why 5 %: on a
plane seen at angle θ from its normal, neighbouring grid pixels differ by about
stride · tan θ / f of their depth, so with f = 500 px a 5 % limit keeps planes up to
θ ≈ 87.7° at stride 1 and ≈ 81° at stride 4 — the floor in front of a standing camera
survives — while two objects 5 % apart in depth (10 cm at 2 m) are cut apart. The limit
therefore also rejects cells seen at grazing angles, the sheets a silhouette would
otherwise stretch along the view rays; no separate angle test is needed."""


EXTRAPOLATION_BASELINE_PX = 8
"""Pixels (rows or columns) between the two depths whose slope ``extend_depth`` continues
past the image's border: long enough that a stereo depth's pixel-to-pixel noise is not
magnified by the length of the extension."""


def extend_depth(depth, pad, baseline: int = EXTRAPOLATION_BASELINE_PX) -> np.ndarray:
    """The depth continued past its borders, every plane as it was.

    Inverse depth is affine in the image for any plane (1/z = a u + b v + c), so it is
    extended linearly: row by row past the top and bottom from the slope between the
    border and ``baseline`` pixels in, then column by column past the sides. Where it
    reaches 0 or below (past a plane's horizon), or a border pixel has no depth, there is
    none. depth: (h, w) metres, NaN = no data. pad: pixels past every border, or
    (top, bottom, left, right). Returns (h + top + bottom, w + left + right) float64;
    pixel (r, c) of ``depth`` is (r + top, c + left) of the result.
    """
    z = np.asarray(depth, dtype=np.float64)
    top, bottom, left, right = (int(pad),) * 4 if np.ndim(pad) == 0 else (int(p) for p in pad)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = np.where(np.isfinite(z) & (z > 0), 1.0 / z, np.nan)

    def extend(a, before, after):  # along axis 0
        m = min(baseline, a.shape[0] - 1)
        head = a[0] + np.arange(before, 0, -1, dtype=np.float64)[:, None] * (a[0] - a[m]) / m
        tail = a[-1] + np.arange(1, after + 1, dtype=np.float64)[:, None] * (a[-1] - a[-1 - m]) / m
        return np.concatenate([head, a, tail])

    inv = extend(extend(inv, top, bottom).T, left, right).T
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(inv > 0, 1.0 / inv, np.nan)


def _check_K(K) -> np.ndarray:
    """K: 3×3 pinhole intrinsics in pixels [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] (a skew
    K[0, 1] is allowed). Returns float64 (3, 3); ParamError when it is not one."""
    try:
        k = np.asarray(K, dtype=np.float64)
    except (TypeError, ValueError):
        raise ParamError(f"intrinsics: not a 3×3 matrix of numbers: {K!r}") from None
    if k.shape != (3, 3):
        raise ParamError(f"intrinsics: K must be 3×3, got shape {k.shape}")
    if not np.all(np.isfinite(k)):
        raise ParamError("intrinsics: K has a NaN or infinite entry")
    if not (k[0, 0] > 0 and k[1, 1] > 0):
        raise ParamError(f"intrinsics: fx and fy must be > 0, got {k[0, 0]:g} and {k[1, 1]:g}")
    if k[1, 0] != 0 or k[2, 0] != 0 or k[2, 1] != 0 or k[2, 2] != 1:
        raise ParamError(f"intrinsics: K's last row must be (0, 0, 1) and K[1, 0] = 0, got {k.tolist()}")
    return k


def _check_depth(depth, path) -> np.ndarray:
    """depth: (h, w) numbers. Returns float64 (h, w) with every pixel without data
    (0, negative, NaN, ±inf) set to NaN; InputError naming ``path`` otherwise."""
    try:
        z = np.array(depth, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(path, "depth is not an array of numbers") from None
    if z.ndim == 3 and z.shape[2] == 1:
        z = z[:, :, 0]
    if z.ndim != 2:
        raise InputError(path, f"depth must be one channel (h, w), got shape {z.shape}")
    if z.shape[0] < 2 or z.shape[1] < 2:
        raise InputError(path, f"depth is {z.shape[1]}×{z.shape[0]} pixels; need at least 2×2")
    z[~(np.isfinite(z) & (z > 0))] = np.nan
    return z


def backproject(depth, K, path="depth") -> np.ndarray:
    """Every pixel's point in camera axes.

    depth: (h, w) z along the optical axis, metres; 0, negative, NaN and inf mean no data.
    K: 3×3 intrinsics in pixels. Returns (h, w, 3) float64 (x right, y down, z forward),
    NaN where there is no data.
    """
    k = _check_K(K)
    z = _check_depth(depth, path)
    return _backproject(z, k, np.arange(z.shape[0]), np.arange(z.shape[1]))


def _backproject(z, k, rows, cols):
    """z: (len(rows), len(cols)) float64 depths at those rows/columns of the full image."""
    fx, s, cx = k[0]
    fy, cy = k[1, 1], k[1, 2]
    r = rows.astype(np.float64)[:, None]
    c = cols.astype(np.float64)[None, :]
    y = (r - cy) / fy * z
    x = ((c - cx) - s * (r - cy) / fy) / fx * z
    return np.stack(np.broadcast_arrays(x, y, z), axis=-1)


def _grid_normals(p: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals of the kept cells' triangles, summed on the grid by
    slices (what ``scene.vertex_normals`` gives, without its scatter-add: several times
    faster on a photo's million vertices). p: (gh, gw, 3) float64 with NaN where no data;
    keep: (gh - 1, gw - 1) bool. Returns (gh, gw, 3) float64, unnormalised, facing the
    camera; zero at pixels no kept cell uses (the Mesh normalises them)."""
    a, b, c, d = p[:-1, :-1], p[:-1, 1:], p[1:, :-1], p[1:, 1:]
    w = keep[..., None]
    n1 = np.where(w, np.cross(c - a, b - a), 0.0)   # triangle a, c, b; length = 2 · area
    n2 = np.where(w, np.cross(c - b, d - b), 0.0)   # triangle b, c, d
    out = np.zeros_like(p)
    out[:-1, :-1] += n1
    out[1:, :-1] += n1 + n2
    out[:-1, 1:] += n1 + n2
    out[1:, 1:] += n2
    return out


def depth_mesh_pixels(depth, K, stride: int = 1, max_jump: float | None = None,
                      path="depth", name: str = "photo", model: str = "surface",
                      steps=None) -> tuple[Mesh, np.ndarray]:
    """The mesh of ``depth_mesh`` and, per vertex, the pixel it came from.

    Returns (mesh, pixel): pixel is (n,) int64, the flat index row · w + column of the
    vertex's pixel in the full-resolution (h, w) depth map — what per-pixel outputs (AOVs)
    are scattered by.
    """
    k = _check_K(K)
    z_full = _check_depth(depth, path)
    if isinstance(stride, bool) or not isinstance(stride, (int, np.integer)) or stride < 1:
        raise ParamError(f"stride must be a whole number >= 1, got {stride!r}")
    if model not in DEPTH_MODELS:
        raise ParamError(f"the depth model is one of {', '.join(DEPTH_MODELS)}, not {model!r}")
    if max_jump is None:
        max_jump = MAX_SLOPE_RESIDUAL if model == "surface" else MAX_DEPTH_JUMP
    try:
        jump = float(max_jump)
    except (TypeError, ValueError):
        raise ParamError(f"max_jump must be a number, got {max_jump!r}") from None
    if not (np.isfinite(jump) and jump > 0):
        raise ParamError(f"max_jump must be a ratio > 0, got {max_jump!r}")

    h, w = z_full.shape
    rows = np.arange(0, h, int(stride))
    cols = np.arange(0, w, int(stride))
    if len(rows) < 2 or len(cols) < 2:
        raise InputError(path, f"a {w}×{h} depth at stride {stride} leaves no grid cell")
    z = z_full[np.ix_(rows, cols)]
    p = _backproject(z, k, rows, cols)

    # corners of each cell: a = (r, c), b = (r, c+1), c_ = (r+1, c), d = (r+1, c+1)
    a, b, c_, d = z[:-1, :-1], z[:-1, 1:], z[1:, :-1], z[1:, 1:]

    def same(z1, z2):  # NaN compares False: a missing corner cuts the cell
        return np.abs(z1 - z2) <= jump * np.minimum(z1, z2)

    if model == "surface":  # its four sides run on one surface (edges.surface_edges)
        with np.errstate(divide="ignore", invalid="ignore"):
            across, down = surface_edges(1.0 / z, max_residual=jump)
        keep = across[:-1] & across[1:] & down[:, :-1] & down[:, 1:]
    else:  # "grid": every pair of corners within ``jump`` of each other
        keep = (same(a, b) & same(a, c_) & same(b, d) & same(c_, d) & same(a, d) & same(b, c_))
    gh, gw = z.shape
    idx = np.arange(gh * gw).reshape(gh, gw)
    ia, ib, ic, id_ = (idx[:-1, :-1][keep], idx[:-1, 1:][keep],
                       idx[1:, :-1][keep], idx[1:, 1:][keep])
    # Wound a, c, b and b, c, d: in right-handed camera axes these face the origin (-z for
    # a fronto-parallel cell), i.e. the camera that saw them.
    faces = np.concatenate([np.stack([ia, ic, ib], 1), np.stack([ib, ic, id_], 1)])
    if len(faces) == 0:
        raise InputError(path, "no grid cell has depth at all four corners, each within "
                               f"{jump:g} × the nearer depth of the others; nothing to mesh")
    normals = _grid_normals(p, keep)
    if model == "surface":
        length = np.linalg.norm(normals, axis=-1, keepdims=True)
        cells = np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)
        normals = support_normals(p, steps or DepthSteps(), 0.5 * (k[0, 0] + k[1, 1]), int(stride), cells)
    used = np.zeros(gh * gw, bool)
    used[faces.ravel()] = True
    used = np.flatnonzero(used)
    remap = np.full(gh * gw, -1, np.int64)
    remap[used] = np.arange(len(used))
    faces = remap[faces]

    grid_r, grid_c = np.divmod(used, gw)
    pixel_r, pixel_c = rows[grid_r], cols[grid_c]
    # texture coordinates: the pixel centre over the image size, v up (OpenGL), so the
    # photo (top row first) is the texture as it is
    uvs = np.stack([(pixel_c + 0.5) / w, 1.0 - (pixel_r + 0.5) / h], axis=1)
    mesh = Mesh(positions=p.reshape(-1, 3)[used], faces=faces,
                normals=normals.reshape(-1, 3)[used], uvs=uvs, name=name)
    # One view's surface is never closed (the grid's outer edges have no twin): say so,
    # rather than have Mesh.closed sort a photo's millions of edges to find out.
    mesh.__dict__["closed"] = False
    # and no two of its vertices share a position (each lies on its own pixel's ray)
    mesh.__dict__["weld_group"] = np.arange(len(used), dtype=np.int64)
    return mesh, (pixel_r * w + pixel_c).astype(np.int64)


def depth_mesh(depth, K, stride: int = 1, max_jump: float | None = None,
               path="depth", name: str = "photo", model: str = "surface", steps=None) -> Mesh:
    """Back-project a depth map to a triangle mesh on its pixel grid.

    depth: (h, w) z along the optical axis in metres (any float or int dtype); 0,
        negative, NaN and ±inf mean no data.
    K: 3×3 intrinsics in pixels (fx, fy > 0; principal point cx, cy).
    stride: take every ``stride``-th row and column (1 = full resolution; 2 gives about a
        quarter of the vertices).
    model: "surface" (the default: a cell is kept where its four sides run on one surface,
        ``edges.surface_edges``, and each vertex's normal spans the pixels the depth's
        precision ``steps`` (edges.DepthSteps) calls for, ``edges.support_normals``), or
        "grid" (the way before: every pair of a cell's corners, sides and diagonals, within
        ``max_jump`` of each other; normals from the grid's own cells).
    max_jump: ratio > 0; "surface": the largest share of the nearer pixel's inverse depth
        by which a step may stray from what the slopes beside it predict (None:
        ``edges.MAX_SLOPE_RESIDUAL``); "grid": the largest relative depth step
        |z1 - z2| / min(z1, z2) (None: ``MAX_DEPTH_JUMP``).
    path: the file name bad input is reported against.

    Returns a Mesh in camera axes (x right, y down, z forward, metres; *not* y up — the
    caller turns it into the world): one vertex per grid pixel that a kept cell uses,
    two triangles per kept cell, wound so their normals face the camera; uvs per vertex =
    (column + 0.5) / w, 1 − (row + 0.5) / h, so the photo can be its texture.
    """
    return depth_mesh_pixels(depth, K, stride, max_jump, path, name, model, steps)[0]
