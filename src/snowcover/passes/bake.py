"""Export --bake: the paper's per-fragment snow rendered into each mesh's texture layout.

A mesh with a texture keeps it: its texture layout (or, where its uvs leave [0, 1] or it
has none, an atlas made by xatlas) is rasterised and every texel runs the same f_e, f_inc,
noise and blend as a frame's fragment, against the same occlusion map (bake.glsl). The
result is the mesh's base colour with the snow in it, and a coverage texture, at the
chosen resolution; a cut-out (glTF MASK) keeps its alpha. Texels no triangle covers take
their nearest covered neighbour's value, so filtering never bleeds the background in.
"""

from __future__ import annotations

import warnings
from dataclasses import replace

import moderngl
import numpy as np

from ..errors import MissingExtra, ParamError, SnowcoverWarning
from ..extras import missing, require
from ..srgb import to_uint8
from ..gl.meshes import GL_SRGB8_ALPHA8, srgb_texture
from . import surface

#: Largest baked texture side, texels; a side a mesh without a texture gets by default.
MAX_BAKE_SIDE, DEFAULT_BAKE_SIDE = 8192, 1024
#: GL_FRAMEBUFFER_SRGB: the baked colour is written sRGB-encoded by the GPU.
GL_FRAMEBUFFER_SRGB = 0x8DB9


#: A texture layout whose triangles cover more than this share of the unit square, summed,
#: must overlap itself (leaf cards that all use the one leaf image): it gets an atlas.
MAX_LAYOUT_AREA = 1.05


def uv_area(uvs: np.ndarray, faces: np.ndarray) -> float:
    """The summed area of the faces in texture space (1: the whole texture, once)."""
    a, b, c = (uvs[faces[:, k]].astype(np.float64) for k in range(3))
    return float(0.5 * np.abs((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1])).sum())


def _layout(mesh):
    """(bake_uvs (k, 2), vertex map (k,) into the mesh's vertices, faces (m, 3)) of the
    texture layout to bake into: the mesh's own uvs when all lie in [0, 1] and do not
    overlap (their area, summed, at most MAX_LAYOUT_AREA), else an atlas from xatlas (None
    when xatlas is not installed). The texture is read at the mesh's own uvs either way."""
    own = mesh.uvs is not None and np.all((mesh.uvs >= 0.0) & (mesh.uvs <= 1.0))
    if own and uv_area(mesh.uvs, mesh.faces) <= MAX_LAYOUT_AREA:
        return mesh.uvs.astype(np.float32), np.arange(len(mesh.positions)), mesh.faces.astype(np.int64)
    try:
        xatlas = require("atlas")
    except MissingExtra:  # (said by the caller's warning)
        return None

    vmap, faces, uvs = xatlas.parametrize(mesh.positions, mesh.faces.astype(np.uint32))
    return uvs.astype(np.float32), vmap.astype(np.int64), faces.astype(np.int64)


def _fill(colour: np.ndarray, cover: np.ndarray, covered: np.ndarray):
    """Texels no triangle reached take their nearest covered texel's values."""
    from scipy import ndimage

    if covered.all() or not covered.any():
        return colour, cover
    _, (rows, cols) = ndimage.distance_transform_edt(~covered, return_indices=True)
    return colour[rows, cols], cover[rows, cols]


def bake_mesh(kit, mesh, model, params, inputs, side: int):
    """(layout or None, colour (side, side, 4) uint8 sRGB, cover (side, side) uint8): the
    snow of ``mesh`` (posed by ``model``, or None) baked into its texture layout.
    ``kit``: gl.kit.Kit; ``inputs``: passes.surface.SurfaceInputs of the scene."""
    ctx, programs = kit.ctx, kit.programs
    layout = _layout(mesh)
    if layout is None:
        return None, None, None
    bake_uv, vmap, faces = layout
    uv = mesh.uvs[vmap] if mesh.uvs is not None else np.zeros((len(vmap), 2), np.float32)
    # (the normal slot holds the snow's normals: the bake shades nothing but the snow's terms)
    data = np.hstack([mesh.positions[vmap], mesh.normals_for_snow[vmap], uv, bake_uv, mesh.colors[vmap]]).astype(np.float32)
    has_texture = mesh.texture is not None and mesh.uvs is not None
    prog = programs.get("bake.glsl", HAS_TEXTURE=int(has_texture), **surface.shading_switches(params, inputs))
    made = []
    try:
        vbo = ctx.buffer(np.ascontiguousarray(data).tobytes())
        ibo = ctx.buffer(np.ascontiguousarray(faces, dtype=np.uint32).tobytes())
        made += [vbo, ibo]
        names = ["in_position", "in_normal", "in_uv", "in_bake_uv", "in_color"]
        fmt = " ".join(f if n in prog else f"{int(f[0]) * 4}x" for f, n in zip(("3f", "3f", "2f", "2f", "4f"), names))
        vao = ctx.vertex_array(prog, [(vbo, fmt, *[n for n in names if n in prog])], index_buffer=ibo,
                               index_element_size=4)
        colour_tex = ctx.texture((side, side), 4, internal_format=GL_SRGB8_ALPHA8)
        cover_tex = ctx.texture((side, side), 4, dtype="f4")
        fbo = ctx.framebuffer(color_attachments=[colour_tex, cover_tex])
        made += [vao, colour_tex, cover_tex, fbo]
        texture = srgb_texture(ctx, mesh.texture) if has_texture else None
        if texture is not None:
            texture.repeat_x = texture.repeat_y = True
            made.append(texture)
        surface.set_snow_uniforms(prog, params, inputs)
        pose = np.eye(4) if model is None else np.asarray(model, np.float64)
        if "u_model" in prog:
            prog["u_model"].write(np.ascontiguousarray(pose.T, dtype=np.float32).tobytes())
        if "u_normal_matrix" in prog:
            normal = np.linalg.inv(pose[:3, :3]).T
            prog["u_normal_matrix"].write(np.ascontiguousarray(normal.T, dtype=np.float32).tobytes())
        if texture is not None:
            texture.use(surface.UNIT_ALBEDO)
            prog["u_albedo"].value = surface.UNIT_ALBEDO
        if "u_double_sided" in prog:
            prog["u_double_sided"].value = bool(mesh.double_sided)
        with ctx.scope(fbo):
            ctx.viewport = (0, 0, side, side)
            fbo.clear(0.0, 0.0, 0.0, 0.0)
            ctx.disable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
            ctx.enable_direct(GL_FRAMEBUFFER_SRGB)
            try:
                vao.render(moderngl.TRIANGLES)
            finally:
                ctx.disable_direct(GL_FRAMEBUFFER_SRGB)
        colour = np.frombuffer(fbo.read(components=4, attachment=0), np.uint8).reshape(side, side, 4)[::-1]
        cover = np.frombuffer(fbo.read(components=4, attachment=1, dtype="f4"), np.float32).reshape(side, side, 4)[::-1]
    finally:
        for obj in reversed(made):
            obj.release()
    covered = cover[..., 3] > 0.5
    colour, value = _fill(colour.copy(), cover[..., 0].copy(), covered)
    return (bake_uv, vmap, faces), colour, to_uint8(value)


def bake_meshes(kit, inputs, scene, meshes: list, params, side, pose=None) -> list:
    """The exported meshes (export.SnowyMesh, one per mesh of ``scene``) with the snow
    baked into a texture of ``side`` texels (None: each mesh's own texture's size, else
    DEFAULT_BAKE_SIDE): the base colour replaces the vertex colours, and each gets its
    coverage texture (``coverage``). A mesh that cannot be laid out (no uvs, no xatlas)
    keeps its vertex colours, with a warning. ``inputs``: passes.surface.SurfaceInputs of
    ``scene`` for ``params`` (Engine.surface_inputs)."""
    if side is not None and not 1 <= side <= MAX_BAKE_SIDE:
        raise ParamError(f"--bake must be in [1, {MAX_BAKE_SIDE}] texels a side, not {side}")
    kit.make_current()
    out = []
    models = [None] * len(scene.meshes) if pose is None else pose.transforms
    for mesh, snowy, model in zip(scene.meshes, meshes, models):
        size = side or (max(mesh.texture.shape[:2]) if mesh.texture is not None else DEFAULT_BAKE_SIDE)
        layout, colour, cover = bake_mesh(kit, mesh, model, params, inputs, int(size))
        if layout is None:
            warnings.warn(f"mesh {mesh.name!r} has no texture layout to bake into ({missing('atlas')}); "
                          "it keeps the snow in its vertex colours", SnowcoverWarning, stacklevel=3)
            out.append(snowy)
            continue
        bake_uv, vmap, faces = layout
        pick = lambda a: None if a is None else a[vmap]
        white = np.concatenate([np.ones((len(vmap), 3), np.float32), snowy.colors[vmap, 3:4]], axis=1)
        out.append(replace(snowy, positions=snowy.positions[vmap], faces=faces, snow=snowy.snow[vmap], colors=white,
                           normals=pick(snowy.normals), depth=pick(snowy.depth), uvs=bake_uv, texture=colour,
                           alpha_cutoff=mesh.alpha_cutoff,
                           coverage=cover, cutout=None))  # the baked texture holds the alpha
    return out
