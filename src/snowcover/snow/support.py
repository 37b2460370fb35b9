"""How wide the surface under each vertex is, seen from the sky (SnowParams.support = width).

Snow is no deeper than the surface that carries it is wide: a twig carries a twig's worth,
a roof its full depth. The width is that of the surface's plateau in the occlusion map:
the diameter of the widest disc that lies on one surface there (its rim samples on the
plane fitted through them and its centre, within a tolerance that lets the plateau bend
by up to 45° along the surface) and that the vertex lies on, or next to: the disc's
centre may be up to 2.83 radii from the vertex, so the corners of a box top, which no
disc on the top contains, carry the top's width to its edges. The plane is the disc's
own, not the vertex's (the normal only widens the tolerance on a tilted face), so a normal
averaged over a box's corner does not tilt it, and the mesh's tessellation does not enter.
A vertex that lies on no disc's plane (on a twig thinner than a texel) gets one texel.

The search (``support_width``; its twin is ``gl/shaders/support.glsl``, which takes the
same offsets, ``ring_steps``):
- radii 1, 4, 16, 64 texels (SUPPORT_COARSE_OCTAVES doublings apart, up to
  SUPPORT_MAX_TEXELS), until no disc of that radius is found, so a disc is only found
  where the smaller ones round the vertex were (the plateau is followed out from it); a
  vertex under something (the ground under a post, under the eaves) whose own surface
  the map does not show round it follows the plateau from the first radius found;
- then bisection between the last radius found and the first not, over the radii
  2^(j / SUPPORT_STEPS_PER_OCTAVE) texels, so a width is known to within
  2^(1 / SUPPORT_STEPS_PER_OCTAVE) (19 %), never above the disc that was found;
- a disc of radius r is tried centred on the vertex, then centred 1.19 r and 2.83 r from
  it in each of the SUPPORT_DIRECTIONS directions (SUPPORT_NEAR_STEP, SUPPORT_FAR_STEP).
Most vertices (on open ground, roofs) are found by the first disc at every radius: 9
fetches a radius, 36 in all; vertices without snow are not measured. It knows no GL.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .skydata import sky_coordinates

#: Samples on a disc's rim, and directions of the centres round the vertex (COMPASS).
SUPPORT_DIRECTIONS = 8
#: Largest disc radius probed, map texels: a surface that holds it is unlimited.
SUPPORT_MAX_TEXELS = 64
#: Radii of the refined search per doubling (radius index j: 2^(j / this) texels).
SUPPORT_STEPS_PER_OCTAVE = 4
#: Doublings between the radii of the first search (1, 4, 16, 64 texels); bisection then
#: halves the step down to one radius index (a width known to within 2^(1/4), 19 %).
SUPPORT_COARSE_OCTAVES = 2
#: Where a disc's centre is tried beyond the vertex itself, in radius-index steps beyond
#: its radius (the rings of those indices are the centres): 2^(1/4) r = 1.19 r (>= 1 / cos
#: 22.5°: a disc touching a straight edge at any angle to the directions) and 2^(6/4) r =
#: 2.83 r (>= 1 / sin 22.5°: a disc in a right-angled corner at any angle).
SUPPORT_NEAR_STEP, SUPPORT_FAR_STEP = 1, 6
#: How far from a disc's plane a sample may lie and still be on it, in map texels of depth
#: (world units of one texel), up to SUPPORT_FLAT_TEXELS texels from the disc's centre;
#: farther, SUPPORT_TOLERANCE_TEXELS / SUPPORT_FLAT_TEXELS = 1 per texel: the plateau may
#: bend by up to 45° (a round bar is one surface out to its flanks, an eight-sided limb
#: too), and a step lower than about a disc's radius is crossed (a surface buried by snow
#: as deep as the disc is wide carries the snow beside it).
SUPPORT_TOLERANCE_TEXELS = 2.0
SUPPORT_FLAT_TEXELS = 2.0
#: Most the tolerances grow on a tilted face (support_stretch): 1 / cos 60°. A face tilted
#: by θ is 1 / cos θ longer than its footprint in the map, so a bend of 45° along it is a
#: steeper one in the map; past 60° it counts as 60° (such faces carry little snow).
SUPPORT_MAX_STRETCH = 2.0
#: Radius indices 0 .. SUPPORT_LEVELS - 1 (1 … SUPPORT_MAX_TEXELS texels), and the step
#: of the first search in them.
SUPPORT_LEVELS = int(round(np.log2(SUPPORT_MAX_TEXELS))) * SUPPORT_STEPS_PER_OCTAVE + 1
SUPPORT_COARSE_STEP = SUPPORT_COARSE_OCTAVES * SUPPORT_STEPS_PER_OCTAVE
assert (SUPPORT_LEVELS - 1) % SUPPORT_COARSE_STEP == 0, "the first search must end at the largest radius"
#: Rings in the table: every radius index and the centre rings beyond the largest.
SUPPORT_RINGS = SUPPORT_LEVELS + SUPPORT_FAR_STEP


#: Vertices measured at once on the CPU (about 3.3 KB of temporaries each): bounds the
#: memory of a big scene's read-back path to about 200 MB.
SUPPORT_BLOCK_VERTICES = 65536

def support_texel(extent, size: int) -> float:
    """One texel of a size² occlusion map over ``extent`` (world width, height), world
    units: the larger side of a texel (radii are counted in it)."""
    return max(extent) / size


def support_tolerance(extent, size: int, depth_range: float) -> float:
    """How far (map depth units) a sample may lie off a disc's plane and still be on it,
    up to SUPPORT_FLAT_TEXELS texels from the centre (farther: in proportion)."""
    return SUPPORT_TOLERANCE_TEXELS * support_texel(extent, size) / depth_range


def texel_world(extent, size: int) -> np.ndarray:
    """(2,) float64 world size of one map texel along u and v."""
    return np.asarray(extent, dtype=np.float64) / size


#: The eight directions of a ring, (u, v) signs, counter-clockwise from +u; even ones are
#: axes (their offset: sign x the ring's axis steps), odd ones diagonals (x its diagonal
#: steps). The tables keep two offsets a ring (ring_steps) and this symmetry gives the rest.
COMPASS = np.array([(1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1)])
assert SUPPORT_DIRECTIONS == len(COMPASS)


def ring_steps(extent, size: int) -> np.ndarray:
    """(SUPPORT_RINGS, 4) int32 (axis u, axis v, diagonal u, diagonal v) texel steps of the
    ring of radius 2^(j / SUPPORT_STEPS_PER_OCTAVE) support texels for every radius index
    j, a circle in world units (texels need not be square), rounded once here (the GPU
    takes the same table)."""
    per_texel = support_texel(extent, size) / texel_world(extent, size)       # texels per support texel
    radii = 2.0 ** (np.arange(SUPPORT_RINGS) / SUPPORT_STEPS_PER_OCTAVE)
    axis = np.rint(radii[:, None] * per_texel[None])
    diagonal = np.rint(radii[:, None] * per_texel[None] * np.sqrt(0.5))
    return np.concatenate([axis, diagonal], axis=1).astype(np.int32)


def support_rings(extent, size: int) -> np.ndarray:
    """(SUPPORT_RINGS, SUPPORT_DIRECTIONS, 2) int64 texel offsets (u, v) of every ring, in
    COMPASS order (from ring_steps)."""
    steps = ring_steps(extent, size).astype(np.int64)
    diagonal = (np.arange(SUPPORT_DIRECTIONS) % 2 == 1)[None, :, None]
    return COMPASS[None] * np.where(diagonal, steps[:, None, 2:], steps[:, None, :2])


def ring_radii(extent, size: int) -> np.ndarray:
    """(SUPPORT_RINGS,) float64 world radius each ring guarantees: its nearest sample's
    distance (a disc found at index j is at least twice this wide)."""
    rings = support_rings(extent, size).astype(np.float64) * texel_world(extent, size)
    return np.linalg.norm(rings, axis=2).min(axis=1)


def ring_fit(extent, size: int) -> np.ndarray:
    """(SUPPORT_RINGS, 2) float64: 1 / the sum over each ring of its offsets squared, per
    axis (a ring's least-squares slope is its sum of depth x offset times this)."""
    rings = support_rings(extent, size).astype(np.float64)
    return 1.0 / np.maximum((rings * rings).sum(axis=1), 1e-30)


def rim_tolerances(extent, size: int, depth_range: float) -> np.ndarray:
    """(SUPPORT_RINGS, 3) float64: how far (map depth units) a rim sample of each ring may
    lie off its disc's plane: on the u axis, the v axis, a diagonal."""
    steps = ring_steps(extent, size).astype(np.float64)
    cell = texel_world(extent, size)
    reach = np.stack([steps[:, 0] * cell[0], steps[:, 1] * cell[1],
                      np.hypot(steps[:, 2] * cell[0], steps[:, 3] * cell[1])], axis=1)
    return _tolerance(reach, support_tolerance(extent, size, depth_range), support_texel(extent, size))


def _per_sample(tolerances: np.ndarray) -> np.ndarray:
    """(rings, 3) u / v / diagonal tolerances as (rings, SUPPORT_DIRECTIONS), COMPASS order."""
    return tolerances[:, [0, 2, 1, 2, 0, 2, 1, 2]]


def _fetch(depth: np.ndarray, texel: np.ndarray) -> np.ndarray:
    """float64 depths at integer texels (..., 2) (u, v), clamped to the map as texelFetch is."""
    size = depth.shape[0]
    t = np.clip(texel, 0, size - 1)
    return depth.ravel()[t[..., 1] * size + t[..., 0]].astype(np.float64)


def _tolerance(distance, tol: float, texel: float):
    """Depth tolerance for a point ``distance`` world units from a disc's centre."""
    return tol * np.maximum(1.0, distance / (SUPPORT_FLAT_TEXELS * texel))


def _discs_on(sky, texel, at, depth, j, centre_offsets, t, stretch) -> np.ndarray:
    """(m, c) bool: whether the disc of radius index ``j`` ((m,) int) centred at
    texel + centre_offsets ((m, c, 2) int) lies on one plane that the vertex (its texel
    coordinates ``at`` (m, 2), depth (m,)) lies on too, its tolerances grown by ``stretch``
    ((m,)). ``t``: _Tables."""
    c = texel[:, None, :] + centre_offsets                                   # (m, c, 2)
    o = t.rings[j]                                                           # (m, k, 2)
    s0 = _fetch(sky.depth, c)                                                # (m, c)
    rim = _fetch(sky.depth, c[:, :, None, :] + o[:, None]) - s0[..., None]   # (m, c, k)
    of = o.astype(np.float64)
    g = np.einsum("mck,mkd->mcd", rim, of) * t.fit[j][:, None, :]            # (m, c, 2) depth per texel
    off = np.abs(rim - np.einsum("mcd,mkd->mck", g, of))
    ok = (off <= (t.rim_tolerance[j] * stretch[:, None])[:, None, :]).all(axis=2)
    delta = at[:, None, :] - (c + 0.5)                                       # vertex from the centre, texels
    plane = s0 + np.einsum("mcd,mcd->mc", g, delta)
    gap = np.maximum(np.linalg.norm(delta * t.cell, axis=2) - t.radii[j][:, None], 0.0)  # beyond the rim
    return ok & (np.abs(depth[:, None] - plane) <= _tolerance(gap, t.tolerance, t.unit) * stretch[:, None])


def _any_disc(sky, texel, at, depth, j, t, stretch) -> np.ndarray:
    """(m,) bool: a disc of radius index j ((m,) int) is found for each vertex: centred on
    it, or at the rings SUPPORT_NEAR_STEP or SUPPORT_FAR_STEP beyond j round it."""
    found = _discs_on(sky, texel, at, depth, j, np.zeros((len(j), 1, 2), np.int64), t, stretch)[:, 0]
    for reach in (SUPPORT_NEAR_STEP, SUPPORT_FAR_STEP):
        rest = np.flatnonzero(~found)
        if not len(rest):
            break
        jr = j[rest]
        found[rest] = _discs_on(sky, texel[rest], at[rest], depth[rest], jr, t.rings[jr + reach], t,
                                stretch[rest]).any(axis=1)
    return found


@dataclass(frozen=True)
class _Tables:
    """What support_width's search reads for one map (the GPU gets the same, displace.py)."""

    rings: np.ndarray          # support_rings
    fit: np.ndarray            # ring_fit
    rim_tolerance: np.ndarray  # rim_tolerances, per sample
    radii: np.ndarray          # ring_radii
    cell: np.ndarray           # texel_world
    unit: float                # support_texel
    tolerance: float           # support_tolerance


def _tables(sky) -> _Tables:
    size = sky.depth.shape[0]
    e, r = sky.extent, sky.depth_range
    return _Tables(support_rings(e, size), ring_fit(e, size), _per_sample(rim_tolerances(e, size, r)),
                   ring_radii(e, size), texel_world(e, size), support_texel(e, size), support_tolerance(e, size, r))


def support_stretch(sky, normals: np.ndarray) -> np.ndarray:
    """(n,) float64 in [1, SUPPORT_MAX_STRETCH]: how much longer the surface is than its footprint
    in the map at each vertex (1 / cos of its normal's angle from the sky, world normals
    (n, 3)): the tolerances grow by it, so a bend of 45° is one along the surface."""
    n = np.asarray(normals, dtype=np.float64) @ sky.rotation.T
    length = np.maximum(np.linalg.norm(n, axis=1), 1e-30)
    return np.clip(length / np.maximum(n[:, 2], 1e-30), 1.0, SUPPORT_MAX_STRETCH)


def support_width(sky, world: np.ndarray, normals: np.ndarray, where=None) -> np.ndarray:
    """(n,) float64: how wide the surface under each vertex (world positions and normals,
    (n, 3)) is, seen from the sky, world units: twice the radius of the widest disc the
    search finds (see the module's notes); one texel where not even a disc of one texel is
    found (a twig thinner than a texel, or under something with none round it); inf where
    the widest holds (SUPPORT_MAX_TEXELS).
    ``sky``: vertex_snow.SkyData. ``where``: (n,) bool, the vertices to measure (others:
    inf; the renderer measures those with snow)."""

    width = np.full(len(world), np.inf)
    idx = np.arange(len(world)) if where is None else np.flatnonzero(where)
    world, normals = np.asarray(world, dtype=np.float64), np.asarray(normals)
    t = _tables(sky)
    for start in range(0, len(idx), SUPPORT_BLOCK_VERTICES):  # bounded memory on big scenes
        block = idx[start:start + SUPPORT_BLOCK_VERTICES]
        width[block] = _widths(sky, t, world[block], normals[block])
    return width


def _widths(sky, t, world: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """support_width of every vertex of ``world`` (k, 3) (``t``: the map's _tables)."""
    size = sky.depth.shape[0]
    idx = np.arange(len(world))
    coords = sky_coordinates(sky, world)
    at = coords[:, :2] * size - 0.5                                          # texel coordinates (centres whole)
    texel = np.clip((coords[:, :2] * size).astype(np.int64), 0, size - 1)
    depth = coords[:, 2]
    stretch = support_stretch(sky, normals)
    # under something (the map nearer the sky than the vertex): its own surface is not
    # seen round it, so the search goes on out until a disc is found, and follows it then
    hidden = _fetch(sky.depth, texel) < depth - t.tolerance * stretch
    found = np.full(len(idx), -1)                                            # last radius index found
    alive = np.ones(len(idx), bool)
    for j in range(0, SUPPORT_LEVELS, SUPPORT_COARSE_STEP):
        a = np.flatnonzero(alive)
        if not len(a):
            break
        ok = _any_disc(sky, texel[a], at[a], depth[a], np.full(len(a), j), t, stretch[a])
        found[a[ok]] = j
        alive[a[~ok & ~(hidden[a] & (found[a] < 0))]] = False
    step = SUPPORT_COARSE_STEP
    while step > 1:  # bisect between found and found + step (not found)
        step //= 2
        a = np.flatnonzero((found >= 0) & (found < SUPPORT_LEVELS - 1))
        if not len(a):
            break
        ok = _any_disc(sky, texel[a], at[a], depth[a], found[a] + step, t, stretch[a])
        found[a[ok]] += step
    out = np.where(found < 0, t.unit, 2.0 * t.radii[np.maximum(found, 0)])
    return np.where(found >= SUPPORT_LEVELS - 1, np.inf, out)
