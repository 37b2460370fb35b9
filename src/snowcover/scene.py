"""Scene data: triangle meshes with their surface colour, in world space, y up.

These objects know nothing of OpenGL. Arrays are made read-only when a
:class:`Mesh` is built, so a renderer may cache GPU copies by object identity.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .errors import InputError, ParamError
from .progress import plural

#: Axis conventions accepted for input files; inside snowcover world y is always up.
UP_AXES = ("y", "z")
#: Colour of a surface that has none (no vertex colours, material or texture), linear RGB:
#: a mid grey, 0.5 (sRGB 188), so bare ground reads as "not snow" beside the snow's
#: (0.92, 0.92, 1.0). Blender's default material is 0.8, too close to snow for this.
DEFAULT_SURFACE_COLOR = (0.5, 0.5, 0.5)


def _readonly(a: np.ndarray | None) -> np.ndarray | None:
    if a is not None:
        a.flags.writeable = False
    return a


def vertex_normals(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals.

    positions: (n, 3) float32; faces: (m, 3) uint32. Returns (n, 3) float32, unit
    length where a vertex touches a face of non-zero area, (0, 1, 0) elsewhere.
    """
    p = positions.astype(np.float64)
    f = faces.astype(np.int64)
    face_n = np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])  # length = 2 * area
    n = np.zeros_like(p)
    for k in range(3):
        np.add.at(n, f[:, k], face_n)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    out = np.where(length > 0, n / np.where(length > 0, length, 1.0), (0.0, 1.0, 0.0))
    return out.astype(np.float32)


def weld(positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Group vertices at bit-identical positions. Returns (first, group): the index of one
    vertex per group, and each vertex's group number, both int64."""
    p = np.ascontiguousarray(positions, dtype=np.float32) + np.float32(0.0)  # -0.0 -> 0.0
    _, first, group = np.unique(p.view(np.dtype((np.void, 12))).ravel(), return_index=True,
                                return_inverse=True)
    return first, group.ravel()


#: A given normal whose length is this close to 1 is already unit (float32 rounding).
UNIT_LENGTH_TOLERANCE = 1e-6


def unit_normals(normals: np.ndarray, positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(n, 3) float32: ``normals`` scaled to unit length; where one is zero or not finite,
    the face-computed normal (``vertex_normals``) instead."""
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    ok = np.isfinite(length[:, 0]) & (length[:, 0] > 0)
    unit = np.abs(length[:, 0] - 1.0) <= UNIT_LENGTH_TOLERANCE  # kept as given, bit for bit
    out = np.where(ok[:, None], normals / np.where(ok[:, None] & ~unit[:, None], length, 1.0), 0.0)
    if not ok.all():
        out[~ok] = vertex_normals(positions, faces)[~ok]
    return np.ascontiguousarray(out, dtype=np.float32)


@dataclass(eq=False)
class Mesh:
    """One triangle mesh with one material.

    positions: (n, 3) float32, world units, y up.
    faces:     (m, 3) uint32 indices into positions, all < n.
    normals:   (n, 3) float32 unit vectors (given ones are scaled to unit length, and a
               zero or non-finite one is replaced by the face normal); computed from the
               faces when None.
    colors:    (n, 4) float32 linear RGBA in [0, 1]: vertex colour times the material's
               base colour factor; DEFAULT_SURFACE_COLOR when None.
    uvs:       (n, 2) float32 texture coordinates (OpenGL convention, v up) or None.
    texture:   (h, w, 4) uint8 sRGB-encoded RGBA base-colour image, top row first, or None.
    alpha_cutoff: fragments whose texture alpha * colour alpha is below this are cut out
               (glTF alphaMode MASK); None means opaque.
    double_sided: back faces are shaded with the normal flipped (leaf cards, single quads).
    unlit:     the surface shows its colour as it is, with no light on it (glTF's
               KHR_materials_unlit; a photograph's own colour): the snow's blend goes over
               the colour itself.
    name: for messages.
    snow_normals: (n, 3) float32 unit vectors the snow's terms read (inclination, slope,
               support, offsets, sun), for a mesh sorted into the sides of its creases
               (geometry/creases.py), or None: ``normals``, and vertices at one position
               move together.
    skirts:    (k, 3) uint32 faces that close the step where two sides of a crease lie
               apart under the snow (of no area undisplaced; geometry/creases.py), or None.
    """

    positions: np.ndarray
    faces: np.ndarray
    normals: np.ndarray | None = None
    colors: np.ndarray | None = None
    uvs: np.ndarray | None = None
    texture: np.ndarray | None = None
    alpha_cutoff: float | None = None
    double_sided: bool = False
    name: str = "mesh"
    unlit: bool = False  # (after name: positional calls keep their meaning)
    snow_normals: np.ndarray | None = None
    skirts: np.ndarray | None = None

    def __post_init__(self):
        self.positions = np.ascontiguousarray(self.positions, dtype=np.float32).reshape(-1, 3)
        self.faces = np.ascontiguousarray(self.faces, dtype=np.uint32).reshape(-1, 3)
        n = len(self.positions)
        if self.normals is None:
            self.normals = vertex_normals(self.positions, self.faces)
        else:
            self.normals = unit_normals(np.asarray(self.normals, dtype=np.float64).reshape(n, 3),
                                        self.positions, self.faces)
        if self.colors is None:
            self.colors = np.tile(np.float32([*DEFAULT_SURFACE_COLOR, 1.0]), (n, 1))
        else:
            c = np.asarray(self.colors, dtype=np.float32)
            if c.ndim == 1:
                c = np.broadcast_to(c, (n, c.shape[0]))
            if c.shape[1] == 3:
                c = np.concatenate([c, np.ones((n, 1), np.float32)], axis=1)
            self.colors = np.ascontiguousarray(c.reshape(n, 4))
        if self.uvs is not None:
            self.uvs = np.ascontiguousarray(self.uvs, dtype=np.float32).reshape(n, 2)
        if self.snow_normals is not None:
            self.snow_normals = unit_normals(np.asarray(self.snow_normals, dtype=np.float64).reshape(n, 3),
                                             self.positions, self.faces)
        if self.skirts is not None:
            self.skirts = np.ascontiguousarray(self.skirts, dtype=np.uint32).reshape(-1, 3)
        if self.texture is not None:
            t = np.asarray(self.texture)
            if t.dtype != np.uint8 or t.ndim != 3 or t.shape[2] != 4:
                raise ValueError("Mesh.texture must be (h, w, 4) uint8")
            self.texture = np.ascontiguousarray(t)
        for a in (self.positions, self.faces, self.normals, self.colors, self.uvs, self.texture, self.snow_normals,
                  self.skirts):
            _readonly(a)

    @property
    def triangle_count(self) -> int:
        return len(self.faces)

    def __repr__(self) -> str:
        extras = [f"texture {self.texture.shape[1]}x{self.texture.shape[0]}" if self.texture is not None else "",
                  "UVs" if self.uvs is not None else "", "double-sided" if self.double_sided else "",
                  "unlit" if self.unlit else "",
                  f"cut out below alpha {self.alpha_cutoff:g}" if self.alpha_cutoff is not None else ""]
        return (f"<Mesh {self.name!r}: {plural(len(self.positions), 'vertex', 'vertices')}, "
                f"{plural(self.triangle_count, 'triangle')}"
                + "".join(f", {e}" for e in extras if e) + ">")

    @cached_property
    def closed(self) -> bool:
        """True when the faces enclose volumes and wind outward: every edge is run once in
        each direction by two faces, and every connected part has a positive signed volume.
        From outside such a mesh no back face can be seen (the renderer then skips them,
        unless the mesh has cut-outs or two sides). A mesh sorted into the sides of its creases
        (snow_normals) is judged by its positions: its sides' copies hold one surface."""
        f = self.faces.astype(np.int64)
        if len(f) < 4:
            return False
        if self.snow_normals is not None:
            f = self.weld_group[f]
        n = len(self.positions)
        a, b = f.ravel(), f[:, [1, 2, 0]].ravel()
        edges = np.sort(a * n + b)
        if np.any(edges[1:] == edges[:-1]):  # an edge run twice the same way
            return False
        if not np.array_equal(edges, np.sort(b * n + a)):  # an edge without its twin
            return False
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components

        v = self.positions.astype(np.float64)
        volume = np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])) / 6.0
        graph = coo_matrix((np.ones(len(a), np.int8), (a, b)), shape=(n, n))
        _, part = connected_components(graph, directed=False)
        per_part = np.bincount(part[f[:, 0]], weights=volume)
        used = np.bincount(part[f[:, 0]]) > 0
        return bool(np.all(per_part[used] > 0.0))

    @cached_property
    def weld_group(self) -> np.ndarray:
        """(n,) int64: which group of vertices at one position each vertex is in (``weld``)."""
        return weld(self.positions)[1]

    @property
    def normals_for_snow(self) -> np.ndarray:
        """(n, 3) float32: the normals the snow's terms read: ``snow_normals``, or ``normals``."""
        return self.normals if self.snow_normals is None else self.snow_normals

    @cached_property
    def snow_weld_group(self) -> np.ndarray:
        """(n,) int64: the vertices that move together under the snow (one depth): at one
        position and, with snow_normals, on one side of a crease (the same snow normal);
        without them, ``weld_group``."""
        if self.snow_normals is None:
            return self.weld_group
        key = np.concatenate([self.positions, self.snow_normals], axis=1) + np.float32(0.0)  # -0.0 -> 0.0
        return np.unique(np.ascontiguousarray(key).view(np.dtype((np.void, key.itemsize * 6))).ravel(),
                         return_inverse=True)[1].ravel().astype(np.int64)

    @cached_property
    def bounds(self) -> np.ndarray:
        """(2, 3) float64: min and max corner of the vertices used by faces."""
        if not len(self.faces):
            return np.array([self.positions.min(axis=0), self.positions.max(axis=0)], dtype=np.float64)
        used = np.zeros(len(self.positions), bool)  # (a mask, not np.unique: a tenth of the time)
        used[self.faces.ravel()] = True
        used = self.positions[used]
        return np.array([used.min(axis=0), used.max(axis=0)], dtype=np.float64)


#: Metres per unit of the length units a user may name (``--unit``, a data set's ``unit``).
UNIT_METRES = {"m": 1.0, "km": 1000.0, "cm": 0.01, "mm": 0.001, "ft": 0.3048, "in": 0.0254}


@dataclass(frozen=True)
class Unit:
    """How long one world unit is, and who says so.

    metres: metres per world unit (> 0); said: where that came from, for the output ("glTF
    is in metres by its specification"); known: whether the file or the user said it (False:
    nothing did, and metres are assumed)."""

    metres: float = 1.0
    said: str = "nothing says its unit: metres assumed"
    known: bool = False

    @classmethod
    def named(cls, text, said: str) -> "Unit":
        """The unit ``text`` names: a key of UNIT_METRES ("cm") or a number of metres per
        world unit ("0.3048"); ``said``: who named it. ParamError for anything else."""
        text = str(text).strip().lower()
        metres = UNIT_METRES.get(text)
        if metres is None:
            try:
                metres = float(text)
            except ValueError:
                metres = float("nan")
        if not (np.isfinite(metres) and metres > 0):
            raise ParamError(f"{said}: a unit is one of {', '.join(UNIT_METRES)} or metres per world unit "
                             f"(a number > 0), not {text!r}")
        return cls(metres, said, True)

    @classmethod
    def checked(cls, text, said: str) -> str | None:
        """``text`` as a string where it names a unit (see ``named``), None for None; a
        ParamError otherwise."""
        return None if text is None else str(text) if cls.named(text, said) else None


#: The unit of a scene made in code (snowcover's own test scenes, the demo): metres.
METRES = Unit(1.0, "snowcover's own scenes are in metres", True)


class Extent:
    """What a camera and the snow's derived values read of a scene's size, from its
    ``bounds`` ((2, 3) float64, given by the class it is mixed into: Scene, and
    splat.SplatScene)."""

    @property
    def center(self) -> np.ndarray:
        """(3,) float64 centre of the bounding box."""
        return self.bounds.mean(axis=0)

    @property
    def radius(self) -> float:
        """Half the bounding-box diagonal, world units (> 0)."""
        lo, hi = self.bounds
        return max(float(np.linalg.norm(hi - lo)) / 2.0, 1e-12)


@dataclass(eq=False)
class Scene(Extent):
    """A list of meshes in one world frame (y up), and where they came from.

    ``source`` names the file for messages ("<demo>" for the built-in scene); ``unit``:
    how long a world unit is (Unit: metres assumed unless the file or the user said);
    ``shelter``: meshes that the sky pass draws and nothing else, what shelters the scene
    without being seen in it (the matter behind a photo's surface, photo/unseen.py): never
    drawn, exported, snowed on or counted.
    """

    meshes: list[Mesh] = field(default_factory=list)
    source: str = "<memory>"
    unit: Unit = Unit()
    shelter: tuple = ()

    def __post_init__(self):
        self.meshes = [m for m in self.meshes if m.triangle_count > 0]
        self.shelter = tuple(m for m in self.shelter if m.triangle_count > 0)
        if not self.meshes:
            raise InputError(self.source, "the scene contains no triangles")

    @property
    def triangle_count(self) -> int:
        return sum(m.triangle_count for m in self.meshes)

    @property
    def vertex_count(self) -> int:
        return sum(len(m.positions) for m in self.meshes)

    @property
    def counted(self) -> str:
        """What it is made of, for a command's output ("16,000 triangles")."""
        return plural(self.triangle_count, "triangle")

    def __repr__(self) -> str:
        lo, hi = self.bounds
        size = " x ".join(f"{v:.3g}" for v in hi - lo)
        names = ", ".join(repr(m.name) for m in self.meshes[:4]) + (", ..." if len(self.meshes) > 4 else "")
        return (f"<Scene {self.source!r}: {plural(len(self.meshes), 'mesh', 'meshes')} "
                f"({names}), {plural(self.triangle_count, 'triangle')}, {size} world units>")

    @cached_property
    def bounds(self) -> np.ndarray:
        """(2, 3) float64 axis-aligned bounds of every mesh, world units."""
        b = np.array([m.bounds for m in self.meshes])
        return np.array([b[:, 0].min(axis=0), b[:, 1].max(axis=0)])

    def with_meshes(self, meshes) -> "Scene":
        """A scene of ``meshes`` from the same source, in the same unit (a refined surface,
        a scene split or moved)."""
        return Scene(list(meshes), source=self.source, unit=self.unit, shelter=self.shelter)

    def all_positions(self) -> np.ndarray:
        """(N, 3) float32 every vertex of every mesh, stacked."""
        return np.concatenate([m.positions for m in self.meshes])

    def merged(self) -> "Scene":
        """The scene as one Mesh: every mesh's positions stacked and its faces renumbered
        into them (geometry only: normals from the faces, the default colour); the scene
        itself when it has one mesh already."""
        if len(self.meshes) == 1:
            return self
        offsets = np.cumsum([0] + [len(m.positions) for m in self.meshes[:-1]])
        faces = np.concatenate([m.faces.astype(np.int64) + off for m, off in zip(self.meshes, offsets)])
        return self.with_meshes([Mesh(self.all_positions(), faces)])


#: Rotation taking a z-up file into snowcover's y-up world: (x, y, z) -> (x, z, -y).
Z_UP_TO_Y_UP = np.array([[1, 0, 0], [0, 0, 1], [0, -1, 0]], dtype=np.float64)

