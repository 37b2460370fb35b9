"""The sky over a splat (§4.1 for Gaussians): the occlusion map drawn from above through the
Gaussians, floaters left out.

A map texel's depth is where the opacity accumulated from the sky first reaches 1/2
(passes/splat.py; the depth 1, open, where it never does). A floater, what a capture's
training leaves in the air, is a Gaussian with few others near it, or one too faint to
matter: ``floaters`` finds them, and they shelter nothing.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from ..passes import splat as splat_pass
from ..snow.skydata import SkyData

#: The floater filter's cell side, in the splat's typical Gaussian size (the median of
#: each Gaussian's longest axis): a Gaussian counts its neighbours in the 3 x 3 x 3 cells
#: round its own.
FLOATER_CELL_SIZES = 4.0
#: A Gaussian with fewer Gaussians than this in those 27 cells (itself included) is isolated.
FLOATER_MIN_NEIGHBOURS = 8
#: A Gaussian fainter than this peak opacity shelters nothing either.
FAINT_OPACITY = 0.1
#: Most cells the filter's count grid may hold; coarser cells beyond (memory: 4 bytes each),
#: each try this many times as wide as the last.
MAX_FILTER_CELLS, CELL_GROWTH = 1 << 25, 1.5


def floaters(gaussians) -> np.ndarray:
    """(n,) bool: the Gaussians that shelter nothing: isolated (fewer than
    FLOATER_MIN_NEIGHBOURS in the 27 cells of FLOATER_CELL_SIZES typical sizes round them)
    or faint (peak opacity under FAINT_OPACITY)."""
    means = gaussians.means.astype(np.float64)
    typical = float(np.median(gaussians.scales.max(axis=1)))
    lo, hi = means.min(axis=0), means.max(axis=0)
    cell = max(FLOATER_CELL_SIZES * typical, 1e-9)
    while np.prod(np.floor((hi - lo) / cell) + 3) > MAX_FILTER_CELLS:
        cell *= CELL_GROWTH
    index = np.floor((means - lo) / cell).astype(np.int64) + 1
    shape = tuple(index.max(axis=0) + 2)
    counts = np.bincount(np.ravel_multi_index(tuple(index.T), shape), minlength=int(np.prod(shape)))
    counts = counts.reshape(shape).astype(np.int32)
    around = ndimage.convolve(counts, np.ones((3, 3, 3), np.int32), mode="constant")
    isolated = around[tuple(index.T)] < FLOATER_MIN_NEIGHBOURS
    return isolated | (gaussians.opacities < FAINT_OPACITY)


def sky_map(kit, buffers, gaussians, view, size: int, keep: np.ndarray) -> SkyData:
    """The occlusion map of the Gaussians ``keep`` ((n,) bool) of ``gaussians`` on the GPU
    as ``buffers`` (passes.splat.SplatBuffers), seen through ``view`` (camera.SkyView),
    ``size`` texels a side, as snow.skydata.SkyData (depth (size, size) float32 in [0, 1],
    1 where nothing reaches opacity 1/2)."""
    import moderngl

    ctx = kit.ctx
    m = np.asarray(view.matrix, np.float64)
    depth = gaussians.means.astype(np.float64) @ m[2, :3] + m[2, 3]  # clip z: -1 at the sky
    drawn = splat_pass.order(np.where(keep, depth, np.inf))
    drawn = drawn[np.isfinite(depth[drawn]) & keep[drawn]]
    fetch = splat_pass.has_fetch(ctx)
    # (median depth, 1 - T); blended, (sum a T d, ., ., 1 - T): the "under" operator needs alpha
    components = 2 if fetch else 4
    tex = ctx.texture((size, size), components, dtype="f4")
    fbo = ctx.framebuffer(color_attachments=[tex])
    try:
        with ctx.scope(fbo):
            ctx.viewport = (0, 0, size, size)
            fbo.clear(1.0, 0.0, 0.0, 0.0) if fetch else fbo.clear(0.0, 0.0, 0.0, 0.0)
            splat_pass.draw(kit, buffers, drawn, m, (size, size), sky=True, fetch=fetch)
        # with fetch the depth alone (its red channel) is read back
        raw = np.frombuffer(fbo.read(components=1 if fetch else 4, dtype="f4"), np.float32)
        raw = raw.reshape(size, size, 1 if fetch else 4)
    finally:
        fbo.release()
        tex.release()
        ctx.blend_func = moderngl.DEFAULT_BLENDING
    if fetch:
        out = raw[..., 0].copy()
    else:  # blended: the opacity-weighted mean depth where the opacity reaches 1/2
        out = np.where(raw[..., 3] >= splat_pass.MEDIAN_OPACITY, raw[..., 0] / np.maximum(raw[..., 3], 1e-12), 1.0).astype(np.float32)
    return SkyData(np.ascontiguousarray(out), view.matrix, view.rotation, view.extent, view.depth_range)
