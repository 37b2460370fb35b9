"""GPU copies of scene meshes: one interleaved vertex buffer, index buffer and texture each."""

from __future__ import annotations

from dataclasses import dataclass

import moderngl
import numpy as np

#: Vertex layout shared by every program: position, normal, uv, colour (all float32).
VERTEX_FORMAT = "3f 3f 2f 4f"
VERTEX_ATTRIBUTES = ("in_position", "in_normal", "in_uv", "in_color")
#: GL internal format that decodes sRGB texels to linear when sampled.
GL_SRGB8_ALPHA8 = 0x8C43


def interleave(mesh) -> np.ndarray:
    """(n, 12) float32: position, normal, uv (zeros when absent), linear RGBA colour."""
    n = len(mesh.positions)
    uvs = mesh.uvs if mesh.uvs is not None else np.zeros((n, 2), np.float32)
    return np.ascontiguousarray(np.hstack([mesh.positions, mesh.normals, uvs, mesh.colors]),
                                dtype=np.float32)


def srgb_texture(ctx: moderngl.Context, image: np.ndarray) -> moderngl.Texture:
    """Upload an (h, w, 4) uint8 sRGB image (top row first) as a mipmapped linear-decoding
    texture with the GL origin (bottom row first)."""
    h, w = image.shape[:2]
    tex = ctx.texture((w, h), 4, np.ascontiguousarray(image[::-1]).tobytes(),
                      internal_format=GL_SRGB8_ALPHA8)
    tex.build_mipmaps()
    tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
    return tex


@dataclass
class GpuMesh:
    vbo: moderngl.Buffer
    ibo: moderngl.Buffer
    offsets: moderngl.Buffer         # (n, 3) float32 method-1 displacement per unit thickness
    texture: moderngl.Texture | None
    alpha_cutoff: float              # < 0: opaque
    double_sided: bool
    triangles: int
    vertices: int
    vertex_colors: bool              # False: every vertex has ``color``
    color: tuple                     # linear RGBA of the first vertex
    closed: bool                     # single-sided, no cut-outs, Mesh.closed: back faces may be culled
    bounds: np.ndarray               # (2, 3) float64, Mesh.bounds

    def may_cull(self, eye, margin: float) -> bool:
        """Whether skipping back faces changes nothing seen from ``eye``: the mesh is
        closed and the eye is more than ``margin`` (world units: the near plane's reach,
        plus the snow's thickness when the mesh is displaced) outside its bounds, so every
        back face lies behind a front face."""
        if not self.closed:
            return False
        lo, hi = self.bounds
        e = np.asarray(eye, dtype=np.float64)
        return bool(np.any(e < lo - margin) or np.any(e > hi + margin))

    @property
    def defines(self) -> dict:
        """The per-mesh switches of surface.glsl and sky.glsl: what this mesh has."""
        return {"HAS_TEXTURE": int(self.texture is not None), "ALPHA_CUTOUT": int(self.alpha_cutoff >= 0.0),
                "VERTEX_COLORS": int(self.vertex_colors)}

    def release(self):
        for r in (self.vbo, self.ibo, self.offsets, self.texture):
            if r is not None:
                r.release()


class GpuScene:
    """Every mesh of one Scene on the GPU, with vertex arrays made per program on demand."""

    def __init__(self, ctx: moderngl.Context, scene):
        self.ctx = ctx
        self.scene = scene
        self.meshes: list[GpuMesh] = []
        for m in scene.meshes:
            tex = srgb_texture(ctx, m.texture) if m.texture is not None and m.uvs is not None else None
            self.meshes.append(GpuMesh(
                vbo=ctx.buffer(interleave(m).tobytes()),
                ibo=ctx.buffer(m.faces.astype(np.uint32).tobytes()),
                offsets=ctx.buffer(np.zeros((len(m.positions), 3), np.float32).tobytes()),
                texture=tex,
                alpha_cutoff=-1.0 if m.alpha_cutoff is None else float(m.alpha_cutoff),
                double_sided=bool(m.double_sided),
                triangles=m.triangle_count,
                vertices=len(m.positions),
                vertex_colors=bool(len(m.colors) and np.any(m.colors != m.colors[0])),
                color=tuple(float(c) for c in (m.colors[0] if len(m.colors) else (1, 1, 1, 1))),
                closed=bool(not m.double_sided and m.alpha_cutoff is None and m.closed),
                bounds=m.bounds,
            ))
        self._vaos: dict = {}

    def vertex_array(self, index: int, program: moderngl.Program, indexed: bool = True) -> moderngl.VertexArray:
        """The VAO of mesh ``index`` for ``program`` (attributes it does not use are
        skipped), cached; ``indexed`` False gives one vertex per mesh vertex (for
        transform feedback)."""
        key = (program.glo, index, indexed)
        vao = self._vaos.get(key)
        if vao is None:
            m = self.meshes[index]
            used = [a if a in program else None for a in VERTEX_ATTRIBUTES]
            fmt = " ".join(f if a else f"{int(f[0]) * 4}x" for f, a in zip(VERTEX_FORMAT.split(), used))
            content = [(m.vbo, fmt, *[a for a in used if a])]
            if "in_offset" in program:
                content.append((m.offsets, "3f", "in_offset"))
            vao = self.ctx.vertex_array(program, content, index_buffer=m.ibo if indexed else None,
                                        index_element_size=4)
            self._vaos[key] = vao
        return vao

    def vertex_arrays(self, program: moderngl.Program, indexed: bool = True) -> list[moderngl.VertexArray]:
        """One VAO per mesh for ``program`` (see ``vertex_array``)."""
        return [self.vertex_array(i, program, indexed) for i in range(len(self.meshes))]

    def forget_program(self, program: moderngl.Program) -> None:
        """Release the VAOs made for ``program`` (before it is released: the cache is keyed
        by its GL name, which a later program may be given)."""
        for key in [k for k in self._vaos if k[0] == program.glo]:
            self._vaos.pop(key).release()

    def write_offsets(self, offsets: list):
        """Method 1: upload each mesh's (n, 3) float32 unit-thickness displacement."""
        for m, o in zip(self.meshes, offsets):
            m.offsets.write(np.ascontiguousarray(o, dtype=np.float32).tobytes())

    def release(self):
        for vao in self._vaos.values():
            vao.release()
        self._vaos.clear()
        for m in self.meshes:
            m.release()
        self.meshes.clear()
