"""Method 1's per-vertex snow on the GPU (§4.1.1, without the read-back).

One vertex-only draw per mesh with transform feedback: every vertex is projected into the
occlusion map and gets f_e, f_inc and f_p exactly as a fragment would (slope from the
normal). The paper's way, reading the map back and doing this on the CPU, is
``vertex_snow.vertex_snow``; ``SnowParams.vertex_snow`` picks one.
"""

from __future__ import annotations

import moderngl
import numpy as np

from . import surface


def gpu_vertex_snow(ctx: moderngl.Context, programs, gpu_scene, params, inputs, fbo) -> list[np.ndarray]:
    """One (n, 3) float32 array (f_e, f_inc, f_p) per mesh of ``gpu_scene``. ``fbo``: any
    complete framebuffer (a headless context has none by default, and a draw needs one
    bound even when nothing is rasterised)."""
    defines = surface.defines(params, write_aovs=False, control=inputs.has_control)
    defines = {k: defines[k] for k in ("RING_SAMPLES", "NOISE_OCTAVES", "NOISE_LOOKUPS", "PACKED_RING",
                                         "HAS_CONTROL", "RIM_BLOCKER", "SLIDE")}
    prog = programs.get("vertex_snow.glsl", varyings=("out_snow",), **defines)
    surface.set_snow_uniforms(prog, params, inputs)
    out = []
    with ctx.scope(fbo):  # the scope restores the previous binding, so fbo may be released later
        for mesh, vao in zip(gpu_scene.meshes, gpu_scene.vertex_arrays(prog, indexed=False)):
            mesh.set_uniforms(prog)
            buf = ctx.buffer(reserve=mesh.vertices * 12)
            vao.transform(buf, mode=moderngl.POINTS, vertices=mesh.vertices)
            out.append(np.frombuffer(buf.read(), dtype=np.float32).reshape(-1, 3).copy())
            buf.release()
    return out
