"""Deferred shading: a geometry pass into the G-buffer, then one full-screen resolve.

The geometry pass (gbuffer.glsl) stores each pixel's surface point, normal and albedo
(with intermediates, straight into the position and normal targets too); the resolve
(resolve.glsl) evaluates the snow once per covered pixel, with the same equations as the
forward pass (snow_terms.glsl); the paper's receiver slope comes from the plane of each
pixel's triangle, which the geometry pass stores. A snowfall's G-buffer also holds the
object-space point and residual.
"""

from __future__ import annotations

import moderngl

from . import surface


def draw_deferred(kit, targets, gpu_scene, camera, params, inputs: surface.SurfaceInputs, write_aovs: bool,
                  displace: int, timeline: bool = False, mark=lambda name: None) -> None:
    """Both passes into ``targets`` (gl.targets.Targets): the image target, or with
    ``write_aovs`` the intermediates. ``displace``: 1 for method 1, else 0. ``mark(name)``
    is called after each pass (the renderer's profile)."""
    ctx = kit.ctx
    image_geometry, coverage = targets.gbuffer()
    aov_geometry, aov_resolve = targets.gbuffer_aov() if write_aovs else (None, None)
    if timeline:
        image_geometry, aov_geometry = targets.timeline()
    w, h = targets.size
    aspect = w / h
    # coverage 0 where nothing is drawn (the depth is cleared with the targets already,
    # and the packed target is only read where something was drawn)
    with ctx.scope(coverage):
        ctx.viewport = (0, 0, w, h)
        coverage.clear(0.0, 0.0, 0.0, 0.0)
    geometry = aov_geometry if write_aovs else image_geometry
    with ctx.scope(geometry, enable=moderngl.DEPTH_TEST):
        ctx.viewport = (0, 0, w, h)
        surface.draw(kit, gpu_scene,
                     surface.defines(params, write_aovs, displace=displace, control=inputs.has_control,
                                     timeline=timeline),
                     lambda prog: surface.set_uniforms(prog, camera, aspect, params, inputs),
                     camera=camera, aspect=aspect, program="gbuffer.glsl",
                     thickness=inputs.thickness if displace == 1 else 0.0)
    mark("geometry")
    target = aov_resolve if write_aovs else targets.image_fbo
    with ctx.scope(target, enable=moderngl.DEPTH_TEST):
        ctx.viewport = (0, 0, w, h)
        # only where the geometry pass drew (depth < 1): the triangle lies at depth 1
        ctx.depth_func = ">"
        target.depth_mask = False
        try:
            gbuffer = [*targets.gbuffer_textures, targets.timeline_texture] if timeline else targets.gbuffer_textures
            surface.resolve(kit, camera, aspect, targets.size, params, inputs, gbuffer, write_aovs,
                            timeline=timeline)
        finally:  # the next draw must find the usual state even after an error here
            target.depth_mask = True
            ctx.depth_func = "<"
    mark("resolve")
