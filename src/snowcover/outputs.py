"""Writing results so that a failure never leaves a half-written file behind.

Every file is written to a temporary name in its destination folder and renamed into
place only when complete (a rename within one folder is atomic on POSIX and Windows).
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image

from .errors import OutputError
from .srgb import to_uint8

#: Image formats Pillow writes for us, by extension.
IMAGE_EXTENSIONS = {".png": "PNG", ".jpg": "JPEG", ".jpeg": "JPEG", ".tif": "TIFF",
                    ".tiff": "TIFF", ".bmp": "BMP", ".webp": "WEBP"}


def os_cause(e: OSError) -> str:
    """The cause of a failed write in words: numpy reports a full disk only as "N requested
    and M written"."""
    if e.errno == errno.ENOSPC:
        return "no space left on the device"
    if e.errno is None and "requested and" in str(e):
        return f"the write stopped short ({e}): the disk is full or a file-size limit was reached"
    if e.errno == errno.EFBIG:
        return "file too large (the system's file-size limit)"
    return e.strerror or str(e)


def check_output(path, extensions=None) -> Path:
    """Fail early, before any rendering, if ``path`` cannot be written."""
    if not str(path).strip():
        raise OutputError("-o ''", "an empty output name; give a file such as out.png")
    path = Path(path)
    if extensions is not None and path.suffix.lower() not in extensions:
        raise OutputError(path, f"unsupported output type {path.suffix or '(none)'}; use one of "
                                f"{', '.join(sorted(extensions))}")
    if path.is_dir():
        raise OutputError(path, "is a directory")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise OutputError(path, f"folder {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise OutputError(path, f"folder {parent} is not writable")
    return path


#: Mode of a newly created file before the umask, as open() uses.
_FILE_MODE = 0o666


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_path(path):
    """Yield a temporary path beside ``path``; rename it to ``path`` if the block succeeds."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=path.parent or ".")
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, _FILE_MODE & ~_umask())  # mkstemp makes it 0600; give it an ordinary file's mode
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


#: zlib level (0-9) of a PNG written without one: Pillow's own default, small files.
DEFAULT_PNG_LEVEL = 6
#: A PNG written where speed matters more than its size (a photo's outputs): about a
#: third of level 6's time on a photo, for a file about a quarter larger.
FAST_PNG_LEVEL = 1


def write_image(path, image: np.ndarray, png_level: int = DEFAULT_PNG_LEVEL) -> Path:
    """Write an (h, w, 3|4) uint8 or (h, w) uint8 image atomically; png_level: zlib level
    0-9 when it is a PNG."""
    path = check_output(path, IMAGE_EXTENSIONS)
    fmt = IMAGE_EXTENSIONS[path.suffix.lower()]
    options = {"compress_level": png_level} if fmt == "PNG" else {}
    try:
        with atomic_path(path) as tmp:
            Image.fromarray(image).save(tmp, format=fmt, **options)
    except OSError as e:
        raise OutputError(path, os_cause(e)) from e
    return path


def _preview(a: np.ndarray, mask: np.ndarray, invert: bool = False, fraction: bool = True) -> np.ndarray:
    """uint8 grey preview: fractions as 0..max(1, largest); others stretched min..max
    (``invert``: near is white, for depth); background black."""
    v = np.where(mask, a, np.nan)
    finite = v[np.isfinite(v)]
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    if fraction:
        lo, hi = 0.0, max(1.0, hi)
    elif not invert:
        lo = 0.0
    span = hi - lo if hi > lo else 1.0
    t = np.clip((np.nan_to_num(v, nan=lo if not invert else hi) - lo) / span, 0.0, 1.0)
    return to_uint8(1.0 - t if invert else t)


def check_folder(folder) -> tuple[Path, Path]:
    """Fail early if ``folder`` cannot be made or written into. Returns (folder, parent)."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise OutputError(folder, "exists and is not a folder")
    parent = folder.parent if str(folder.parent) else Path(".")
    if not parent.is_dir():
        raise OutputError(folder, f"folder {parent} does not exist")
    if not os.access(parent, os.W_OK) or (folder.is_dir() and not os.access(folder, os.W_OK)):
        raise OutputError(folder, "is not writable")
    return folder, parent


def write_files(folder, writers: dict) -> Path:
    """Write a folder's files all or nothing: ``writers`` maps each file name to a
    function ``write(path)`` that writes it. They are written into a staging folder beside
    ``folder`` and moved in only when every one is done; ``folder`` is created if missing.
    Returns ``folder``; OutputError naming it when it cannot be written."""
    folder, parent = check_folder(folder)
    try:
        staging = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", dir=parent))
    except OSError as e:
        raise OutputError(folder, os_cause(e)) from e
    try:
        for name, write in writers.items():
            write(staging / name)
        folder.mkdir(exist_ok=True)
        for f in staging.iterdir():
            os.replace(f, folder / f.name)
    except OSError as e:
        raise OutputError(folder, os_cause(e)) from e
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return folder


def npy_writer(a: np.ndarray):
    """A ``write(path)`` for write_files: ``a`` as float32 .npy."""
    return lambda path: np.save(path, np.ascontiguousarray(a, dtype=np.float32))


def png_writer(image: np.ndarray, level: int = DEFAULT_PNG_LEVEL):
    """A ``write(path)`` for write_files: a uint8 image (h, w[, c]) as PNG at zlib ``level``."""
    return lambda path: Image.fromarray(image).save(path, format="PNG", compress_level=level)


def write_aovs(folder, frame) -> Path:
    """Write every intermediate of ``frame`` (a :class:`snowcover.Frame`) into ``folder``
    (created if missing):
    float32 .npy arrays top row first (snow, exposure, inclination, position, normal,
    depth, thickness; a snowfall's exposure_time; a melt's melt and sun), color.png and a PNG preview of each
    scalar. All or nothing."""
    writers = {f"{name}.npy": npy_writer(getattr(frame, name)) for name in frame.AOV_NAMES}
    if frame.exposure_time is not None:  # a snowfall's: hours of full exposure gathered
        writers["exposure_time.npy"] = npy_writer(frame.exposure_time)
        writers["exposure_time.png"] = png_writer(_preview(frame.exposure_time, frame.mask, fraction=False))
    for name in ("melt", "sun"):  # a melting snowfall's: mm w.e. melted, the sun's share now
        if getattr(frame, name) is not None:
            writers[f"{name}.npy"] = npy_writer(getattr(frame, name))
            writers[f"{name}.png"] = png_writer(_preview(getattr(frame, name), frame.mask, fraction=name == "sun"))
    writers["color.png"] = png_writer(frame.image())
    for name in ("snow", "exposure", "inclination"):
        writers[f"{name}.png"] = png_writer(_preview(getattr(frame, name), frame.mask))
    writers["depth.png"] = png_writer(_preview(frame.depth, frame.mask, invert=True, fraction=False))
    writers["thickness.png"] = png_writer(_preview(frame.thickness, frame.mask, fraction=False))
    return write_files(folder, writers)
