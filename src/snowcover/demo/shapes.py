"""Test scenes made in code: a table over flat ground, a tilted board, a floating roof, an
arcaded courtyard (world y up, metres)."""

from __future__ import annotations

import numpy as np
import trimesh

from ..scene import METRES, Mesh, Scene
from .parts import C, UP, _box, _flat, _grid, _move, _rot, _span_box

TABLE_HALF_SIZE_M = 1.0             #: table_scene: top is 2 x 2 m ...
TABLE_THICK_M = 0.1                 #: ... 0.1 m thick ...
TABLE_UNDERSIDE_M = 1.0             #: ... underside at y = 1.0, top at y = 1.1
GROUND_SIZE_M, GROUND_CELLS = 10.0, 10  #: test ground: 10 x 10 m at y = 0, 1 m quads
BOARD_SIZE_M, BOARD_THICK_M = 3.0, 0.05  #: slope_scene board: 3 x 3 m, 0.05 m thick ...
BOARD_CENTER = (0.0, 2.0, 0.0)      #: ... centred here, tilted about the x axis


def _test_ground() -> Mesh:
    """GROUND_SIZE_M square at y = 0 in GROUND_CELLS^2 quads, normals straight up."""
    pos, faces = _grid(GROUND_SIZE_M, GROUND_CELLS, lambda x, z: np.zeros_like(x))
    return Mesh(pos, faces, np.tile(UP, (len(pos), 1)), C["grass"], name="ground")


def table_scene() -> Scene:
    """Flat ground plus a floating table top, for tests.

    Ground: 10 x 10 m (GROUND_SIZE_M) at y = 0, 1 m quads (GROUND_CELLS = 10), normals +y.
    Table top: closed box 2 x 2 m (TABLE_HALF_SIZE_M = 1.0, so x and z in [-1, 1]),
    TABLE_THICK_M = 0.1 thick, underside at y = TABLE_UNDERSIDE_M = 1.0, top at y = 1.1,
    centred on the origin; no legs, so the ground under it is a clean shadow.
    """
    s = TABLE_HALF_SIZE_M
    top = _span_box((-s, TABLE_UNDERSIDE_M, -s), (s, TABLE_UNDERSIDE_M + TABLE_THICK_M, s))
    return Scene([_test_ground(), _flat(top, C["wood"], "table_top")], source="<table>", unit=METRES)


def slope_scene(angle_deg: float) -> Scene:
    """Flat ground plus one tilted board, for tests.

    Ground: as in :func:`table_scene` (10 x 10 m at y = 0, 1 m quads, normals +y).
    Board: closed box BOARD_SIZE_M = 3.0 m square, BOARD_THICK_M = 0.05 m thick, centred at
    BOARD_CENTER = (0, 2, 0), rotated by angle_deg about the +x axis (right-handed), so
    its upper face normal is (0, cos(angle), sin(angle)).
    """
    m = _move(BOARD_CENTER) @ _rot((1, 0, 0), angle_deg)
    board = _box((BOARD_SIZE_M, BOARD_THICK_M, BOARD_SIZE_M), m)
    return Scene([_test_ground(), _flat(board, C["wood"], "board")], source=f"<slope {angle_deg:g}>",
                 unit=METRES)


#: Blocker scenes (``blocker_scene``): a roof ROOF_SIZE_M square and ROOF_THICK_M thick.
ROOF_SIZE_M, ROOF_THICK_M = 3.0, 0.1


def blocker_scene(height_m: float) -> Scene:
    """Flat ground plus one floating roof, for measuring rims against their blocker.

    Ground: as in :func:`table_scene`, split into 0.1 m cells. Roof: closed box
    ROOF_SIZE_M square, ROOF_THICK_M thick, its underside ``height_m`` above the ground,
    centred on the origin."""
    from ..geometry.refine import subdivide

    s = ROOF_SIZE_M / 2.0
    roof = _span_box((-s, height_m, -s), (s, height_m + ROOF_THICK_M, s))
    ground = subdivide(Scene([_test_ground()]), 0.1).meshes[0]
    return Scene([ground, _flat(roof, C["wood"], "roof")], source=f"<blocker {height_m:g} m>", unit=METRES)



#: arcade_scene: a courtyard floor ARCADE_SIZE_M square in ARCADE_CELLS² quads; a gallery
#: GALLERY_DEPTH_M deep, its slab (and back wall) GALLERY_SLAB_M thick, on columns COLUMN_M
#: square every COLUMN_BAY_M.
ARCADE_SIZE_M, ARCADE_CELLS, GALLERY_DEPTH_M, GALLERY_SLAB_M, COLUMN_M, COLUMN_BAY_M = 16.0, 64, 4.0, 0.3, 0.4, 4.0


def arcade_scene(height_m: float = 4.0, storey_m: float = 4.0) -> Scene:
    """A courtyard with one gallery, for measuring shelter seen from inside it.

    Floor: ARCADE_SIZE_M square at y = 0 (x, z in [-8, 8]), normals +y. Gallery along its
    -z edge (z in [-8, -4]): a ceiling ``height_m`` up under a slab and a building
    ``storey_m`` tall (0: the bare slab), a back wall at z = -8, columns along z = -4."""
    e = ARCADE_SIZE_M / 2.0
    pos, faces = _grid(ARCADE_SIZE_M, ARCADE_CELLS, lambda x, z: np.zeros_like(x))
    floor = Mesh(pos, faces, np.tile(UP, (len(pos), 1)), C["stone"], name="floor")
    front, top = -e + GALLERY_DEPTH_M, height_m + GALLERY_SLAB_M + storey_m
    parts = [_span_box((-e, height_m, -e), (e, top, front)), _span_box((-e, 0.0, -e - GALLERY_SLAB_M), (e, top, -e))]
    parts += [_span_box((x - COLUMN_M / 2, 0.0, front - COLUMN_M), (x + COLUMN_M / 2, height_m, front))
              for x in np.arange(-e + COLUMN_BAY_M / 2, e, COLUMN_BAY_M)]
    gallery = _flat(trimesh.util.concatenate(parts), C["wall"], "gallery")
    return Scene([floor, gallery], source=f"<arcade {height_m:g} m, storey {storey_m:g} m>", unit=METRES)
