"""Per-vertex values as an image: what a melt's AOVs (melt.npy, sun.npy) are drawn with.

The surface pass shades per pixel what it can compute there; a snowfall's melt is state
per vertex (melt.py). This pass draws the scene again from the same camera, each mesh
where the draw put it (its pose, method 1's offsets at the draw's thickness), with two
values per vertex interpolated across faces, and reads them back.
"""

from __future__ import annotations

import moderngl
import numpy as np

from ..camera import gl_bytes
from ..gl.meshes import VERTEX_FORMAT

#: The shared vertex buffer read for its positions alone: the rest of each vertex skipped.
POSITIONS_ONLY = " ".join(["3f"] + [f"{int(f[0]) * 4}x" for f in VERTEX_FORMAT.split()[1:]])


def draw_values(kit, gpu_scene, camera, size, values: list, thickness: float = 0.0) -> np.ndarray:
    """(h, w, 2) float32, top row first: the values (per mesh (n, 2) float) of the surface
    each pixel sees, NaN on background. ``camera``: as drawn (Camera.for_image);
    ``thickness``: method 1's depth scale of the draw (0: undisplaced)."""
    ctx, (w, h) = kit.ctx, size
    prog = kit.programs.get("vertex_values.glsl")
    color = ctx.texture((w, h), 4, dtype="f4")
    depth = ctx.depth_renderbuffer((w, h))
    fbo = ctx.framebuffer(color_attachments=[color], depth_attachment=depth)
    buffers, vaos = [], []
    try:
        with ctx.scope(fbo, enable=moderngl.DEPTH_TEST):
            ctx.viewport = (0, 0, w, h)
            fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
            prog["u_view_proj"].write(gl_bytes(camera.projection(w / h) @ camera.view()))
            prog["u_thickness"].value = float(thickness)
            for mesh, v in zip(gpu_scene.meshes, values):
                buf = ctx.buffer(np.ascontiguousarray(v, dtype=np.float32).tobytes())
                buffers.append(buf)
                vao = ctx.vertex_array(prog, [(mesh.vbo, POSITIONS_ONLY, "in_position"), (mesh.offsets, "3f", "in_offset"),
                                              (buf, "2f", "in_values")],
                                       index_buffer=mesh.ibo, index_element_size=4)
                vaos.append(vao)
                mesh.set_uniforms(prog)
                vao.render(moderngl.TRIANGLES)
        raw = np.frombuffer(fbo.read(components=4, dtype="f4"), np.float32).reshape(h, w, 4)[::-1]
    finally:
        for r in (*vaos, *buffers, fbo, color, depth):
            r.release()
    return np.where(raw[..., 3:4] > 0.5, raw[..., :2], np.nan).astype(np.float32)


def melt_aovs(kit, frame, gpu_scene, camera, thickness: float, instant):
    """``frame`` (a Frame) with a melt's AOVs drawn in: ``melt`` (mm w.e. melted) and
    ``sun`` (the sun's share now, [0, 1]) of the surface each pixel sees, 0 off it, from
    ``instant``'s per-vertex state (snowfall.Instant, with melt), drawn as the frame was
    (``camera`` as drawn, method 1's ``thickness``)."""
    from dataclasses import replace

    values = [np.stack([m, s], axis=1) for m, s in zip(instant.melted, instant.sun)]
    v = draw_values(kit, gpu_scene, camera, frame.mask.shape[::-1], values, thickness)
    inside = frame.mask & np.isfinite(v[..., 0])
    return replace(frame, melt=np.where(inside, v[..., 0], 0.0).astype(np.float32),
                   sun=np.where(inside, np.clip(v[..., 1], 0.0, 1.0), 0.0).astype(np.float32))
