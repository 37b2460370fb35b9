"""Frame: one rendered image and every intermediate, as numpy arrays (no GL).

All arrays are (H, W[, C]) float32 (``mask`` is bool) with the top image row first (``img[0]``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .srgb import linear_to_srgb, to_uint8


@dataclass
class Frame:
    """A rendered frame.

    color:       (H, W, 3) linear RGB in [0, 1]; background filled with SnowParams.background.
    mask:        (H, W) bool, True where a surface was hit.
    snow:        (H, W) f_p in [0, 1]; 0 on background.
    exposure:    (H, W) f_e in [0, 1]; 0 on background.
    inclination: (H, W) f_inc in [0, 1 + inclination_noise]; 0 on background.
    position:    (H, W, 3) world coordinates; NaN on background.
    normal:      (H, W, 3) world unit normal as shaded; 0 on background.
    depth:       (H, W) distance along the camera's viewing axis, world units; inf on background.
    thickness:   (H, W) snow depth on the surface seen, world units; 0 on background.
    instance:    (H, W) int32 index of the mesh seen, in scene order; -1 on background.
    exposure_time: (H, W) a snowfall's exposure-time A, hours (``snow`` is then its
                 coverage clamp(A / τ, 0, 1)); None for a single frame.
    melt:        (H, W) a melting snowfall's snow melted so far, mm of water equivalent;
                 0 on background; None without melt.
    sun:         (H, W) the sun's visibility there now in [0, 1] (0: in shadow or the
                 sun down); 0 on background; None without melt.
    """

    color: np.ndarray
    mask: np.ndarray
    snow: np.ndarray | None = None
    exposure: np.ndarray | None = None
    inclination: np.ndarray | None = None
    position: np.ndarray | None = None
    normal: np.ndarray | None = None
    depth: np.ndarray | None = None
    thickness: np.ndarray | None = None
    instance: np.ndarray | None = None
    exposure_time: np.ndarray | None = None
    melt: np.ndarray | None = None
    sun: np.ndarray | None = None

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) in pixels."""
        return self.color.shape[1], self.color.shape[0]

    def image(self) -> np.ndarray:
        """(H, W, 3) uint8 sRGB image of ``color``, top row first: what ``save`` writes, and
        what ``PIL.Image.fromarray`` or ``imageio.imwrite`` take as they are."""
        return to_uint8(linear_to_srgb(self.color))

    def save(self, path, aovs=None):
        """Write the picture to ``path`` (.png, .jpg, .tif, .webp, .bmp), atomically; with
        ``aovs`` (a folder), every intermediate too, as ``snowcover render --aov`` does.
        Returns the image's path. Raises OutputError for a path that cannot be written."""
        from .outputs import write_aovs, write_image

        if aovs is not None:
            write_aovs(aovs, self)
        return write_image(path, self.image())

    def _repr_png_(self) -> bytes:
        """The picture as PNG bytes: a notebook (Jupyter, IPython) shows a Frame as its image."""
        import io

        from PIL import Image

        buffer = io.BytesIO()
        Image.fromarray(self.image()).save(buffer, format="PNG")
        return buffer.getvalue()

    def __repr__(self) -> str:
        w, h = self.size
        covered = float(self.mask.mean()) if self.mask.size else 0.0
        snowy = float(self.snow[self.mask].mean()) if self.snow is not None and self.mask.any() else 0.0
        return f"<Frame {w}x{h}, surface on {covered:.0%} of the pixels, mean snow there {snowy:.2f}>"

    #: Names of the scalar and vector intermediates, for ``--aov``.
    AOV_NAMES = ("snow", "exposure", "inclination", "position", "normal", "depth", "thickness")
