"""Read triangle scenes (OBJ, PLY, STL, OFF, GLB, glTF) into a :class:`~snowcover.scene.Scene`.

Files are read with trimesh; the scene graph is flattened so every geometry
*instance* becomes one :class:`~snowcover.scene.Mesh` in world space, y up.
"""

from __future__ import annotations

import json
import re
import struct
import warnings
from pathlib import Path

import numpy as np
import trimesh
from trimesh.visual.color import ColorVisuals
from trimesh.visual.material import PBRMaterial, SimpleMaterial
from trimesh.visual.texture import TextureVisuals

from .errors import InputError, ParamError, SnowcoverWarning
from .srgb import srgb_to_linear
from .normals import AUTO_SMOOTH_DEG, FLAT_DEG, crease_normals
from .orient import orient
from .scene import DEFAULT_SURFACE_COLOR, UP_AXES, Z_UP_TO_Y_UP, Mesh, Scene

#: File extension (lower case) -> trimesh file type.
SUPPORTED = {".obj": "obj", ".ply": "ply", ".stl": "stl", ".off": "off", ".glb": "glb", ".gltf": "gltf"}
#: Formats whose colours are linear by specification (glTF 2.0 baseColorFactor, COLOR_0).
#: Colours of every other format are 8-bit sRGB-encoded.
LINEAR_COLOUR_TYPES = ("glb", "gltf")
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
_WHITE = np.ones(4)


def _linear_rgba(c, srgb: bool) -> np.ndarray:
    """(4,) or (n, 3|4) colour, integer (0..max) or float (0..1) -> float64 linear RGBA.

    Integer RGB is sRGB-decoded when ``srgb``; float colour is taken as linear; alpha never is decoded.
    """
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
            warnings.warn(f"{path}: ignored an unreadable texture: {_reason(exc)}", SnowcoverWarning, stacklevel=4)
            cache[id(image)] = None
    return cache[id(image)]


def _surface(visual, n: int, srgb: bool, path, textures: dict) -> dict:
    """The surface of one trimesh geometry with n vertices.

    Returns vertex (n, 4) / face (m, 4) linear RGBA or None, factor (4,) linear RGBA,
    texture (h, w, 4) uint8 and uvs (n, 2) (both or neither), alpha_cutoff, double_sided.
    """
    out = dict(vertex=None, face=None, factor=_WHITE, texture=None, uvs=None, alpha_cutoff=None, double_sided=False)
    if isinstance(visual, ColorVisuals):  # kind None means no colour at all (not trimesh's grey default)
        if visual.kind == "vertex":
            out["vertex"] = _linear_rgba(visual.vertex_colors, srgb)
        elif visual.kind == "face":
            out["face"] = _linear_rgba(visual.face_colors, srgb)
        else:
            out["factor"] = np.array([*DEFAULT_SURFACE_COLOR, 1.0])
        return out
    if not isinstance(visual, TextureVisuals):
        out["factor"] = np.array([*DEFAULT_SURFACE_COLOR, 1.0])
        return out
    raw = visual.vertex_attributes.get("color")  # glTF COLOR_0 next to a material
    if raw is not None and len(raw) == n:
        out["vertex"] = _linear_rgba(raw, srgb)
    mat, image = visual.material, None
    if isinstance(mat, PBRMaterial):
        if mat.baseColorFactor is not None:
            out["factor"] = _linear_rgba(mat.baseColorFactor, srgb)
        image = mat.baseColorTexture
        if mat.alphaMode == "MASK":
            out["alpha_cutoff"] = DEFAULT_ALPHA_CUTOFF if mat.alphaCutoff is None else float(mat.alphaCutoff)
        out["double_sided"] = bool(mat.doubleSided)
    elif isinstance(mat, SimpleMaterial):
        # trimesh fills a missing MTL Kd with grey, so a texture alone decides the colour
        image = mat.image
        if image is None:
            out["factor"] = _linear_rgba(mat.diffuse, srgb)
    uv = visual.uv
    if image is not None and uv is not None and len(uv) == n:
        out["texture"] = _texture(image, path, textures)
        if out["texture"] is not None:
            out["uvs"] = np.nan_to_num(np.asarray(uv, dtype=np.float64))
    return out


#: trimesh gives a PLY with s, t but no texture file a stand-in image this small.
PLACEHOLDER_TEXTURE_SIDE = 2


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
    return _linear_rgba(np.stack(channels, axis=1).astype(np.uint8), True)


def _instance(geom, matrix: np.ndarray, name: str, srgb: bool, path, textures: dict, crease_deg: float):
    """One geometry instance under the 4x4 world matrix -> (Mesh or None, faces dropped for
    NaN/inf, zero-area). Without normals in the file, normals are made smooth within
    ``crease_deg`` degrees (0: flat)."""
    pos = np.asarray(geom.vertices, dtype=np.float64).reshape(-1, 3)
    faces = np.asarray(geom.faces, dtype=np.int64).reshape(-1, 3)
    n = len(pos)
    if len(faces) == 0:
        return None, 0, 0
    if faces.min() < 0 or faces.max() >= n:
        worst = int(faces.max()) if faces.max() >= n else int(faces.min())
        base = {".ply": " (PLY counts vertices from 0)", ".off": " (OFF counts vertices from 0)"}.get(
            Path(path).suffix.lower(), "")
        raise InputError(path, f"face indices past the vertex array: a face of mesh {name!r} uses vertex "
                               f"{worst}, and it has {n} vertices{base}")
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
    if turned.turned:
        warnings.warn(f"{path}: mesh {name!r}: turned {turned.turned} of {len(faces)} faces that were wound "
                      "against their neighbours", SnowcoverWarning, stacklevel=4)
    if turned.two_sided and not s["double_sided"]:
        warnings.warn(f"{path}: mesh {name!r} cannot be wound one way (a one-sided surface, such as a "
                      "Möbius band); shading it from both sides", SnowcoverWarning, stacklevel=4)
    faces = turned.faces
    if normals is None:  # flat for glTF (its spec), else smooth within the crease angle
        source, faces, normals = crease_normals(pos, faces, crease_deg)
        pos, colors = pos[source], colors[source]
        uvs = None if uvs is None else uvs[source]
    mesh = Mesh(pos, faces, normals, colors, uvs, s["texture"],
                s["alpha_cutoff"], s["double_sided"] or turned.two_sided, name)
    return mesh, n_bad, n_zero


def _reason(exc: BaseException) -> str:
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


#: GLB container: magic, supported version, header and chunk-header sizes in bytes.
GLB_MAGIC, GLB_VERSION, GLB_HEADER_BYTES, GLB_CHUNK_HEADER_BYTES = b"glTF", 2, 12, 8


def _check_glb(p: Path, data: bytes):
    """Fail clearly on a GLB whose header or chunk lengths do not match the file."""
    if len(data) < GLB_HEADER_BYTES + GLB_CHUNK_HEADER_BYTES or data[:4] != GLB_MAGIC:
        raise InputError(p, "cannot read GLB file: no glTF binary header")
    version, total = struct.unpack_from("<II", data, 4)
    if version != GLB_VERSION:
        raise InputError(p, f"cannot read GLB file: version {version}, only {GLB_VERSION} is supported")
    if total != len(data):
        raise InputError(p, f"cannot read GLB file: header says {total} bytes, the file has {len(data)} "
                            "(truncated or corrupt)")
    offset = GLB_HEADER_BYTES
    while offset < len(data):
        if offset + GLB_CHUNK_HEADER_BYTES > len(data):
            raise InputError(p, "cannot read GLB file: a chunk header runs past the end of the file")
        length = struct.unpack_from("<I", data, offset)[0]
        offset += GLB_CHUNK_HEADER_BYTES + length
        if offset > len(data):
            raise InputError(p, f"cannot read GLB file: a chunk claims {length} bytes, more than the file "
                                "has left (its lengths lie)")


def _image_uris(p: Path, file_type: str) -> list[str]:
    """External image files a glTF or an OBJ's materials name (relative to the file)."""
    uris = []
    if file_type == "gltf":
        doc = json.loads(p.read_bytes())
        uris = [im["uri"] for im in doc.get("images", []) if "uri" in im and not im["uri"].startswith("data:")]
    elif file_type == "obj":
        for line in p.read_text(errors="replace").splitlines():
            if line.startswith("mtllib"):
                mtl = p.parent / line.split(None, 1)[1].strip()
                if mtl.is_file():
                    for m in mtl.read_text(errors="replace").splitlines():
                        if m.strip().startswith("map_Kd"):
                            rest = m.strip().split(None, 1)[1] if len(m.split()) > 1 else ""
                            # options (-s 1 1 1 …) come first; without them the rest is the name
                            uris.append(rest.split()[-1] if rest.startswith("-") else rest.strip())
    return uris


def _warn_bad_textures(p: Path, file_type: str):
    """A missing or corrupt texture is drawn without (with a warning), as other viewers do."""
    from PIL import Image, UnidentifiedImageError

    for uri in _image_uris(p, file_type):
        f = p.parent / uri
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


#: Bytes read from the start of a file to tell its format by content.
SNIFF_BYTES = 4096
#: Binary STL: an 80-byte header, a uint32 triangle count, then 50 bytes a triangle.
STL_HEADER_BYTES, STL_TRIANGLE_BYTES = 84, 50
#: The first word of an OBJ statement (what its first non-comment line may start with).
OBJ_STATEMENTS = {b"v", b"vn", b"vt", b"vp", b"f", b"o", b"g", b"s", b"l", b"p", b"mtllib", b"usemtl",
                  b"mg", b"cstype", b"deg", b"bmat", b"step", b"curv", b"curv2", b"surf", b"call", b"csh",
                  b"maplib", b"usemap", b"lod", b"shadow_obj", b"trace_obj", b"bevel", b"c_interp", b"d_interp"}
#: What a file of each format was expected to start with, when its content says nothing.
NOT_THIS_FORMAT = {"obj": "its first line is no OBJ statement (v, f, o, ...)",
                   "stl": "neither a binary STL (its length does not match its triangle count) nor an "
                          "ASCII one (solid ... facet)",
                   "off": "no OFF header", "ply": "no 'ply' header"}
#: What each format is called in a message.
FORMAT_NAMES = {"obj": "OBJ", "ply": "PLY", "stl": "STL", "off": "OFF", "glb": "GLB", "gltf": "glTF (JSON)"}
#: An OBJ face corner whose vertex index is 0 (OBJ counts from 1).
_OBJ_ZERO_INDEX = re.compile(rb"(?m)^f[ \t](?:[^\n#]*[ \t])?0(?:/|[ \t]|\r?$)")


def sniff(head: bytes, size: int) -> str | None:
    """The format a file's content says it is: 'glb', 'ply', 'off', 'stl', 'gltf', 'obj',
    or None when its first bytes match none (random bytes, a truncated file).

    head: the file's first SNIFF_BYTES (or all of it); size: its length in bytes."""
    if head.startswith(b"glTF"):
        return "glb"
    if head.startswith((b"ply\n", b"ply\r")):
        return "ply"
    if size >= STL_HEADER_BYTES:  # binary STL: its length is fixed by its triangle count
        count = struct.unpack_from("<I", head, 80)[0] if len(head) >= STL_HEADER_BYTES else -1
        if size == STL_HEADER_BYTES + STL_TRIANGLE_BYTES * count:
            return "stl"
    text = head.lstrip(b"\xef\xbb\xbf \t\r\n")
    first = text.split(None, 1)[0] if text.split(None, 1) else b""
    if first.endswith(b"OFF") and len(first) <= 6:  # OFF, COFF, NOFF, STOFF, 4OFF, ...
        return "off"
    if first == b"solid" and b"facet" in text:
        return "stl"
    if text.startswith(b"{") and text[1:].lstrip(b" \t\r\n")[:1] in (b'"', b"}"):  # a JSON object
        return "gltf"
    for line in text.splitlines():
        words = line.split(None, 1)
        if not words or words[0].startswith(b"#"):
            continue
        return "obj" if words[0] in OBJ_STATEMENTS else None
    return None


def _check_kind(p: Path, file_type: str):
    """A file whose content says it is another format than its extension: say so."""
    with open(p, "rb") as f:
        head = f.read(SNIFF_BYTES)
    kind = sniff(head, p.stat().st_size)
    if kind is None and file_type in NOT_THIS_FORMAT and p.stat().st_size:
        raise InputError(p, f"cannot read {FORMAT_NAMES[file_type]} file: {NOT_THIS_FORMAT[file_type]}, "
                            "nor any other format's (truncated or corrupt?)")
    if kind is None or kind == file_type:
        return
    raise InputError(p, f"is {'an' if kind in ('obj', 'off', 'stl') else 'a'} {FORMAT_NAMES[kind]} file, "
                        f"not {FORMAT_NAMES[file_type]}: rename it to .{kind}")


def _check_obj_indices(p: Path):
    if _OBJ_ZERO_INDEX.search(p.read_bytes()):
        raise InputError(p, "a face uses vertex index 0; OBJ counts vertices from 1")


def _obj_index_past_vertices(p: Path) -> str | None:
    """The first OBJ face corner naming a vertex the file has not defined, counted as the
    file counts (from 1; negative: back from the last vertex so far), or None."""
    vertices = 0
    for number, line in enumerate(p.read_bytes().splitlines(), start=1):
        words = line.split(b"#", 1)[0].split()
        if not words:
            continue
        if words[0] == b"v":
            vertices += 1
        elif words[0] == b"f":
            for corner in words[1:]:
                try:
                    i = int(corner.split(b"/", 1)[0])
                except ValueError:
                    continue
                if i > vertices or -i > vertices:
                    total = sum(1 for w in p.read_bytes().splitlines() if w.split()[:1] == [b"v"])
                    where = (f"vertex {i}, and only {vertices} are defined above it" if i < 0 or i <= total
                             else f"vertex {i}, and the file has {total} vertices")
                    return f"face indices past the vertex array: line {number} uses {where} (OBJ counts from 1)"
    return None


def _off_index_past_vertices(p: Path) -> str | None:
    """The first face of an OFF file naming a vertex past its vertex count, counted as the
    file counts (from 0), or None (also for a file this simple reading cannot follow)."""
    lines = [(k, line.split(b"#", 1)[0].split()) for k, line in enumerate(p.read_bytes().splitlines(), start=1)]
    lines = [(k, w) for k, w in lines if w]
    if not lines or not lines[0][1][0].endswith(b"OFF"):
        return None
    head = lines[0][1][1:] or (lines[1][1] if len(lines) > 1 else [])
    rest = lines[1:] if lines[0][1][1:] else lines[2:]
    try:
        vertices, faces = int(head[0]), int(head[1])
        for number, words in rest[vertices:vertices + faces]:
            corners = [int(w) for w in words[1:1 + int(words[0])]]
            bad = [i for i in corners if i < 0 or i >= vertices]
            if bad:
                return (f"face indices past the vertex array: line {number} uses vertex {bad[0]}, and the "
                        f"file has {vertices} vertices (OFF counts from 0)")
    except (ValueError, IndexError):
        return None
    return None


def _check_ascii_ply_length(p: Path):
    """An ASCII PLY holds one line per element its header declares; fewer lines means the
    file was cut short (trimesh would read what is there without a word)."""
    data = p.read_bytes()
    head, sep, body = data.partition(b"end_header")
    if not sep or not re.search(rb"(?m)^format ascii", head):
        return
    counts = {name.decode(): int(n) for name, n in re.findall(rb"(?m)^element (\w+) (\d+)\s*$", head)}
    body = body.split(b"\n", 1)[1] if b"\n" in body else b""
    lines = body.count(b"\n") + (1 if body and not body.endswith(b"\n") else 0)
    if lines < sum(counts.values()):
        promised = " and ".join(f"{n} {name}" for name, n in counts.items())
        raise InputError(p, f"truncated: its header promises {promised} records, and it has {lines} lines of data")


#: An OBJ object (``o``) or group (``g``) statement and its name.
_OBJ_NAMES = re.compile(rb"(?m)^([og])[ \t]+([^\r\n#]*?)[ \t]*\r?$")


def _obj_options(p: Path) -> tuple[dict, list[str]]:
    """How to read an OBJ so each object stays its own mesh, as Blender and glTF viewers
    show it: split at every ``o``; a file without any ``o`` (older exporters) is split at
    its ``g`` groups instead (Blender writes ``g`` under ``o`` only as an option, and
    splitting at both would cut every object in two). Returns trimesh's keywords and the
    names in file order (to keep the meshes in that order)."""
    found = _OBJ_NAMES.findall(p.read_bytes())
    kind = b"o" if any(k == b"o" for k, _ in found) else b"g"
    names = list(dict.fromkeys(n.decode("utf-8", "replace") for k, n in found if k == kind and n))
    return {"split_objects": True, "split_groups": kind == b"g"}, names


def _obj_meshes(nodes, names: list[str]) -> list[tuple[str, str]]:
    """(node, mesh name) in file order. trimesh names a piece ``object`` or, in a file of
    several materials, ``object_material``; an object drawn in one material is called by
    its own name, one of several materials keeps the material in its name."""
    def owner(node: str) -> int:
        for i, n in enumerate(names):
            if node == n or node.startswith(n + "_"):
                return i
        return len(names)

    nodes = sorted(nodes, key=lambda n: (owner(n), n))
    pieces = {}
    for n in nodes:
        pieces[owner(n)] = pieces.get(owner(n), 0) + 1
    return [(n, names[owner(n)] if owner(n) < len(names) and pieces[owner(n)] == 1 else n) for n in nodes]


#: A node name trimesh makes up for a glTF node without one: its index (and primitive).
_UNNAMED_NODE = re.compile(r"^\d+(_\d+)?$")


def _gltf_node_names(p: Path) -> list:
    """The names of a glTF's (or GLB's) nodes in file order (None for a nameless one), or
    [] where the JSON cannot be read here."""
    try:
        data = p.read_bytes()
        if data[:4] == GLB_MAGIC:
            length = struct.unpack_from("<I", data, GLB_HEADER_BYTES)[0]
            data = data[GLB_HEADER_BYTES + GLB_CHUNK_HEADER_BYTES:GLB_HEADER_BYTES + GLB_CHUNK_HEADER_BYTES + length]
        return [n.get("name") for n in json.loads(data).get("nodes", [])]
    except (ValueError, OSError, struct.error, AttributeError):
        return []


def _gltf_names(tscene, node_names: list) -> list[tuple[str, str]]:
    """(node, mesh name) per geometry instance of a glTF, in the file's node order
    (``node_names``: _gltf_node_names): the node's own name where it has one, else its
    mesh's (primitives beyond the first as mesh_1, mesh_2, as trimesh names them), a second
    instance of a name as name.001 (as Blender does)."""
    index = {n: i for i, n in reversed(list(enumerate(node_names))) if n is not None}

    def file_order(node):
        name = str(node)
        if _UNNAMED_NODE.match(name):  # "<node index>" or "<node index>_<primitive>"
            return tuple(int(k) for k in name.split("_"))
        return (index.get(name, len(node_names)), 0)

    out, seen = [], {}
    for node in sorted(tscene.graph.nodes_geometry, key=file_order):
        name = str(node)
        if _UNNAMED_NODE.match(name):
            name = str(tscene.graph[node][1])
        count = seen.get(name, 0)
        seen[name] = count + 1
        out.append((node, name if count == 0 else f"{name}.{count:03d}"))
    return out


def _read(p: Path, file_type: str) -> trimesh.Scene:
    """Parse the file with trimesh, unprocessed (so NaN vertices and file normals survive)."""
    label = file_type.upper()
    if p.stat().st_size == 0:
        raise InputError(p, "file is empty (0 bytes)")
    _check_kind(p, file_type)
    if file_type == "gltf":  # trimesh hides JSON errors behind a confusing missing-file error
        try:
            json.loads(p.read_bytes())
        except (ValueError, OSError) as exc:
            raise InputError(p, f"cannot read GLTF file: invalid JSON ({_reason(exc)})") from exc
    if file_type == "glb":
        _check_glb(p, p.read_bytes())
    if file_type == "obj":
        _check_obj_indices(p)
    if file_type == "ply":
        _check_ascii_ply_length(p)
    _warn_bad_textures(p, file_type)
    options = _obj_options(p)[0] if file_type == "obj" else {}
    try:
        return trimesh.load(str(p), file_type=file_type, force="scene", process=False, **options)
    except Exception as exc:  # trimesh readers raise anything from IndexError to struct.error
        if file_type == "obj" and isinstance(exc, IndexError):  # its face-to-vertex lookup fails first
            raise InputError(p, _obj_index_past_vertices(p) or
                             f"face indices past the vertex array ({_reason(exc)})") from exc
        if file_type == "off" and _off_index_past_vertices(p):  # trimesh checks, without numbers
            raise InputError(p, _off_index_past_vertices(p)) from exc
        hint = " (truncated or corrupt?)" if file_type in ("ply", "stl", "off") else ""
        raise InputError(p, f"cannot read {label} file{hint}: {_reason(exc)}") from exc


def load(path, up: str = "y", crease_deg: float = AUTO_SMOOTH_DEG) -> Scene:
    """Read a scene file into a :class:`Scene` (world units as in the file, y up).

    path: an .obj, .ply, .stl, .off, .glb or .gltf file. up: "y" if the file is y-up
    (kept as is), "z" if z-up (rotated by ``Z_UP_TO_Y_UP``). One :class:`Mesh` per
    geometry instance (an OBJ: per object), with its node transform applied; point clouds
    and paths are skipped. Faces touching NaN/inf vertices and zero-area faces are dropped
    with a :class:`SnowcoverWarning`; faces wound against their neighbours are turned
    (``orient``), with one. Normals the file gives are kept; without them glTF meshes get
    flat normals (as its spec says) and other formats normals smooth within
    ``crease_deg`` degrees and split across sharper edges (Blender's auto smooth).
    Uncoloured meshes get DEFAULT_SURFACE_COLOR.

    Raises ParamError for a bad ``up``, InputError for a missing, unreadable,
    corrupt or triangle-free file.
    """
    if up not in UP_AXES:
        raise ParamError(f"up must be one of {', '.join(map(repr, UP_AXES))} (the file's up axis), got {up!r}")
    p = Path(path)
    if not p.exists():
        raise InputError(p, "file not found")
    if p.is_dir():
        raise InputError(p, "is a directory, not a scene file")
    file_type = SUPPORTED.get(p.suffix.lower())
    if file_type is None:
        raise InputError(p, f"unsupported file type {p.suffix or '(no extension)'!r}; supported: {', '.join(SUPPORTED)}")
    tscene = _read(p, file_type)

    world = np.eye(4)
    if up == "z":
        world[:3, :3] = Z_UP_TO_Y_UP
    srgb = file_type not in LINEAR_COLOUR_TYPES
    meshes, textures, n_tri, n_bad, n_zero = [], {}, 0, 0, 0
    # a PLY, STL or OFF holds one mesh, which trimesh names after the file: name it after the
    # file's stem, as Blender does
    named = [(n, p.stem if str(n) == p.name else str(n)) for n in tscene.graph.nodes_geometry]
    if file_type == "obj":  # trimesh gives the objects in reverse; keep the file's order
        named = _obj_meshes(tscene.graph.nodes_geometry, _obj_options(p)[1])
    elif file_type in ("glb", "gltf"):
        named = _gltf_names(tscene, _gltf_node_names(p))
    for node, name in named:
        matrix, geom_name = tscene.graph[node]
        geom = tscene.geometry.get(geom_name)
        if not isinstance(geom, trimesh.Trimesh) or len(geom.faces) == 0:
            continue  # PointCloud, Path2D/3D, empty mesh
        n_tri += len(geom.faces)
        mesh, bad, zero = _instance(geom, world @ np.asarray(matrix, np.float64), name, srgb, p, textures,
                                    FLAT_DEG if file_type in LINEAR_COLOUR_TYPES else crease_deg)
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
    if n_bad or n_zero:
        warnings.warn(f"{p}: dropped {n_bad + n_zero} faces ({n_bad} touching NaN/inf vertices, "
                      f"{n_zero} of zero area)", SnowcoverWarning, stacklevel=2)
    return Scene(meshes, source=str(path))
