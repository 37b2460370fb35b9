"""The built-in village (``snowcover demo``): terrain, house, table, trees, fence, ramp,
board, rock and ball. Every random choice comes from a fixed seed, so each call returns an
identical scene; terrain, trunks and round things get smooth normals."""

from __future__ import annotations

import numpy as np
import trimesh

from ..scene import METRES, Mesh, Scene
from .parts import C, UP, _beam, _box, _flat, _grid, _move, _prism, _rot, _span_box

SEED = 20040601                     #: numpy RNG seed for tree, rock and terrain tint

TERRAIN_SIZE_M = 24.0               #: square terrain edge length, centred on the origin
TERRAIN_CELLS = 48                  #: grid cells per edge (0.5 m cells, 4608 triangles)
HILLS = ((7.0, -7.0, 1.2, 3.5), (-8.0, 8.0, 0.9, 4.0), (8.0, 8.0, 0.6, 3.0))  #: x, z, height m, radius m
FLAT_MARGIN_M = 1.5                 #: terrain is perfectly flat this far around the house
FLAT_BLEND_M = 3.0                  #: ... then blends back to the hills over this distance
EMBED_M = 0.2                       #: how far objects reach below the ground (no gaps)

HOUSE_XZ = (-4.0, -4.0)             #: centre of the house footprint
HOUSE_SIZE_M = (6.0, 3.0, 5.0)      #: walls: x length, wall height, z depth
ROOF_PITCH_DEG = 37.0               #: slope of both roof slabs
ROOF_EAVE_M = 0.5                   #: overhang past the walls on all sides
ROOF_THICK_M = 0.1                   #: roof slab thickness (0.1: the village was always drawn so)
FLOOR_RISE_M = 0.6                  #: door sill above the ground, reached by the steps
STEP_COUNT, STEP_RUN_M, STEP_WIDTH_M = 3, 0.3, 1.4
DOOR_SIZE_M = (1.0, 2.0)            #: width, height; the door is on the +z wall
CHIMNEY_XZ_M, CHIMNEY_SIZE_M = (1.8, -1.2), 0.6  #: offset from the house centre; square side
CHIMNEY_ABOVE_M = 0.9               #: chimney top above the roof ridge underside

TABLE_XZ = (4.0, 2.0)               #: village table centre
TABLE_SIZE_M = (2.0, 0.8, 1.0)      #: top x length, top height above ground, z depth
TABLE_TOP_THICK_M, TABLE_LEG_M = 0.06, 0.07

TREE_XZ, TREE_LEVELS, TREE_CHILDREN = (5.0, -5.0), 4, 3
TRUNK_LENGTH_M, TRUNK_RADIUS_M = 2.6, 0.16
BRANCH_LENGTH_RATIO, BRANCH_RADIUS_RATIO = 0.68, 0.55   #: per level; twigs start at ~1.5 cm radius
BRANCH_TAPER = 0.6                  #: tip radius / base radius of each branch tube
BRANCH_TILT_DEG, BRANCH_START = (25.0, 45.0), (0.7, 0.95)  #: child angle; where on the parent
BRANCH_LIFT = 0.25                  #: upward bias added to child directions
CONIFER_XZ = (-9.0, 5.0)
FENCE_Z, FENCE_X = 9.5, (-6.0, 6.0)  #: fence line along x at this z
FENCE_POST_M, FENCE_SPACING_M, FENCE_HEIGHT_M = 0.1, 2.0, 1.1
RAMP_XZ, RAMP_DEG = (-2.0, 5.0), 30.0
BOARD_XZ, BOARD_DEG = (1.5, 6.0), 60.0
ROCK_XZ, BALL_XZ = (8.5, 5.0), (2.0, 0.5)


def _hills(x, z):
    """Analytic rolling hills: two low sine waves plus the Gaussian HILLS."""
    x, z = np.asarray(x, float), np.asarray(z, float)
    h = 0.18 * np.sin(0.45 * x + 0.5) * np.cos(0.38 * z - 0.3) + 0.12 * np.sin(0.21 * x + 0.27 * z + 1.1)
    for hx, hz, hh, hr in HILLS:
        h = h + hh * np.exp(-((x - hx) ** 2 + (z - hz) ** 2) / (2 * hr * hr))
    return h


def _house_flatness(x, z):
    """1 inside the flat pad around the house, falling smoothly to 0 outside."""
    dx = np.maximum(np.abs(x - HOUSE_XZ[0]) - HOUSE_SIZE_M[0] / 2 - FLAT_MARGIN_M, 0)
    dz = np.maximum(np.abs(z - HOUSE_XZ[1]) - HOUSE_SIZE_M[2] / 2 - FLAT_MARGIN_M, 0)
    s = np.clip(1 - np.hypot(dx, dz) / FLAT_BLEND_M, 0, 1)
    return s * s * (3 - 2 * s)


HOUSE_GROUND_M = float(_hills(*HOUSE_XZ))  #: height of the flat pad under the house


def _ground(x, z):
    """Terrain height at vertices: hills blended into the flat house pad."""
    w = _house_flatness(x, z)
    return (1 - w) * _hills(x, z) + w * HOUSE_GROUND_M


_CELL = TERRAIN_SIZE_M / TERRAIN_CELLS


def ground_height(x: float, z: float) -> float:
    """Height of the triangulated terrain surface (not the analytic one) at (x, z)."""
    fx, fz = (x + TERRAIN_SIZE_M / 2) / _CELL, (z + TERRAIN_SIZE_M / 2) / _CELL
    i, j = int(np.clip(fx, 0, TERRAIN_CELLS - 1)), int(np.clip(fz, 0, TERRAIN_CELLS - 1))
    u, v = fx - i, fz - j
    x0, z0 = -TERRAIN_SIZE_M / 2 + i * _CELL, -TERRAIN_SIZE_M / 2 + j * _CELL
    h00, h10, h01, h11 = (float(_ground(x0 + a * _CELL, z0 + b * _CELL)) for a, b in ((0, 0), (1, 0), (0, 1), (1, 1)))
    if u >= v:
        return h00 + u * (h10 - h00) + v * (h11 - h10)
    return h00 + v * (h01 - h00) + u * (h11 - h01)


def _min_ground(cx, cz, hx, hz) -> float:
    """Lowest terrain height over a rectangle's corners, centre and edge midpoints."""
    return min(ground_height(cx + a * hx, cz + b * hz) for a in (-1, 0, 1) for b in (-1, 0, 1))


def _terrain(rng) -> Mesh:
    pos, faces = _grid(TERRAIN_SIZE_M, TERRAIN_CELLS, _ground)
    mix = np.clip(0.5 + 0.6 * np.sin(0.3 * pos[:, 0] - 0.2 * pos[:, 2]) + 0.15 * rng.standard_normal(len(pos)), 0, 1)
    colors = (1 - mix)[:, None] * C["grass"] + mix[:, None] * C["soil"]
    return Mesh(pos, faces, None, colors, name="terrain")


def _house() -> list[Mesh]:
    """Walls with gables, two roof slabs with eaves, chimney, door and front steps."""
    (hx, hz), (lx, wall, dz) = HOUSE_XZ, HOUSE_SIZE_M
    g, t = HOUSE_GROUND_M, np.tan(np.radians(ROOF_PITCH_DEG))
    top, half = g + wall, dz / 2
    ridge = top + half * t                        # underside of the roof above the ridge line
    # pentagon profile in (z, y), extruded along x: walls + gable ends, closed
    body = [(half, g - EMBED_M), (half, top), (0, ridge), (-half, top), (-half, g - EMBED_M)]
    walls = _prism(body, lx, _move((hx, 0, hz)) @ _rot(UP, 90))
    a = np.radians(ROOF_PITCH_DEG)
    run = half + ROOF_EAVE_M
    extra = ROOF_THICK_M * t                      # reach past the ridge so the top faces meet
    slope_len = run / np.cos(a) + extra
    slabs = []
    for side in (1, -1):
        down = np.array([0, -np.sin(a), side * np.cos(a)])
        out = np.array([0, np.cos(a), side * np.sin(a)])
        centre = np.array([hx, ridge, hz]) + down * (slope_len / 2 - extra) + out * ROOF_THICK_M / 2
        m = _move(centre) @ _rot((1, 0, 0), side * ROOF_PITCH_DEG)
        slabs.append(_box((lx + 2 * ROOF_EAVE_M, ROOF_THICK_M, slope_len), m))
    (cx, cz), r = np.add(HOUSE_XZ, CHIMNEY_XZ_M), CHIMNEY_SIZE_M / 2
    chimney = _span_box((cx - r, top, cz - r), (cx + r, ridge + CHIMNEY_ABOVE_M, cz + r))
    front, (dw, dh) = hz + half, DOOR_SIZE_M
    door = _span_box((hx - dw / 2, g + FLOOR_RISE_M, front - 0.05), (hx + dw / 2, g + FLOOR_RISE_M + dh, front + 0.04))
    rise = FLOOR_RISE_M / STEP_COUNT
    steps = [_span_box((hx - STEP_WIDTH_M / 2, g - EMBED_M, front + (STEP_COUNT - i) * STEP_RUN_M),
                       (hx + STEP_WIDTH_M / 2, g + i * rise, front + (STEP_COUNT - i + 1) * STEP_RUN_M))
             for i in range(1, STEP_COUNT + 1)]
    return [_flat(walls, C["wall"], "house_walls"), _flat(trimesh.util.concatenate(slabs), C["roof"], "house_roof"),
            _flat(chimney, C["brick"], "chimney"), _flat(door, C["door"], "door"),
            _flat(trimesh.util.concatenate(steps), C["stone"], "steps")]


def _table() -> Mesh:
    """Table top at TABLE_SIZE_M[1] above the highest leg foot; each leg reaches into the ground."""
    (cx, cz), (lx, height, lz) = TABLE_XZ, TABLE_SIZE_M
    legs_xz = [(cx + a * (lx / 2 - 0.12), cz + b * (lz / 2 - 0.12)) for a in (-1, 1) for b in (-1, 1)]
    under = max(ground_height(x, z) for x, z in legs_xz) + height - TABLE_TOP_THICK_M
    parts = [_span_box((cx - lx / 2, under, cz - lz / 2), (cx + lx / 2, under + TABLE_TOP_THICK_M, cz + lz / 2))]
    r = TABLE_LEG_M / 2
    parts += [_span_box((x - r, ground_height(x, z) - EMBED_M, z - r), (x + r, under, z + r)) for x, z in legs_xz]
    return _flat(trimesh.util.concatenate(parts), C["wood"], "table")


def _tube(p0, p1, r0: float, r1: float, sections: int):
    """Closed tapered cylinder (a cone when r1 == 0) with smooth sides; returns (pos, faces, normals)."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    axis = (p1 - p0) / np.linalg.norm(p1 - p0)
    e1, e2 = _perpendiculars(axis)
    ang = np.linspace(0, 2 * np.pi, sections, endpoint=False)
    radial = np.cos(ang)[:, None] * e1 + np.sin(ang)[:, None] * e2
    slope = (r0 - r1) / np.linalg.norm(p1 - p0)
    side_n = (radial + slope * axis) / np.sqrt(1 + slope * slope)
    s, i = sections, np.arange(sections)
    j = (i + 1) % s
    # rings: side bottom [0, s), side top [s, 2s), bottom cap [2s, 3s), then centres / top cap
    pos = [p0 + r0 * radial, p1 + r1 * radial, p0 + r0 * radial, [p0]]
    nrm = [side_n, side_n, np.tile(-axis, (s + 1, 1))]
    faces = [np.c_[i, j, j + s], np.c_[np.full(s, 3 * s), j + 2 * s, i + 2 * s]]
    if r1 > 0:
        pos += [p1 + r1 * radial, [p1]]
        nrm.append(np.tile(axis, (s + 1, 1)))
        faces += [np.c_[i, j + s, i + s], np.c_[np.full(s, 4 * s + 1), i + 3 * s + 1, j + 3 * s + 1]]
    return np.vstack(pos), np.vstack(faces), np.vstack(nrm)


def _perpendiculars(axis) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors e1, e2 with (axis, e1, e2) right-handed and orthonormal."""
    e1 = np.cross(axis, (1, 0, 0) if abs(axis[0]) < 0.9 else (0, 0, 1))
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(axis, e1)


def _merge(tubes, color, name: str) -> Mesh:
    """One Mesh from several (pos, faces, normals) parts."""
    offs = np.cumsum([0] + [len(p) for p, _, _ in tubes])
    return Mesh(np.vstack([p for p, _, _ in tubes]), np.vstack([f + o for (_, f, _), o in zip(tubes, offs)]),
                np.vstack([n for _, _, n in tubes]), color, name=name)


def _branch(rng, p0, direction, length, radius, level, out) -> None:
    """Append a tube from p0 along direction, then TREE_CHILDREN smaller branches near its end."""
    p1 = p0 + direction * length
    out.append(_tube(p0, p1, radius, radius * BRANCH_TAPER, max(5, 4 + 2 * level)))
    if level == 0:
        return
    e1, e2 = _perpendiculars(direction)
    for k in range(TREE_CHILDREN):
        az = 2 * np.pi * k / TREE_CHILDREN + rng.uniform(-0.5, 0.5)
        tilt = np.radians(rng.uniform(*BRANCH_TILT_DEG))
        d = np.cos(tilt) * direction + np.sin(tilt) * (np.cos(az) * e1 + np.sin(az) * e2) + BRANCH_LIFT * UP
        start = p0 + direction * length * rng.uniform(*BRANCH_START)
        _branch(rng, start, d / np.linalg.norm(d), length * BRANCH_LENGTH_RATIO,
                radius * BRANCH_RADIUS_RATIO, level - 1, out)


def _trees(rng) -> list[Mesh]:
    """A bare deciduous tree with recursive branches, and a conifer of stacked cones."""
    tubes = []
    base = np.array([TREE_XZ[0], ground_height(*TREE_XZ) - EMBED_M, TREE_XZ[1]])
    _branch(rng, base, UP, TRUNK_LENGTH_M + EMBED_M, TRUNK_RADIUS_M, TREE_LEVELS, tubes)
    cx, cz = CONIFER_XZ
    g = ground_height(cx, cz)
    trunk = _tube((cx, g - EMBED_M, cz), (cx, g + 1.2, cz), 0.14, 0.1, 10)
    cones = [_tube((cx, g + 0.7 + 0.8 * k, cz), (cx, g + 2.5 + 0.75 * k, cz), 1.6 - 0.3 * k, 0.0, 20) for k in range(4)]
    return [_merge(tubes, C["bark"], "tree"), _merge([trunk], C["bark"], "conifer_trunk"),
            _merge(cones, C["needles"], "conifer")]


def _props(rng) -> list[Mesh]:
    """Fence, a 30 degree ramp, a 60 degree board, a rock and a ball."""
    xs = np.arange(FENCE_X[0], FENCE_X[1] + 1e-9, FENCE_SPACING_M)
    tops = [(x, ground_height(x, FENCE_Z)) for x in xs]
    r = FENCE_POST_M / 2
    fence = [_span_box((x - r, g - EMBED_M, FENCE_Z - r), (x + r, g + FENCE_HEIGHT_M, FENCE_Z + r)) for x, g in tops]
    for h in (0.45, 0.85):
        fence += [_beam((x0 - r, g0 + h, FENCE_Z + r + 0.015), (x1 + r, g1 + h, FENCE_Z + r + 0.015), 0.03, 0.1)
                  for (x0, g0), (x1, g1) in zip(tops, tops[1:])]
    (rx, rz), run = RAMP_XZ, 2.0
    rise = run * np.tan(np.radians(RAMP_DEG))
    g = _min_ground(rx, rz, run / 2, 0.75) - EMBED_M
    ramp = _prism([(-run / 2, 0), (run / 2, 0), (run / 2, rise)], 1.5, _move((rx, g, rz)))
    (bx, bz) = BOARD_XZ
    lift = 0.75 * np.sin(np.radians(BOARD_DEG)) + ground_height(bx, bz) - 0.1
    board = _box((1.5, 0.05, 1.5), _move((bx, lift, bz)) @ _rot((1, 0, 0), BOARD_DEG))
    rock = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    v = rock.vertices * (1 + 0.12 * np.sin(rock.vertices @ rng.normal(size=(3, 3)) * 2.5).sum(1, keepdims=True) / 3)
    v = v * (0.9, 0.55, 0.7) + (ROCK_XZ[0], _min_ground(*ROCK_XZ, 0.9, 0.7) + 0.35, ROCK_XZ[1])
    ball = trimesh.creation.icosphere(subdivisions=3, radius=0.4)
    ball_v = ball.vertices + (BALL_XZ[0], ground_height(*BALL_XZ) + 0.38, BALL_XZ[1])
    return [_flat(trimesh.util.concatenate(fence), C["wood"], "fence"), _flat(ramp, C["wood"], "ramp_30deg"),
            _flat(board, C["wood"], "board_60deg"), Mesh(v, rock.faces, None, C["rock"], name="rock"),
            Mesh(ball_v, ball.faces, ball.vertex_normals, C["ball"], name="ball")]


def demo_scene() -> Scene:
    """The built-in village: terrain, house, table, trees, fence, ramp, board, rock, ball."""
    rng = np.random.default_rng(SEED)
    meshes = [_terrain(rng), *_house(), _table(), *_trees(rng), *_props(rng)]
    return Scene(meshes, source="<demo>", unit=METRES)
