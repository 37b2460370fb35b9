"""Depth maps and camera intrinsics of RGB-D photographs (issue 22, `snowcover photo`).

Depth files are told apart by their content (magic bytes), not their extension, through a
registry (:data:`DEPTH_READERS`, a registry.Registry); a new format is one
``register_depth_reader`` call:

    npy   NumPy array, float in metres (integers: millimetres, as PNG16)
    png   16-bit grey PNG, millimetres (``depth_scale`` for other units)
    exr   OpenEXR (the ``openexr`` package), float in metres; channel Z, depth, Y, R or the only one
    tiff  TIFF (``tifffile``), float in metres or integers in millimetres
    pfm   Portable Float Map (Middlebury's disparity files), float

Every depth comes back as ``(h, w) float32`` metres along the optical axis (z, not the
distance along the ray), NaN where there is no data: 0, NaN, ±inf and negative values in
a file all mean "no data". Disparity maps (Middlebury, KITTI) turn into depth with
:func:`depth_from_disparity`: Z = F·B / (d + D).

Intrinsics are a (3, 3) float64 K in OpenCV's pinhole convention: x right, y down, z
forward; pixel (0, 0)'s centre at (0, 0), so an image of w × h pixels spans
[-0.5, w - 0.5] × [-0.5, h - 0.5]. Image sizes are (width, height) in pixels, as elsewhere
in snowcover. Nothing here touches OpenGL.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ..errors import InputError, ParamError
from .registry import Format, Registry

#: Metres per unit of integer depth files (PNG16, integer TIFF/npy): millimetres.
DEFAULT_DEPTH_SCALE_M = 0.001
#: KITTI's 16-bit disparity PNGs store disparity × 256 (0 = no data).
KITTI_DISPARITY_UNITS_PER_PX = 256.0
#: Half a pixel (px): how far past the pixel centres a principal point may lie.
HALF_PIXEL_PX = 0.5
#: Bytes read from a file's head to tell its format.
SNIFF_BYTES = 16
#: EXR channel names tried in order for the depth (the only channel is used when there is one).
EXR_DEPTH_CHANNELS = ("Z", "depth", "Depth", "distance", "Y", "R")


#: Depth readers by kind ("npy", "png", "exr", "tiff", "pfm"), in sniffing order. Each
#: one's ``read(p: Path) -> (h, w) array`` gives the file's raw values (any real dtype, no
#: unit applied, no-data values kept), failures as InputError naming ``p``; its
#: ``sniff(head: bytes) -> bool`` says whether the first SNIFF_BYTES bytes are its format's.
DEPTH_READERS = Registry("depth map")


def register_depth_reader(kind: str, read, *, extensions, name: str, sniff) -> Format:
    """Add a depth format: ``read`` and ``sniff`` as in DEPTH_READERS."""
    return DEPTH_READERS.register(kind, read, extensions=extensions, name=name, sniff=sniff)


def _plane(path: Path, a, what: str) -> np.ndarray:
    """One (h, w) plane of real numbers out of ``a``, or one line naming the file."""
    a = np.asarray(a)
    if a.ndim == 3 and a.shape[2] == 1:
        a = a[:, :, 0]
    if a.ndim != 2:
        raise InputError(path, f"{what} has shape {a.shape}; a depth map is one channel, (h, w)")
    if not (np.issubdtype(a.dtype, np.integer) or np.issubdtype(a.dtype, np.floating)):
        raise InputError(path, f"{what} holds {a.dtype} values; depth is numbers")
    if 0 in a.shape:
        raise InputError(path, f"{what} is empty ({a.shape[1]}×{a.shape[0]} pixels)")
    return a


def _read_npy(path: Path) -> np.ndarray:
    try:
        a = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError) as e:
        raise InputError(path, f"cannot read the depth as a .npy array: {e}") from e
    return _plane(path, a, "the .npy array")


def _read_png(path: Path) -> np.ndarray:
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as im:
            mode = im.mode
            if mode not in ("I;16", "I;16B", "I;16L", "I"):
                raise InputError(path, f"a depth PNG is 16-bit grey (millimetres); this one is {mode!r}")
            a = np.asarray(im, dtype=np.int64)
    except (UnidentifiedImageError, OSError, ValueError) as e:
        raise InputError(path, f"cannot read the depth PNG: {e}") from e
    return _plane(path, a, "the PNG")


def _read_exr(path: Path) -> np.ndarray:
    from ..extras import require

    OpenEXR = require("exr", path)
    try:
        with OpenEXR.File(str(path), separate_channels=True) as f:
            channels = {name: ch.pixels for name, ch in f.channels().items()}
    except Exception as e:  # the binding raises RuntimeError and others on corrupt files
        raise InputError(path, f"cannot read the OpenEXR file: {e}") from e
    if len(channels) == 1:
        (a,) = channels.values()
    else:
        found = [c for c in EXR_DEPTH_CHANNELS if c in channels]
        if not found:
            raise InputError(path, f"no depth channel among {sorted(channels)} "
                                   f"(looked for {', '.join(EXR_DEPTH_CHANNELS)})")
        a = channels[found[0]]
    return _plane(path, a, "the EXR channel")


def _read_tiff(path: Path) -> np.ndarray:
    from ..extras import require

    tifffile = require("tiff", path)
    try:
        a = tifffile.imread(str(path))
    except Exception as e:  # tifffile raises TiffFileError, ValueError, OSError...
        raise InputError(path, f"cannot read the TIFF: {e}") from e
    return _plane(path, a, "the TIFF image")


def _read_pfm(path: Path) -> np.ndarray:
    try:
        with open(path, "rb") as f:
            kind = f.readline().strip()
            dims = f.readline().split()
            scale = float(f.readline().strip())
            w, h = int(dims[0]), int(dims[1])
            channels = 3 if kind == b"PF" else 1
            dtype = "<f4" if scale < 0 else ">f4"
            a = np.fromfile(f, dtype=dtype, count=w * h * channels)
    except (OSError, ValueError, IndexError) as e:
        raise InputError(path, f"cannot read the PFM header: {e}") from e
    if channels != 1:
        raise InputError(path, "a colour PFM (PF) is not a depth or disparity map; expected Pf")
    if a.size != w * h:
        raise InputError(path, f"the PFM is cut short: {a.size} of {w * h} values")
    return _plane(path, a.reshape(h, w)[::-1].astype(np.float32), "the PFM")  # rows stored bottom up


register_depth_reader("npy", _read_npy, extensions=(".npy",), name="NumPy .npy",
                      sniff=lambda head: head.startswith(b"\x93NUMPY"))
register_depth_reader("png", _read_png, extensions=(".png",), name="PNG",
                      sniff=lambda head: head.startswith(b"\x89PNG\r\n\x1a\n"))
register_depth_reader("exr", _read_exr, extensions=(".exr",), name="OpenEXR",
                      sniff=lambda head: head.startswith(b"\x76\x2f\x31\x01"))
register_depth_reader("tiff", _read_tiff, extensions=(".tif", ".tiff"), name="TIFF",
                      sniff=lambda head: head[:4] in (b"II*\x00", b"MM\x00*", b"II+\x00", b"MM\x00+"))
register_depth_reader("pfm", _read_pfm, extensions=(".pfm",), name="PFM",
                      sniff=lambda head: head[:3] in (b"Pf\n", b"PF\n", b"Pf\r", b"PF\r"))


def read_raw(path) -> tuple[np.ndarray, str]:
    """The raw values of a depth or disparity file, by its content: ((h, w) array of the
    file's dtype, format kind). InputError: missing, empty, or no known format."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "file not found" if not path.exists() else "is not a file")
    try:
        with open(path, "rb") as f:
            head = f.read(SNIFF_BYTES)
    except OSError as e:
        raise InputError(path, f"cannot read: {e.strerror or e}") from e
    if not head:
        raise InputError(path, "the file is empty")
    reader = DEPTH_READERS.by_content(head)
    if reader is not None:
        return reader.read(path), reader.kind
    names = ", ".join(f"{r.name} ({'/'.join(r.extensions)})" for r in DEPTH_READERS)
    raise InputError(path, f"not a depth format snowcover reads; expected one of {names}")


def _no_data_to_nan(values: np.ndarray) -> np.ndarray:
    """float32 copy with 0, negative, NaN and ±inf set to NaN."""
    z = np.asarray(values, dtype=np.float32).copy()
    with np.errstate(invalid="ignore"):
        z[~(np.isfinite(z) & (z > 0))] = np.nan
    return z


def check_depth(depth: np.ndarray, source, image_size=None) -> np.ndarray:
    """``depth`` (h, w) float32 metres, NaN = no data, checked: InputError naming ``source``
    when every pixel is empty, or when ``image_size`` (width, height) px differs from its
    size. Returns ``depth``."""
    h, w = depth.shape
    if image_size is not None:
        iw, ih = int(image_size[0]), int(image_size[1])
        if (w, h) != (iw, ih):
            raise InputError(source, f"the depth is {w}×{h} pixels but the image is {iw}×{ih}")
    if not np.isfinite(depth).any():
        raise InputError(source, "the depth has no data: every pixel is 0, negative, NaN or inf")
    return depth


def read_depth(path, *, depth_scale: float | None = None, image_size=None) -> np.ndarray:
    """A depth file -> (h, w) float32 metres along the optical axis (z), NaN = no data.

    depth_scale: metres per unit of the file's values, > 0; None: DEFAULT_DEPTH_SCALE_M
    (millimetres) for integer data (PNG16, integer TIFF or npy), 1 (metres) for floats.
    image_size: (width, height) px the depth must match, or None. Bad input (unreadable,
    unknown format, several channels, wrong size, no data) is one InputError naming
    ``path``; a bad depth_scale a ParamError."""
    if depth_scale is not None and not (math.isfinite(depth_scale) and depth_scale > 0):
        raise ParamError(f"depth scale must be a positive number of metres per unit, not {depth_scale}")
    return read_depth_stepped(path, depth_scale=depth_scale, image_size=image_size)[0]


def read_depth_stepped(path, *, depth_scale: float | None = None, image_size=None) -> tuple[np.ndarray, float | None]:
    """``read_depth``'s depth, and the metres one unit of an integer file stands for (the
    smallest step it records), None for a float file. Saturated 16-bit pixels are no data,
    depths beyond depth_sense.MAX_DEPTH_M too, and float depths that read as kilometres
    are warned about (depth_sense)."""
    from .depth_sense import plausible_metres, saturated_as_none

    if depth_scale is not None and not (math.isfinite(depth_scale) and depth_scale > 0):
        raise ParamError(f"depth scale must be a positive number of metres per unit, not {depth_scale}")
    raw, _ = read_raw(path)
    integer = bool(np.issubdtype(raw.dtype, np.integer))
    given = depth_scale is not None
    if depth_scale is None:
        depth_scale = DEFAULT_DEPTH_SCALE_M if integer else 1.0
    if integer:
        raw = saturated_as_none(raw, path)
    with np.errstate(over="ignore", invalid="ignore"):
        depth = _no_data_to_nan(raw.astype(np.float64) * depth_scale)
    depth = plausible_metres(check_depth(depth, path, image_size), path, integer, given)
    return depth, (depth_scale if integer else None)


def depth_from_disparity(disparity, focal_px: float, baseline: float, doffs_px: float = 0.0, *,
                         unit_m: float = 1.0, disparity_scale: float | None = None,
                         image_size=None) -> np.ndarray:
    """Disparity -> (h, w) float32 depth in metres along z: Z = F·B / (d + D) · unit_m.

    disparity: (h, w) array of disparities (pixels × disparity_scale's inverse), or a path
    to a file of them (PFM, PNG16, npy, TIFF, EXR). focal_px: F, the rectified focal
    length, px, > 0. baseline: B, > 0, in any unit; unit_m: metres per that unit (0.001
    for a baseline in millimetres). doffs_px: D, the principal points' x difference, px
    (Middlebury's doffs; 0 for KITTI). disparity_scale: pixels per stored unit; None: 1/256
    for integer data (KITTI's PNG16), 1 for floats. A disparity that is not finite, or
    with d + D <= 0, or d <= 0 (KITTI's "no data" 0), gives NaN. Bad input: one
    InputError (the file) or ParamError (a number)."""
    for name, value in (("focal length", focal_px), ("baseline", baseline), ("baseline unit", unit_m)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ParamError(f"disparity: the {name} must be a positive number, not {value!r}")
    if not (isinstance(doffs_px, (int, float)) and math.isfinite(doffs_px)):
        raise ParamError(f"disparity: doffs must be a finite number of pixels, not {doffs_px!r}")
    if disparity_scale is not None and not (math.isfinite(disparity_scale) and disparity_scale > 0):
        raise ParamError(f"disparity scale must be a positive number of pixels per unit, not {disparity_scale}")
    if isinstance(disparity, (str, Path)):
        source = Path(disparity)
        raw, _ = read_raw(source)
    else:
        source = "disparity"
        raw = np.asarray(disparity)
        if raw.ndim != 2 or not (np.issubdtype(raw.dtype, np.integer) or np.issubdtype(raw.dtype, np.floating)):
            raise ParamError(f"disparity: expected an (h, w) array of numbers, got {raw.dtype} {raw.shape}")
    if disparity_scale is None:
        disparity_scale = 1.0 / KITTI_DISPARITY_UNITS_PER_PX if np.issubdtype(raw.dtype, np.integer) else 1.0
    d = raw.astype(np.float64) * disparity_scale
    with np.errstate(invalid="ignore", divide="ignore"):
        bad = ~np.isfinite(d) | (d <= 0) | (d + doffs_px <= 0)
        z = focal_px * baseline * unit_m / (d + doffs_px)
    z[bad] = np.nan
    return check_depth(_no_data_to_nan(z), source, image_size)


def check_intrinsics(K, image_size, source=None) -> np.ndarray:
    """``K`` checked against an image of ``image_size`` (width, height) px: (3, 3) finite,
    fx, fy > 0, bottom row (0, 0, 1), K[1, 0] = 0, principal point within the image
    ([-0.5, w - 0.5] × [-0.5, h - 0.5]). Returns (3, 3) float64. Failure: one InputError
    naming ``source`` (a file) or, with no source, a ParamError."""
    from .depth_sense import check_principal_point

    def fail(cause):
        if source is None:
            raise ParamError(f"intrinsics: {cause}")
        raise InputError(source, cause)

    try:
        K = np.array(K, dtype=np.float64)
    except (TypeError, ValueError):
        fail("K is not a 3×3 matrix of numbers")
    if K.shape != (3, 3):
        fail(f"K must be 3×3, not {'×'.join(map(str, K.shape)) or 'a number'}")
    if not np.isfinite(K).all():
        fail("K holds a value that is not finite")
    if not (K[2] == (0.0, 0.0, 1.0)).all() or K[1, 0] != 0.0:
        fail(f"K is not a pinhole camera matrix: its bottom row is {K[2].tolist()} (expected [0, 0, 1])"
             + ("" if K[1, 0] == 0.0 else f" and K[1][0] is {K[1, 0]:g} (expected 0)"))
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    if fx <= 0 or fy <= 0:
        fail(f"focal lengths must be positive pixels, not fx={fx:g}, fy={fy:g}")
    w, h = int(image_size[0]), int(image_size[1])
    if not (-HALF_PIXEL_PX <= cx <= w - HALF_PIXEL_PX and -HALF_PIXEL_PX <= cy <= h - HALF_PIXEL_PX):
        fail(f"principal point ({cx:g}, {cy:g}) px lies outside the {w}×{h} image")
    check_principal_point(K, (w, h), source)
    return K


def read_intrinsics(path, image_size) -> np.ndarray:
    """A K.json -> (3, 3) float64 pinhole K (px) for an image of ``image_size`` (width,
    height) px. The JSON holds {"fx", "fy", "cx", "cy"} (numbers, px) or {"K": 3×3 rows};
    optional "width"/"height" must equal the image's. Bad input is one InputError naming
    ``path`` (unreadable, not JSON, keys missing, or a K that does not fit the image)."""
    from .depth_sense import check_keys
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "file not found" if not path.exists() else "is not a file")
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise InputError(path, f"cannot read the intrinsics as JSON: {e}") from e
    if not isinstance(doc, dict):
        raise InputError(path, 'intrinsics must be a JSON object with "fx", "fy", "cx", "cy" or "K"')
    check_keys(doc, path)
    if "K" in doc:
        K = doc["K"]
    elif all(k in doc for k in ("fx", "fy", "cx", "cy")):
        values = [doc[k] for k in ("fx", "fy", "cx", "cy")]
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
            raise InputError(path, '"fx", "fy", "cx", "cy" must be numbers (pixels)')
        fx, fy, cx, cy = values
        K = [[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]]
    else:
        missing = [k for k in ("fx", "fy", "cx", "cy") if k not in doc]
        raise InputError(path, f'intrinsics need "K" or all of "fx", "fy", "cx", "cy" (missing {", ".join(missing)})')
    for key, given in (("width", image_size[0]), ("height", image_size[1])):
        if key in doc and doc[key] != int(given):
            raise InputError(path, f'the intrinsics are for a {key} of {doc[key]} px; the image\'s is {int(given)}')
    return check_intrinsics(K, image_size, path)


def intrinsics_from_fov(fov_deg: float, image_size) -> np.ndarray:
    """(3, 3) float64 K of a pinhole camera with vertical field of view ``fov_deg``
    degrees, in (0, 180), over an image of ``image_size`` (width, height) px: square
    pixels (fx = fy = (h / 2) / tan(fov / 2)), principal point at the image's centre
    ((w - 1) / 2, (h - 1) / 2). ParamError outside the range."""
    if not (isinstance(fov_deg, (int, float)) and math.isfinite(fov_deg) and 0.0 < fov_deg < 180.0):
        raise ParamError(f"field of view must be between 0 and 180 degrees (exclusive), not {fov_deg!r}")
    w, h = int(image_size[0]), int(image_size[1])
    if w <= 0 or h <= 0:
        raise ParamError(f"image size must be positive pixels, not {w}×{h}")
    f = (h / 2.0) / math.tan(math.radians(fov_deg) / 2.0)
    return check_intrinsics([[f, 0.0, (w - 1) / 2.0], [0.0, f, (h - 1) / 2.0], [0.0, 0.0, 1.0]], (w, h))
