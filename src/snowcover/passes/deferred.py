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

from ..snow.plan import Layer
from . import surface


def draw_deferred(kit, targets, gpu_scene, camera, params, inputs: surface.SurfaceInputs, plan,
                  mark=lambda name: None) -> None:
    """Both passes into ``targets`` (gl.targets.Targets): the image target, or with
    ``plan.write_aovs`` the intermediates (plan: snow.plan.Plan, its shading deferred;
    its displacement moves the geometry pass's vertices). ``mark(name)`` is called after
    each pass (the renderer's clock, gl.kit.PassClock)."""
    ctx = kit.ctx
    write_aovs = plan.write_aovs
    image_geometry, coverage = targets.gbuffer()
    aov_geometry, aov_resolve = targets.gbuffer_aov() if write_aovs else (None, None)
    if plan.timeline:
        image_geometry, aov_geometry = targets.timeline()
    w, h = targets.size
    aspect = w / h
    # coverage 0 where nothing is drawn (the depth is cleared with the targets already,
    # and the packed target is only read where something was drawn)
    with ctx.scope(coverage):
        ctx.viewport = (0, 0, w, h)
        coverage.clear(0.0, 0.0, 0.0, 0.0)
    geometry = aov_geometry if write_aovs else image_geometry
    layer = Layer("surface", plan.displacement, write_aovs)
    with ctx.scope(geometry, enable=moderngl.DEPTH_TEST):
        ctx.viewport = (0, 0, w, h)
        surface.draw(kit, gpu_scene, surface.layer_switches(params, inputs, plan, layer),
                     lambda prog: surface.set_uniforms(prog, camera, aspect, params, inputs),
                     camera=camera, aspect=aspect, program="gbuffer.glsl",
                     thickness=inputs.thickness if plan.displacement == "method1" else 0.0)
    mark("geometry")
    target = aov_resolve if write_aovs else targets.image_fbo
    with ctx.scope(target, enable=moderngl.DEPTH_TEST):
        ctx.viewport = (0, 0, w, h)
        # only where the geometry pass drew (depth < 1): the triangle lies at depth 1
        ctx.depth_func = ">"
        target.depth_mask = False
        try:
            gbuffer = targets.gbuffer_textures
            if plan.timeline:
                gbuffer = [*gbuffer, targets.timeline_texture]
            surface.resolve(kit, camera, aspect, targets.size, params, inputs, gbuffer, plan)
        finally:  # the next draw must find the usual state even after an error here
            target.depth_mask = True
            ctx.depth_func = "<"
    mark("resolve")
