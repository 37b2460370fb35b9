"""glTF 2.0, binary (GLB: read and written) and JSON (.gltf: read).

glTF's colours are linear by specification (baseColorFactor, COLOR_0), its meshes without
normals flat. A scene's meshes are named after their nodes, in the file's node order. An
exported GLB holds one named mesh and node per mesh, with the snow as the attribute
``_snow`` and, since Blender's importer (3.4 and later) keeps POSITION, NORMAL, TEXCOORD_n
and COLOR_n and drops application attributes, also as the colour set COLOR_1 (grey: the
amount in R, G and B; Blender's colour attribute "Col.001"). trimesh writes only COLOR_0:
:func:`add_grey_colour_set` adds the accessor to the container (its JSON chunk and binary
chunk), leaving every byte trimesh wrote where it was.
"""

from __future__ import annotations

import json
import re
import struct
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..geometry.normals import FLAT_DEG
from ..scene import Unit
from . import common, register_reader, register_writer
from .sniff import GLB_MAGIC
from .writing import SNOW_ATTRIBUTE, trimesh_mesh

#: GLB container: supported version, header and chunk-header sizes in bytes, chunk types.
GLB_VERSION, GLB_HEADER_BYTES, GLB_CHUNK_HEADER_BYTES = 2, 12, 8
JSON_CHUNK, BIN_CHUNK = 0x4E4F534A, 0x004E4942
#: Accessor component type of float32; bufferView target of vertex attributes.
FLOAT, ARRAY_BUFFER = 5126, 34962
#: Components of each accessor type.
TYPE_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}
#: Bytes of a float32 component.
FLOAT_BYTES = 4
#: glTF buffers, chunks and views are aligned to this many bytes.
ALIGNMENT = 4
#: The colour set the snow amount is also written as (Blender keeps COLOR_n, drops `_snow`).
SNOW_COLOUR_SET = "COLOR_1"
#: A node name trimesh makes up for a glTF node without one: its index (and primitive).
_UNNAMED_NODE = re.compile(r"^\d+(_\d+)?$")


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


def _scene(p: Path, file_type: str, up: str):
    tscene = common.read_trimesh(p, file_type)
    named = _gltf_names(tscene, _gltf_node_names(p))
    return common.to_scene(tscene, p, named, up, srgb=False, crease_deg=FLAT_DEG)


def read_glb(p: Path, up: str, crease_deg: float):
    """A GLB as a Scene (its container's lengths checked first). Meshes without normals are
    flat, as glTF's spec says: ``crease_deg`` does not apply."""
    _check_glb(p, p.read_bytes())
    return _scene(p, "glb", up)


def read_gltf(p: Path, up: str, crease_deg: float):
    """A glTF (JSON) as a Scene; a missing or corrupt image it names is drawn without, with
    a warning. Meshes without normals are flat (``crease_deg`` does not apply)."""
    try:  # trimesh hides JSON errors behind a confusing missing-file error
        doc = json.loads(p.read_bytes())
    except (ValueError, OSError) as exc:
        raise InputError(p, f"cannot read GLTF file: invalid JSON ({common.reason(exc)})") from exc
    common.warn_bad_textures(p, _image_uris(doc))
    return _scene(p, "gltf", up)


def _image_uris(doc: dict) -> list[str]:
    """The external image files a glTF names (relative to it), not embedded data."""
    return [im["uri"] for im in doc.get("images", []) if "uri" in im and not im["uri"].startswith("data:")]


def _chunks(data: bytes) -> tuple[dict, bytes]:
    if data[:4] != GLB_MAGIC:
        raise ValueError("not a GLB")
    offset, doc, blob = GLB_HEADER_BYTES, None, b""
    while offset < len(data):
        length, kind = struct.unpack_from("<II", data, offset)
        body = data[offset + GLB_CHUNK_HEADER_BYTES: offset + GLB_CHUNK_HEADER_BYTES + length]
        if kind == JSON_CHUNK:
            doc = json.loads(body)
        elif kind == BIN_CHUNK:
            blob = bytes(body)
        offset += GLB_CHUNK_HEADER_BYTES + length
    return doc, blob


def pack_glb(doc: dict, blob: bytes) -> bytes:
    """A GLB container of ``doc`` (the JSON chunk) and ``blob`` (the binary chunk), padded."""
    text = json.dumps(doc, separators=(",", ":")).encode("utf-8")
    text += b" " * (-len(text) % ALIGNMENT)
    blob += b"\0" * (-len(blob) % ALIGNMENT)
    body = struct.pack("<II", len(text), JSON_CHUNK) + text + struct.pack("<II", len(blob), BIN_CHUNK) + blob
    return GLB_MAGIC + struct.pack("<II", GLB_VERSION, GLB_HEADER_BYTES + len(body)) + body


def _read_accessor(doc: dict, blob: bytes, index: int) -> np.ndarray:
    """(count, width) float32: a float accessor of the binary chunk."""
    acc = doc["accessors"][index]
    view = doc["bufferViews"][acc["bufferView"]]
    width = TYPE_WIDTH[acc["type"]]
    start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    stride = view.get("byteStride", FLOAT_BYTES * width)
    raw = np.frombuffer(blob, dtype=np.uint8, count=stride * acc["count"], offset=start)
    return raw.reshape(acc["count"], stride)[:, :FLOAT_BYTES * width].copy().view(np.float32).reshape(acc["count"], width)


def add_grey_colour_set(data: bytes, attribute: str = "_snow", colour_set: str = SNOW_COLOUR_SET) -> bytes:
    """The GLB ``data`` with, on every primitive that has the float attribute
    ``attribute``, a VEC4 float colour set ``colour_set`` = (a, a, a, 1) of its first
    component a."""
    doc, blob = _chunks(data)
    blob = bytearray(blob)
    for mesh in doc.get("meshes", []):
        for prim in mesh.get("primitives", []):
            attrs = prim.get("attributes", {})
            if attribute not in attrs or colour_set in attrs:
                continue
            amount = np.clip(_read_accessor(doc, bytes(blob), attrs[attribute])[:, 0], 0.0, 1.0)
            grey = np.ascontiguousarray(np.stack([amount, amount, amount, np.ones_like(amount)], axis=1),
                                        dtype="<f4")
            blob += b"\0" * (-len(blob) % ALIGNMENT)
            doc.setdefault("bufferViews", []).append({"buffer": 0, "byteOffset": len(blob),
                                                      "byteLength": grey.nbytes, "target": ARRAY_BUFFER})
            blob += grey.tobytes()
            doc.setdefault("accessors", []).append({"bufferView": len(doc["bufferViews"]) - 1,
                                                    "componentType": FLOAT, "count": len(grey), "type": "VEC4"})
            attrs[colour_set] = len(doc["accessors"]) - 1
    doc["buffers"][0]["byteLength"] = len(blob)
    from .._version import __version__

    doc.setdefault("asset", {})["generator"] = f"snowcover {__version__} (through trimesh)"
    return pack_glb(doc, bytes(blob))


def write_glb(meshes, path: Path, to_file=None) -> None:
    """Snowy meshes as a GLB at ``path``: one named mesh and node each, linear COLOR_0 (the
    snow blended in; white under a texture or a snow layer's material), a material each,
    the snow as ``_snow`` and as the grey colour set SNOW_COLOUR_SET."""
    import trimesh

    out = trimesh.Scene()
    for m in meshes:
        t = trimesh_mesh(m, linear_colours=True, with_material=True, to_file=to_file)
        out.add_geometry(t, geom_name=m.name, node_name=m.name)
    Path(path).write_bytes(add_grey_colour_set(out.export(file_type="glb"), "_" + SNOW_ATTRIBUTE, SNOW_COLOUR_SET))


#: glTF 2.0 puts every linear distance in metres (its specification, "Coordinate System and Units").
GLTF_UNIT = Unit(1.0, "glTF is in metres by its specification", True)
register_reader("glb", read_glb, extensions=(".glb",), name="GLB", unit=GLTF_UNIT)
register_reader("gltf", read_gltf, extensions=(".gltf",), name="glTF (JSON)", unit=GLTF_UNIT)
register_writer("glb", write_glb, extensions=(".glb",), textures=True, cutouts=True)
