"""Splat files in: the 3DGS PLY layout (plyfile), PlayCanvas' compressed PLY and Niantic's
SPZ (gsply), told apart from a mesh PLY by the properties its header declares.

The 3DGS layout, per Gaussian (element ``vertex``): x y z; f_dc_0-2 (SH degree 0);
f_rest_0.. (0, 9, 24 or 45 of them: degrees 1-3, all red first, then green, then blue);
opacity as a logit; scale_0-2 as natural logs; rot_0-3 a quaternion, w first, any length.
Other properties (nx ny nz, a trainer's own) are kept, for writing back.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError
from ..scene import Unit, Z_UP_TO_Y_UP
from .axes import SplatFile, ply_properties, turn_quaternions
from .gaussians import Gaussians, SplatScene, check_gaussians

#: The properties every 3DGS PLY Gaussian has.
REQUIRED = ("x", "y", "z", "f_dc_0", "f_dc_1", "f_dc_2", "opacity", "scale_0", "scale_1", "scale_2",
            "rot_0", "rot_1", "rot_2", "rot_3")
#: Properties only a splat has: a vertex element with any of them is read as a splat (and
#: one with some but not all of REQUIRED is an error, not a point cloud). (``opacity``
#: alone is not one: point clouds carry it too.)
SPLAT_ONLY = ("f_dc_0", "f_dc_1", "f_dc_2", "scale_0", "scale_1", "scale_2", "rot_0", "rot_1", "rot_2", "rot_3")
#: How many f_rest_* a file of SH degree 1, 2, 3 has (3 channels x (degree + 1)^2 - 1).
REST_COUNTS = (0, 9, 24, 45)
#: The element PlayCanvas' compressed PLY keeps its per-chunk ranges in.
COMPRESSED_CHUNK = "chunk"
#: Largest log scale taken as a number (e^700 is near float64's end): beyond, not finite.
LOG_SCALE_MAX = 700.0
#: Logits are clipped to this before the sigmoid (its value is 0 or 1 to float precision).
LOGIT_CLIP = 80.0


def ply_elements(p: Path) -> dict | None:
    """{element name: [property names]} of a PLY's header, parsed by plyfile (its data
    is not read); None for a header plyfile cannot parse (the mesh reader says why)."""
    from plyfile import PlyData, PlyHeaderParseError

    try:
        with open(p, "rb") as f:
            ply = PlyData._parse_header(f)  # plyfile's own header parser, without the data
    except (PlyHeaderParseError, UnicodeDecodeError, ValueError):
        return None
    return {el.name: [prop.name for prop in el.properties] for el in ply.elements}


def splat_kind(p: Path) -> str | None:
    """"ply", "compressed ply" or None (a mesh or point cloud PLY) by the header's
    elements; an InputError where some but not all of the splat properties are declared."""
    elements = ply_elements(p)
    if elements is None:
        return None
    if COMPRESSED_CHUNK in elements and "packed_position" in elements.get("vertex", ()):
        return "compressed ply"
    names = set(elements.get("vertex", ()))
    found = [n for n in SPLAT_ONLY if n in names]
    if not found:
        return None
    missing = [n for n in REQUIRED if n not in names]
    if missing:
        raise InputError(p, f"declares some Gaussian splat properties ({', '.join(found[:4])}...) but not "
                            f"{', '.join(missing)}: neither a 3DGS splat nor a mesh")
    rest = sum(1 for n in names if n.startswith("f_rest_"))
    if rest not in REST_COUNTS:
        raise InputError(p, f"has {rest} f_rest_* properties: a 3DGS splat has 0, 9, 24 or 45")
    return "ply"


def _sigmoid(x):
    return 1.0 / (1.0 + np.exp(-np.clip(x, -LOGIT_CLIP, LOGIT_CLIP)))


def _world(p: Path, means, log_scales, quats, logit_opacity, sh, up: str):
    """Gaussians in snowcover's world from the 3DGS encodings (log scales, logit opacity,
    quaternions of any length), checked; (Gaussians, to_file)."""
    with np.errstate(over="ignore"):  # (a log past float's range is a scale that is no number)
        scales = np.exp(np.minimum(log_scales, LOG_SCALE_MAX))
    check_gaussians(p, means, np.where(log_scales > LOG_SCALE_MAX, np.inf, scales), quats)
    q = quats / np.linalg.norm(quats, axis=1, keepdims=True)
    if not np.isfinite(logit_opacity).all():
        raise InputError(p, f"Gaussian {int(np.argmax(~np.isfinite(logit_opacity)))} has an opacity that is "
                            "not a finite number")
    if up == "z":
        means = means @ Z_UP_TO_Y_UP.T
        q = turn_quaternions(q, Z_UP_TO_Y_UP)
        to_file = Z_UP_TO_Y_UP.T.copy()
    else:
        to_file = np.eye(3)
    return Gaussians(means, scales, q, _sigmoid(logit_opacity), sh), to_file


def _read_3dgs_ply(p: Path):
    from plyfile import PlyData

    try:
        data = PlyData.read(str(p))["vertex"].data
    except Exception as e:  # plyfile's own errors, and numpy's on a file cut short
        raise InputError(p, f"is not a readable PLY splat ({type(e).__name__}: {e})") from e
    col = lambda *names: np.stack([np.asarray(data[n], np.float64) for n in names], axis=1)  # noqa: E731
    rest = sorted((n for n in data.dtype.names if n.startswith("f_rest_")), key=lambda n: int(n[7:]))
    dc = col("f_dc_0", "f_dc_1", "f_dc_2")
    k = len(rest) // 3
    sh = dc[:, None, :] if not k else np.concatenate(
        [dc[:, None, :], col(*rest).reshape(len(data), 3, k).transpose(0, 2, 1)], axis=1)
    return (col("x", "y", "z"), col("scale_0", "scale_1", "scale_2"), col("rot_0", "rot_1", "rot_2", "rot_3"),
            np.asarray(data["opacity"], np.float64), sh, np.asarray(data))


def _read_gsply(p: Path, kind: str):
    from ..extras import require

    gsply = require("splat", p)
    try:
        d = gsply.read_spz(str(p)) if kind == "spz" else gsply.plyread(str(p))
    except Exception as e:  # gzip's, zlib's, struct's and gsply's own errors on a broken file
        said = str(e).replace(f": {p}", "").replace(str(p), "the file")[:100] or "no detail"
        if "zstandard" in said:  # an SPZ 4 (NGSP) without its decompressor
            from ..extras import missing

            raise missing("spz4", p) from e
        cause = "is cut short or corrupt" if kind == "spz" or isinstance(e, EOFError) else "is not a readable splat"
        raise InputError(p, f"{cause} ({type(e).__name__}: {said})") from e
    means = np.asarray(d.means, np.float64)
    sh0 = np.asarray(d.sh0, np.float64).reshape(len(means), 1, 3)
    shn = np.asarray(d.shN, np.float64).reshape(len(means), -1, 3) if d.shN is not None and np.size(d.shN) else None
    sh = sh0 if shn is None else np.concatenate([sh0, shn], axis=1)
    if sh.shape[1] not in (1, 4, 9, 16):
        raise InputError(p, f"has {sh.shape[1] - 1} higher SH coefficients a channel: not degree 0-3")
    return (means, np.asarray(d.scales, np.float64), np.asarray(d.quats, np.float64),
            np.asarray(d.opacities, np.float64).reshape(-1), sh, None)


def read_splat(path, up: str = "y", kind: str | None = None) -> SplatScene:
    """A splat file (.ply of the 3DGS layout or PlayCanvas' compressed one, .spz) as a
    SplatScene, y up (``up``: the file's up axis, "y" or "z"). ``kind``: as splat_kind
    says (None: found here). InputError naming the file for a broken one: splat
    properties missing, a mean, scale or opacity not finite, a zero-length quaternion,
    a file cut short."""
    p = Path(path)
    if kind is None:
        kind = "spz" if p.suffix.lower() == ".spz" else splat_kind(p)
        if kind is None:
            raise InputError(p, "declares no Gaussian splat properties (f_dc_0, opacity, scale_0, rot_0, ...)")
    means, log_scales, quats, logit, sh, props = _read_3dgs_ply(p) if kind == "ply" else _read_gsply(p, kind)
    if len(means) == 0:
        raise InputError(p, "the splat has no Gaussians")
    gaussians, to_file = _world(p, means, log_scales, quats, logit, sh, up)
    if props is None:
        props = ply_properties(means, log_scales, quats, logit, sh)
    return SplatScene(gaussians, source=str(path), unit=Unit(1.0, "a splat does not say its unit: metres assumed"),
                      file=SplatFile(kind, props, to_file))
