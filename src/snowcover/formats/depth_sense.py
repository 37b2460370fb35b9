"""Depth and intrinsics that are wrong but look right: the checks ``formats.depth`` runs on
what it reads, each a SnowcoverWarning naming the file (the photo is still drawn) or one
InputError (nothing could be drawn from it). No GL; numpy and the standard library.
"""

from __future__ import annotations

import difflib
import warnings

import numpy as np

from ..errors import InputError, SnowcoverWarning

#: The largest value a 16-bit depth file holds; sensors write it where they measured nothing
#: (out of range, saturated), so it is read as no data.
SATURATED_16BIT = 65535
#: Share of the pixels (ratio) at SATURATED_16BIT beyond which the reader says so.
SATURATED_WARN_SHARE = 0.01
#: A float depth map whose median is beyond this many metres is more likely millimetres (a
#: room read as 12 km deep) than metres: the reader says to give --depth-scale.
MAX_LIKELY_MEDIAN_M = 200.0
#: Depths beyond this many metres (100 km) are no depth a camera measures: no data.
MAX_DEPTH_M = 1.0e5
#: Keys a K.json may hold (the rest are warned about, or refused when close to one of these).
K_KEYS = ("fx", "fy", "cx", "cy", "K", "width", "height")
#: How alike (difflib's ratio, [0, 1]) an unknown key must be to a known one to be its typo.
TYPO_SIMILARITY = 0.6
#: A principal point farther than this share of the image's side (ratio) from its centre is
#: probably a K made for another image size (real ones lie within a few per cent of it; a K
#: for half the size puts it a quarter off): warned about.
FAR_PRINCIPAL_SHARE = 0.2


def _warn(path, text: str) -> None:
    warnings.warn(f"{path}: {text}", SnowcoverWarning, stacklevel=4)


def saturated_as_none(raw: np.ndarray, path) -> np.ndarray:
    """(h, w) raw values with a 16-bit file's SATURATED_16BIT pixels set to 0 (no data), said
    when they are more than SATURATED_WARN_SHARE of the pixels. Other dtypes as they are."""
    if not (np.issubdtype(raw.dtype, np.integer) and raw.size and raw.max() == SATURATED_16BIT):
        return raw
    full = raw == SATURATED_16BIT
    share = float(full.mean())
    if share == 0.0:
        return raw
    if share > SATURATED_WARN_SHARE:
        _warn(path, f"{share:.0%} of the pixels are {SATURATED_16BIT}, the 16-bit maximum a sensor writes where it "
                    "measured nothing: read as no data")
    out = raw.copy()
    out[full] = 0
    return out


def plausible_metres(depth: np.ndarray, path, integer: bool, scale_given: bool) -> np.ndarray:
    """``depth`` (h, w) float metres, NaN = no data, with what no camera measures (beyond
    MAX_DEPTH_M) set to NaN, and a warning where a float file's median is beyond
    MAX_LIKELY_MEDIAN_M and no --depth-scale was given (millimetres read as metres).
    InputError when nothing plausible is left."""
    finite = np.isfinite(depth)
    with np.errstate(invalid="ignore"):
        far = finite & (depth > MAX_DEPTH_M)
    if far.any():
        if far.sum() == finite.sum():
            raise InputError(path, f"every depth is beyond {MAX_DEPTH_M / 1000:g} km (the median is "
                                   f"{np.median(depth[finite]):.3g} m): not a depth in metres (give --depth-scale "
                                   "metres per unit of the file)")
        _warn(path, f"{far.sum():,} pixels deeper than {MAX_DEPTH_M / 1000:g} km read as no data")
        depth = np.where(far, np.nan, depth).astype(depth.dtype)
        finite &= ~far
    if not integer and not scale_given and finite.any():
        median = float(np.median(depth[finite]))
        if median > MAX_LIKELY_MEDIAN_M:
            _warn(path, f"its depths read as metres put half the pixels beyond {median:,.0f} m "
                        f"({median / 1000:.3g} km): if they are millimetres, give --depth-scale 0.001")
    return depth


def check_keys(doc: dict, path) -> None:
    """A K.json's keys: InputError for one that is a typo of a known key (``"widht"``: did you
    mean "width"?), a warning for other keys it ignores."""
    unknown = [k for k in doc if k not in K_KEYS]
    for key in unknown:
        close = difflib.get_close_matches(str(key), K_KEYS, n=1, cutoff=TYPO_SIMILARITY)
        if close and close[0] not in doc:
            raise InputError(path, f'unknown key "{key}" (did you mean "{close[0]}"?); the keys are '
                                   + ", ".join(f'"{k}"' for k in K_KEYS))
    others = [k for k in unknown if not difflib.get_close_matches(str(k), K_KEYS, n=1, cutoff=TYPO_SIMILARITY)
              or difflib.get_close_matches(str(k), K_KEYS, n=1, cutoff=TYPO_SIMILARITY)[0] in doc]
    if others:
        _warn(path, "ignored the keys " + ", ".join(f'"{k}"' for k in others) + " (the intrinsics read "
                    + ", ".join(f'"{k}"' for k in K_KEYS) + ")")


def check_principal_point(K: np.ndarray, image_size, source) -> None:
    """Warn where K's principal point lies farther than FAR_PRINCIPAL_SHARE of the image's
    side from its centre: a K made for another image size, most likely."""
    w, h = int(image_size[0]), int(image_size[1])
    cx, cy = float(K[0, 2]), float(K[1, 2])
    off_x, off_y = abs(cx - (w - 1) / 2.0) / w, abs(cy - (h - 1) / 2.0) / h
    if max(off_x, off_y) > FAR_PRINCIPAL_SHARE:
        guess = f"; it is the centre of a {round(2 * cx + 1)}×{round(2 * cy + 1)} image" if cx > 0 and cy > 0 else ""
        message = (f"the principal point ({cx:g}, {cy:g}) px lies far from the centre of the {w}×{h} image "
                   f"(({(w - 1) / 2:g}, {(h - 1) / 2:g})): are the intrinsics for another image size{guess}?")
        if source is None:
            warnings.warn(f"intrinsics: {message}", SnowcoverWarning, stacklevel=4)
        else:
            _warn(source, message)
