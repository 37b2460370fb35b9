"""Render targets of one image size: what they are, when they are made, how they go.

The image alone (an 8-bit sRGB colour target and a depth renderbuffer) is made with the
size; the float intermediates (``aov``), the deferred G-buffer (``gbuffer``,
``gbuffer_aov``) and a snowfall's extra G-buffer target (``timeline``) are made on first
use, so an image alone never pays for them. If the driver refuses one, what was made for
it is released and one GLError says what and at which size.
"""

from __future__ import annotations

from contextlib import contextmanager

import moderngl

from ..errors import GLError
from .meshes import GL_SRGB8_ALPHA8


class Targets:
    """The targets of one (width, height) image of ``ctx``.

    image_fbo: image_tex (RGBA8 sRGB) + depth (renderbuffer). ``aov()``: colour, snow,
    position and normal textures (RGBA32F each, 64 bytes a pixel, in ``textures``) over the
    same depth, and method 2's colour-only layer framebuffer.
    """

    def __init__(self, ctx: moderngl.Context, size, renderer_name: str):
        self.ctx, self.size, self._name = ctx, tuple(size), renderer_name
        self.textures: list = []
        self.gbuffer_textures: list = []
        self.timeline_texture = None
        self._aov = self._gbuffer = self._gbuffer_aov = self._timeline = None
        with self._allocating("the image") as made:
            self.depth = made(ctx.depth_renderbuffer(self.size))
            self.image_tex = made(ctx.texture(self.size, 4, internal_format=GL_SRGB8_ALPHA8))
            self.image_fbo = made(ctx.framebuffer(color_attachments=[self.image_tex], depth_attachment=self.depth))

    @contextmanager
    def _allocating(self, what: str):
        """Yield ``made(obj) -> obj``, which records each GL object as it is made; if the
        driver refuses one, the objects of this block are released and a GLError says so."""
        objects = []

        def made(obj):
            objects.append(obj)
            return obj

        try:
            yield made
        except moderngl.Error as e:
            for obj in reversed(objects):
                obj.release()
            w, h = self.size
            raise GLError(f"{self._name} cannot make {what} at {w}x{h} pixels "
                          f"({str(e).strip()}); try a smaller size") from e

    @property
    def has_aov(self) -> bool:
        """Whether the intermediates were made (a draw with them happened at this size)."""
        return self._aov is not None

    def aov(self):
        """(all four float targets, the colour target alone) framebuffers, made on first use."""
        if self._aov is None:
            w, h = self.size
            with self._allocating("the intermediate arrays (64 bytes a pixel)") as made:
                tex = [made(self.ctx.texture((w, h), 4, dtype="f4")) for _ in range(4)]
                fbo = made(self.ctx.framebuffer(color_attachments=tex, depth_attachment=self.depth))
                # method 2's snow layer writes colour only, over the first pass's depth
                layer = made(self.ctx.framebuffer(color_attachments=tex[:1], depth_attachment=self.depth))
            self.textures, self._aov = tex, (fbo, layer)
        return self._aov

    def gbuffer(self):
        """Deferred shading's (G-buffer, coverage target alone) framebuffers, made on first
        use: the surface point (RGBA32F), the normal, albedo and face plane packed in
        RGBA32UI, and the snow's normal (R32UI), 36 bytes a pixel."""
        if self._gbuffer is None:
            with self._allocating("the G-buffer (36 bytes a pixel)") as made:
                tex = [made(self.ctx.texture(self.size, 4, dtype="f4")), made(self.ctx.texture(self.size, 4, dtype="u4")),
                       made(self.ctx.texture(self.size, 1, dtype="u4"))]
                for t in tex:
                    t.filter = (moderngl.NEAREST, moderngl.NEAREST)
                fb = self.ctx.framebuffer
                fbos = (made(fb(color_attachments=tex, depth_attachment=self.depth)),
                        made(fb(color_attachments=tex[:1])))
            self.gbuffer_textures, self._gbuffer = tex, fbos
        return self._gbuffer

    def gbuffer_aov(self):
        """With intermediates: (G-buffer + position and normal targets, colour + snow
        targets) framebuffers, made on first use."""
        if self._gbuffer_aov is None:
            self.gbuffer()
            self.aov()
            fb, d, tex = self.ctx.framebuffer, self.depth, self.gbuffer_textures
            with self._allocating("the G-buffer") as made:
                self._gbuffer_aov = (made(fb(color_attachments=[*tex, *self.textures[2:4]], depth_attachment=d)),
                                     made(fb(color_attachments=self.textures[:2], depth_attachment=d)))
        return self._gbuffer_aov

    def timeline(self):
        """A snowfall's (image, with-AOV) geometry framebuffers, which also hold the
        object-space point and residual (RGBA32F, 16 bytes a pixel more), made on first use."""
        if self._timeline is None:
            self.gbuffer_aov()
            fb, d, tex = self.ctx.framebuffer, self.depth, self.gbuffer_textures
            with self._allocating("a snowfall's G-buffer (16 bytes a pixel)") as made:
                obj = made(self.ctx.texture(self.size, 4, dtype="f4"))
                obj.filter = (moderngl.NEAREST, moderngl.NEAREST)
                fbos = (made(fb(color_attachments=[*tex, obj], depth_attachment=d)),
                        made(fb(color_attachments=[*tex, *self.textures[2:4], obj], depth_attachment=d)))
            self.timeline_texture, self._timeline = obj, fbos
        return self._timeline

    def release(self) -> None:
        """Release every target, framebuffers before what they draw into."""
        for r in [*(self._timeline or ()), *(self._gbuffer_aov or ()), *(self._gbuffer or ()), *(self._aov or ()),
                  self.image_fbo, self.timeline_texture, *self.gbuffer_textures, *self.textures,
                  self.image_tex, self.depth]:
            if r is not None:
                r.release()
        self._aov = self._gbuffer = self._gbuffer_aov = self._timeline = None
        self.textures, self.gbuffer_textures, self.timeline_texture = [], [], None
        self.image_fbo = self.image_tex = self.depth = None
