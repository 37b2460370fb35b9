"""Phone photos that carry their own depth: no separate depth file, no K.json.

- **HEIF/HEIC portrait photos** (iPhones): a depth auxiliary image, read by pillow-heif,
  with its depth representation info (ISO/IEC 23002-3 as libheif gives it: a type and
  d_min, d_max). Apple stores disparity in 1/m ("uniform disparity"), so z = 1 / d.
- **Android's Dynamic Depth 1.0 JPEGs**: the depth map is an item of the JPEG's container
  (Container:Directory in its XMP; the items follow the primary image's end), described
  by Camera:DepthMap (Format RangeLinear or RangeInverse, Near, Far, Units, MeasureType)
  with Camera:ImagingModel's intrinsics (focal length normalised by the image's larger
  side, principal point by its width and height).
- **GDepth JPEGs** (Google Camera's lens blur): GDepth:Format, Near, Far, Mime and Data
  (base64) in the XMP, Data in the extended XMP where it does not fit.

Where the file gives no intrinsics, they come from EXIF's 35 mm equivalent focal length
(CIPA: a 35 mm frame's 43.27 mm diagonal), else its focal length and focal plane
resolution. A depth without near and far (a HEIF without its representation info) is
relative: it is scaled so that its median is RELATIVE_MEDIAN_M, and said. No GL here.
"""

from __future__ import annotations

import base64
import io
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError

#: A relative depth (no near, far or scale in the file) is scaled so its median is this many
#: metres: a portrait's subject at arm's length or two, so the photo's 5 cm of snow is a
#: light fall at its scale, not a guess of the true one.
RELATIVE_MEDIAN_M = 2.0
#: The diagonal of a 35 mm film frame (36 × 24 mm), mm: EXIF's FocalLengthIn35mmFilm is the
#: focal length that gives the same angle over this diagonal.
FILM_DIAGONAL_MM = math.hypot(36.0, 24.0)
#: EXIF tags (the Exif IFD, 0x8769): FocalLength, FocalLengthIn35mmFilm, FocalPlaneXResolution,
#: FocalPlaneResolutionUnit; the unit's values in mm (2: inch, 3: cm, 4: mm, 5: µm).
EXIF_IFD, FOCAL_MM, FOCAL_35MM, PLANE_X_RES, PLANE_UNIT = 0x8769, 0x920A, 0xA405, 0xA20E, 0xA210
PLANE_UNIT_MM = {2: 25.4, 3: 10.0, 4: 1.0, 5: 0.001}
#: XMP namespaces.
NS = {"dd_container": "http://ns.google.com/photos/dd/1.0/container/",
      "dd_item": "http://ns.google.com/photos/dd/1.0/item/",
      "dd_depthmap": "http://ns.google.com/photos/dd/1.0/depthmap/",
      "dd_imaging": "http://ns.google.com/photos/dd/1.0/imagingmodel/",
      "gdepth": "http://ns.google.com/photos/1.0/depth/",
      "rdf": "http://www.w3.org/1999/02/22-rdf-syntax-ns#"}
XMP_SIGNATURE = b"http://ns.adobe.com/xap/1.0/\x00"
EXTENDED_XMP_SIGNATURE = b"http://ns.adobe.com/xmp/extension/\x00"
#: An extended XMP chunk's header after its signature: a 32-byte GUID, then the full length
#: and this chunk's offset, big-endian uint32 each.
EXTENDED_HEADER_BYTES = 40
#: HEIF depth representation types (libheif's heif_depth_representation_type).
UNIFORM_INVERSE_Z, UNIFORM_DISPARITY, UNIFORM_Z, NONUNIFORM_DISPARITY = 0, 1, 2, 3


@dataclass
class PhoneDepth:
    """A phone photo's own depth. image: (h, w, 3) uint8 sRGB; depth: (h, w) float32 z
    along the optical axis, metres, NaN without data, at the image's size; K: (3, 3)
    pixels or None (the caller asks for --fov); metric: whether the file gave the depth's
    scale (False: scaled so its median is RELATIVE_MEDIAN_M); step: the depth's step
    (photo/edges.DepthSteps); said: what came from where, one line each."""

    image: np.ndarray
    depth: np.ndarray
    K: np.ndarray | None
    metric: bool
    step: object
    said: list = field(default_factory=list)


def has_depth(path) -> bool:
    """Whether the file at ``path`` carries a depth map of its own (HEIF depth image,
    Dynamic Depth or GDepth XMP); False for anything unreadable."""
    try:
        return _reader(Path(path)) is not None
    except (OSError, InputError, ValueError, SyntaxError):
        return False


def _reader(p: Path):
    head = p.read_bytes()[:64] if p.is_file() else b""
    if head[4:8] == b"ftyp":
        return _read_heif
    if head[:2] == b"\xff\xd8":
        data = p.read_bytes()
        if b"dd/1.0/depthmap/" in data or b"photos/1.0/depth/" in data:
            return _read_jpeg
    return None


def read_phone(path) -> PhoneDepth:
    """The photo at ``path`` and its own depth; InputError naming it when it has none."""
    p = Path(path)
    if not p.is_file():
        raise InputError(p, "file not found" if not p.exists() else "is not a file")
    read = _reader(p)
    if read is None:
        raise InputError(p, "has no depth of its own (a HEIF depth image, Dynamic Depth or GDepth XMP): "
                            "give --depth")
    return read(p)


def _read_heif(p: Path) -> PhoneDepth:
    from ..extras import require
    from .edges import DepthSteps

    require("phone", p)
    import pillow_heif

    try:
        heif = pillow_heif.open_heif(str(p), convert_hdr_to_8bit=True)
    except (ValueError, RuntimeError, OSError) as e:
        raise InputError(p, f"cannot read it as HEIF: {e}") from e
    primary = heif[heif.primary_index]
    image = np.asarray(primary.to_pillow().convert("RGB"))
    depths = primary.info.get("depth_images") or []
    if not depths:
        raise InputError(p, "is a HEIF photo without a depth image (not a portrait photo?): give --depth")
    d = depths[0]
    raw = np.asarray(d.to_pillow(), dtype=np.float64)
    top = float(2 ** int(d.info.get("bit_depth", 8)) - 1) if raw.max() > 255 else 255.0
    v = raw / top
    meta = d.info.get("metadata") or {}
    said = [f"depth: the HEIF's depth image, {raw.shape[1]}×{raw.shape[0]}"]
    kind, lo, hi = meta.get("representation_type"), meta.get("d_min"), meta.get("d_max")
    metric = lo is not None and hi is not None and hi > lo and (lo > 0 or kind == UNIFORM_Z)
    with np.errstate(divide="ignore", invalid="ignore"):
        if metric and kind in (UNIFORM_DISPARITY, NONUNIFORM_DISPARITY):
            z = 1.0 / (lo + v * (hi - lo))
            step = DepthSteps(relative=0.0, disparity_fb=1.0, disparity_px=(hi - lo) / top)
            said.append(f"disparity from {lo:.3g} to {hi:.3g} 1/m (Apple's, z = 1 / d)"
                        + (" (non-uniform: read as uniform)" if kind == NONUNIFORM_DISPARITY else ""))
        elif metric and kind == UNIFORM_INVERSE_Z:
            z = 1.0 / (1.0 / hi + v * (1.0 / lo - 1.0 / hi))
            step = DepthSteps(relative=0.0, disparity_fb=1.0, disparity_px=(1.0 / lo - 1.0 / hi) / top)
            said.append(f"inverse depth from {lo:.3g} to {hi:.3g} m")
        elif metric and kind == UNIFORM_Z:
            z = lo + v * (hi - lo)
            step = DepthSteps(absolute=(hi - lo) / top, relative=0.0)
            said.append(f"depth from {lo:.3g} to {hi:.3g} m")
        else:  # no representation info: a disparity of unknown scale, nearer brighter
            z = 1.0 / v
            z = z * (RELATIVE_MEDIAN_M / np.nanmedian(z[np.isfinite(z)]))
            step = DepthSteps(relative=1.0 / top)
            said.append(f"no depth range in the file: relative, its median taken as {RELATIVE_MEDIAN_M:g} m")
    depth = _to_size(np.where(np.isfinite(z) & (z > 0), z, np.nan), image.shape[1::-1])
    exif = primary.to_pillow().getexif()
    K, k_said = exif_intrinsics(exif, image.shape[1::-1])
    return PhoneDepth(image, depth, K, bool(metric), step, said + [k_said])


def _to_size(z: np.ndarray, size) -> np.ndarray:
    """(h, w) depth resampled to ``size`` (w, h) in inverse depth (planes stay planes), NaN
    kept where a sample's neighbours have none: float32."""
    from PIL import Image

    w, h = size
    if z.shape == (h, w):
        return z.astype(np.float32)
    inv = np.where(np.isfinite(z), 1.0 / z, 0.0).astype(np.float32)
    have = np.isfinite(z).astype(np.float32)
    big = np.asarray(Image.fromarray(inv, "F").resize((w, h), Image.BILINEAR))
    weight = np.asarray(Image.fromarray(have, "F").resize((w, h), Image.BILINEAR))
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(weight > 0.999, weight / big, np.nan)
    return out.astype(np.float32)


def exif_intrinsics(exif, size) -> tuple[np.ndarray | None, str]:
    """(K (3, 3) pixels or None, where it came from) for an image of ``size`` (w, h) from its
    EXIF (a PIL.Image.Exif): the 35 mm equivalent focal length over the frame's diagonal,
    else the focal length in mm and the focal plane's resolution; the principal point at
    the centre."""
    w, h = size
    ifd = exif.get_ifd(EXIF_IFD) if exif else {}
    f35, fmm = ifd.get(FOCAL_35MM), ifd.get(FOCAL_MM)
    f = None
    if f35:
        f = float(f35) / FILM_DIAGONAL_MM * math.hypot(w, h)
        said = f"intrinsics: EXIF's 35 mm equivalent focal length, {float(f35):g} mm -> {f:.0f} px"
    elif fmm and ifd.get(PLANE_X_RES) and ifd.get(PLANE_UNIT) in PLANE_UNIT_MM:
        px_per_mm = float(ifd[PLANE_X_RES]) / PLANE_UNIT_MM[ifd[PLANE_UNIT]]
        f = float(fmm) * px_per_mm
        said = f"intrinsics: EXIF's focal length {float(fmm):g} mm at {px_per_mm:g} px/mm -> {f:.0f} px"
    if f is None:
        return None, "intrinsics: none in the file"
    return np.array([[f, 0.0, (w - 1) / 2.0], [0.0, f, (h - 1) / 2.0], [0.0, 0.0, 1.0]]), said


# --- JPEG: Dynamic Depth and GDepth ---------------------------------------------------------------

def _xmp_packets(im) -> list[bytes]:
    """The XMP of a JPEG opened by Pillow: the standard packet, and the extended one put
    together from its chunks (XMP part 3), each as bytes."""
    standard, chunks = [], {}
    for marker, body in getattr(im, "applist", []):
        if marker != "APP1":
            continue
        if body.startswith(XMP_SIGNATURE):
            standard.append(body[len(XMP_SIGNATURE):])
        elif body.startswith(EXTENDED_XMP_SIGNATURE):
            rest = body[len(EXTENDED_XMP_SIGNATURE):]
            guid, offset = rest[:32], int.from_bytes(rest[36:40], "big")
            chunks.setdefault(guid, []).append((offset, rest[EXTENDED_HEADER_BYTES:]))
    extended = [b"".join(c for _, c in sorted(parts)) for parts in chunks.values()]
    return standard + extended


def _xml(packet: bytes):
    """An XMP packet's x:xmpmeta (or rdf:RDF) element, parsed; the xpacket wrapper and any
    padding around it left out."""
    text = packet.decode("utf-8", "replace")
    for opening, closing in (("<x:xmpmeta", "</x:xmpmeta>"), ("<rdf:RDF", "</rdf:RDF>")):
        start, end = text.find(opening), text.rfind(closing)
        if start >= 0 and end > start:
            return ET.fromstring(text[start:end + len(closing)])
    return ET.fromstring(text.strip("\x00 \r\n\t"))


def _prop(root, ns: str, name: str):
    """The first value of property ns:name anywhere in the XMP trees: an attribute or an
    element's text."""
    tag = f"{{{NS[ns]}}}{name}"
    for tree in root:
        for el in tree.iter():
            if tag in el.attrib:
                return el.attrib[tag]
            if el.tag == tag and (el.text or "").strip():
                return el.text.strip()
    return None


def _decode_range(v: np.ndarray, fmt: str, near: float, far: float) -> np.ndarray:
    """Depth from values normalised to [0, 1] by the GDepth / Dynamic Depth formats."""
    if fmt == "RangeInverse":
        return far * near / (far - v * (far - near))
    return v * (far - near) + near  # RangeLinear


def _read_jpeg(p: Path) -> PhoneDepth:
    from PIL import Image

    from .edges import DepthSteps

    data = p.read_bytes()
    with Image.open(io.BytesIO(data)) as im:
        image = np.asarray(im.convert("RGB"))
        try:
            trees = [_xml(packet) for packet in _xmp_packets(im)]
        except ET.ParseError as e:
            raise InputError(p, f"its XMP is not XML: {e}") from e
        exif = im.getexif()
    size = image.shape[1::-1]
    if _prop(trees, "dd_depthmap", "Format") is not None:
        fmt, near, far = (_prop(trees, "dd_depthmap", k) for k in ("Format", "Near", "Far"))
        units, measure = _prop(trees, "dd_depthmap", "Units") or "Meters", _prop(trees, "dd_depthmap", "MeasureType")
        blob, mime = _container_item(p, data, trees, _prop(trees, "dd_depthmap", "DepthURI"))
        said = [f"depth: the Dynamic Depth map ({mime}, {fmt}, {near} to {far} {units.lower()})"]
        K, k_said = _imaging_model(trees, size)
    elif _prop(trees, "gdepth", "Format") is not None:
        fmt, near, far = (_prop(trees, "gdepth", k) for k in ("Format", "Near", "Far"))
        units, measure, mime = _prop(trees, "gdepth", "Units") or "Meters", None, _prop(trees, "gdepth", "Mime")
        encoded = _prop(trees, "gdepth", "Data")
        if not encoded:
            raise InputError(p, "its GDepth XMP has no Data (the depth map)")
        blob = base64.b64decode(encoded)
        said, K, k_said = [f"depth: the GDepth map ({mime}, {fmt}, {near} to {far} {units.lower()})"], None, ""
    else:
        raise InputError(p, "has no Dynamic Depth or GDepth depth map in its XMP: give --depth")
    try:
        near, far = float(near), float(far)
    except (TypeError, ValueError):
        raise InputError(p, f"its depth map's Near and Far are not numbers: {near!r}, {far!r}") from None
    if not (far > near >= 0 and fmt in ("RangeLinear", "RangeInverse")):
        raise InputError(p, f"its depth map says Format {fmt!r}, Near {near:g}, Far {far:g}: expected "
                            "RangeLinear or RangeInverse with Far > Near >= 0")
    with Image.open(io.BytesIO(blob)) as dm:
        raw = np.asarray(dm if dm.mode in ("L", "I;16", "I") else dm.convert("L"), dtype=np.float64)
    top = 65535.0 if raw.max() > 255 else 255.0
    z = _decode_range(raw / top, fmt, near, far)
    if measure == "OpticRay":  # distance along each pixel's ray: z along the axis is shorter
        r, c = np.mgrid[0:z.shape[0], 0:z.shape[1]]
        kk = K if K is not None else exif_intrinsics(exif, size)[0]
        if kk is not None:
            sx, sy = size[0] / z.shape[1], size[1] / z.shape[0]
            x = ((c + 0.5) * sx - 0.5 - kk[0, 2]) / kk[0, 0]
            y = ((r + 0.5) * sy - 0.5 - kk[1, 2]) / kk[1, 1]
            z = z / np.sqrt(1.0 + x * x + y * y)
    if units.lower().startswith("diopter"):
        raise InputError(p, "its depth map is in diopters; snowcover reads depth in metres")
    if K is None:
        K, k_said = exif_intrinsics(exif, size)
    step = DepthSteps(absolute=(far - near) / top, relative=0.0) if fmt == "RangeLinear" else \
        DepthSteps(relative=0.0, disparity_fb=1.0, disparity_px=(1.0 / near - 1.0 / far) / top if near > 0 else 1.0)
    return PhoneDepth(image, _to_size(z, size), K, True, step, said + [k_said])


def _container_item(p: Path, data: bytes, trees, uri) -> tuple[bytes, str]:
    """The bytes and mime type of the Dynamic Depth container's item the depth map names
    (by DataURI; else the first item after the primary), from the bytes that follow the
    primary image (the items in directory order, each Length bytes, then Padding)."""
    items = []
    tag = f"{{{NS['dd_container']}}}Item"
    for tree in trees:
        for el in tree.iter(tag):
            a = {k.split("}")[-1]: v for k, v in el.attrib.items()}
            for child in el:
                a[child.tag.split("}")[-1]] = (child.text or "").strip()
            items.append(a)
    if len(items) < 2:
        raise InputError(p, "its Dynamic Depth container lists no item after the primary image")
    lengths = [int(float(i.get("Length", 0) or 0)) for i in items]
    paddings = [int(float(i.get("Padding", 0) or 0)) for i in items]
    total = sum(lengths[1:]) + sum(paddings[1:])
    start = len(data) - total  # the items end the file
    offsets = np.cumsum([start] + [lengths[k] + paddings[k] for k in range(1, len(items) - 1)])
    pick = next((k for k, i in enumerate(items) if k and uri and i.get("DataURI") == uri), 1)
    begin = int(offsets[pick - 1])
    blob = data[begin:begin + lengths[pick]]
    if len(blob) != lengths[pick] or begin < 0:
        raise InputError(p, "its Dynamic Depth container's items do not fit the file (truncated?)")
    return blob, items[pick].get("Mime", "?")


def _imaging_model(trees, size) -> tuple[np.ndarray | None, str]:
    """K from Dynamic Depth's ImagingModel for an image of ``size`` (w, h), or (None, "")."""
    fx = _prop(trees, "dd_imaging", "FocalLengthX")
    if fx is None:
        return None, ""
    w, h = size
    get = lambda k, d: float(_prop(trees, "dd_imaging", k) or d)  # noqa: E731
    iw, ih = get("ImageWidth", w), get("ImageHeight", h)
    big = max(iw, ih)
    fx, fy = get("FocalLengthX", 0.0), get("FocalLengthY", fx)
    cx, cy = get("PrincipalPointX", 0.5), get("PrincipalPointY", 0.5)
    sx, sy = w / iw, h / ih  # (the model's image size may be the sensor's, not this JPEG's)
    K = np.array([[fx * big * sx, 0.0, cx * iw * sx - 0.5], [0.0, fy * big * sy, cy * ih * sy - 0.5],
                  [0.0, 0.0, 1.0]])
    return K, f"intrinsics: the Dynamic Depth ImagingModel, f = {K[0, 0]:.0f} px"
