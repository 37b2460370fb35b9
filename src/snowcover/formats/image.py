"""Images beside the scene: the control map read in, a bake's coverage textures written out.

Both are Pillow's formats (PNG, TIFF, ...), one grey channel each. The control map's
readers are a registry (:data:`CONTROL_READERS`, told by content): Pillow's images.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError, OutputError
from ..outputs import os_cause
from .registry import Registry

#: Pillow's modes of 16-bit (and 32-bit integer) greys, read at full precision.
WIDE_GREY_MODES = ("I;16", "I;16B", "I;16L", "I")
#: Full scale of a 16-bit grey and of an 8-bit one.
GREY_16_MAX, GREY_8_MAX = 65535.0, 255.0
#: Mode of the folder the coverage textures go in (mkdtemp makes it 0700; an ordinary folder's).
FOLDER_MODE = 0o755


def read_with_pillow(path, read, what: str = "an image"):
    """``read(im)`` of the image file at ``path`` opened with Pillow, or one InputError
    naming the file: missing, not a file, or not ``what`` Pillow can read."""
    from PIL import Image, UnidentifiedImageError

    p = Path(path)
    if not p.is_file():
        raise InputError(p, "file not found" if not p.exists() else "is not a file")
    _heif_opener(p)
    try:
        with Image.open(p) as im:
            return read(im)
    except (UnidentifiedImageError, OSError, ValueError) as e:
        raise InputError(p, f"not {what} Pillow can read ({e.__class__.__name__})") from None


#: Bytes 4 to 8 of an ISO base media file (HEIF, HEIC, AVIF): its ftyp box.
FTYP = b"ftyp"


def _heif_opener(p: Path) -> None:
    """Let Pillow open a HEIF/HEIC file (pillow-heif's opener, the photo extra's) where the
    file is one; nothing for other files."""
    with open(p, "rb") as f:
        head = f.read(12)
    if head[4:8] == FTYP:
        from ..extras import require

        require("phone", p).register_heif_opener()


def load_control(path) -> np.ndarray:
    """A control map file -> (h, w) float32 in [0, 1], top row first, read by the
    CONTROL_READERS format its content is (an image: grey level / full scale)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "file not found" if not path.exists() else "is not a file")
    try:
        with open(path, "rb") as f:
            head = f.read(CONTROL_SNIFF_BYTES)
    except OSError as e:
        raise InputError(path, f"cannot read the control image: {e}") from e
    return CONTROL_READERS.by_content(head).read(path)


def _read_control_image(path: Path) -> np.ndarray:
    """A control image (any Pillow reads) -> (h, w) float32 in [0, 1]: 8-bit greys / 255,
    16-bit ones / 65535, float ones clamped; colour taken as its luma."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as im:
            if im.mode in WIDE_GREY_MODES:  # 16-bit greys keep their precision
                grey = np.clip(np.asarray(im, dtype=np.float32) / GREY_16_MAX, 0.0, 1.0)
            elif im.mode == "F":
                grey = np.clip(np.asarray(im, dtype=np.float32), 0.0, 1.0)
            else:
                grey = np.asarray(im.convert("L"), dtype=np.float32) / GREY_8_MAX
    except (UnidentifiedImageError, OSError, ValueError) as e:
        raise InputError(path, f"cannot read the control image: {e}") from e
    return grey


#: Bytes read from a control map's head to tell its format.
CONTROL_SNIFF_BYTES = 16
#: Control map readers, told by content; Pillow's images take what no other format does.
CONTROL_READERS = Registry("control map")
CONTROL_READERS.register("image", _read_control_image, name="an image Pillow reads")


def coverage_folder(path) -> Path:
    """Where --bake writes the coverage textures of ``path``: ``<name>.coverage/`` beside it."""
    path = Path(path)
    return path.with_name(path.stem + ".coverage")


def write_coverage(path, meshes) -> None:
    """One grey PNG per baked mesh (``<mesh name>.png``; ``coverage`` (h, w) uint8, 255 =
    full cover, in the texture's layout) in coverage_folder(path), all or nothing."""
    import os
    import shutil
    import tempfile

    from PIL import Image

    folder = coverage_folder(path)
    staging = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", dir=folder.parent))
    try:
        for m in meshes:
            safe = "".join(c if c.isalnum() or c in "._-" else "_" for c in m.name)
            Image.fromarray(m.coverage).save(staging / f"{safe}.png")
        os.chmod(staging, FOLDER_MODE)
        if folder.exists():
            shutil.rmtree(folder)
        os.replace(staging, folder)
    except OSError as e:
        shutil.rmtree(staging, ignore_errors=True)
        raise OutputError(folder, os_cause(e)) from e
