"""Wavefront OBJ: read (with its MTL materials and textures) and written.

An OBJ's colours are 8-bit sRGB; it counts vertices from 1. Each object (``o``) is its
own mesh, in file order; an exported OBJ holds one named object per mesh, with its own
normals and the blended colours (OBJ has no place for a per-vertex value).
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

from ..errors import InputError, SnowcoverWarning
from . import common, register_reader, register_writer
from .writing import trimesh_mesh

#: An OBJ face corner whose vertex, texture or normal index is 0 (OBJ counts from 1).
_OBJ_ZERO_INDEX = re.compile(rb"(?m)^f[ \t](?:[^\n#]*[ \t/])?0(?:/|[ \t]|\r?$)")
#: An OBJ object (``o``) or group (``g``) statement and its name.
_OBJ_NAMES = re.compile(rb"(?m)^([og])[ \t]+([^\r\n#]*?)[ \t]*\r?$")
#: OBJ face corners: vertex[/uv[/normal]], 1-based.
_OBJ_CORNER = re.compile(r"(\d+)(?:/(\d*))?(?:/(\d+))?")


#: The index slots of an OBJ face corner (v/vt/vn): the statement each counts, its name
#: (one, many) and what an index past its array is called.
_OBJ_SLOTS = ((b"v", "vertex", "vertices", "face indices past the vertex array"),
              (b"vt", "texture coordinate", "texture coordinates",
               "texture indices past the texture coordinate array"),
              (b"vn", "normal", "normals", "normal indices past the normal array"))
#: A face that names a texture coordinate (v/vt...), and one that names a normal (v/vt/vn, v//vn).
_OBJ_VT_USED = re.compile(rb"(?m)^[ \t]*f[ \t]+-?\d+/-?\d")
_OBJ_VN_USED = re.compile(rb"(?m)^[ \t]*f[ \t]+-?\d+/-?\d*/-?\d")


def _many(count: int, one: str, many: str) -> str:
    return f"{count} {one if count == 1 else many}"


#: What comes before and after every index 0 that _OBJ_ZERO_INDEX finds: a file without
#: any of these pairs (Blender's, whose numbers all have decimals) needs no regex search.
_ZERO_BEFORE, _ZERO_AFTER = (b" ", b"\t", b"/"), (b"/", b" ", b"\t", b"\n", b"\r")


def _check_obj_indices(p: Path, data: bytes):
    """A face corner with an index 0 (vertex, texture or normal; OBJ counts from 1): one
    InputError naming the line. ``data``: the file's bytes. A few substring scans first
    (a tenth of the regex's time), the regex only where one hits; the line only where it matches."""
    maybe = data.endswith(tuple(b + b"0" for b in _ZERO_BEFORE)) or any(
        b + b"0" + a in data for b in _ZERO_BEFORE for a in _ZERO_AFTER)
    if maybe and _OBJ_ZERO_INDEX.search(data):
        raise InputError(p, _obj_index_past(p) or "a face uses index 0; OBJ counts from 1")


def _check_dropped(p: Path, tscene, data: bytes) -> None:
    """trimesh drops an object's texture coordinates or normals, silently, where a face's
    index runs past their array: where the file's faces name some and an object came
    without, look for the line. A vertex past the array is one InputError; texture
    coordinates or normals past theirs a SnowcoverWarning (the geometry is sound)."""
    geoms = list(tscene.geometry.values())
    no_uv = any(getattr(g.visual, "uv", None) is None for g in geoms)
    no_normals = any("vertex_normals" not in g._cache for g in geoms)
    if not (no_uv or no_normals):
        return
    if (no_uv and _OBJ_VT_USED.search(data)) or (no_normals and _OBJ_VN_USED.search(data)):
        found = _first_index_past(p)
        if found is None:
            return
        message, kind = found
        if kind == b"v":
            raise InputError(p, message)
        # a face naming texture coordinates or normals the file never defines keeps its
        # geometry (trimesh, Blender and MeshLab read it): what is missing is dropped, and said
        what = "texture coordinates" if kind == b"vt" else "normals (they are made from the faces)"
        warnings.warn(f"{p}: {message}; drawing its geometry without those {what}", SnowcoverWarning,
                      stacklevel=5)


def _obj_index_past(p: Path) -> str | None:
    """The first OBJ face corner naming a vertex, texture coordinate or normal the file has
    not defined, counted as the file counts (from 1; negative: back from the last one so
    far), or naming index 0, as one message; or None."""
    found = _first_index_past(p)
    return None if found is None else found[0]


def _first_index_past(p: Path) -> tuple[str, bytes] | None:
    """(``_obj_index_past``'s message, the statement it counts: b"v", b"vt" or b"vn"), or None:
    the first vertex past its array where there is one (the error that stops the file),
    else the first texture coordinate or normal."""
    lines = p.read_bytes().splitlines()
    so_far = {slot[0]: 0 for slot in _OBJ_SLOTS}
    totals = {kind: 0 for kind in so_far}
    for line in lines:
        first = line.split(b"#", 1)[0].split()[:1]
        if first and first[0] in totals:
            totals[first[0]] += 1
    first = None
    for number, line in enumerate(lines, start=1):
        words = line.split(b"#", 1)[0].split()
        if not words:
            continue
        if words[0] in so_far:
            so_far[words[0]] += 1
        elif words[0] == b"f":
            for corner in words[1:]:
                for (kind, one, many, past), part in zip(_OBJ_SLOTS, corner.split(b"/")):
                    try:
                        i = int(part)
                    except ValueError:
                        continue  # an empty slot (1//3), or a word trimesh reports itself
                    if i == 0:
                        found = f"a face uses {one} index 0 (line {number}); OBJ counts {many} from 1", kind
                    # a positive index may name one defined further down (readers take the whole
                    # file's list); a negative one counts back from the last one so far
                    elif i > totals[kind] or -i > so_far[kind]:
                        where = (f"{one} {i}, and only {so_far[kind]} {'is' if so_far[kind] == 1 else 'are'} "
                                 "defined above it" if i < 0
                                 else f"{one} {i}, and the file has {_many(totals[kind], one, many)}")
                        found = f"{past}: line {number} uses {where} (OBJ counts from 1)", kind
                    else:
                        continue
                    if kind == b"v":
                        return found
                    first = first or found
    return first


def _obj_options(data: bytes) -> tuple[dict, list[str]]:
    """How to read an OBJ so each object stays its own mesh, as Blender and glTF viewers
    show it: split at every ``o``; a file without any ``o`` (older exporters) is split at
    its ``g`` groups instead (Blender writes ``g`` under ``o`` only as an option, and
    splitting at both would cut every object in two). Returns trimesh's keywords and the
    names in file order (to keep the meshes in that order)."""
    found = _OBJ_NAMES.findall(data)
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


def _mtllib_lines(data: bytes) -> list[str]:
    """The lines of an OBJ (``data``, its bytes) that begin with ``mtllib``, found by
    substring search (a file is mostly v and f lines: a tenth of the time of splitting it)."""
    out, at = [], data.find(b"mtllib")
    while at >= 0:
        if at == 0 or data[at - 1:at] in (b"\n", b"\r"):
            ends = [e for e in (data.find(b"\n", at), data.find(b"\r", at)) if e >= 0]
            out.append(data[at:min(ends) if ends else len(data)].decode("utf-8", "replace"))
        at = data.find(b"mtllib", at + 1)
    return out


def _image_uris(p: Path, data: bytes) -> list[str]:
    """The image files an OBJ's materials name (map_Kd, relative to the file); ``data``: its bytes."""
    uris = []
    for line in _mtllib_lines(data):
        if line.split(None, 1)[1:]:
            mtl = p.parent / line.split(None, 1)[1].strip()
            if mtl.is_file():
                for m in mtl.read_text(errors="replace").splitlines():
                    if m.strip().startswith("map_Kd"):
                        rest = m.strip().split(None, 1)[1] if len(m.split()) > 1 else ""
                        # options (-s 1 1 1 …) come first; without them the rest is the name
                        uris.append(rest.split()[-1] if rest.startswith("-") else rest.strip())
    return uris


def _index_error(p: Path, exc: Exception) -> str | None:
    """trimesh's face-to-vertex lookup fails first on an index past the vertices: say which."""
    if isinstance(exc, IndexError):
        return _obj_index_past(p) or f"face indices past the vertex array ({common.reason(exc)})"
    return None


def read(p: Path, up: str, crease_deg: float):
    """An OBJ as a Scene: one mesh per object (per group where it has no ``o``), in file order."""
    data = p.read_bytes()
    _check_obj_indices(p, data)
    common.warn_bad_textures(p, _image_uris(p, data))
    options, names = _obj_options(data)
    tscene = common.read_trimesh(p, "obj", on_error=_index_error, **options)
    _check_dropped(p, tscene, data)
    # trimesh gives the objects in reverse; keep the file's order
    named = _obj_meshes(tscene.graph.nodes_geometry, names)
    return common.to_scene(tscene, p, named, up, srgb=True, crease_deg=crease_deg)


def _obj_objects(meshes, parts) -> str:
    """The OBJ text of ``parts`` (trimesh meshes without textures) as one named object each,
    with their own normals and colours: each written by trimesh, its indices then counted
    on from the objects before it (trimesh's scene export would recompute the normals)."""
    from trimesh.exchange.obj import export_obj

    out, offsets = ["# snowcover"], [0, 0, 0]  # v, vt, vn written so far
    for m, t in zip(meshes, parts):
        t.metadata["name"] = m.name
        text = export_obj(t, include_normals=True, include_texture=False, header=None)
        counts = [0, 0, 0]
        for line in text.splitlines():
            head = line.split(" ", 1)[0]
            if head in ("v", "vt", "vn"):
                counts[("v", "vt", "vn").index(head)] += 1
            elif head == "f":
                def shift(c):
                    v, vt, vn = c.group(1), c.group(2), c.group(3)
                    s = str(int(v) + offsets[0])
                    if vt is not None:
                        s += "/" + (str(int(vt) + offsets[1]) if vt else "")
                    if vn is not None:
                        s += "/" + str(int(vn) + offsets[2])
                    return s
                line = "f " + " ".join(_OBJ_CORNER.sub(shift, w) for w in line.split()[1:])
            out.append(line)
        offsets = [a + b for a, b in zip(offsets, counts)]
    return "\n".join(out) + "\n"


def write(meshes, path: Path, to_file=None) -> None:
    """Snowy meshes as an OBJ at ``path``: one named object (``o``) each, as Blender and
    trimesh read them, sRGB vertex colours (the snow blended in) and the meshes' normals."""
    parts = [trimesh_mesh(m, linear_colours=False, with_material=m.texture is not None, to_file=to_file)
             for m in meshes]
    Path(path).write_text(_obj_objects(meshes, parts))


register_reader("obj", read, extensions=(".obj",), name="OBJ",
                expected="its first line is no OBJ statement (v, f, o, ...)")
register_writer("obj", write, extensions=(".obj",))
