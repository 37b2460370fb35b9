"""The coarse shapes users bring, made in code (world y up, metres): a courtyard whose floor
is a few big triangles under arcaded galleries, a carport over a two-triangle ground, a
low-poly gable house whose ridge both slopes share, and boxes of eight vertices with the
averaged corner normals exporters write. Each takes the snow's shelter lines across big
faces, where a value made per vertex and interpolated puts snow metres under a roof."""

from __future__ import annotations

import numpy as np
import trimesh

from ..scene import METRES, Mesh, Scene
from .parts import C, UP, _flat, _span_box

#: atrium_scene: a courtyard ATRIUM_X_M x ATRIUM_Z_M whose floor is ATRIUM_FLOOR_X x
#: ATRIUM_FLOOR_Z vertices (big triangles, their lines not on the galleries' edges); galleries
#: GALLERY_M deep on every side, their ceilings GALLERY_HEIGHT_M up under a slab SLAB_M thick
#: and a storey STOREY_M tall, on columns COLUMN_M square every BAY_M.
ATRIUM_X_M, ATRIUM_Z_M = 24.0, 16.0
ATRIUM_FLOOR_X = (-12.0, -3.0, 5.0, 12.0)
ATRIUM_FLOOR_Z = (-8.0, 1.0, 8.0)
GALLERY_M, GALLERY_HEIGHT_M, SLAB_M, STOREY_M, COLUMN_M, BAY_M = 4.0, 4.0, 0.3, 4.0, 0.4, 4.0
#: A ground GROUND_M square of two triangles (carport, gable, boxes).
GROUND_M = 20.0
#: carport_scene: a roof CARPORT_X_M x CARPORT_Z_M, CARPORT_SLAB_M thick, its underside
#: CARPORT_HEIGHT_M up on four posts POST_M square.
CARPORT_X_M, CARPORT_Z_M, CARPORT_SLAB_M, CARPORT_HEIGHT_M, POST_M = 3.0, 6.0, 0.1, 2.4, 0.12
#: porch_scene: a house PORCH_HOUSE_M (x, y, z) on the GROUND_M ground, its front at z = 0, and a
#: porch roof PORCH_X_M wide reaching PORCH_Z_M out from it, its underside PORCH_HEIGHT_M up,
#: CARPORT_SLAB_M thick, on two posts POST_M square at its outer corners.
PORCH_HOUSE_M, PORCH_X_M, PORCH_Z_M, PORCH_HEIGHT_M = (10.0, 5.0, 6.0), 6.0, 3.0, 2.6
#: gable_scene: walls HOUSE_X_M x HOUSE_Z_M, WALL_M tall; a roof of one mesh (six vertices,
#: the ridge along x shared by both slopes) pitched PITCH_DEG, its eaves EAVE_M past the walls.
HOUSE_X_M, HOUSE_Z_M, WALL_M, PITCH_DEG, EAVE_M = 8.0, 6.0, 3.0, 35.0, 0.5
#: boxes_scene: (centre x, centre z, size x, size y, size z) of each box, metres.
BOXES = ((-5.0, -4.0, 1.0, 1.0, 1.0), (3.0, -3.0, 2.0, 0.6, 1.2), (0.0, 4.0, 3.0, 1.5, 2.0))


def _two_triangles(size: float, name: str = "ground") -> Mesh:
    """A flat ground ``size`` square at y = 0, centred on the origin: two triangles."""
    s = size / 2.0
    pos = np.array([[-s, 0.0, -s], [s, 0.0, -s], [s, 0.0, s], [-s, 0.0, s]])
    return Mesh(pos, [[0, 2, 1], [0, 3, 2]], np.tile(UP, (4, 1)), C["grass"], name=name)


def atrium_scene() -> Scene:
    """A courtyard ATRIUM_X_M x ATRIUM_Z_M (x in [-12, 12], z in [-8, 8]) walled round, under
    galleries on all four sides: the open middle is x in [-8, 8], z in [-4, 4]. Its floor is one mesh
    of ATRIUM_FLOOR_X x ATRIUM_FLOOR_Z vertices (12 triangles, normals +y) whose edges cross
    the galleries' edges, as an atrium modelled for a game is."""
    x, z = np.meshgrid(ATRIUM_FLOOR_X, ATRIUM_FLOOR_Z, indexing="ij")
    pos = np.stack([x, np.zeros_like(x), z], axis=-1).reshape(-1, 3)
    nz = len(ATRIUM_FLOOR_Z)
    v00 = np.array([i * nz + j for i in range(len(ATRIUM_FLOOR_X) - 1) for j in range(nz - 1)])
    faces = np.vstack([np.c_[v00, v00 + nz + 1, v00 + nz], np.c_[v00, v00 + 1, v00 + nz + 1]])
    floor = Mesh(pos, faces, np.tile(UP, (len(pos), 1)), C["stone"], name="floor")
    ex, ez, top = ATRIUM_X_M / 2, ATRIUM_Z_M / 2, GALLERY_HEIGHT_M + SLAB_M + STOREY_M
    ix, iz = ex - GALLERY_M, ez - GALLERY_M  # the open middle's half sizes
    parts = [_span_box((-ex, GALLERY_HEIGHT_M, -ez), (ex, top, -iz)),   # north and south wings
             _span_box((-ex, GALLERY_HEIGHT_M, iz), (ex, top, ez)),
             _span_box((-ex, GALLERY_HEIGHT_M, -iz), (-ix, top, iz)),   # west and east wings
             _span_box((ix, GALLERY_HEIGHT_M, -iz), (ex, top, iz)),
             _span_box((-ex - SLAB_M, 0.0, -ez - SLAB_M), (ex + SLAB_M, top, -ez)),  # the outer walls
             _span_box((-ex - SLAB_M, 0.0, ez), (ex + SLAB_M, top, ez + SLAB_M)),
             _span_box((-ex - SLAB_M, 0.0, -ez), (-ex, top, ez)),
             _span_box((ex, 0.0, -ez), (ex + SLAB_M, top, ez))]
    h = COLUMN_M / 2
    for cx in np.arange(-ix, ix + 1e-9, BAY_M):
        for cz in (-iz, iz):
            parts.append(_span_box((cx - h, 0.0, cz - h), (cx + h, GALLERY_HEIGHT_M, cz + h)))
    for cz in np.arange(-iz + BAY_M, iz - 1e-9, BAY_M):
        for cx in (-ix, ix):
            parts.append(_span_box((cx - h, 0.0, cz - h), (cx + h, GALLERY_HEIGHT_M, cz + h)))
    galleries = _flat(trimesh.util.concatenate(parts), C["wall"], "galleries")
    return Scene([floor, galleries], source="<atrium>", unit=METRES)


def carport_scene() -> Scene:
    """A carport roof CARPORT_X_M x CARPORT_Z_M (x in [-1.5, 1.5], z in [-3, 3]) with its
    underside CARPORT_HEIGHT_M up, on four posts, over a GROUND_M ground of two triangles."""
    hx, hz, y = CARPORT_X_M / 2, CARPORT_Z_M / 2, CARPORT_HEIGHT_M
    parts = [_span_box((-hx, y, -hz), (hx, y + CARPORT_SLAB_M, hz))]
    for px in (-hx + POST_M / 2, hx - POST_M / 2):
        for pz in (-hz + POST_M / 2, hz - POST_M / 2):
            parts.append(_span_box((px - POST_M / 2, 0.0, pz - POST_M / 2), (px + POST_M / 2, y, pz + POST_M / 2)))
    return Scene([_two_triangles(GROUND_M), _flat(trimesh.util.concatenate(parts), C["wood"], "carport")],
                 source="<carport>", unit=METRES)


def porch_scene() -> Scene:
    """A house (x in [-5, 5], z in [-6, 0]) whose front has a porch: a roof PORCH_X_M x PORCH_Z_M
    (x in [-3, 3], z in [0, 3]) PORCH_HEIGHT_M up on two posts, over a GROUND_M ground of two
    triangles. Under the roof the ground is sheltered; past its eave it is open."""
    hx, (sx, sy, sz) = PORCH_X_M / 2, PORCH_HOUSE_M
    y = PORCH_HEIGHT_M
    house = _span_box((-sx / 2, 0.0, -sz), (sx / 2, sy, 0.0))
    parts = [_span_box((-hx, y, 0.0), (hx, y + CARPORT_SLAB_M, PORCH_Z_M))]
    for px in (-hx + POST_M / 2, hx - POST_M / 2):
        pz = PORCH_Z_M - POST_M / 2
        parts.append(_span_box((px - POST_M / 2, 0.0, pz - POST_M / 2), (px + POST_M / 2, y, pz + POST_M / 2)))
    return Scene([_two_triangles(GROUND_M), _flat(house, C["wall"], "house"),
                  _flat(trimesh.util.concatenate(parts), C["wood"], "porch")], source="<porch>", unit=METRES)


def gable_roof() -> Mesh:
    """The gable's roof as exporters write it: one open mesh of six vertices, the ridge (along
    x, at z = 0) shared by the north (-z) and south (+z) slopes, smooth normals averaged at
    the ridge (straight up there)."""
    hx, hz = HOUSE_X_M / 2 + EAVE_M, HOUSE_Z_M / 2 + EAVE_M
    ridge = WALL_M + hz * np.tan(np.radians(PITCH_DEG))
    pos = np.array([[-hx, ridge, 0.0], [hx, ridge, 0.0],            # 0, 1: the ridge
                    [-hx, WALL_M, -hz], [hx, WALL_M, -hz],            # 2, 3: the north eave
                    [-hx, WALL_M, hz], [hx, WALL_M, hz]])             # 4, 5: the south eave
    faces = [[0, 1, 3], [0, 3, 2], [0, 4, 5], [0, 5, 1]]              # wound up
    return Mesh(pos, faces, colors=C["roof"], name="roof")


def gable_scene() -> Scene:
    """A house HOUSE_X_M x HOUSE_Z_M with walls WALL_M tall and the gable_roof over them, on a
    GROUND_M ground of two triangles: the south slope faces +z, the north slope -z."""
    walls = _span_box((-HOUSE_X_M / 2, 0.0, -HOUSE_Z_M / 2), (HOUSE_X_M / 2, WALL_M, HOUSE_Z_M / 2))
    return Scene([_two_triangles(GROUND_M), _flat(walls, C["wall"], "walls"), gable_roof()], source="<gable>",
                 unit=METRES)


def box8(centre, size, name: str = "box") -> Mesh:
    """A box of eight shared vertices and twelve triangles whose normals are the averages of
    its corners' faces (as many exporters write a box), standing on y = 0 at ``centre``
    (x, z), ``size`` (x, y, z) metres."""
    tm = trimesh.creation.box(extents=size)
    tm.apply_translation([centre[0], size[1] / 2.0, centre[1]])
    return Mesh(tm.vertices, tm.faces, colors=C["wood"], name=name)  # normals: averaged (vertex_normals)


def boxes_scene() -> Scene:
    """BOXES as box8 meshes on a GROUND_M ground of two triangles."""
    boxes = [box8((x, z), (sx, sy, sz), f"box{k}") for k, (x, z, sx, sy, sz) in enumerate(BOXES)]
    return Scene([_two_triangles(GROUND_M), *boxes], source="<boxes>", unit=METRES)
