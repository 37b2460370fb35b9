"""The snow-covered scene as a mesh file: "two scenes for the price of one" (§1).

Every vertex is moved along its (welded) normal by thickness × f_p, the per-vertex snow
of method 1 (§4.1.1). The snow amount travels as a vertex attribute (glTF ``_snow``,
PLY property ``snow``) and, blended with the surface colour, as the vertex colour.
Here the snowy meshes are made (the displacement, the bake) and written; ``layer.py`` makes
the snow alone (``--snow-only``), ``snowy.py`` holds the mesh the formats' writers
(formats.WRITERS: gltf.py, ply.py, obj.py, usd.py) take.
"""

from __future__ import annotations

import warnings
from dataclasses import replace

import numpy as np

from .. import formats
from ..snow import derive
from ..errors import OutputError, SnowcoverWarning
from ..srgb import srgb_to_linear
from ..outputs import check_output
from ..scene import Z_UP_TO_Y_UP, vertex_normals
from ..snow.vertex import weld
from .layer import _cutout, open_edges, snow_layer
from .snowy import SnowyMesh

#: Mesh formats written, by extension -> format kind (the registered writers').
MESH_EXTENSIONS = formats.WRITABLE
#: Vertices at one position whose own normals agree once rounded to 1/NORMAL_GROUP_STEPS
#: share one exported normal (split only for UVs or colours, they shade smoothly across
#: the seam); vertices split for a hard edge keep it.
NORMAL_GROUP_STEPS = 256
#: A skirt (the step between a crease's sides, geometry/creases.py) is written where its
#: area is more than this share of the square of the mesh's size (the rest have no area).
SKIRT_MIN_AREA_SHARE = 1e-12


def displaced_normals(mesh, positions: np.ndarray) -> np.ndarray:
    """(n, 3) float32 unit normals of ``mesh`` moved to ``positions``: area-weighted face
    normals of the moved surface, summed over the vertices that are one smooth point (same
    position, same original normal; see NORMAL_GROUP_STEPS). Where that sum vanishes, the
    original normal."""
    _, at = weld(mesh.positions)
    q = np.round(mesh.normals.astype(np.float64) * NORMAL_GROUP_STEPS).astype(np.int64)
    point = _row_groups(np.column_stack([at, q]))
    p, f = positions.astype(np.float64), mesh.faces.astype(np.int64)
    face_n = np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])
    groups = int(point.max()) + 1 if len(point) else 0
    # the corners' face normals summed per point, corner 0 of every face first, then 1,
    # then 2 (the order np.add.at took, so the same sums to the bit)
    corners = point[f.T.ravel()]
    acc = np.stack([np.bincount(corners, weights=np.tile(face_n[:, c], 3), minlength=groups)
                    for c in range(3)], axis=1)
    n = acc[point]
    length = np.linalg.norm(n, axis=1, keepdims=True)
    out = np.where(length > 0, n / np.where(length > 0, length, 1.0), mesh.normals)
    return out.astype(np.float32)


def _row_groups(rows: np.ndarray) -> np.ndarray:
    """(n,) int64 group of each row of ``rows`` (n, k) int64, numbered in the rows' sorted
    (lexicographic) order, as ``np.unique(rows, axis=0, return_inverse=True)`` numbers
    them: through one int64 key per row (mixed radix over the columns' ranges) where it
    fits, a tenth of the time of the row-wise unique; else that unique itself."""
    if not len(rows):
        return np.zeros(0, np.int64)
    low = rows.min(axis=0)
    spans = (rows.max(axis=0) - low + 1).tolist()
    if float(np.prod(np.array(spans, dtype=np.float64))) >= 2.0 ** 62:
        return np.unique(rows, axis=0, return_inverse=True)[1].ravel()
    key = np.zeros(len(rows), np.int64)
    for column, span in zip((rows - low).T, spans):
        key = key * span + column
    return np.unique(key, return_inverse=True)[1].ravel()


def _albedo(mesh) -> np.ndarray:
    """(n, 3) linear surface colour per vertex: vertex colour times the texture at its UV."""
    rgb = mesh.colors[:, :3].astype(np.float64)
    if mesh.texture is not None and mesh.uvs is not None:
        h, w = mesh.texture.shape[:2]
        u = np.mod(mesh.uvs[:, 0], 1.0)
        v = np.mod(mesh.uvs[:, 1], 1.0)
        px = np.clip((u * w).astype(int), 0, w - 1)
        py = np.clip(((1.0 - v) * h).astype(int), 0, h - 1)  # texture rows: top first
        rgb = rgb * srgb_to_linear(mesh.texture[py, px, :3] / 255.0)
    return rgb


def instant_snow(surface, params, instant, limits=None) -> list:
    """A snowfall's moment as per-vertex snow of the meshes of ``surface`` (the snow surface
    its arrays are per vertex of): VertexSnow per mesh whose ``snow`` is the
    coverage clamp(A / τ, 0, 1) and ``offset`` the depth r A along the welded normals
    (world units, so the thickness is 1), no deeper than ``limits`` (per mesh, or None;
    by default the room each vertex had while the snow fell, ``instant.depth_limit``)."""
    from ..snow.vertex import VertexSnow, mesh_offsets

    if limits is None:
        limits = instant.depth_limit
    out = []
    for k, (m, a) in enumerate(zip(surface.meshes, instant.exposure_time)):
        a = np.asarray(a, dtype=np.float64)
        cover = np.clip(a / instant.cover_h, 0.0, 1.0).astype(np.float32)
        depth = instant.rate_m_per_h * a if params.displacement != "off" else np.zeros_like(a)
        if limits is not None and limits[k] is not None:
            depth = np.minimum(depth, limits[k])
        offset = mesh_offsets(m, depth)
        out.append(VertexSnow(cover, cover, cover, offset))
    return out


def _pose(mesh, positions, normals, model):
    """Positions and normals of ``mesh`` moved by a rigid ``model`` (4, 4), or as they are."""
    if model is None:
        return positions, normals
    m = np.asarray(model, dtype=np.float64)
    return ((positions.astype(np.float64) @ m[:3, :3].T + m[:3, 3]).astype(np.float32),
            (normals.astype(np.float64) @ m[:3, :3].T).astype(np.float32))


def snowy_meshes(engine, scene, params, control=None, instant=None) -> list[SnowyMesh]:
    """Displace every mesh of ``scene`` by its method-1 snow (engine: an engine.Engine, or
    a Renderer for its engine), or by a snowfall's ``instant``: each mesh where it is then,
    by the depth gathered."""
    from ..engine import as_engine

    engine = as_engine(engine)
    # the surface the snow is per vertex of: the engine's (refined where the snow changes
    # across a face), or the snowfall's
    surface = engine.snow_surface(scene, params, control) if instant is None else instant.surface
    if instant is None:
        snow, thickness = engine.vertex_snow(scene, params, control, surface=surface), derive.thickness(scene, params)
        models = [None] * len(scene.meshes)
    else:
        now = engine.vertex_snow(scene, params.replace(direction=instant.direction), control, pose=instant.pose,
                                 surface=surface)
        recorded = instant.depth_limit or [None] * len(now)
        snow = instant_snow(surface, params, instant, [v.limit if k is None else k for v, k in zip(now, recorded)])
        thickness, models = 1.0, instant.pose.transforms
    out = []
    for mesh, vs, model in zip(surface.meshes, snow, models):
        colour = (1.0 - vs.snow[:, None]) * _albedo(mesh) + vs.snow[:, None] * np.asarray(params.snow_color)
        rgba = np.concatenate([colour, mesh.colors[:, 3:4]], axis=1)
        moved = mesh.positions + thickness * vs.offset
        normals = displaced_normals(mesh, moved)
        moved, normals = _pose(mesh, moved, normals, model)
        uvs, cutout, cutoff = _cutout(mesh)
        depth = (thickness * np.linalg.norm(vs.offset, axis=1)).astype(np.float32)
        faces = with_skirts(mesh, moved)
        out.append(SnowyMesh(moved, faces, vs.snow, rgba, mesh.name, mesh.double_sided, normals, uvs=uvs,
                             alpha_cutoff=cutoff, cutout=cutout, depth=depth, skirts=len(faces) - len(mesh.faces)))
    return out


def with_skirts(mesh, moved: np.ndarray) -> np.ndarray:
    """(m', 3) int64: ``mesh``'s faces and, where the snow has opened a step between the
    sides of a crease (``moved``: its displaced positions), the skirts that close it
    (Mesh.skirts: those of no area left out)."""
    faces = mesh.faces.astype(np.int64)
    if mesh.skirts is None or not len(mesh.skirts):
        return faces
    s = mesh.skirts.astype(np.int64)
    p = moved.astype(np.float64)
    area = np.linalg.norm(np.cross(p[s[:, 1]] - p[s[:, 0]], p[s[:, 2]] - p[s[:, 0]]), axis=1)
    return np.concatenate([faces, s[area > SKIRT_MIN_AREA_SHARE * max(float(np.ptp(p, axis=0).max()), 1e-30) ** 2]])


def face_facing_normals(m: SnowyMesh) -> SnowyMesh:
    """``m`` with no face corner whose normal points away from its face: such a corner
    (where a thin part's displaced surface bent further than its smooth normal allows)
    gets a vertex of its own with its face's normal; the others are as they were."""
    if not len(m.faces):
        return m
    if m.normals is None:  # (a snow layer's): the smooth normals a file would get, then checked
        m = replace(m, normals=vertex_normals(m.positions, m.faces.astype(np.uint32)))
    p, f = m.positions.astype(np.float64), m.faces
    face_n = np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])
    length = np.linalg.norm(face_n, axis=1, keepdims=True)
    face_n = np.where(length > 0, face_n / np.where(length > 0, length, 1.0), 0.0)
    away = np.einsum("fkc,fc->fk", m.normals[f].astype(np.float64), face_n) <= 0.0
    away &= (length[:, 0] > 0)[:, None]
    if not away.any():
        return m
    rows, cols = np.nonzero(away)
    source = f[rows, cols]
    n = len(m.positions)
    faces = f.copy()
    faces[rows, cols] = n + np.arange(len(source))
    pick = lambda a: None if a is None else np.concatenate([a, a[source]])
    normals = np.concatenate([m.normals, face_n[rows].astype(np.float32)])
    return replace(m, positions=pick(m.positions), faces=faces, snow=pick(m.snow), colors=pick(m.colors),
                   normals=normals, uvs=pick(m.uvs), depth=pick(m.depth))


def _writers_that(what: str) -> str:
    """The extensions of the writers with capability ``what`` ("textures", "cutouts"), as
    a message offers them (".glb")."""
    return " or ".join(e for e, kind in formats.WRITABLE.items() if getattr(formats.WRITERS[kind], what))


def export(engine, scene, path, params, control=None, snow_only: bool = False, up: str = "y",
           instant=None, write_up: str | None = None, bake: int | None = None) -> dict:
    """Write the snowy scene (or its snow layer alone) to ``path`` (.glb, .ply, .obj, USD),
    its snow made with ``engine`` (an engine.Engine, or a Renderer for its engine).

    A GLB holds one named mesh and node per input mesh, an OBJ one named object (``o``)
    each; PLY holds one mesh, so the meshes are concatenated there. OBJ has no place for a
    per-vertex value: it gets the blended colours only. ``up`` "z" turns the result back
    into the z-up axes the scene was read with. Returns counts for a report.
    """
    from ..engine import as_engine

    engine = as_engine(engine)
    path = check_output(path, MESH_EXTENSIONS)
    writer = formats.writer_for(path)
    meshes = snowy_meshes(engine, scene, params, control, instant)
    if snow_only:
        thickness = derive.thickness(scene, params) if instant is None else 1.0
        if thickness <= 0.0 or (instant is not None and params.displacement == "off"):
            why = "displacement is off" if params.displacement == "off" else "thickness is 0"
            raise OutputError(path, f"--snow-only needs snow with depth, and {why}")
        surface = engine.snow_surface(scene, params, control) if instant is None else instant.surface
        snow = (engine.vertex_snow(scene, params, control, surface=surface) if instant is None
                else instant_snow(surface, params, instant))
        models = [None] * len(scene.meshes) if instant is None else instant.pose.transforms
        layers = [(snow_layer(m, vs, thickness, params.snow_color, f"{m.name}_snow"), model)
                  for m, vs, model in zip(surface.meshes, snow, models)]
        meshes = []
        for layer, model in layers:
            if layer is not None:
                layer.positions = _pose(None, layer.positions, np.zeros_like(layer.positions), model)[0]
                meshes.append(layer)
        if not meshes:
            raise OutputError(path, "no snow lies anywhere in the scene, so there is no layer to write")
        for m in meshes:
            _, welded = weld(m.positions)
            k = open_edges(welded[m.faces])
            if k:
                warnings.warn(f"{path}: the snow layer of mesh {m.name!r} is not a closed solid: {k} open "
                              "edges (where the snowy surface is not edge-manifold: edges of three or more "
                              "faces, or patches that touch at a point)", SnowcoverWarning, stacklevel=2)
    elif bake is not None:
        from ..passes.bake import bake_meshes

        if not writer.textures:
            raise OutputError(path, f"--bake writes textures into the file: export to {_writers_that('textures')}")
        bake_params = params if instant is None else params.replace(direction=instant.direction)
        pose = None if instant is None else instant.pose
        inputs = engine.surface_inputs(scene, bake_params, control, pose)
        meshes = bake_meshes(engine.kit, inputs, scene, meshes, bake_params, bake or None, pose)
    meshes = [face_facing_normals(m) for m in meshes]
    if not writer.cutouts:
        cut = [m.name for m in meshes if m.cutout is not None]
        if cut:
            warnings.warn(f"{path}: {', '.join(map(repr, cut))} {'is' if len(cut) == 1 else 'are'} cut out by "
                          f"a texture's alpha, which a .{writer.kind} file cannot carry here: export to "
                          f"{_writers_that('cutouts')} to keep the outline", SnowcoverWarning, stacklevel=2)
            meshes = [replace(m, cutout=None, uvs=None, alpha_cutoff=None) if m.cutout is not None else m
                      for m in meshes]
    # write in the axes asked for: by default those the file came in
    to_file = Z_UP_TO_Y_UP.T if (write_up or up) == "z" else None
    formats.save(meshes, path, to_file)
    baked = [m for m in meshes if m.coverage is not None]
    if baked:  # the coverage of each baked texture, beside the file
        formats.write_coverage(path, baked)
    return {"meshes": len(meshes), "vertices": sum(len(m.positions) for m in meshes),
            "triangles": sum(len(m.faces) for m in meshes), "skirts": sum(m.skirts for m in meshes),
            "baked": len(baked),
            "coverage": str(formats.coverage_folder(path)) if baked else None}
