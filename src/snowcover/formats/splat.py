"""Gaussian splats in and out: a PLY whose header declares the 3DGS properties (read by the
PLY family, which asks ``splat_kind`` first) and Niantic's SPZ (.spz) registered here; the
snowy splat written back as .ply, .spz or .glb (``write_splat``). The reading itself, and
the splat's axes and encodings, are snowcover.splat's (read.py, axes.py).

The input's Gaussians come first, in their order, then the snow Gaussians. A PLY keeps
every property of the input's vertex element, in its order and types, in the file's own
axes, and adds ``snow`` (float32: the coverage; 1 on snow Gaussians); the snow
Gaussians' other properties (a trainer's own) are 0. SPZ has a fixed set of fields and
no room for ``snow``: it goes beside the file as ``<name>.snow.npy``. A GLB is in glTF's
axes, y up (snowcover's world: the file read with its ``--up``), the snow as the
application attribute ``_SNOW``; its Gaussians in the file's axes (where the SH were
fitted), the node's rotation turning them into glTF's y up where those differ.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import ParamError
from ..splat.axes import file_encoding, ply_properties, quaternion_of
from . import register_reader
from .gltf import pack_glb

#: The first bytes of an SPZ: a gzip stream (versions 1-3) or the NGSP container (4).
SPZ_MAGICS = (b"\x1f\x8b", b"NGSP")


def is_spz(head: bytes, size: int) -> bool:
    """An SPZ: gzip's magic number or NGSP's."""
    return head.startswith(SPZ_MAGICS)


def read_spz(p: Path, up: str, crease_deg: float):
    """An SPZ as a splat.SplatScene (``crease_deg``: unused, a splat has no faces)."""
    from ..splat.read import read_splat

    return read_splat(p, up, kind="spz")


register_reader("spz", read_spz, extensions=(".spz",), name="SPZ", sniff=is_spz,
                expected="neither a gzip stream nor an NGSP container")

#: The extensions write_splat writes.
SPLAT_EXTENSIONS = (".ply", ".spz", ".glb")
#: The per-Gaussian property (PLY) and attribute (GLB) the coverage is written as.
SNOW_PROPERTY, SNOW_ATTRIBUTE = "snow", "_SNOW"
#: glTF: float and unsigned-byte components, POINTS mode, vertex-attribute views.
FLOAT, UNSIGNED_BYTE, POINTS, ARRAY_BUFFER = 5126, 5121, 0, 34962
#: The KHR_gaussian_splatting extension's name and its object on the primitive.
KHR = "KHR_gaussian_splatting"
KHR_OBJECT = {"kernel": "ellipse", "colorSpace": "srgb_rec709_display"}


def _parts(scene, snow, snow_only: bool):
    """(the Gaussians to write, how many of them are the input's) of the snowy splat."""
    if snow is None:
        return scene.gaussians, len(scene.gaussians)
    if snow_only:
        return snow.snowy.take(np.arange(len(scene.gaussians), len(snow.snowy))), 0
    return snow.snowy, len(scene.gaussians)


def write_ply(scene, snow, path: Path, snow_only: bool = False) -> None:
    """The snowy splat as a 3DGS PLY (see the module)."""
    from plyfile import PlyData, PlyElement

    g, kept = _parts(scene, snow, snow_only)
    to_file = scene.file.to_file if scene.file is not None else np.eye(3)
    enc = file_encoding(g, to_file)
    source = scene.file.properties if scene.file is not None else ply_properties(*file_encoding(scene.gaussians, to_file))
    k = g.sh.shape[1] - 1
    made = ply_properties(*enc)  # every Gaussian's 3DGS properties, float32
    fields = [(name, source.dtype[name]) for name in source.dtype.names if name != SNOW_PROPERTY]
    names = {name for name, _ in fields}
    fields += [(name, "<f4") for name in made.dtype.names if name not in names]  # (a degree the input lacks)
    out = np.zeros(len(g), dtype=fields + [(SNOW_PROPERTY, "<f4")])
    if kept:  # the input's own, bit for bit, but for the colour the snow changes
        for name, _ in fields:
            if name in source.dtype.names:
                out[name][:kept] = source[name]
        for name in ["f_dc_0", "f_dc_1", "f_dc_2"] + [f"f_rest_{i}" for i in range(3 * k)]:
            out[name][:kept] = made[name][:kept]
    for name in made.dtype.names:  # the snow Gaussians
        out[name][kept:] = made[name][kept:]
    out[SNOW_PROPERTY] = g.snow
    PlyData([PlyElement.describe(out, "vertex")], byte_order="<").write(str(path))


def write_spz(scene, snow, path: Path, snow_only: bool = False) -> Path:
    """The snowy splat as an SPZ (version 3), the coverage beside it; returns that path."""
    from ..extras import require

    gsply = require("splat", path)
    g, _ = _parts(scene, snow, snow_only)
    to_file = scene.file.to_file if scene.file is not None else np.eye(3)
    means, log_scales, quats, logit, sh = (np.ascontiguousarray(a, np.float32) for a in file_encoding(g, to_file))
    shn = sh[:, 1:] if sh.shape[1] > 1 else np.zeros((len(g), 0, 3), np.float32)
    data = gsply.GSData(means=means, scales=log_scales, quats=quats, opacities=logit, sh0=sh[:, 0], shN=shn)
    gsply.write_spz(str(path), data)
    return path


def write_glb(scene, snow, path: Path, snow_only: bool = False) -> None:
    """The snowy splat as a GLB of one POINTS primitive with KHR_gaussian_splatting (see
    the module): POSITION, COLOR_0 (the base colour, linear, and the opacity, 8 bits, for
    viewers that draw points), the extension's ROTATION (x, y, z, w), SCALE (axis lengths),
    OPACITY, SH_DEGREE_l_COEF_k, and _SNOW. They are in the file's axes, where its SH were
    fitted; where those are not glTF's (a z-up file), the node's rotation turns them y up."""
    from ..srgb import srgb_to_linear, to_uint8

    g, _ = _parts(scene, snow, snow_only)
    n, k = len(g), g.sh.shape[1]
    to_file = scene.file.to_file if scene.file is not None else np.eye(3)
    means, log_scales, quats, _, _ = file_encoding(g, to_file)
    colour = np.concatenate([srgb_to_linear(np.clip(g.base_colors(), 0.0, 1.0)), g.opacities[:, None]], axis=1)
    columns = [("POSITION", means, FLOAT), ("COLOR_0", to_uint8(colour), UNSIGNED_BYTE),
               (f"{KHR}:ROTATION", quats[:, [1, 2, 3, 0]], FLOAT), (f"{KHR}:SCALE", g.scales, FLOAT),
               (f"{KHR}:OPACITY", g.opacities, FLOAT), (f"{KHR}:SH_DEGREE_0_COEF_0", g.sh[:, 0], FLOAT)]
    j = 1
    for degree in (1, 2, 3):
        for coef in range(2 * degree + 1):
            if j < k:
                columns.append((f"{KHR}:SH_DEGREE_{degree}_COEF_{coef}", g.sh[:, j], FLOAT))
            j += 1
    columns.append((SNOW_ATTRIBUTE, g.snow, FLOAT))
    blob, views, accessors, attributes = b"", [], [], {}
    for name, values, component in columns:
        a = np.ascontiguousarray(values, np.uint8 if component == UNSIGNED_BYTE else np.float32).reshape(n, -1)
        width = a.shape[1]
        views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": a.nbytes, "target": ARRAY_BUFFER})
        accessor = {"bufferView": len(views) - 1, "componentType": component, "count": n,
                    "type": {1: "SCALAR", 3: "VEC3", 4: "VEC4"}[width]}
        if component == UNSIGNED_BYTE:
            accessor["normalized"] = True
        if name == "POSITION":
            accessor["min"], accessor["max"] = a.min(axis=0).tolist(), a.max(axis=0).tolist()
        accessors.append(accessor)
        attributes[name] = len(accessors) - 1
        blob += a.tobytes() + b"\0" * (-a.nbytes % 4)
    node = {"mesh": 0, "name": Path(scene.source).stem or "splat"}
    if not np.allclose(to_file, np.eye(3)):  # file -> glTF's y up: to_file's inverse
        w, x, y, z = quaternion_of(np.asarray(to_file, np.float64).T)
        node["rotation"] = [float(x), float(y), float(z), float(w)]
    doc = {"asset": {"version": "2.0", "generator": "snowcover"}, "extensionsUsed": [KHR],
           "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [node],
           "meshes": [{"primitives": [{"attributes": attributes, "mode": POINTS, "extensions": {KHR: dict(KHR_OBJECT)}}]}],
           "buffers": [{"byteLength": len(blob)}], "bufferViews": views, "accessors": accessors}
    path.write_bytes(pack_glb(doc, blob))


WRITERS = {".ply": write_ply, ".spz": write_spz, ".glb": write_glb}


def write_splat(scene, snow, path, snow_only: bool = False) -> dict:
    """Write the snowy splat of ``scene`` (a SplatScene; ``snow`` its splat.snow.SplatSnow,
    or None for the splat as read) to ``path`` (.ply, .spz, .glb; see the module),
    through a temporary name. ``snow_only``: the snow Gaussians alone. Returns counts:
    gaussians, input (how many of them are the input's), snow, and ``sidecar`` (the
    coverage's .npy beside an SPZ) or None. OutputError for a path that cannot be written."""
    from ..outputs import atomic_path, check_output, os_cause
    from ..errors import OutputError

    out = check_output(path, SPLAT_EXTENSIONS)
    if snow_only and (snow is None or snow.added == 0):
        raise ParamError("--snow-only writes the snow Gaussians, and there are no snow Gaussians to write: no "
                         "Gaussian of the splat has snow >= 0.5")
    g, kept = _parts(scene, snow, snow_only)
    sidecar = None
    try:
        with atomic_path(out) as tmp:
            WRITERS[out.suffix.lower()](scene, snow, tmp, snow_only)
        if out.suffix.lower() == ".spz":
            sidecar = out.with_suffix(".snow.npy")
            with atomic_path(sidecar) as tmp:
                with open(tmp, "wb") as f:
                    np.save(f, np.asarray(g.snow, np.float32))
    except OSError as e:
        raise OutputError(out, os_cause(e)) from e
    return {"gaussians": len(g), "input": kept, "snow": len(g) - kept, "sidecar": sidecar}
