"""The splat pass (gl/shaders/splat.glsl): Gaussians sorted on the CPU, front to back,
drawn as instanced quads into a camera's targets or an occlusion map.

``upload`` puts one set of Gaussians on the GPU (storage buffers, read by index);
``order`` sorts the ones in front of a view; ``draw`` draws them. Which way the pixels
are composited (``fetch``: reading the sums so far, for the exact median surface; or
blending, in core GL) is the context's: ``has_fetch``.
"""

from __future__ import annotations

from dataclasses import dataclass

import moderngl
import numpy as np

#: The extension that lets a fragment read its pixel's values so far (Mesa has it).
FETCH_EXTENSION = "GL_EXT_shader_framebuffer_fetch"
#: The accumulated opacity at which a pixel meets its surface (the median depth), as
#: splat.glsl's MEDIAN: where a pixel never reaches it, it shows no surface.
MEDIAN_OPACITY = 0.5
#: Storage-buffer bindings, as splat.glsl declares them.
BIND_MEANS, BIND_SHAPES, BIND_ORDER, BIND_TERMS, _, BIND_SH = range(6)


def has_fetch(ctx: moderngl.Context) -> bool:
    """Whether ``ctx`` lets a fragment read its pixel (the exact median surface)."""
    return FETCH_EXTENSION in ctx.extensions


@dataclass
class SplatBuffers:
    """One set of Gaussians on the GPU: storage buffers of means and opacity (n, 4), the
    shapes (n, 8: the unit quaternion w x y z, the axis lengths and a pad), the snow's
    terms (n, 4: f_p, f_e, f_inc, thickness) and the SH coefficients (n, k, 3), all
    float32; ``count`` n, ``sh_coeffs`` k. The shader makes each covariance and normal."""

    means: moderngl.Buffer
    shapes: moderngl.Buffer
    terms: moderngl.Buffer
    sh: moderngl.Buffer
    count: int
    sh_coeffs: int

    def release(self) -> None:
        for b in (self.means, self.shapes, self.terms, self.sh):
            b.release()


def upload(ctx: moderngl.Context, gaussians, terms: np.ndarray | None = None) -> SplatBuffers:
    """``gaussians`` (splat.gaussians.Gaussians) on the GPU. terms: (n, 4) float32 per
    Gaussian (f_p, f_e, f_inc, snow depth), zeros if None."""
    n = len(gaussians)
    means = np.empty((n, 4), np.float32)
    means[:, :3], means[:, 3] = gaussians.means, gaussians.opacities
    shapes = np.zeros((n, 8), np.float32)
    shapes[:, :4], shapes[:, 4:7] = gaussians.rotations, gaussians.scales
    terms = np.zeros((n, 4), np.float32) if terms is None else terms
    buf = lambda a: ctx.buffer(np.ascontiguousarray(a, np.float32).tobytes() or b"\0" * 16)  # noqa: E731
    return SplatBuffers(buf(means), buf(shapes), buf(terms), buf(gaussians.sh), n, gaussians.sh.shape[1])


def order(depth: np.ndarray, near: float | None = None) -> np.ndarray:
    """(m,) uint32 the Gaussians to draw, nearest first: ``depth`` (n,) their depths along
    the view (camera: view depth; sky: map depth), those at or behind ``near`` left out.
    A stable sort, so equal depths keep the file's order (the same pixels every time)."""
    keep = np.flatnonzero(depth > near) if near is not None else np.arange(len(depth))
    return keep[np.argsort(depth[keep], kind="stable")].astype(np.uint32)


def draw(kit, buffers: SplatBuffers, drawn: np.ndarray, view: np.ndarray, size, *, sky: bool,
         fetch: bool, proj: np.ndarray | None = None, eye=None, sh_frame=None, aovs: bool = True) -> None:
    """Draw the Gaussians ``drawn`` ((m,) uint32, front to back: ``order``) into the bound
    framebuffer (its viewport ``size``): with ``sky``, the occlusion map's one target
    through ``view`` (world -> sky clip, (4, 4)); else the camera's four (colour, snow,
    position, normal; the colour alone without ``aovs``) through ``view`` and ``proj``, from
    ``eye`` (3,), the SH evaluated in the file's axes (``sh_frame``: (3, 3) world -> file). The targets hold the sums so
    far: cleared to zero (the sky's to (0, 1)) before the first draw."""
    ctx = kit.ctx
    if len(drawn) == 0:
        return
    prog = kit.programs.get("splat.glsl", FETCH=int(fetch), SKY=int(sky), SH_COEFFS=buffers.sh_coeffs,
                            AOVS=int(aovs and not sky), MEDIAN=MEDIAN_OPACITY)
    order_buffer = ctx.buffer(np.ascontiguousarray(drawn, np.uint32).tobytes())
    try:
        binds = [(buffers.means, BIND_MEANS), (buffers.shapes, BIND_SHAPES), (order_buffer, BIND_ORDER)]
        if not sky:
            binds += [(buffers.terms, BIND_TERMS), (buffers.sh, BIND_SH)]
        for buffer, binding in binds:
            buffer.bind_to_storage_buffer(binding)
        uniforms = {"u_view": view, "u_size": np.asarray(size, np.float32)}
        if not sky:
            uniforms.update({"u_proj": proj, "u_view_inverse": np.linalg.inv(np.asarray(view, np.float64)),
                             "u_eye": eye, "u_sh_frame": np.eye(3) if sh_frame is None else sh_frame})
        for name, value in uniforms.items():
            if name in prog:  # (the compiler drops what a variant does not read: u_sh_frame at degree 0)
                # GL's matrices are column-major: the transpose's bytes
                prog[name].write(np.ascontiguousarray(np.asarray(value, np.float32).T).tobytes())
        ctx.disable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
        if fetch:
            ctx.disable(moderngl.BLEND)
        else:  # the "under" operator: each target's alpha is the opacity so far
            ctx.enable(moderngl.BLEND)
            ctx.blend_equation = moderngl.FUNC_ADD
            ctx.blend_func = moderngl.ONE_MINUS_DST_ALPHA, moderngl.ONE
        kit.empty_vao(prog).render(moderngl.TRIANGLE_STRIP, vertices=4, instances=len(drawn))
    finally:
        ctx.disable(moderngl.BLEND)
        ctx.blend_func = moderngl.DEFAULT_BLENDING
        order_buffer.release()
