"""GPU copies of scene meshes: one interleaved vertex buffer, index buffer and texture each."""

from __future__ import annotations

from dataclasses import dataclass

import moderngl
import numpy as np

#: Vertex layout shared by every program: position, normal, uv, colour (all float32).
VERTEX_FORMAT = "3f 3f 2f 4f"
VERTEX_ATTRIBUTES = ("in_position", "in_normal", "in_uv", "in_color")
#: The shared vertex buffer read for its normals alone, as the snow's normals of a mesh that
#: has none of its own (Mesh.snow_normals None): the position, uv and colour skipped.
NORMALS_ONLY = "12x 3f 24x"
#: GL internal format that decodes sRGB texels to linear when sampled.
GL_SRGB8_ALPHA8 = 0x8C43
#: The pose of a mesh that does not move, as GLSL mat4 / mat3 bytes.
IDENTITY_MAT4 = np.eye(4, dtype=np.float32).tobytes()
IDENTITY_MAT3 = np.eye(3, dtype=np.float32).tobytes()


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
    unlit: bool                      # shown as its colour, no light (Mesh.unlit)
    triangles: int
    vertices: int
    vertex_colors: bool              # False: every vertex has ``color``
    color: tuple                     # linear RGBA of the first vertex
    closed: bool                     # single-sided, no cut-outs, Mesh.closed: back faces may be culled
    bounds: np.ndarray               # (2, 3) float64, Mesh.bounds
    residual: moderngl.Buffer        # (n,) float32 a snowfall's R / τ per vertex (0 without one)
    snow_normals: moderngl.Buffer | None = None  # (n, 3) float32 Mesh.snow_normals (None: the normals)
    skirts: int = 0                  # Mesh.skirts' triangles, in the index buffer after the faces
    model: bytes = IDENTITY_MAT4     # object -> world, column-major float32 (set_pose)
    normal_matrix: bytes = IDENTITY_MAT3
    moved: bool = False              # a pose other than where the file put it
    to_object: np.ndarray | None = None  # (4, 4) float64 world -> object of a moved mesh (rigid)

    def may_cull(self, eye, margin: float) -> bool:
        """Whether skipping back faces changes nothing seen from ``eye``: the mesh is
        closed and the eye is more than ``margin`` (world units: the near plane's reach,
        plus the snow's thickness when the mesh is displaced) outside its bounds, so every
        back face lies behind a front face."""
        if not self.closed:
            return False
        lo, hi = self.bounds  # (where the file put the mesh: a moved one is asked in its own space)
        e = np.asarray(eye, dtype=np.float64)
        if self.moved:
            e = self.to_object[:3, :3] @ e + self.to_object[:3, 3]
        return bool(np.any(e < lo - margin) or np.any(e > hi + margin))

    @property
    def defines(self) -> dict:
        """The per-mesh switches of surface.glsl and sky.glsl: what this mesh has."""
        return {"HAS_TEXTURE": int(self.texture is not None), "ALPHA_CUTOUT": int(self.alpha_cutoff >= 0.0),
                "VERTEX_COLORS": int(self.vertex_colors)}

    def set_uniforms(self, prog) -> None:
        """Its pose: u_model and u_normal_matrix of ``prog``, where it has them."""
        if "u_model" in prog:
            prog["u_model"].write(self.model)
        if "u_normal_matrix" in prog:
            prog["u_normal_matrix"].write(self.normal_matrix)

    def release(self):
        for r in (self.vbo, self.ibo, self.offsets, self.residual, self.texture, self.snow_normals):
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
                ibo=ctx.buffer(np.concatenate([m.faces, np.zeros((0, 3), np.uint32) if m.skirts is None
                                               else m.skirts]).astype(np.uint32).tobytes()),
                offsets=ctx.buffer(np.zeros((len(m.positions), 3), np.float32).tobytes()),
                texture=tex,
                alpha_cutoff=-1.0 if m.alpha_cutoff is None else float(m.alpha_cutoff),
                double_sided=bool(m.double_sided),
                unlit=bool(m.unlit),
                triangles=m.triangle_count,
                vertices=len(m.positions),
                vertex_colors=bool(len(m.colors) and np.any(m.colors != m.colors[0])),
                color=tuple(float(c) for c in (m.colors[0] if len(m.colors) else (1, 1, 1, 1))),
                closed=bool(not m.double_sided and m.alpha_cutoff is None and m.closed),
                bounds=m.bounds,
                residual=ctx.buffer(np.zeros(len(m.positions), np.float32).tobytes()),
                snow_normals=None if m.snow_normals is None else ctx.buffer(
                    np.ascontiguousarray(m.snow_normals, dtype=np.float32).tobytes()),
                skirts=0 if m.skirts is None else len(m.skirts),
            ))
        self._vaos: dict = {}
        self.pose_key = None
        #: the scene's shelter (Scene.shelter) on the GPU, for the sky pass alone, or None
        self.shelter = None
        if getattr(scene, "shelter", ()):
            from ..scene import Scene

            self.shelter = GpuScene(ctx, Scene(list(scene.shelter), source=scene.source))
            self.shelter.set_pose(None)

    def set_pose(self, transforms) -> None:
        """Each mesh's (4, 4) object-to-world matrix (rigid), or None where it stays where
        the file put it; ``transforms`` None: every mesh there."""
        transforms = transforms or [None] * len(self.meshes)
        key = tuple(None if t is None else np.asarray(t, np.float64).tobytes() for t in transforms)
        if key == self.pose_key:
            return
        for mesh, t in zip(self.meshes, transforms):
            if t is None:
                mesh.model, mesh.normal_matrix, mesh.moved, mesh.to_object = IDENTITY_MAT4, IDENTITY_MAT3, False, None
            else:
                t = np.asarray(t, dtype=np.float64)
                normal = np.linalg.inv(t[:3, :3]).T  # (the rotation itself for a rigid move)
                mesh.model = np.ascontiguousarray(t.T, dtype=np.float32).tobytes()
                mesh.normal_matrix = np.ascontiguousarray(normal.T, dtype=np.float32).tobytes()
                mesh.moved, mesh.to_object = True, np.linalg.inv(t)
        self.pose_key = key

    def vertex_array(self, index: int, program: moderngl.Program, indexed: bool = True) -> moderngl.VertexArray:
        """The VAO of mesh ``index`` for ``program`` (attributes it does not use are
        skipped), cached; ``indexed`` False gives one vertex per mesh vertex (for
        transform feedback)."""
        key = (program.glo, index, indexed)
        vao = self._vaos.get(key)
        if vao is None:
            m = self.meshes[index]
            vao = self.ctx.vertex_array(program, self._content(m, program), index_buffer=m.ibo if indexed else None,
                                        index_element_size=4)
            self._vaos[key] = vao
        return vao

    def points_array(self, index: int, program: moderngl.Program, points: moderngl.Buffer) -> moderngl.VertexArray:
        """A VAO of mesh ``index`` for ``program`` whose index buffer ``points`` (uint32)
        names some of its vertices: transform feedback over those alone. Not cached: the
        caller releases it."""
        return self.ctx.vertex_array(program, self._content(self.meshes[index], program), index_buffer=points,
                                     index_element_size=4)

    @staticmethod
    def _content(m: GpuMesh, program: moderngl.Program) -> list:
        used = [a if a in program else None for a in VERTEX_ATTRIBUTES]
        fmt = " ".join(f if a else f"{int(f[0]) * 4}x" for f, a in zip(VERTEX_FORMAT.split(), used))
        content = [(m.vbo, fmt, *[a for a in used if a])]
        if "in_offset" in program:
            content.append((m.offsets, "3f", "in_offset"))
        if "in_residual" in program:
            content.append((m.residual, "1f", "in_residual"))
        if "in_snow_normal" in program:  # the snow's normals (Mesh.snow_normals), or the normals again
            content.append((m.snow_normals, "3f", "in_snow_normal") if m.snow_normals is not None
                           else (m.vbo, NORMALS_ONLY, "in_snow_normal"))
        return content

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

    def write_residuals(self, residuals: list):
        """A snowfall: upload each mesh's (n,) R / τ per vertex."""
        for m, r in zip(self.meshes, residuals):
            m.residual.write(np.ascontiguousarray(r, dtype=np.float32).tobytes())

    def release(self):
        for vao in self._vaos.values():
            vao.release()
        self._vaos.clear()
        for m in self.meshes:
            m.release()
        if self.shelter is not None:
            self.shelter.release()
        self.meshes.clear()
