"""The sky pass (§4.1): the occlusion map, and the §6 packed ring made from it."""

from __future__ import annotations

import math
from dataclasses import dataclass

import moderngl
import numpy as np

from ..camera import SkyView, gl_bytes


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
        """The map and its projection for the CPU (vertex_snow.SkyData), read back once."""
        from ..vertex_snow import SkyData

        if getattr(self, "_data", None) is None:
            raw = np.frombuffer(self.depth.read(), dtype=np.float32).reshape(self.size, self.size)
            v = self.view
            self._data = SkyData(raw, v.matrix, v.rotation, v.extent, v.depth_range)
        return self._data

    def release(self):
        self.depth.release()


def render_sky_map(ctx: moderngl.Context, programs, gpu_scene, direction, size: int,
                   white: moderngl.Texture) -> SkyMap:
    """Render the scene's depth seen along ``direction`` into a size x size map, fitted
    tightly to the scene's vertices."""
    view = SkyView.fit(gpu_scene.scene.all_positions(), direction)
    depth = ctx.depth_texture((size, size))
    depth.compare_func = ""  # sample raw depths, not comparisons
    depth.filter = (moderngl.NEAREST, moderngl.NEAREST)
    depth.repeat_x = depth.repeat_y = False
    fbo = ctx.framebuffer(depth_attachment=depth)
    with ctx.scope(fbo, enable=moderngl.DEPTH_TEST):
        ctx.viewport = (0, 0, size, size)
        fbo.clear(depth=1.0)
        for i, mesh in enumerate(gpu_scene.meshes):
            cutout = mesh.alpha_cutoff >= 0.0
            prog = programs.get("sky.glsl", ALPHA_CUTOUT=int(cutout))
            prog["u_sky_matrix"].write(gl_bytes(view.matrix))
            if cutout:
                (mesh.texture if mesh.texture is not None else white).use(0)
                prog["u_albedo"].value = 0
                prog["u_alpha_cutoff"].value = mesh.alpha_cutoff
            gpu_scene.vertex_array(i, prog).render(moderngl.TRIANGLES)
    fbo.release()
    return SkyMap(depth, view, size)


def ring_offsets(ring_samples: int, radius_world: float, extent, size: int) -> np.ndarray:
    """(ring_samples, 2) int32: the ring's offsets in whole map texels, evenly spaced on
    a circle of ``radius_world`` world units (the map covers ``extent`` world units)."""
    k = np.arange(ring_samples)
    angle = 2.0 * math.pi * k / max(ring_samples, 1)
    texels = np.array([size / extent[0], size / extent[1]]) * radius_world
    off = np.stack([np.cos(angle) * texels[0], np.sin(angle) * texels[1]], axis=1)
    # a sample more than a map away lands outside it either way (and int32 must not overflow)
    return np.rint(np.clip(off, -2 * size, 2 * size)).astype(np.int32)


def pack_ring(ctx: moderngl.Context, programs, sky: SkyMap, offsets: np.ndarray) -> list:
    """§6: RGBA float textures holding the map's depth at the ring offsets, four a texel."""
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
    vao = ctx.vertex_array(prog, [])
    with ctx.scope(fbo):
        ctx.viewport = (0, 0, sky.size, sky.size)
        vao.render(moderngl.TRIANGLES, vertices=3)
    vao.release()
    fbo.release()
    return textures
