"""Gaussians: a 3D Gaussian splat as data, in snowcover's world (y up). No GL.

A splat is N anisotropic Gaussians, each a mean, three axis lengths, a rotation, an opacity
and a colour as spherical-harmonic coefficients (3D Gaussian Splatting, Kerbl et al. 2023).
``SplatScene`` holds one with the face the commands read of a scene (source, unit, bounds,
centre, radius), so a camera orbits it and the snow's derived values are made for it as
for meshes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ..errors import InputError
from ..scene import Extent, Unit

#: The zeroth spherical-harmonic basis function, 1 / (2 sqrt(pi)): colour = 0.5 + SH_C0 * f_dc.
SH_C0 = 0.28209479177387814
#: Coefficients per colour channel for SH degrees 0-3.
SH_COEFFS = {1: 0, 4: 1, 9: 2, 16: 3}
#: Axis lengths beyond this many times the scene's size are a broken file (world / world).
MAX_SCALE_SHARE = 1e3


def _ro(a):
    a = np.ascontiguousarray(a, dtype=np.float32)
    a.flags.writeable = False
    return a


@dataclass(eq=False)
class Gaussians:
    """N Gaussians in world space, y up.

    means:     (n, 3) float32 centres, world units.
    scales:    (n, 3) float32 axis lengths (one standard deviation), world units, > 0.
    rotations: (n, 4) float32 unit quaternions (w, x, y, z) turning the axes into the world.
    opacities: (n,) float32 peak opacity in [0, 1].
    sh:        (n, k, 3) float32 spherical-harmonic colour coefficients, k in (1, 4, 9, 16)
               (degree 0-3), ``sh[:, 0]`` the DC term; colour = 0.5 + SH_C0 sh[:, 0] + ...,
               in the display's (sRGB) values, as the captures were fitted.
    snow:      (n,) float32 coverage in [0, 1] (0 on a splat as read; 1 on snow Gaussians).
    """

    means: np.ndarray
    scales: np.ndarray
    rotations: np.ndarray
    opacities: np.ndarray
    sh: np.ndarray
    snow: np.ndarray | None = None

    def __post_init__(self):
        n = len(self.means)
        self.means, self.scales = _ro(self.means).reshape(n, 3), _ro(self.scales).reshape(n, 3)
        self.rotations, self.opacities = _ro(self.rotations).reshape(n, 4), _ro(self.opacities).reshape(n)
        sh = np.asarray(self.sh)
        self.sh = _ro(sh if sh.ndim == 3 else sh.reshape(n, -1, 3))  # ((0, k, 3) for none: its k kept)
        self.snow = _ro(np.zeros(n) if self.snow is None else self.snow).reshape(n)
        if self.sh.shape[1] not in SH_COEFFS:
            raise ValueError(f"sh has {self.sh.shape[1]} coefficients a channel, not 1, 4, 9 or 16")

    def __len__(self) -> int:
        return len(self.means)

    @property
    def sh_degree(self) -> int:
        return SH_COEFFS[self.sh.shape[1]]

    @cached_property
    def axes(self) -> np.ndarray:
        """(n, 3, 3) float32 rotation matrices; column k is the world direction of axis k."""
        from scipy.spatial.transform import Rotation

        if not len(self):
            return np.zeros((0, 3, 3), np.float32)
        return Rotation.from_quat(self.rotations[:, [1, 2, 3, 0]].astype(np.float64)).as_matrix().astype(np.float32)

    @cached_property
    def thin_axis(self) -> np.ndarray:
        """(n, 3) float32 unit world direction of each Gaussian's shortest axis: the normal of
        the surface a flat Gaussian lies on (its sign as the rotation gives it)."""
        k = np.argmin(self.scales, axis=1)
        return np.ascontiguousarray(self.axes[np.arange(len(self)), :, k])

    def up_normals(self, up) -> np.ndarray:
        """(n, 3) float32 the thin axis turned to the sky's side (n . up >= 0)."""
        n = self.thin_axis
        side = np.where(n @ np.asarray(up, np.float32) < 0, -1.0, 1.0).astype(np.float32)
        return n * side[:, None]

    def base_colors(self) -> np.ndarray:
        """(n, 3) float32 the view-independent colour 0.5 + SH_C0 f_dc, display values, >= 0."""
        return np.maximum(0.5 + SH_C0 * self.sh[:, 0], 0.0).astype(np.float32)

    def bounds(self) -> np.ndarray:
        """(2, 3) float64 axis-aligned bounds of the means."""
        return np.array([self.means.min(axis=0), self.means.max(axis=0)], dtype=np.float64)

    def take(self, index) -> "Gaussians":
        """The Gaussians at ``index`` (a bool mask or int indices), in that order."""
        return Gaussians(self.means[index], self.scales[index], self.rotations[index], self.opacities[index],
                         self.sh[index], self.snow[index])

    @staticmethod
    def concatenate(parts) -> "Gaussians":
        """Several Gaussians as one, in order; SH padded with zeros to the highest degree."""
        k = max(p.sh.shape[1] for p in parts)
        sh = [np.pad(p.sh, ((0, 0), (0, k - p.sh.shape[1]), (0, 0))) for p in parts]
        cat = np.concatenate
        return Gaussians(cat([p.means for p in parts]), cat([p.scales for p in parts]),
                         cat([p.rotations for p in parts]), cat([p.opacities for p in parts]), cat(sh),
                         cat([p.snow for p in parts]))


def check_gaussians(path, means, scales, quats) -> None:
    """InputError naming ``path`` and the first Gaussian at fault: a mean or scale (axis
    lengths, world units: the file's logs taken out) NaN or infinite, a quaternion of zero
    length (or not finite), a scale past MAX_SCALE_SHARE of the means' extent."""
    for name, a in (("position", means), ("scale", scales), ("rotation", quats)):
        bad = ~np.isfinite(a).all(axis=1)
        if bad.any():
            k = int(np.argmax(bad))
            raise InputError(path, f"Gaussian {k} has a {name} that is not a finite number "
                                   f"({', '.join(f'{v:g}' for v in a[k])}); {int(bad.sum())} such in all")
    length = np.linalg.norm(quats, axis=1)
    zero = length < 1e-12
    if zero.any():
        k = int(np.argmax(zero))
        raise InputError(path, f"Gaussian {k} has a rotation quaternion of zero length "
                               f"({int(zero.sum())} such in all): it gives the Gaussian no orientation")
    extent = float(np.ptp(means, axis=0).max()) if len(means) > 1 else 1.0
    big = scales.max(axis=1) > MAX_SCALE_SHARE * max(extent, 1e-6)
    if big.any():
        k = int(np.argmax(big))
        raise InputError(path, f"Gaussian {k} is {float(scales[k].max()):.3g} world units across, over "
                               f"{MAX_SCALE_SHARE:g} times the splat's extent ({extent:.3g}): a broken scale")


@dataclass(eq=False)
class SplatScene(Extent):
    """A splat as a scene: its Gaussians in the world (y up) and what a command reads of a
    scene (``source``, ``unit``, ``bounds``, ``center``, ``radius``, ``all_positions``).

    file: what writing back needs of the file read (splat.read.SplatFile: its format, its
    own properties per Gaussian, its axes); None for a splat made in memory.
    """

    gaussians: Gaussians
    source: str = "<memory>"
    unit: Unit = Unit()
    file: object = None
    meshes: list = field(default_factory=list)  # none: a splat draws no triangles
    shelter: tuple = ()

    def __post_init__(self):
        if len(self.gaussians) == 0:
            raise InputError(self.source, "the splat has no Gaussians")

    triangle_count = 0
    vertex_count = 0

    @property
    def gaussian_count(self) -> int:
        return len(self.gaussians)

    @property
    def counted(self) -> str:
        """What it is made of, for a command's output ("500,000 Gaussians")."""
        from ..progress import plural

        return plural(len(self.gaussians), "Gaussian")

    def __repr__(self) -> str:
        lo, hi = self.bounds
        size = " x ".join(f"{v:.3g}" for v in hi - lo)
        return (f"<SplatScene {self.source!r}: {len(self.gaussians):,} Gaussians (SH degree "
                f"{self.gaussians.sh_degree}), {size} world units>")

    @cached_property
    def bounds(self) -> np.ndarray:
        """(2, 3) float64 bounds of the means, world units."""
        return self.gaussians.bounds()

    def all_positions(self) -> np.ndarray:
        """(n, 3) float32 the means."""
        return self.gaussians.means

    def turned(self, rotation: np.ndarray, dark: bool = False) -> "SplatScene":
        """This splat turned by ``rotation`` (3, 3) about the origin (means and orientations;
        the SH stay in the file's axes, which ``file.to_file`` follows). ``dark``: every
        colour black (the twin a capture's snow is drawn from, as its meshes are black)."""
        from dataclasses import replace

        from .axes import SplatFile, file_encoding, ply_properties, turn_quaternions

        r = np.asarray(rotation, np.float64)
        g = self.gaussians
        q = turn_quaternions(g.rotations.astype(np.float64), r)
        sh = g.sh
        if dark:
            sh = np.zeros_like(sh)
            sh[:, 0] = -0.5 / SH_C0
        moved = Gaussians(g.means.astype(np.float64) @ r.T, g.scales, q, g.opacities, sh, g.snow)
        file = self.file
        if file is None:  # a splat made in memory: its axes before the turn are its own
            file = SplatFile("memory", ply_properties(*file_encoding(g, np.eye(3))), np.eye(3))
        file = replace(file, to_file=np.asarray(file.to_file) @ r.T)
        return SplatScene(moved, source=self.source, unit=self.unit, file=file)


def is_splat_scene(scene) -> bool:
    """Whether ``scene`` is a SplatScene (what the commands and the renderer route by)."""
    return isinstance(scene, SplatScene)
