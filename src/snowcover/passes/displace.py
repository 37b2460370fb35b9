"""Method 1's per-vertex snow on the GPU (§4.1.1, without the read-back).

One vertex-only draw per mesh with transform feedback: every vertex is projected into the
occlusion map and gets f_e, f_inc and f_p exactly as a fragment would (slope from the
normal). The paper's way, reading the map back and doing this on the CPU, is
``vertex_snow.vertex_snow``; ``SnowParams.vertex_snow`` picks one.
"""

from __future__ import annotations

import moderngl
import numpy as np

from ..snow import support as sw
from . import surface

#: Bytes per vertex written back: f_e, f_inc, f_p and the support width, float32.
VALUES_BYTES = 16


def gpu_vertex_snow(kit, gpu_scene, params, inputs, support: bool = False, subsets=None) -> list[np.ndarray]:
    """One (n, 4) float32 array (f_e, f_inc, f_p, w) per mesh of ``gpu_scene`` (with
    ``subsets``, per mesh None for every vertex or an int array of those to do: (k, 4) for
    those k, in that order); with
    ``support``, w is the world width of the surface under each vertex with snow (the
    twin of ``support.support_width``; -1 where unlimited or f_p = 0), else -1. ``kit``:
    gl.kit.Kit (its 1x1 framebuffer is bound: a headless context has none, and a draw needs
    one even when nothing is rasterised)."""
    ctx, programs = kit.ctx, kit.programs
    defines = surface.snow_switches(params, inputs)
    if support:
        defines.update(SUPPORT_WIDTH=1, SUPPORT_DIRECTIONS=sw.SUPPORT_DIRECTIONS, SUPPORT_RINGS=sw.SUPPORT_RINGS,
                       SUPPORT_LEVELS=sw.SUPPORT_LEVELS, SUPPORT_COARSE_STEP=sw.SUPPORT_COARSE_STEP,
                       SUPPORT_NEAR_STEP=sw.SUPPORT_NEAR_STEP, SUPPORT_FAR_STEP=sw.SUPPORT_FAR_STEP,
                       SUPPORT_FLAT_TEXELS=f"{sw.SUPPORT_FLAT_TEXELS:.1f}",
                       SUPPORT_MAX_STRETCH=f"{sw.SUPPORT_MAX_STRETCH:.1f}")
    prog = programs.get("vertex_snow.glsl", varyings=("out_snow",), **defines)
    surface.set_snow_uniforms(prog, params, inputs)
    if support:
        extent, size, depth_range = inputs.sky.view.extent, inputs.sky.size, inputs.sky.view.depth_range
        prog["u_support_steps"].write(sw.ring_steps(extent, size).tobytes())
        prog["u_support_fit"].write(np.float32(sw.ring_fit(extent, size)).tobytes())
        prog["u_support_rim_tolerance"].write(np.float32(sw.rim_tolerances(extent, size, depth_range)).tobytes())
        prog["u_support_radii"].write(np.float32(sw.ring_radii(extent, size)).tobytes())
        prog["u_support_cell"].value = tuple(float(c) for c in sw.texel_world(extent, size))
        prog["u_support_unit"].value = sw.support_texel(extent, size)
        prog["u_support_tolerance"].value = sw.support_tolerance(extent, size, depth_range)
    out = []
    with ctx.scope(kit.bound()):  # the scope restores the previous binding
        for i, mesh in enumerate(gpu_scene.meshes):
            some = None if subsets is None else subsets[i]
            count = mesh.vertices if some is None else len(some)
            if count == 0:
                out.append(np.zeros((0, 4), np.float32))
                continue
            mesh.set_uniforms(prog)
            buf = ctx.buffer(reserve=count * VALUES_BYTES)
            if some is None:
                gpu_scene.vertex_array(i, prog, indexed=False).transform(buf, mode=moderngl.POINTS, vertices=count)
            else:
                points = ctx.buffer(np.ascontiguousarray(some, dtype=np.uint32).tobytes())
                vao = gpu_scene.points_array(i, prog, points)
                vao.transform(buf, mode=moderngl.POINTS, vertices=count)
                vao.release()
                points.release()
            out.append(np.frombuffer(buf.read(), dtype=np.float32).reshape(-1, 4).copy())
            buf.release()
    return out
