"""What the trimesh-read formats share: colours, textures, instances, reasons, the scene.

A reader parses its file with trimesh (:func:`read_trimesh`), names the geometry
instances its own way, and hands them to :func:`to_scene`, which flattens the scene graph
so every *instance* becomes one :class:`~snowcover.scene.Mesh` in world space, y up.
trimesh is imported where it is used, so importing the formats costs nothing.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Callable

import numpy as np

from ..errors import InputError, SnowcoverWarning
from ..geometry.normals import crease_normals
from ..geometry.orient import orient
from ..scene import DEFAULT_SURFACE_COLOR, Z_UP_TO_Y_UP, Mesh, Scene
from ..srgb import srgb_to_linear

#: glTF default alphaCutoff for alphaMode MASK, fraction of full alpha.
DEFAULT_ALPHA_CUTOFF = 0.5
#: A face whose area, at float32 precision, is at most this fraction of the squared
#: bounding-box diagonal of its mesh counts as zero-area (about float32 epsilon squared).
DEGENERATE_AREA_REL = 1e-14
#: Largest coordinate accepted, world units. The GL works in float32: beyond this, squared
#: distances and the sky map's depth lose all precision (and near 1e19 overflow).
MAX_COORDINATE = 1e12
#: Longest reader error message quoted to the user, characters.
MAX_REASON_CHARS = 120
#: trimesh gives a PLY with s, t but no texture file a stand-in image this small.
PLACEHOLDER_TEXTURE_SIDE = 2
_WHITE = np.ones(4)


def linear_rgba(c, srgb: bool) -> np.ndarray:
    """(4,) or (n, 3|4) colour, integer (0..max) or float (0..1) -> float64 linear RGBA.

    Integer RGB is sRGB-decoded when ``srgb``; float colour is taken as linear; alpha never is decoded.
    """
    import trimesh

    c = np.asarray(c)
    f = trimesh.visual.color.to_float(c)
    if f.shape[-1] == 3:
        f = np.concatenate([f, np.ones(f.shape[:-1] + (1,))], axis=-1)
    if srgb and c.dtype.kind in "iu":
        f[..., :3] = srgb_to_linear(f[..., :3])
    return np.clip(f, 0.0, 1.0)


def _texture(image, path, cache: dict) -> np.ndarray | None:
    """PIL image -> (h, w, 4) uint8 RGBA, top row first, encoding unchanged; None if undecodable."""
    if id(image) not in cache:
        try:
            cache[id(image)] = np.asarray(image.convert("RGBA"), dtype=np.uint8)
        except Exception as exc:  # PIL decodes lazily: a corrupt texture shows up here
            # stacklevel 6: formats.load (texture < surface < instance < to_scene < read < load)
            warnings.warn(f"{path}: ignored an unreadable texture: {reason(exc)}", SnowcoverWarning, stacklevel=6)
            cache[id(image)] = None
    return cache[id(image)]


def _surface(visual, n: int, srgb: bool, path, textures: dict) -> dict:
    """The surface of one trimesh geometry with n vertices.

    Returns vertex (n, 4) / face (m, 4) linear RGBA or None, factor (4,) linear RGBA,
    texture (h, w, 4) uint8 and uvs (n, 2) (both or neither), alpha_cutoff, double_sided.
    """
    from trimesh.visual.color import ColorVisuals
    from trimesh.visual.material import PBRMaterial, SimpleMaterial
    from trimesh.visual.texture import TextureVisuals

    out = dict(vertex=None, face=None, factor=_WHITE, texture=None, uvs=None, alpha_cutoff=None, double_sided=False)
    if isinstance(visual, ColorVisuals):  # kind None means no colour at all (not trimesh's grey default)
        if visual.kind == "vertex":
            out["vertex"] = linear_rgba(visual.vertex_colors, srgb)
        elif visual.kind == "face":
            out["face"] = linear_rgba(visual.face_colors, srgb)
        else:
            out["factor"] = np.array([*DEFAULT_SURFACE_COLOR, 1.0])
        return out
    if not isinstance(visual, TextureVisuals):
        out["factor"] = np.array([*DEFAULT_SURFACE_COLOR, 1.0])
        return out
    raw = visual.vertex_attributes.get("color")  # glTF COLOR_0 next to a material
    if raw is not None and len(raw) == n:
        out["vertex"] = linear_rgba(raw, srgb)
    mat, image = visual.material, None
    if isinstance(mat, PBRMaterial):
        if mat.baseColorFactor is not None:
            out["factor"] = linear_rgba(mat.baseColorFactor, srgb)
        image = mat.baseColorTexture
        if mat.alphaMode == "MASK":
            out["alpha_cutoff"] = DEFAULT_ALPHA_CUTOFF if mat.alphaCutoff is None else float(mat.alphaCutoff)
        out["double_sided"] = bool(mat.doubleSided)
    elif isinstance(mat, SimpleMaterial):
        # trimesh fills a missing MTL Kd with grey, so a texture alone decides the colour
        image = mat.image
        if image is None:
            out["factor"] = linear_rgba(mat.diffuse, srgb)
    uv = visual.uv
    if image is not None and uv is not None and len(uv) == n:
        out["texture"] = _texture(image, path, textures)
        if out["texture"] is not None:
            out["uvs"] = np.nan_to_num(np.asarray(uv, dtype=np.float64))
    return out


def _ply_colours(geom, n: int) -> np.ndarray | None:
    """(n, 4) linear RGBA of a PLY's red/green/blue(/alpha) vertex properties, where trimesh
    took its s, t for texture coordinates and left the colours in the raw data; else None."""
    raw = geom.metadata.get("_ply_raw", {}).get("vertex", {}).get("data") if hasattr(geom, "metadata") else None
    names = (set(raw) if isinstance(raw, dict) else set(raw.dtype.names or ())) if raw is not None else set()
    if not {"red", "green", "blue"} <= names:
        return None
    channels = [np.asarray(raw[c]).ravel() for c in ("red", "green", "blue")]
    if "alpha" in names:
        channels.append(np.asarray(raw["alpha"]).ravel())
    if len(channels[0]) != n:
        return None
    return linear_rgba(np.stack(channels, axis=1).astype(np.uint8), True)


def _instance(geom, matrix: np.ndarray, name: str, srgb: bool, path, textures: dict, crease_deg: float,
              counts_from: str):
    """One geometry instance under the 4x4 world matrix -> (Mesh or None, faces dropped for
    NaN/inf, zero-area). Without normals in the file, normals are made smooth within
    ``crease_deg`` degrees (0: flat). ``counts_from``: how the file counts its vertices,
    for a message (" (PLY counts vertices from 0)", or "")."""
    pos = np.asarray(geom.vertices, dtype=np.float64).reshape(-1, 3)
    faces = np.asarray(geom.faces, dtype=np.int64).reshape(-1, 3)
    n = len(pos)
    if len(faces) == 0:
        return None, 0, 0
    if faces.min() < 0 or faces.max() >= n:
        worst = int(faces.max()) if faces.max() >= n else int(faces.min())
        raise InputError(path, f"face indices past the vertex array: a face of mesh {name!r} uses vertex "
                               f"{worst}, and it has {n} vertices{counts_from}")
    # the loaders store normals read from the file in the cache; otherwise there are none yet
    normals = None
    if "vertex_normals" in geom._cache:
        normals = np.asarray(geom.vertex_normals, dtype=np.float64)
        normals = normals if normals.shape == pos.shape else None
    s = _surface(geom.visual, n, srgb, path, textures)
    placeholder = s["texture"] is not None and max(s["texture"].shape[:2]) <= PLACEHOLDER_TEXTURE_SIDE
    if s["vertex"] is None and (s["texture"] is None or placeholder):
        ply = _ply_colours(geom, n)
        if ply is not None:  # a PLY whose s, t trimesh took for uvs: its colours are the surface
            s.update(vertex=ply, factor=_WHITE, texture=None, uvs=None)
    colors = s["vertex"]
    if s["face"] is not None:  # per-face colour: give every face its own three vertices
        idx = faces.reshape(-1)
        pos, colors = pos[idx], np.repeat(s["face"], 3, axis=0)
        normals = None if normals is None else normals[idx]
        faces = np.arange(len(idx)).reshape(-1, 3)

    a, t = matrix[:3, :3], matrix[:3, 3]
    with np.errstate(invalid="ignore", over="ignore"):  # NaN/inf vertices are dropped below
        pos = pos @ a.T + t
    if normals is not None:
        try:
            normals = normals @ np.linalg.inv(a)  # row vectors: n' = inverse-transpose(a) n
        except np.linalg.LinAlgError:
            normals = None
    if np.linalg.det(a) < 0:
        faces = faces[:, ::-1]

    # a coordinate beyond float32's range is as unusable as inf (snowcover stores float32)
    finite = np.isfinite(pos).all(axis=1) & (np.abs(pos) <= np.finfo(np.float32).max).all(axis=1)
    bad = (~finite)[faces].any(axis=1)
    with np.errstate(over="ignore", invalid="ignore"):
        p = pos.astype(np.float32).astype(np.float64)
    with np.errstate(invalid="ignore", over="ignore"):
        area = 0.5 * np.linalg.norm(np.cross(p[faces[:, 1]] - p[faces[:, 0]], p[faces[:, 2]] - p[faces[:, 0]]), axis=1)
    used = p[np.unique(faces[~bad])] if (~bad).any() else np.zeros((1, 3))
    diag2 = float(np.sum((used.max(axis=0) - used.min(axis=0)) ** 2))
    zero = ~bad & ~(area > DEGENERATE_AREA_REL * diag2)
    keep = ~bad & ~zero
    n_bad, n_zero = int(bad.sum()), int(zero.sum())
    if not keep.any():
        return None, n_bad, n_zero

    keep_v, faces = np.unique(faces[keep], return_inverse=True)
    faces = faces.reshape(-1, 3)
    pos = pos[keep_v]
    colors = (_WHITE if colors is None else colors[keep_v]) * s["factor"]
    if normals is not None:  # Mesh scales them to unit length and replaces broken ones
        normals = normals[keep_v]
    uvs = None if s["uvs"] is None else s["uvs"][keep_v]
    colors = np.broadcast_to(colors, (len(pos), 4))
    turned = orient(pos.astype(np.float32), faces, normals)
    # stacklevel 6: the caller of formats.load's caller (instance < to_scene < read < load)
    if turned.turned:
        seen = f", {turned.by_view} of them by which side the sky sees" if turned.by_view else ""
        warnings.warn(f"{path}: mesh {name!r}: turned {turned.turned} of {len(faces)} faces that were wound "
                      f"against their neighbours{seen}", SnowcoverWarning, stacklevel=6)
    if turned.two_sided and not s["double_sided"]:
        warnings.warn(f"{path}: mesh {name!r} cannot be wound one way (a one-sided surface, such as a "
                      "Möbius band); shading it from both sides", SnowcoverWarning, stacklevel=6)
    faces, normals = turned.faces, turned.normals  # given normals follow their turned faces
    if normals is None:  # flat for glTF (its spec), else smooth within the crease angle
        source, faces, normals = crease_normals(pos, faces, crease_deg)
        pos, colors = pos[source], colors[source]
        uvs = None if uvs is None else uvs[source]
    mesh = Mesh(pos, faces, normals, colors, uvs, s["texture"],
                s["alpha_cutoff"], s["double_sided"] or turned.two_sided, name)
    return mesh, n_bad, n_zero


def reason(exc: BaseException) -> str:
    """A one-line, human cause for an exception raised while reading a file."""
    if isinstance(exc, ImportError):  # trimesh needs charset_normalizer to guess a non-UTF-8 text encoding
        return "not UTF-8 text and not a recognised binary layout"
    if isinstance(exc, FileNotFoundError):  # from trimesh's resolver: a buffer or image the file refers to
        return f"a file it refers to is missing: {exc.filename or exc}"
    if isinstance(exc, AssertionError) and not str(exc).strip():  # trimesh's internal checks
        return "inconsistent data (a buffer or accessor shorter than the file says?)"
    text = (str(exc).strip().splitlines() or [""])[0]
    text = text if text else type(exc).__name__
    return text if len(text) <= MAX_REASON_CHARS else text[: MAX_REASON_CHARS - 3] + "..."


def warn_bad_textures(p: Path, uris: list[str]) -> None:
    """A missing or corrupt texture (``uris``: the image files the file names, relative to
    it) is drawn without, with a warning, as other viewers do."""
    from PIL import Image, UnidentifiedImageError

    for uri in uris:
        f = p.parent / uri
        # stacklevel 3: formats.load (warn_bad_textures < read < load)
        if not f.is_file():
            warnings.warn(f"{p}: texture {uri} is missing; drawing that surface without it",
                          SnowcoverWarning, stacklevel=3)
            continue
        try:
            with Image.open(f) as im:
                im.load()
        except (UnidentifiedImageError, OSError, ValueError):
            warnings.warn(f"{p}: texture {uri} is corrupt; drawing that surface without it",
                          SnowcoverWarning, stacklevel=3)


def read_trimesh(p: Path, file_type: str, hint: str = "", on_error: Callable | None = None, **options):
    """The file parsed by trimesh as a trimesh.Scene, unprocessed (so NaN vertices and file
    normals survive). A failure is an InputError: ``on_error(p, exc)``'s message where it
    gives one, else "cannot read <TYPE> file<hint>: <reason>". ``options``: trimesh.load's."""
    import trimesh

    try:
        return trimesh.load(str(p), file_type=file_type, force="scene", process=False, **options)
    except Exception as exc:  # trimesh readers raise anything from IndexError to struct.error
        message = on_error(p, exc) if on_error is not None else None
        if message:
            raise InputError(p, message) from exc
        raise InputError(p, f"cannot read {file_type.upper()} file{hint}: {reason(exc)}") from exc


def up_matrix(up: str) -> np.ndarray:
    """(4, 4) float64: the file's axes to snowcover's y-up world (``up``: "y" or "z")."""
    world = np.eye(4)
    if up == "z":
        world[:3, :3] = Z_UP_TO_Y_UP
    return world


def stem_names(tscene, p: Path) -> list[tuple[str, str]]:
    """(node, mesh name) of a file with one mesh, which trimesh names after the file: named
    after the file's stem instead, as Blender does."""
    return [(n, p.stem if str(n) == p.name else str(n)) for n in tscene.graph.nodes_geometry]


def to_scene(tscene, p: Path, named: list, up: str, srgb: bool, crease_deg: float,
             counts_from: str = "") -> Scene:
    """The :class:`Scene` of a parsed trimesh.Scene: one Mesh per geometry instance in
    ``named`` ((node, mesh name), in the order wanted), its node transform applied, in
    snowcover's y-up world (``up``: the file's). srgb: the file's integer colours are
    sRGB-encoded (else linear); crease_deg: the smoothing angle where the file gives no
    normals; counts_from: see _instance.

    Faces touching NaN/inf vertices and zero-area faces are dropped with a warning; a file
    without (usable) triangles, or reaching past MAX_COORDINATE, is an InputError."""
    import trimesh

    world = up_matrix(up)
    meshes, textures, n_tri, n_bad, n_zero = [], {}, 0, 0, 0
    for node, name in named:
        matrix, geom_name = tscene.graph[node]
        geom = tscene.geometry.get(geom_name)
        if not isinstance(geom, trimesh.Trimesh) or len(geom.faces) == 0:
            continue  # PointCloud, Path2D/3D, empty mesh
        n_tri += len(geom.faces)
        mesh, bad, zero = _instance(geom, world @ np.asarray(matrix, np.float64), name, srgb, p, textures,
                                    crease_deg, counts_from)
        n_bad, n_zero = n_bad + bad, n_zero + zero
        if mesh is not None:
            meshes.append(mesh)
    if n_tri == 0:
        raise InputError(p, "contains no triangles (point cloud or empty mesh)")
    if not meshes:
        raise InputError(p, f"no usable triangles: {n_bad} faces touch NaN/inf coordinates, {n_zero} have zero area")
    reach = max(float(np.abs(m.bounds).max()) for m in meshes)
    if reach > MAX_COORDINATE:
        raise InputError(p, f"coordinates reach {reach:.3g} world units; snowcover draws in float32 and "
                            f"takes up to {MAX_COORDINATE:g}: scale the scene down")
    if n_bad or n_zero:  # stacklevel 4: the caller of formats.load (to_scene < read < load)
        warnings.warn(f"{p}: dropped {n_bad + n_zero} faces ({n_bad} touching NaN/inf vertices, "
                      f"{n_zero} of zero area)", SnowcoverWarning, stacklevel=4)
    return Scene(meshes, source=str(p))
