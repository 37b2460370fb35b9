"""Read-back: render targets to numpy, flipped so the top image row comes first."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from ..errors import GLError, ParamError
from ..frame import Frame


def read_rgba(fbo, attachment: int, size) -> np.ndarray:
    """(h, w, 4) float32 from colour attachment ``attachment``, top row first."""
    w, h = size
    raw = fbo.read(components=4, attachment=attachment, dtype="f4")
    return np.frombuffer(raw, dtype=np.float32).reshape(h, w, 4)[::-1]


def read_image(fbo, size) -> np.ndarray:
    """(h, w, 3) uint8 sRGB from the 8-bit image target, top row first."""
    w, h = size
    return np.frombuffer(fbo.read(components=3), np.uint8).reshape(h, w, 3)[::-1]


def aov_fbo(targets, what: str):
    """The intermediates' framebuffer of ``targets`` (gl.targets.Targets, or None), or a
    GLError naming ``what`` (the call) when no draw has written them."""
    if targets is None or not targets.has_aov:
        raise GLError(f"{what} reads the last draw's intermediates: render() (or draw() with write_aovs) first")
    return targets.aov()[0]


def read_frame(targets, timeline: bool) -> Frame:
    """A Frame from the four intermediate targets of the last draw into ``targets``
    (gl.targets.Targets.aov): colour (linear RGB, a snowfall's A in alpha), snow (f_p,
    f_e, f_inc, mesh index + 1), position (xyz, view depth), normal (xyz, thickness).
    ``timeline``: the draw was a snowfall's instant (``exposure_time`` is read)."""
    fbo, size = aov_fbo(targets, "read_frame()"), targets.size
    color = read_rgba(fbo, 0, size)
    snow = read_rgba(fbo, 1, size)
    pos = read_rgba(fbo, 2, size)
    nrm = read_rgba(fbo, 3, size)
    mask = snow[..., 3] > 0.5  # coverage: the mesh's index + 1, 0 on background
    instance = np.where(mask, np.rint(snow[..., 3]) - 1.0, -1.0).astype(np.int32)
    position = np.where(mask[..., None], pos[..., :3], np.nan).astype(np.float32)
    depth = np.where(mask, pos[..., 3], np.inf).astype(np.float32)
    normal = np.where(mask[..., None], nrm[..., :3], 0.0).astype(np.float32)
    thickness = np.where(mask, np.maximum(nrm[..., 3], 0.0), 0.0).astype(np.float32)  # (rounding: -1e-6)
    hours = np.where(mask, color[..., 3], 0.0).astype(np.float32) if timeline else None
    return Frame(
        color=np.ascontiguousarray(np.clip(color[..., :3], 0.0, 1.0)),
        mask=mask,
        snow=np.where(mask, snow[..., 0], 0.0).astype(np.float32),
        exposure=np.where(mask, snow[..., 1], 0.0).astype(np.float32),
        inclination=np.where(mask, snow[..., 2], 0.0).astype(np.float32),
        position=position, normal=normal, depth=depth, thickness=thickness, instance=instance,
        exposure_time=hours)


def read_world_point(targets, x: int, y: int):
    """World position (3,) float64 under pixel (x, y) (top row 0) of the intermediates of
    ``targets``' last draw, or None on background. ParamError for a pixel outside."""
    fbo, (w, h) = aov_fbo(targets, "pick()"), targets.size
    if not (0 <= x < w and 0 <= y < h):
        raise ParamError(f"pixel ({x}, {y}) is outside the {w}x{h} image")
    view = (int(x), h - 1 - int(y), 1, 1)
    raw = fbo.read(viewport=view, components=4, attachment=2, dtype="f4")
    cov = fbo.read(viewport=view, components=4, attachment=1, dtype="f4")
    if np.frombuffer(cov, np.float32)[3] < 0.5:
        return None
    return np.frombuffer(raw, np.float32)[:3].astype(np.float64)



#: The intermediate target (a key of Renderer.targets) each data-set layer is made from;
#: "snow" (coverage and mesh index) is always read: the mask and the record come from it.
LAYER_TARGET = {"color": "color", "depth": "position", "normal": "normal", "thickness": "normal"}


def _texture_rgba(texture) -> np.ndarray:
    """(h, w, 4) float32 of an RGBA32F texture, top row first."""
    w, h = texture.size
    return np.frombuffer(texture.read(), dtype=np.float32).reshape(h, w, 4)[::-1]


def read_layers(targets: dict, wanted) -> SimpleNamespace:
    """The float layers a data set writes, read from only the targets they need.

    targets: Renderer.targets after a draw with intermediates (RGBA32F textures, GL
    origin). wanted: names among LAYER_TARGET's keys. Returns an object with ``mask`` (h, w)
    bool, ``snow`` (f_p, (h, w) float32 in [0, 1], 0 on background) and ``instance`` ((h, w)
    int32, -1 on background) always; ``color`` (linear RGB in [0, 1], (h, w, 3) float32),
    ``depth`` ((h, w) float32 world units, inf on background), ``normal`` ((h, w, 3) float32,
    0 on background) and ``thickness`` ((h, w) float32 world units, 0 on background) where
    wanted, else None. Each equals, value for value, that field of ``read_frame``'s Frame;
    the Frame's other fields (position, exposure, inclination) are not made. Top row first."""
    unknown = set(wanted) - set(LAYER_TARGET)
    if unknown:
        raise ParamError(f"read_layers: unknown layer(s) {', '.join(sorted(unknown))}; it reads "
                         f"{', '.join(LAYER_TARGET)}")
    read = {t: _texture_rgba(targets[t]) for t in {"snow", *(LAYER_TARGET[k] for k in wanted)}}
    snow = read["snow"]
    mask = snow[..., 3] > 0.5  # the mesh's index + 1, 0 on background
    out = SimpleNamespace(
        mask=mask, snow=np.where(mask, snow[..., 0], 0.0).astype(np.float32),
        instance=np.where(mask, np.rint(snow[..., 3]) - 1.0, -1.0).astype(np.int32),
        color=None, depth=None, normal=None, thickness=None)
    if "color" in wanted:
        out.color = np.clip(read["color"][..., :3], 0.0, 1.0)
    if "depth" in wanted:
        out.depth = np.where(mask, read["position"][..., 3], np.inf).astype(np.float32)
    if "normal" in wanted:
        out.normal = np.where(mask[..., None], read["normal"][..., :3], 0.0).astype(np.float32)
    if "thickness" in wanted:
        out.thickness = np.where(mask, np.maximum(read["normal"][..., 3], 0.0), 0.0).astype(np.float32)
    return out
