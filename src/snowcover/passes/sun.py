"""A melt's sun per vertex on the GPU: the sun map's test at every vertex, by transform feedback.

The sun map is the sky pass (passes/sky.py) drawn along the sun's light. Reading a
2048² depth map back costs tens of milliseconds on llvmpipe, more than the rest of a
melt step, so the test runs where the map is, as method 1's per-vertex snow does
(passes/displace.py); ``vertex_snow.sun_visibility`` is its read-back twin.
"""

from __future__ import annotations

import moderngl
import numpy as np

from ..camera import gl_bytes
from ..snow.vertex import DEPTH_EPSILON_STEPS, DEPTH_STEP

#: Bytes per vertex written back: its sun share, float32.
SUN_BYTES = 4


def gpu_sun_visibility(kit, gpu_scene, sky, params) -> list[np.ndarray]:
    """Per mesh of ``gpu_scene``, (n,) float32 in [0, 1]: whether the sun map ``sky``
    (passes.sky.SkyMap) sees each vertex, each mesh in its pose (``GpuScene.set_pose``);
    ``params``: SnowParams (its depth_bias)."""
    ctx = kit.ctx
    prog = kit.programs.get("sun_vertex.glsl", varyings=("out_sun",))
    view = sky.view
    prog["u_sky_matrix"].write(gl_bytes(view.matrix))
    prog["u_sky_rotation"].write(np.ascontiguousarray(view.rotation.T, dtype=np.float32).tobytes())
    prog["u_sky_depth_per_view"].value = (view.extent[0] / view.depth_range, view.extent[1] / view.depth_range)
    prog["u_sky_texel"].value = (1.0 / sky.size, 1.0 / sky.size)
    prog["u_bias_texels"].value = params.depth_bias
    prog["u_depth_epsilon"].value = DEPTH_EPSILON_STEPS * DEPTH_STEP
    if "u_ring_bias" in prog:
        prog["u_ring_bias"].value = 0.0
    sky.depth.use(0)
    prog["u_sky_depth"].value = 0
    counts = [mesh.vertices for mesh in gpu_scene.meshes]
    buf = ctx.buffer(reserve=max(sum(counts), 1) * SUN_BYTES)  # one buffer, read once: one wait
    try:
        with ctx.scope(kit.bound()):
            at = 0
            for mesh, vao in zip(gpu_scene.meshes, gpu_scene.vertex_arrays(prog, indexed=False)):
                if mesh.vertices:
                    mesh.set_uniforms(prog)
                    vao.transform(buf, mode=moderngl.POINTS, vertices=mesh.vertices, buffer_offset=at * SUN_BYTES)
                at += mesh.vertices
        values = np.frombuffer(buf.read(), dtype=np.float32)
    finally:
        buf.release()
    return np.split(values[:sum(counts)].copy(), np.cumsum(counts)[:-1])
