"""Depth maps of a capture fused into one mesh by TSDF integration (issue 22, `snowcover capture`).

Each view with a depth map is integrated into an Open3D ``VoxelBlockGrid`` (a sparse,
hashed grid of voxel blocks holding truncated signed distances, Curless & Levoy 1996, as in
KinectFusion) with its photograph as colour, averaged in linear light; marching cubes over
the grid gives the mesh. (Open3D 0.20's legacy ``ScalableTSDFVolume``, in the open3d-cpu
wheel, extracts no surface at all, not even of a flat wall at 2 m; the tensor grid does.)
Distorted views (SIMPLE_RADIAL, OPENCV) are undistorted first, the photo bilinearly and the
depth by nearest neighbour, onto COLMAP's pinhole camera (``undistort.py``), since Open3D's
integration takes pinhole intrinsics only.

Units and axes: depths are z along the optical axis in the capture's world units (metres
when the capture is metric); the mesh is in the capture's world axes (``twin.choose_up`` says
which way is up; the caller turns it into snowcover's y-up world). No GL here.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError, ParamError
from ..formats.depth import check_depth, read_depth
from ..scene import Mesh
from ..srgb import srgb_to_linear
from .capture import Capture, View
from .undistort import PINHOLE_MODELS, undistort

#: Default voxel edge in pixel footprints at the views' median depth (depth / fx per
#: pixel): a voxel finer than one footprint resolves nothing the depth maps hold, and at 2
#: each voxel the surface crosses still gets about 2 × 2 depth samples per view.
DEFAULT_VOXEL_PIXELS = 2.0
#: ... and at least the median depth divided by this (unitless), so a high-resolution
#: capture does not ask for millions of tiny voxels.
MAX_VOXELS_PER_DEPTH = 256.0
#: Truncation distance of the signed distance, in voxels: the band around each depth
#: sample that a view updates. Projective distances bulge convex edges outward by up to
#: about the band: on the tests' box (4 views, 160×120) the farthest vertex lies 1.0 voxel
#: off the true surface at 3, 2.2 at 4 and 3.5 at 6 (Open3D's default is 8). The band must
#: still exceed the depth maps' noise, or the noise carves holes: 3 voxels at the default
#: voxel size (2 pixel footprints) allows about 6 pixel footprints of depth noise.
SDF_TRUNC_VOXELS = 3.0
#: Voxels per side of one of the grid's blocks (Open3D's default), and the blocks its hash
#: map is made for at first: a block of 16³ voxels × 5 float32 (TSDF, weight, RGB) is 80 KiB,
#: so 1000 allocate 80 MiB up front; the map grows when a capture needs more.
BLOCK_RESOLUTION = 16
INITIAL_BLOCK_COUNT = 1000
#: Weight threshold of the surface extraction: each view that saw a voxel within the
#: truncation band adds 1 to its weight, and Open3D skips voxels whose weight is not above
#: the threshold. 0.5 keeps surfaces only one view saw, which a capture of a few views
#: needs (Open3D's default, 3, suits video streams).
MIN_WEIGHT = 0.5
#: Open3D's integration reads the depth of a voxel projecting to (u, v) at pixel
#: (int(u), int(v)), truncating: its pixel i spans [i, i + 1), centre i + 0.5. The
#: principal point handed to it is K's plus this (px), so the truncation picks the pixel
#: whose centre is nearest (K's own convention has the centre at i).
OPEN3D_PIXEL_OFFSET = 0.5
#: A COLMAP dense depth map's suffix (``<image>.geometric.bin``), read by pycolmap.
COLMAP_DEPTH_SUFFIX = ".bin"


def _positive(name: str, value) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and value > 0):
        raise ParamError(f"fuse: {name} must be a positive number, not {value!r}")
    return float(value)


def read_view_depth(view: View, depth_scale: float | None = None) -> np.ndarray:
    """The view's depth map -> (h, w) float32 z in world units, NaN = no data, on the
    stored image's pixel grid (``view.size``). COLMAP's ``*.bin`` through
    ``pycolmap.DepthMap``; every other file through ``formats.depth.read_depth`` (with
    ``depth_scale`` world units per step of integer data; None: millimetres -> metres)."""
    path = view.depth_path
    if path is None:
        raise InputError(view.image_path, "this view has no depth map")
    if path.suffix.lower() == COLMAP_DEPTH_SUFFIX:
        from .undistort import pycolmap_module

        pycolmap = pycolmap_module(path)
        if not path.is_file():
            raise InputError(path, "file not found")
        dm = pycolmap.DepthMap()
        try:
            dm.read(str(path))
        except (ValueError, RuntimeError, OSError) as e:
            raise InputError(path, f"cannot read the COLMAP depth map: {e}") from None
        z = np.array(dm.to_array(), dtype=np.float32)
        with np.errstate(invalid="ignore"):
            z[~(np.isfinite(z) & (z > 0))] = np.nan
        return check_depth(z, path, view.size)
    return read_depth(path, depth_scale=depth_scale, image_size=view.size)


def read_view_image(view: View) -> np.ndarray:
    """The view's photograph -> (h, w, 3) uint8 sRGB, top row first; InputError when it
    cannot be read or is not ``view.size``."""
    from .shot import read_image

    rgb = read_image(view.image_path)
    if (rgb.shape[1], rgb.shape[0]) != tuple(view.size):
        raise InputError(view.image_path, f"the image is {rgb.shape[1]}×{rgb.shape[0]} pixels; "
                                          f"its camera is {view.size[0]}×{view.size[1]}")
    return rgb


def pinhole_rgbd(view: View, depth_scale: float | None = None):
    """(colour (h', w', 3) uint8, depth (h', w') float32 with NaN, K (3, 3) px) of a view on
    a pinhole camera: the stored image's own when its model has no distortion, COLMAP's
    undistorted camera otherwise."""
    depth = read_view_depth(view, depth_scale)
    colour = read_view_image(view)
    if view.model in PINHOLE_MODELS:
        return colour, depth, np.array(view.K, dtype=np.float64)
    colour, K = undistort(view, colour)
    depth, _ = undistort(view, np.nan_to_num(depth, nan=0.0), interpolation="nearest")
    depth = depth.astype(np.float32)
    depth[depth <= 0] = np.nan
    return colour, depth, K


def default_voxel_size(views, depth_scale: float | None = None) -> float:
    """A voxel edge (world units) for ``views``: DEFAULT_VOXEL_PIXELS pixel footprints at
    the median of the views' median depths, or that depth / MAX_VOXELS_PER_DEPTH if larger."""
    medians, footprints = [], []
    for v in views:
        z = read_view_depth(v, depth_scale)
        m = float(np.nanmedian(z))
        medians.append(m)
        footprints.append(m / float(v.K[0, 0]))
    depth = float(np.median(medians))
    return max(DEFAULT_VOXEL_PIXELS * float(np.median(footprints)), depth / MAX_VOXELS_PER_DEPTH)


def fuse_tsdf(capture: Capture, voxel_size: float | None = None, depth_scale=None, max_depth=None) -> Mesh:
    """Fuse the depth maps of ``capture``'s views into one coloured triangle mesh.

    voxel_size: voxel edge in world units, > 0; None: ``default_voxel_size`` (reads the
    depth maps once more). depth_scale: world units per step of integer depth files, > 0;
    None: the capture's own (instant-ngp's integer_depth_scale) or millimetres -> metres.
    max_depth: depths beyond this (world units, > 0) are left out; None keeps all.

    Returns a Mesh in the capture's world units and axes (not rotated to y up): float32
    positions, faces wound so their normals face the cameras that saw them, vertex colours
    the photos' as linear RGBA float32 in [0, 1]. Uses only the views that have a depth
    map; InputError when none has, or when the fusion finds no surface.
    """
    voxel = _positive("voxel_size", voxel_size)
    scale = _positive("depth_scale", depth_scale)
    far = _positive("max_depth", max_depth)
    views = [v for v in capture.views if v.depth_path is not None]
    if not views:
        raise InputError(capture.root, f"none of the capture's {len(capture.views)} views has a depth map; "
                                       "TSDF fusion needs them")
    scale = scale if scale is not None else capture.depth_scale
    from ..extras import require

    o3d = require("tsdf", capture.root)
    import open3d.core as o3c
    if voxel is None:
        voxel = default_voxel_size(views, scale)
    f32 = o3c.float32
    grid = o3d.t.geometry.VoxelBlockGrid(attr_names=("tsdf", "weight", "color"), attr_dtypes=(f32, f32, f32),
                                         attr_channels=((1,), (1,), (3,)), voxel_size=voxel,
                                         block_resolution=BLOCK_RESOLUTION, block_count=INITIAL_BLOCK_COUNT,
                                         device=o3c.Device("CPU:0"))
    integrated = 0
    for v in views:
        rgb, depth, K = pinhole_rgbd(v, scale)
        z = np.nan_to_num(depth, nan=0.0).astype(np.float32)
        if far is not None:
            z[z > far] = 0.0
        if not (z > 0).any():
            continue
        z_max = float(z.max()) * 2.0  # every depth left is integrated; `far` has cut the rest
        linear = srgb_to_linear(rgb.astype(np.float32) / np.float32(np.iinfo(np.uint8).max))
        depth_image = o3d.t.geometry.Image(o3c.Tensor(np.ascontiguousarray(z)))
        colour_image = o3d.t.geometry.Image(o3c.Tensor(np.ascontiguousarray(linear, dtype=np.float32)))
        k_open3d = np.array(K, dtype=np.float64)
        k_open3d[:2, 2] += OPEN3D_PIXEL_OFFSET
        intrinsic = o3c.Tensor(k_open3d, o3c.float64)
        extrinsic = o3c.Tensor(np.linalg.inv(v.camera_to_world), o3c.float64)  # world -> camera
        blocks = grid.compute_unique_block_coordinates(depth_image, intrinsic, extrinsic, 1.0, z_max, SDF_TRUNC_VOXELS)
        grid.integrate(blocks, depth_image, colour_image, intrinsic, extrinsic, 1.0, z_max, SDF_TRUNC_VOXELS)
        integrated += 1
    why = f"voxel {voxel:g}" + (f", max depth {far:g}" if far is not None else "")
    if not integrated:
        raise InputError(capture.root, f"no view has a depth to fuse ({why})")
    mesh = grid.extract_triangle_mesh(weight_threshold=MIN_WEIGHT)
    faces = mesh.triangle.indices.numpy().astype(np.int64) if "indices" in mesh.triangle else np.zeros((0, 3), np.int64)
    if len(faces) == 0:
        raise InputError(capture.root, f"TSDF fusion found no surface ({why})")
    rgb = np.clip(mesh.vertex.colors.numpy(), 0.0, 1.0)
    colors = np.concatenate([rgb, np.ones((len(rgb), 1), np.float32)], axis=1)
    return Mesh(positions=mesh.vertex.positions.numpy(), faces=faces, colors=colors, name="fused")
