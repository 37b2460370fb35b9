"""The exposure at half resolution (``exposure_resolution = "half"``): exposure_half.glsl
finds the raw exposure share for one pixel in each 2 x 2 block of the G-buffer, and
resolve.glsl brings it to every pixel, keeping to one surface. Owns its two targets."""

from __future__ import annotations

import moderngl

from .surface import GBUFFER_SAMPLERS, UNIT_GBUFFER, _set, set_snow_uniforms

#: Texture units of the two half-resolution targets as the resolve reads them (the
#: G-buffer's are 13..15 in passes.surface).
UNIT_HALF = (16, 17)
HALF_SAMPLERS = ("u_half_point", "u_half_normal")
#: Bytes a half-resolution pixel: point and share, normal and coverage, RGBA32F each.
HALF_PIXEL_BYTES = 32


def half_size(size) -> tuple[int, int]:
    """The half-resolution image for a (w, h) image: each side halved, rounded up."""
    return ((size[0] + 1) // 2, (size[1] + 1) // 2)


class HalfExposure:
    """exposure_half.glsl's targets, made on first use for an image size and kept while it
    holds: (w/2, h/2) RGBA32F of the sampled surface point (xyz) and its share (w, in
    [0, 1]), and RGBA32F of its unit normal and coverage (mesh index + 1; 0: none)."""

    def __init__(self, ctx):
        self.ctx = ctx
        self.size = None          # the full image size the targets are for
        self.textures = []
        self.fbo = self.mask_fbo = self.depth = None
        self.vaos = {}

    def _targets(self, size):
        if self.size != tuple(size):
            self.release()
            textures = [self.ctx.texture(half_size(size), 4, dtype="f4") for _ in range(2)]
            for t in textures:
                t.filter = (moderngl.NEAREST, moderngl.NEAREST)
            self.textures = textures
            self.depth = self.ctx.depth_renderbuffer(half_size(size))
            self.mask_fbo = self.ctx.framebuffer(depth_attachment=self.depth)
            self.fbo = self.ctx.framebuffer(color_attachments=textures, depth_attachment=self.depth)
            self.size = tuple(size)
        return self.fbo

    def draw(self, programs, defines: dict, params, inputs, gbuffer, size):
        """The share of every block of the G-buffer ``gbuffer`` (its base and surface
        textures, at ``size``) into the targets. ``defines``: passes.surface.defines()."""
        fbo = self._targets(size)
        keep = ("RING_SAMPLES", "PACKED_RING", "RIM_BLOCKER", "HAS_CONTROL", "SLOPE_FROM_DERIVATIVES")
        kept = {k: v for k, v in defines.items() if k in keep}
        mask, share = (programs.get("exposure_half.glsl", **kept, MASK=m) for m in (1, 0))
        for prog in (mask, share):
            _set(prog, "u_full_size", tuple(int(s) for s in size))
            for unit, name, tex in zip(UNIT_GBUFFER, GBUFFER_SAMPLERS, gbuffer):
                tex.use(unit)
                _set(prog, name, unit)
        set_snow_uniforms(share, params, inputs)
        ctx = self.ctx
        with ctx.scope(fbo):  # blocks the share pass skips must hold no old sample
            ctx.viewport = (0, 0, *half_size(size))
            fbo.clear(0.0, 0.0, 0.0, 0.0)
        with ctx.scope(self.mask_fbo, enable=moderngl.DEPTH_TEST):
            ctx.viewport = (0, 0, *half_size(size))
            ctx.depth_func = "1"  # always: every block marked
            try:
                self._vao(mask).render(moderngl.TRIANGLES, vertices=3)
            finally:
                ctx.depth_func = "<"
        with ctx.scope(fbo, enable=moderngl.DEPTH_TEST):
            ctx.viewport = (0, 0, *half_size(size))
            ctx.depth_func = ">"  # the triangle lies at depth 1: only the marked blocks
            fbo.depth_mask = False
            try:
                self._vao(share).render(moderngl.TRIANGLES, vertices=3)
            finally:
                fbo.depth_mask = True
                ctx.depth_func = "<"

    def _vao(self, prog):
        vao = self.vaos.get(prog.glo)
        if vao is None:
            vao = self.vaos[prog.glo] = self.ctx.vertex_array(prog, [])
        return vao

    def bind(self, prog):
        """The targets as the resolve's ``u_half_point`` and ``u_half_normal``."""
        for unit, name, tex in zip(UNIT_HALF, HALF_SAMPLERS, self.textures):
            tex.use(unit)
            _set(prog, name, unit)
        _set(prog, "u_half_size", half_size(self.size))

    def release(self):
        for r in [self.fbo, self.mask_fbo, self.depth, *self.textures, *self.vaos.values()]:
            if r is not None:
                r.release()
        self.fbo = self.mask_fbo = self.depth = None
        self.textures, self.vaos, self.size = [], {}, None
