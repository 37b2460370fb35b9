"""The sky pass (§4.1): the occlusion map, and the §6 packed ring made from it.

With some meshes moving (a snowfall), a map is drawn over a layer of the meshes that stay,
and only where the movers were or are is that layer restored and the movers drawn again:
``MapRedraw`` is that record, kept between draws beside the map it describes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import moderngl
import numpy as np

from ..camera import SkyView, gl_bytes
from ..errors import ParamError

#: Most GPU memory the §6 packed ring textures may take, bytes (RGBA float32 per block).
MAX_PACKED_RING_BYTES = 2 * 1024 ** 3


@dataclass
class SkyMap:
    """The occlusion map of one scene along one direction.

    depth: depth texture (size, size), nearest filtering, 0 = nearest the sky.
    view: the fitted parallel projection (world -> sky clip space).
    """

    depth: moderngl.Texture
    view: SkyView
    size: int

    def read(self) -> np.ndarray:
        """(size, size) float32 depth in [0, 1], map row 0 at the top (north, world -z)."""
        raw = np.frombuffer(self.depth.read(), dtype=np.float32)
        return raw.reshape(self.size, self.size)[::-1].copy()

    def data(self):
        """The map and its projection for the CPU (snow.skydata.SkyData), read back once."""
        from ..snow.skydata import SkyData

        if getattr(self, "_data", None) is None:
            raw = np.frombuffer(self.depth.read(), dtype=np.float32).reshape(self.size, self.size)
            v = self.view
            self._data = SkyData(raw, v.matrix, v.rotation, v.extent, v.depth_range)
        return self._data

    def release(self):
        self.depth.release()


def render_sky_map(kit, gpu_scene, direction, size: int, fit_points=None, reuse: SkyMap | None = None,
                   only=None, base: SkyMap | None = None, restore=None, view: SkyView | None = None) -> SkyMap:
    """Render the scene's depth seen along ``direction`` into a size x size map, fitted
    tightly to the scene's vertices (or to ``fit_points`` (k, 3): a snowfall fits it to
    everywhere its meshes go, so the map's texels stay put while one moves), each mesh in
    its pose (``GpuScene.set_pose``); ``kit``: gl.kit.Kit. ``reuse``: a map whose texture is drawn over again
    (released at another size); ``only``: per mesh, whether to draw it (default all);
    ``base``: a map of the same fit to start from instead of an empty one (the meshes that
    stay, drawn once, under the ones that move); ``restore``: (x0, y0, x1, y1) texels, the
    only part of ``reuse`` to take from ``base`` again (where the moving meshes were: the
    rest of ``reuse`` already holds ``base``)."""
    ctx, programs = kit.ctx, kit.programs
    if view is None:  # (given: the projection of a map it was fitted for already)
        points = gpu_scene.scene.all_positions() if fit_points is None else fit_points
        view = SkyView.fit(points, direction)
    if reuse is not None and reuse.size == size:  # drawn over again: no new texture to make
        depth = reuse.depth
    else:
        if reuse is not None:
            reuse.release()
        depth = ctx.depth_texture((size, size))
        depth.compare_func = ""  # sample raw depths, not comparisons
        depth.filter = (moderngl.NEAREST, moderngl.NEAREST)
        depth.repeat_x = depth.repeat_y = False
    fbo = ctx.framebuffer(depth_attachment=depth)
    with ctx.scope(fbo, enable=moderngl.DEPTH_TEST):
        ctx.viewport = (0, 0, size, size)
        if base is None:
            fbo.clear(depth=1.0)
        elif restore is not None:
            x0, y0, x1, y1 = restore
            if x1 > x0 and y1 > y0:
                ctx.scissor = (x0, y0, x1 - x0, y1 - y0)
                try:
                    _copy_depth(kit, base.depth)
                finally:
                    ctx.scissor = None
        else:
            _copy_depth(kit, base.depth)
        ctx.front_face, ctx.cull_face = "ccw", "back"
        for i, mesh in enumerate(gpu_scene.meshes):
            if only is not None and not only[i]:
                continue
            # a closed mesh's faces turned from the sky lie behind its faces turned to it:
            # skipping them leaves the map as it is, at less rasterising
            if mesh.closed:
                ctx.enable(moderngl.CULL_FACE)
            else:
                ctx.disable(moderngl.CULL_FACE)
            cutout = mesh.alpha_cutoff >= 0.0
            prog = programs.get("sky.glsl", ALPHA_CUTOUT=int(cutout))
            prog["u_sky_matrix"].write(gl_bytes(view.matrix))
            mesh.set_uniforms(prog)
            if cutout:
                (mesh.texture if mesh.texture is not None else kit.white).use(0)
                prog["u_albedo"].value = 0
                prog["u_alpha_cutoff"].value = mesh.alpha_cutoff
            gpu_scene.vertex_array(i, prog).render(moderngl.TRIANGLES, vertices=3 * mesh.triangles)  # (no skirts)
        ctx.disable(moderngl.CULL_FACE)
        if gpu_scene.shelter is not None and base is None:  # (over a base: the base holds it, as it stays)
            _draw_shelter(programs, gpu_scene.shelter, view)
    fbo.release()
    return SkyMap(depth, view, size)


def _draw_shelter(programs, shelter, view) -> None:
    """Draw the scene's shelter (Scene.shelter: never moved, no cut-outs) into the bound map."""
    prog = programs.get("sky.glsl", ALPHA_CUTOUT=0)
    prog["u_sky_matrix"].write(gl_bytes(view.matrix))
    for i, mesh in enumerate(shelter.meshes):
        mesh.set_uniforms(prog)
        shelter.vertex_array(i, prog).render(moderngl.TRIANGLES, vertices=3 * mesh.triangles)


@dataclass
class MapRedraw:
    """One map's record between draws (the sky's, or a melt's sun map).

    movers: (the still layer's generation, the texels the movers covered) at the last draw
    over that layer, or None; drawn: (the generation of the map that was drawn over, the
    texels redrawn, None for the whole map) at the last draw, or None.
    """

    movers: tuple | None = None
    drawn: tuple | None = None

    def restore(self, layer: int, now: tuple, old: SkyMap | None, size: int) -> tuple | None:
        """The texels of ``old`` (the map about to be drawn over) to take from the still layer
        of generation ``layer`` again, the movers now covering ``now``: where they were and
        are, if ``old`` is of that layer and ``size``; else None, the whole layer. Recorded."""
        restore = None
        if self.movers is not None and self.movers[0] == layer and old is not None and old.size == size:
            restore = union(self.movers[1], now)
        self.movers = (layer, now)
        return restore


def moving_corners(scene, pose) -> np.ndarray:
    """(k, 3) world corners of the boxes of the meshes ``pose`` moves, where it puts them."""
    out = []
    for mesh, t in zip(scene.meshes, pose.transforms):
        if t is not None:
            lo, hi = mesh.bounds
            box = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
            out.append(box @ np.asarray(t)[:3, :3].T + np.asarray(t)[:3, 3])
    return np.concatenate(out) if out else np.zeros((0, 3))


def footprint(view: SkyView, corners: np.ndarray, size: int) -> tuple:
    """(x0, y0, x1, y1) texels of the map covered by world points ``corners`` (k, 3) (the
    boxes of moving meshes), a texel wider on every side, clamped to the map."""
    if not len(corners):
        return (0, 0, 0, 0)
    clip = corners @ view.matrix[:3, :3].T + view.matrix[:3, 3]
    uv = (clip[:, :2] * 0.5 + 0.5) * size
    x0, y0 = np.floor(uv.min(axis=0)).astype(int) - 1
    x1, y1 = np.ceil(uv.max(axis=0)).astype(int) + 1
    return (int(np.clip(x0, 0, size)), int(np.clip(y0, 0, size)), int(np.clip(x1, 0, size)), int(np.clip(y1, 0, size)))


def union(a: tuple, b: tuple) -> tuple:
    """The smallest texel rectangle holding both (an empty one counts for nothing)."""
    if a[2] <= a[0] or a[3] <= a[1]:
        return b
    if b[2] <= b[0] or b[3] <= b[1]:
        return a
    return (min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3]))


def _copy_depth(kit, depth: moderngl.Texture):
    """Write ``depth`` into the bound framebuffer's depth, texel for texel."""
    prog = kit.programs.get("sky_copy.glsl", pin=True)
    depth.use(0)
    prog["u_depth"].value = 0
    kit.ctx.depth_func = "1"  # always: every texel written
    try:
        kit.empty_vao(prog).render(moderngl.TRIANGLES, vertices=3)
    finally:
        kit.ctx.depth_func = "<"


def ring_offsets(ring_samples: int, radius_world: float, extent, size: int) -> np.ndarray:
    """(ring_samples, 2) int32: the ring's offsets in whole map texels, evenly spaced on
    a circle of ``radius_world`` world units (the map covers ``extent`` world units)."""
    k = np.arange(ring_samples)
    angle = 2.0 * math.pi * k / max(ring_samples, 1)
    texels = np.array([size / extent[0], size / extent[1]]) * radius_world
    off = np.stack([np.cos(angle) * texels[0], np.sin(angle) * texels[1]], axis=1)
    # a sample more than a map away lands outside it either way (and int32 must not overflow)
    return np.rint(np.clip(off, -2 * size, 2 * size)).astype(np.int32)


def check_packed_ring(params) -> None:
    """Refuse, before any work, a §6 packed ring too big for the GPU's memory."""
    if params.packed_ring and params.ring_samples > 0:
        need = params.map_size ** 2 * 16 * ((params.ring_samples + 3) // 4)
        if need > MAX_PACKED_RING_BYTES:
            raise ParamError(f"packed_ring with map_size {params.map_size} and {params.ring_samples} "
                             f"ring samples needs {need / 1024 ** 3:.1f} GB of textures (limit "
                             f"{MAX_PACKED_RING_BYTES / 1024 ** 3:.0f} GB); use a smaller map or "
                             "fewer samples")


def pack_ring(kit, sky: SkyMap, offsets: np.ndarray) -> list:
    """§6: RGBA float textures holding the map's depth at the ring offsets, four a texel."""
    ctx, programs = kit.ctx, kit.programs
    k = len(offsets)
    blocks = (k + 3) // 4
    textures = []
    for _ in range(blocks):
        t = ctx.texture((sky.size, sky.size), 4, dtype="f4")
        t.filter = (moderngl.NEAREST, moderngl.NEAREST)
        t.repeat_x = t.repeat_y = False
        textures.append(t)
    fbo = ctx.framebuffer(color_attachments=textures)
    prog = programs.get("ring_pack.glsl", RING_SAMPLES=k)
    prog["u_ring"].write(offsets.astype(np.int32).tobytes())
    sky.depth.use(0)
    prog["u_sky_depth"].value = 0
    with ctx.scope(fbo):
        ctx.viewport = (0, 0, sky.size, sky.size)
        kit.empty_vao(prog).render(moderngl.TRIANGLES, vertices=3)
    fbo.release()
    return textures
