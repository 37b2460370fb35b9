"""One RGB-D photograph's files and how to read them: the photo, its depth or disparity, its
intrinsics, its up and an exclusion mask, read into a ``shot.Shot`` and drawn.

``PhotoSource`` holds what ``snowcover photo``'s options and a data set's ``[[photos]]``
entry both say, with absolute paths: ``check()`` looks at the files without reading them
whole (the image's header for its size, the intrinsics against that size), ``read()``
reads them into a Shot, and ``draw`` renders a Shot pixel for pixel at the photo's size.
Every bad value is a ParamError, every bad file an InputError naming it. No GL here
(``draw`` is handed a renderer made elsewhere).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError, ParamError

#: Fewest pixels a side of a photo may have (a depth mesh needs two rows and two columns).
MIN_PHOTO_SIDE_PX = 2
#: Pillow image modes an exclusion mask is read in as they are (grey, 16/32-bit labels,
#: palette, 1-bit); any other is turned grey first.
EXCLUSION_MODES = ("L", "I", "I;16", "P", "1")


@dataclass(frozen=True)
class Disparity:
    """A disparity map's stereo rig, for Z = F·B / (d + D): focal F (px, > 0), baseline B
    (metres, > 0), doffs D (px, the principal points' x difference; 0 for KITTI)."""

    focal: float
    baseline: float
    doffs: float = 0.0


@dataclass(frozen=True)
class PhotoSource:
    """One photograph with its depth, checked as values (``check()`` checks the files).

    image: the photo (8-bit colour, any format Pillow reads, HEIF/HEIC too); depth: its depth
    map (``formats.depth.read_depth``), or with ``disparity`` a disparity map, or None: the
    photo's own (a phone's portrait photo, photo/phone.py), its intrinsics the file's unless
    given. Intrinsics, exactly one of (at most one with the photo's own depth): ``intrinsics`` a K.json path, ``K`` (3, 3) pixels (OpenCV: pixel
    (0, 0)'s centre at (0, 0)), ``fov`` the vertical field of view in degrees (principal
    point at the centre). up: "auto" (RANSAC on the ground) or (3,) in the camera's OpenCV
    axes (x right, y down, z forward; a level camera's is (0, -1, 0)). depth_scale: metres
    per unit of the depth file (None: millimetres for integers, metres for floats).
    exclude: a mask image (non-zero = no snow, blocks no sky), or a label map with
    ``exclude_labels``. stride: back-project every stride-th row and column (>= 1), or
    "auto" (``shot.auto_stride``: at most ``shot.PHOTO_MAX_VERTICES`` vertices).
    max_depth: metres beyond which depth counts as no data (None: keep all).
    unseen: what lies behind the seen surface, for the sky (photo/unseen.py: "solid", the
    default, "rays", or "none", the surface alone). depth_model: "surface" (the cut and the
    normals follow the surface and the depth's precision, photo/edges.py) or "grid" (the
    way before: a 5 % step cut, the grid cells' normals).
    """

    image: str
    depth: str | None
    intrinsics: str | None = None
    K: tuple | None = None
    fov: float | None = None
    up: str | tuple = "auto"
    depth_scale: float | None = None
    disparity: Disparity | None = None
    exclude: str | None = None
    exclude_labels: tuple = ()
    stride: int | str = "auto"
    max_depth: float | None = None
    unseen: str = "solid"
    depth_model: str = "surface"

    def __post_init__(self):
        given = [what for n, what in (("intrinsics", "intrinsics"), ("K", "fx/fy/cx/cy"), ("fov", "fov"))
                 if getattr(self, n) is not None]
        if len(given) > 1 or (not given and self.depth is not None):
            raise ParamError("give the intrinsics one way: a K.json (intrinsics), fx/fy/cx/cy, or fov"
                             + (f", not {' and '.join(given)}" if given else ""))
        if isinstance(self.up, str):
            if self.up != "auto":
                raise ParamError(f"up must be 'auto' or [x, y, z] in the camera's axes, not {self.up!r}")
        elif (not isinstance(self.up, (tuple, list)) or len(self.up) != 3
              or not all(_is_number(v) and math.isfinite(v) for v in self.up)):
            raise ParamError(f"up must be 'auto' or [x, y, z] in the camera's axes, not {self.up!r}")
        if self.depth_scale is not None:
            if self.disparity is not None:
                raise ParamError("depth_scale is for depth maps; a disparity map is turned into depth by "
                                 "its focal, baseline and doffs")
            _positive(self.depth_scale, "depth_scale (metres per unit of the depth file)")
        if self.max_depth is not None:
            _positive(self.max_depth, "max_depth (metres)")
        if self.stride != "auto" and (isinstance(self.stride, bool) or not isinstance(self.stride, int)
                                      or self.stride < 1):
            raise ParamError(f"stride must be a whole number >= 1 or 'auto', not {self.stride!r}")
        from .rgbd import DEPTH_MODELS
        from .unseen import UNSEEN_WAYS

        if self.unseen not in UNSEEN_WAYS:
            raise ParamError(f"unseen must be one of {', '.join(UNSEEN_WAYS)}, not {self.unseen!r}")
        if self.depth_model not in DEPTH_MODELS:
            raise ParamError(f"depth model must be one of {', '.join(DEPTH_MODELS)}, not {self.depth_model!r}")
        if self.exclude_labels and self.exclude is None:
            raise ParamError("exclude_labels needs exclude (the label map)")
        if not isinstance(self.exclude_labels, (tuple, list)) or not all(
                isinstance(v, int) and not isinstance(v, bool) for v in self.exclude_labels):
            raise ParamError(f"exclude_labels must be whole numbers, not {list(self.exclude_labels)!r}")
        if self.disparity is not None:
            _positive(self.disparity.focal, "disparity focal (pixels)")
            _positive(self.disparity.baseline, "disparity baseline (metres)")
            if not (_is_number(self.disparity.doffs) and math.isfinite(self.disparity.doffs)):
                raise ParamError(f"disparity doffs must be a finite number of pixels, not {self.disparity.doffs!r}")

    def size(self) -> tuple[int, int]:
        """(w, h) pixels of the photo, from its header (the pixels are not decoded)."""
        return image_size(self.image)

    def camera_matrix(self, size) -> np.ndarray:
        """(3, 3) float64 K in pixels for an image of ``size`` (w, h), checked to fit it."""
        from ..formats.depth import check_intrinsics, intrinsics_from_fov, read_intrinsics

        if self.intrinsics is not None:
            return read_intrinsics(self.intrinsics, size)
        if self.K is not None:
            return check_intrinsics(self.K, size)
        return intrinsics_from_fov(self.fov, size)

    def check(self) -> tuple[int, int]:
        """The files without reading them whole: the image's header, the depth there, the
        exclusion mask's header and the intrinsics fitting the image. Returns (w, h) pixels."""
        size = self.size()
        if self.depth is None:
            from .phone import has_depth

            if not has_depth(self.image):
                raise InputError(self.image, "has no depth of its own (a HEIF depth image, Dynamic Depth or GDepth "
                                             "XMP): give --depth")
        elif not Path(self.depth).is_file():
            raise InputError(self.depth, "file not found" if not Path(self.depth).exists() else "is not a file")
        if self.exclude is not None and image_size(self.exclude) != size:
            w, h = image_size(self.exclude)
            raise InputError(self.exclude, f"the mask is {w}×{h} pixels but the photo is {size[0]}×{size[1]}")
        if self.intrinsics is not None or self.K is not None or self.fov is not None:
            self.camera_matrix(size)
        return size

    def read_depth(self, size) -> np.ndarray:
        """(h, w) float32 metres along the optical axis, NaN = no data, checked to be ``size``."""
        return self.read_depth_steps(size)[0]

    def read_depth_steps(self, size):
        """(depth as ``read_depth``, edges.DepthSteps: the smallest step it records)."""
        from ..formats.depth import depth_from_disparity, read_depth_stepped
        from .edges import DepthSteps

        if self.disparity is not None:
            d = self.disparity
            z = depth_from_disparity(self.depth, d.focal, d.baseline, d.doffs, image_size=size)
            return z, DepthSteps(relative=0.0, disparity_fb=d.focal * d.baseline)
        z, unit = read_depth_stepped(self.depth, depth_scale=self.depth_scale, image_size=size)
        return z, DepthSteps() if unit is None else DepthSteps(absolute=unit, relative=0.0)

    def read(self, seed: int = 0):
        """Every file read -> ``shot.Shot`` (``seed``: RANSAC's, for up "auto")."""
        from .shot import make, read_image

        notes = []
        if self.depth is None:  # the photo's own depth (photo/phone.py)
            from .phone import read_phone

            phone = read_phone(self.image)
            image, depth, steps, notes = phone.image, phone.depth, phone.step, list(phone.said)
            size = (image.shape[1], image.shape[0])
            if self.intrinsics is not None or self.K is not None or self.fov is not None:
                K = self.camera_matrix(size)
                notes = [n for n in notes if not n.startswith("intrinsics")]
            elif phone.K is None:
                raise InputError(self.image, "says no intrinsics (no ImagingModel, no EXIF focal length): "
                                             "give --fov or --intrinsics")
            else:
                from ..formats.depth import check_intrinsics

                K = check_intrinsics(phone.K, size, self.image)
        else:
            image = read_image(self.image)
            size = (image.shape[1], image.shape[0])
            depth, steps = self.read_depth_steps(size)
            K = self.camera_matrix(size)
        exclude = read_exclusion(self.exclude, self.exclude_labels, size) if self.exclude else None
        up = self.up if isinstance(self.up, str) else tuple(float(v) for v in self.up)
        shot = make(image, depth, K, up, exclude=exclude, stride=self.stride, max_depth=self.max_depth,
                    seed=seed, depth_source=Path(self.depth or self.image), unseen=self.unseen,
                    model=self.depth_model, steps=steps)
        shot.notes = notes
        return shot


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _positive(v, what: str):
    if not (_is_number(v) and math.isfinite(v) and v > 0):
        raise ParamError(f"{what} must be a positive number, not {v!r}")


def image_size(path) -> tuple[int, int]:
    """(w, h) pixels of an image file from its header; InputError naming the file."""
    from ..formats.image import read_with_pillow

    p = Path(path)
    w, h = read_with_pillow(p, lambda im: im.size)
    if w < MIN_PHOTO_SIDE_PX or h < MIN_PHOTO_SIDE_PX:
        raise InputError(p, f"the image is {w}×{h} pixels; need at least {MIN_PHOTO_SIDE_PX}×{MIN_PHOTO_SIDE_PX}")
    return w, h


def read_exclusion(path, wanted, size) -> np.ndarray:
    """(h, w) bool: the non-zero pixels of the mask image at ``path``, or with ``wanted``
    (whole numbers) the label map's pixels whose value is one of them. ``size``: (w, h)
    pixels the mask must have. InputError naming the file (missing, unreadable, wrong size)."""
    from ..formats.image import read_with_pillow

    p = Path(path)
    a = read_with_pillow(p, lambda im: np.asarray(im if im.mode in EXCLUSION_MODES else im.convert("L")))
    if a.ndim != 2:
        a = a[..., 0]
    if (a.shape[1], a.shape[0]) != tuple(size):
        raise InputError(p, f"the mask is {a.shape[1]}×{a.shape[0]} pixels but the photo is {size[0]}×{size[1]}")
    return np.isin(a, wanted) if wanted else a != 0


def photo_params(params):
    """``params`` with the photo's snow depth (``shot.PHOTO_SNOW_DEPTH_M``, metres) where
    they leave the thickness to the scene: a light fall, where a scene's is 0.25 m."""
    from .shot import PHOTO_SNOW_DEPTH_M

    return params if params.thickness is not None else params.replace(thickness=PHOTO_SNOW_DEPTH_M)


def draw(renderer, shot, params, **render):
    """The Frame of ``shot`` drawn by its own camera at the photo's size (the renderer is
    resized to it and left so), its seams filled from the photo's depth at the mesh's
    stride (``composite.fill_seams``), so frame pixel (r, c) is photo pixel (r, c). ``render``:
    more of ``Renderer.render``'s keywords (control, instant)."""
    from .composite import fill_seams

    renderer.resize(shot.size)
    frame = renderer.render(shot.scene, shot.camera, params, **render)
    return frame if shot.depth is None else fill_seams(frame, shot.depth, shot.stride)
