"""The single-mesh formats: PLY (read and written), STL and OFF (read).

Each holds one mesh, named after the file's stem (as Blender names it); colours are 8-bit
sRGB; PLY and OFF count vertices from 0. An exported PLY holds every mesh concatenated,
with the snow as the vertex property ``snow`` (and as ``s``, which Blender's PLY importer
keeps, where no texture coordinates take its place).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ..errors import InputError
from . import common, register_reader, register_writer
from .writing import SNOW_ATTRIBUTE, trimesh_mesh

#: What a failure to parse each is said to be, most likely.
_HINT = " (truncated or corrupt?)"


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


def _off_error(p: Path, exc: Exception) -> str | None:
    """trimesh checks an OFF's indices, without numbers: give them."""
    return _off_index_past_vertices(p)


def read_ply(p: Path, up: str, crease_deg: float):
    """A PLY as a Scene of one mesh (an ASCII one shorter than its header says: an
    InputError); one whose header declares the 3DGS properties as a splat.SplatScene."""
    from ..splat.read import read_splat, splat_kind

    kind = splat_kind(p)
    if kind is not None:
        return read_splat(p, up, kind)
    _check_ascii_ply_length(p)
    tscene = common.read_trimesh(p, "ply", hint=_HINT)
    return common.to_scene(tscene, p, common.stem_names(tscene, p), up, srgb=True, crease_deg=crease_deg,
                           counts_from=" (PLY counts vertices from 0)")


def read_stl(p: Path, up: str, crease_deg: float):
    """A binary or ASCII STL as a Scene of one mesh."""
    tscene = common.read_trimesh(p, "stl", hint=_HINT)
    return common.to_scene(tscene, p, common.stem_names(tscene, p), up, srgb=True, crease_deg=crease_deg)


def read_off(p: Path, up: str, crease_deg: float):
    """An OFF as a Scene of one mesh."""
    tscene = common.read_trimesh(p, "off", hint=_HINT, on_error=_off_error)
    return common.to_scene(tscene, p, common.stem_names(tscene, p), up, srgb=True, crease_deg=crease_deg,
                           counts_from=" (OFF counts vertices from 0)")


def write_ply(meshes, path: Path, to_file=None) -> None:
    """Snowy meshes as one PLY at ``path``: concatenated, sRGB vertex colours, the meshes'
    normals, the snow (n,) float32 as property ``snow`` (and ``s``, with ``t`` = 0, where no
    mesh has texture coordinates)."""
    import trimesh

    parts = [trimesh_mesh(m, linear_colours=False, with_material=False, to_file=to_file) for m in meshes]
    out = trimesh.util.concatenate(parts) if len(parts) > 1 else parts[0]
    out.vertex_attributes[SNOW_ATTRIBUTE] = np.concatenate([m.snow for m in meshes]).astype(np.float32)
    if all(m.uvs is None for m in meshes):  # Blender's PLY importer keeps s, t only
        out.vertex_attributes["s"] = np.concatenate([m.snow for m in meshes]).astype(np.float32)
        out.vertex_attributes["t"] = np.zeros(len(out.vertices), np.float32)
    out.export(path, file_type="ply")


register_reader("ply", read_ply, extensions=(".ply",), name="PLY", expected="no 'ply' header")
register_reader("stl", read_stl, extensions=(".stl",), name="STL",
                expected="neither a binary STL (its length does not match its triangle count) nor an "
                         "ASCII one (solid ... facet)")
register_reader("off", read_off, extensions=(".off",), name="OFF", expected="no OFF header")
register_writer("ply", write_ply, extensions=(".ply",))
