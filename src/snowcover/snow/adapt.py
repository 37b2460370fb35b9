"""The adaptive snow surface: the mesh refined where the snow changes across a face.

A value made per vertex is interpolated linearly across each face, so a shelter line
crossing a big face (a gallery's edge over a courtyard floor of a dozen triangles) is
smeared over the whole face: metres of snow under the roof in the export, the LiDAR
labels and method 1's displacement, where the per-pixel picture shows none. Here each
face that can hold snow is tested against the occlusion map the picture reads, and split
(conforming longest-edge bisection, geometry/bisect.py) while

- the map's centre test (is the point seen from the sky? vertex.centre_open) differs
  between points of a lattice over the face (where it holds snow): a shelter line
  crosses it; or
- the noise-free snow f_p = f_e f_inc (the ring's exposure share, the inclination, the
  slide: vertex.exposure_share and the rest) at its edges' midpoints or its centre is more
  than ADAPT_TOLERANCE from what its corners interpolate to,

down to a floor of ADAPT_FLOOR_TEXELS of the map's texels (finer than the map cannot
say). A flip of the centre test is confirmed by the full terms at a few of the face's
lattice points, so a twig's thin shadow, which the ring's share hardly feels, splits
nothing. The noise is left out on purpose (it is texture, not shelter), and so is the
control map (a painted footprint is the user's; a brush stroke remakes no surface).
Every product made per vertex is then made on the refined surface
(engine.Engine.snow_surface). No GL.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..geometry.bisect import BelowResolution, bisect_round, edge_lengths, mesh_from, vertex_arrays
from ..scene import Scene
from .skydata import SkyData, sky_coordinates
from .vertex import centre_open, exposure_share, slide_fade

#: Smallest edge the refinement makes, in texels of the occlusion map.
ADAPT_FLOOR_TEXELS = 4.0
#: How far (f_p, in [0, 1]) the snow inside a face may stray from its corners' interpolation.
ADAPT_TOLERANCE = 0.25
#: Spacing of the lattice a face's centre tests are read on, in texels of the map, and the
#: most lattice intervals along a face's edge (its (k + 1)(k + 2) / 2 points).
LATTICE_SPACING_TEXELS = 8.0
MAX_LATTICE_ORDER = 32  # (a power of two)
#: Most lattice points per face whose full terms confirm a flip of the centre test.
CONFIRM_POINTS = 8
#: Most triangles an adaptive surface may have (memory guard): beyond, refinement stops
#: where it is, and the report says so.
MAX_ADAPTED_TRIANGLES = 4_000_000
#: Most refinement rounds (each bisects the faces asked once or twice).
MAX_ROUNDS = 64


@dataclass
class Refinement:
    """What ``adapt`` did: per mesh (names, triangles before and after, how many of the
    triangles made are at the floor where the snow still changed across them), the floor
    in world units, whether MAX_ADAPTED_TRIANGLES stopped it, the seconds it took, and the
    metres a world unit is (the scene's scene.Unit, for the summary)."""

    names: list = field(default_factory=list)
    before: list = field(default_factory=list)
    after: list = field(default_factory=list)
    at_floor: list = field(default_factory=list)
    rounds: list = field(default_factory=list)  # per mesh, per round the (2, v) ends of its new vertices
    floor: float = 0.0
    capped: bool = False
    seconds: float = 0.0
    metres: float = 1.0

    def then(self, later: "Refinement") -> "Refinement":
        """This refinement followed by ``later`` (of its result): from this one's triangles
        to the later one's, the floor where the later one reached it."""
        return Refinement(self.names, self.before, later.after, later.at_floor, floor=later.floor,
                          capped=self.capped or later.capped, seconds=self.seconds + later.seconds,
                          metres=later.metres)

    @property
    def added(self) -> int:
        return sum(self.after) - sum(self.before)

    def summary(self) -> str:
        """One line for a command's output, e.g. 'the snow surface: 375 triangles added where
        the snow changes across a face (82 -> 457; the floor of 3.4 cm reached on 'floor';
        0.05 s)'."""
        if not self.added:
            return "the snow surface: the mesh as given (no face has snow that changes across it)"
        where = [n for n, k in zip(self.names, self.at_floor) if k]
        reached = (f"; the floor of {_length(self.floor * self.metres)} reached on {', '.join(map(repr, where[:3]))}"
                   + (f" and {len(where) - 3} more" if len(where) > 3 else "")) if where else ""
        capped = f"; stopped at {MAX_ADAPTED_TRIANGLES:,} triangles" if self.capped else ""
        return (f"the snow surface: {self.added:,} triangles added where the snow changes across a face "
                f"({sum(self.before):,} -> {sum(self.after):,}{reached}{capped}; {self.seconds:.2f} s)")


def _length(metres: float) -> str:
    return f"{metres * 100:.2g} cm" if metres < 1.0 else f"{metres:.3g} m"


@dataclass
class Sampler:
    """The noise-free snow terms at world points, against one occlusion map: ``sky``
    (SkyData), the §6 ring (k, 2) texel offsets and its reach (world units), the params."""

    sky: SkyData
    ring: np.ndarray
    ring_radius: float
    params: object

    def __post_init__(self):
        self.up = -np.asarray(self.params.direction, dtype=np.float64)

    def holds(self, normals: np.ndarray) -> np.ndarray:
        """(n,) bool: whether a surface of these world normals (n, 3) can hold snow."""
        c = normals @ self.up
        return (c > 0.0) & (slide_fade(c, self.params) > 0.0)

    def opened(self, world: np.ndarray, normals: np.ndarray) -> np.ndarray:
        """(n,) bool: the map's centre test at world points with normals."""
        return centre_open(self.sky, sky_coordinates(self.sky, world), normals, self.params)

    def snow(self, world: np.ndarray, normals: np.ndarray) -> np.ndarray:
        """(n,) float64 f_p without noise at world points (n, 3) with unit normals (n, 3)."""
        coords = sky_coordinates(self.sky, world)
        c = normals @ self.up
        share = exposure_share(self.sky, coords, normals, self.ring, self.params, self.ring_radius)
        return np.clip(share * np.maximum(c, 0.0) * slide_fade(c, self.params), 0.0, 1.0)


def _unit(v: np.ndarray) -> np.ndarray:
    length = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(length, 1e-30)


def _lattice(order: int) -> np.ndarray:
    """(p, 3) barycentric points of the lattice of ``order`` intervals, its corners left out."""
    i, j = np.meshgrid(np.arange(order + 1), np.arange(order + 1), indexing="ij")
    keep = (i + j <= order) & ~(((i == order) | (j == order)) | ((i == 0) & (j == 0)))
    keep &= ~((i + j == order) & ((i == 0) | (j == 0)))
    b = np.stack([i[keep], j[keep], order - i[keep] - j[keep]], axis=1) / order
    return b.astype(np.float64)


def _flips(sampler, world, normals, faces, opened, holds, longest, texel):
    """Where the map's centre test flips inside ``faces`` (a, 3) where they hold snow
    (``opened``, ``holds``: (n,) bool per vertex; ``longest`` (a,) their longest edges),
    read on a lattice of LATTICE_SPACING_TEXELS. Returns (mixed (a,) bool, rows, bary,
    points, normals): faces with both open and sheltered points, and for each at most
    CONFIRM_POINTS of its lattice points, half open, half sheltered (rows into ``faces``, (k, 3)
    barycentrics, (k, 3) world points and unit normals), where the full terms are read."""
    # intervals along the longest edge: a power of two (few lattices to make), at most the most
    need = np.clip(longest / (LATTICE_SPACING_TEXELS * texel), 2, MAX_LATTICE_ORDER)
    order = (2 ** np.round(np.log2(need))).astype(np.int64)
    corner_holds = holds[faces]
    n_open = (opened[faces] & corner_holds).sum(axis=1)
    n_closed = (~opened[faces] & corner_holds).sum(axis=1)
    picked = []
    for k in np.unique(order):
        rows = np.flatnonzero(order == k)
        b = _lattice(int(k))  # (p, 3)
        f = faces[rows]
        p = np.matmul(b, world[f]).reshape(-1, 3)  # (f, p, 3): the lattice of each face
        n = _unit(np.matmul(b, normals[f]).reshape(-1, 3))
        hold = sampler.holds(n)
        seen = np.zeros(len(p), bool)
        seen[hold] = sampler.opened(p[hold], n[hold])
        hold, seen = hold.reshape(len(rows), -1), seen.reshape(len(rows), -1)
        n_open[rows] += (seen & hold).sum(axis=1)
        n_closed[rows] += (~seen & hold).sum(axis=1)
        take = np.zeros_like(hold)
        for kind in (seen & hold, ~seen & hold):  # up to CONFIRM_POINTS / 2 of each kind, spread
            stride = np.maximum(-(-kind.sum(axis=1) // (CONFIRM_POINTS // 2)), 1)
            take |= kind & ((np.cumsum(kind, axis=1) - 1) % stride[:, None] == 0)
        fi, pi = np.nonzero(take)
        picked.append((rows[fi], b[pi], p.reshape(len(rows), -1, 3)[fi, pi], n.reshape(len(rows), -1, 3)[fi, pi]))
    mixed = (n_open > 0) & (n_closed > 0)
    rows, bary, points, units = (np.concatenate(x) for x in zip(*picked))
    keep = mixed[rows]
    return mixed, rows[keep], bary[keep], points[keep], units[keep]


def _confirmed(sampler, faces, value, mixed, rows, bary, points, units) -> np.ndarray:
    """(a,) bool: the ``mixed`` faces where the full snow at one of their points
    (``_flips``) is more than ADAPT_TOLERANCE from what the corners interpolate to (a twig's
    thin shadow flips the centre test but hardly the ring's share: no split)."""
    out = np.zeros(len(faces), bool)
    if len(rows):
        at = sampler.snow(points, units)
        lerp = np.einsum("kc,kc->k", bary, value[faces[rows]])
        np.logical_or.at(out, rows, np.abs(at - lerp) > ADAPT_TOLERANCE)
    return out & mixed


def _strays(sampler, world, normals, faces, value) -> np.ndarray:
    """(a,) bool: faces whose snow at an edge's midpoint or the centre is more than
    ADAPT_TOLERANCE from their corners' interpolation (``value``: (n,) per vertex)."""
    b = np.array([[0.5, 0.5, 0.0], [0.0, 0.5, 0.5], [0.5, 0.0, 0.5], [1 / 3, 1 / 3, 1 / 3]])
    p = np.matmul(b, world[faces]).reshape(-1, 3)
    n = _unit(np.matmul(b, normals[faces]).reshape(-1, 3))
    at = sampler.snow(p, n).reshape(len(faces), -1)
    lerp = value[faces] @ b.T
    return (np.abs(at - lerp) > ADAPT_TOLERANCE).any(axis=1)


def adapt_mesh(mesh, sampler: Sampler, floor: float, texel: float, model=None, budget: int = MAX_ADAPTED_TRIANGLES):
    """``mesh`` refined where its snow changes across a face (the module's docstring), in
    its pose ``model`` ((4, 4) rigid, or None). Returns (Mesh, at_floor, capped, rounds): the
    refined mesh (``mesh`` itself where nothing changed; the first n vertices and their
    attributes are the input's, bit for bit), how many of its faces are at ``floor`` (world
    units) with the snow still changing across them, whether ``budget`` faces stopped it,
    and per round the (2, v) ends of the vertices it made (geometry.bisect.replay)."""
    verts = vertex_arrays(mesh)
    rounds = []  # per round the ends of the vertices it made (bisect.replay)
    faces = mesh.faces.astype(np.int64)
    rot, shift = (np.eye(3), np.zeros(3)) if model is None else (np.asarray(model)[:3, :3], np.asarray(model)[:3, 3])
    inv_t = np.linalg.inv(rot).T
    settled = np.zeros(len(faces), bool)
    capped, changed = False, False

    def grown(arrays):
        """The per-vertex arrays with the vertices made since they were last grown added."""
        n_old = 0 if arrays[0] is None else len(arrays[0])
        n = len(verts["pos"])
        if n == n_old:
            return arrays
        new = slice(n_old, n)
        w = verts["pos"][new].astype(np.float64) @ rot.T + shift
        nn = _unit(verts.get("snow", verts["normal"])[new].astype(np.float64) @ inv_t)
        h = sampler.holds(nn)
        o = np.zeros(len(w), bool)
        o[h] = sampler.opened(w[h], nn[h])
        added = (w, nn, h, o, np.full(len(w), np.nan))
        return tuple(add if old is None else np.concatenate([old, add]) for old, add in zip(arrays, added))

    arrays = (None,) * 5
    lengths = edge_lengths(verts["pos"], faces)  # (carried from round to round: a face not cut keeps its row)
    for _ in range(MAX_ROUNDS):
        arrays = world, normals, holds, opened, value = grown(arrays)
        longest = lengths.max(axis=1)
        cand = ~settled & holds[faces].any(axis=1) & (longest > floor)
        if not cand.any():
            break
        rows = np.flatnonzero(cand)
        want = np.zeros(len(faces), bool)
        mixed, *rare = _flips(sampler, world, normals, faces[rows], opened, holds, longest[rows], texel)
        need = np.unique(faces[rows])
        need = need[np.isnan(value[need])]
        if len(need):  # the full terms at the corners asked about
            value[need] = sampler.snow(world[need], normals[need])
        want[rows] = _confirmed(sampler, faces[rows], value, mixed, *rare)
        rest = rows[~want[rows]]
        vals = value[faces[rest]]
        check = rest[vals.max(axis=1) - vals.min(axis=1) > ADAPT_TOLERANCE]
        if len(check):
            want[check] = _strays(sampler, world, normals, faces[check], value)
        settled |= cand & ~want
        if not want.any():
            break
        try:
            cut = bisect_round(verts, faces, want_faces=want, lengths=lengths, budget=budget)
        except BelowResolution:  # (coordinates too coarse for a finer edge: stop where it is)
            break
        if cut is None:
            capped = True
            break
        changed = True
        rounds.append(cut.ends)
        split = np.bincount(cut.parent, minlength=len(faces)) > 1
        kept = ~split[cut.parent]
        settled = settled[cut.parent] & kept
        carried = np.empty((len(cut.kids), 3))
        carried[kept] = lengths[cut.parent[kept]]
        carried[~kept] = edge_lengths(verts["pos"], cut.kids[~kept])
        faces, lengths = cut.kids, carried
    if not changed:
        return mesh, 0, capped, []
    world, normals, holds, opened, value = grown(arrays)  # (the vertices of the last round)
    if np.isnan(value).any():  # (the corners of faces made last, for the count)
        unknown = np.flatnonzero(np.isnan(value))
        value[unknown] = sampler.snow(world[unknown], normals[unknown])
    at_floor = _count_at_floor(sampler, world, normals, faces, opened, holds, value, lengths, floor, texel)
    return mesh_from(verts, faces, mesh), at_floor, capped, rounds


def _count_at_floor(sampler, world, normals, faces, opened, holds, value, lengths, floor, texel) -> int:
    """How many of ``faces`` are at the floor with a shelter line still crossing them."""
    longest = lengths.max(axis=1)
    rows = np.flatnonzero((longest <= floor) & holds[faces].any(axis=1))
    if not len(rows):
        return 0
    mixed, *rare = _flips(sampler, world, normals, faces[rows], opened, holds, longest[rows], texel)
    return int(_confirmed(sampler, faces[rows], value, mixed, *rare).sum())


def adapt(surface: Scene, sampler: Sampler, models=None) -> tuple[Scene, Refinement]:
    """``surface`` (the scene split at its creases) with each mesh ``adapt_mesh``-ed against
    the sampler's map, in its pose (``models``: per mesh (4, 4) or None); the Scene itself
    where nothing changed. Returns it with its Refinement."""
    start = time.perf_counter()
    sky = sampler.sky
    texel = float(max(sky.extent)) / sky.depth.shape[0]
    floor = ADAPT_FLOOR_TEXELS * texel
    report = Refinement(floor=floor, metres=surface.unit.metres)
    models = [None] * len(surface.meshes) if models is None else models
    meshes, left = [], MAX_ADAPTED_TRIANGLES - surface.triangle_count
    for mesh, model in zip(surface.meshes, models):
        out, at_floor, capped, rounds = adapt_mesh(mesh, sampler, floor, texel, model,
                                                   len(mesh.faces) + max(left, 0))
        left -= len(out.faces) - len(mesh.faces)
        meshes.append(out)
        report.names.append(mesh.name)
        report.before.append(len(mesh.faces))
        report.after.append(len(out.faces))
        report.at_floor.append(at_floor)
        report.rounds.append(rounds)
        report.capped |= capped
    report.seconds = time.perf_counter() - start
    if all(a is b for a, b in zip(meshes, surface.meshes)):
        return surface, report
    return surface.with_meshes(meshes), report
