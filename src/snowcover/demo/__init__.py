"""Built-in scenes made in code: the winter-ready village of ``snowcover demo``
(village.py), the test scenes (shapes.py: a table, a tilted board, a floating roof, an
arcaded courtyard) and the coarse shapes users bring (coarse.py), from the parts in
parts.py. World y is up, units are metres, colours are linear RGBA."""

from .coarse import atrium_scene, box8, boxes_scene, carport_scene, gable_roof, gable_scene
from .parts import C, UP, _flat, _grid
from .shapes import (ARCADE_CELLS, ARCADE_SIZE_M, BOARD_CENTER, BOARD_SIZE_M, BOARD_THICK_M, COLUMN_BAY_M,
                     COLUMN_M, GALLERY_DEPTH_M, GALLERY_SLAB_M, GROUND_CELLS, GROUND_SIZE_M, ROOF_SIZE_M,
                     ROOF_THICK_M, TABLE_HALF_SIZE_M, TABLE_THICK_M, TABLE_UNDERSIDE_M, arcade_scene,
                     blocker_scene, slope_scene, table_scene)
from .village import (EMBED_M, HOUSE_GROUND_M, HOUSE_SIZE_M, HOUSE_XZ, SEED, TABLE_XZ, demo_scene,
                      ground_height)

__all__ = ["demo_scene", "table_scene", "slope_scene", "blocker_scene", "arcade_scene", "ground_height",
           "atrium_scene", "carport_scene", "gable_scene", "boxes_scene"]
