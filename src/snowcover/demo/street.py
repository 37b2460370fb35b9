"""A street to drive down: a road between sidewalks and two rows of buildings, a canopy over
part of the road (a carport a car drives past), a bridge across it, a parked car and one
that moves. World y up, metres; the road runs along +x. Each mesh has the SemanticKITTI
class a drive's labels give it (``STREET_LABELS``), so a recorded drive of it
(drive/record.py) has labels to keep. No GL here.
"""

from __future__ import annotations

import numpy as np
import trimesh

from ..scene import METRES, Mesh, Scene
from .parts import C, _flat, _span_box

#: The road: x in [STREET_START_M, STREET_END_M], z in [-ROAD_HALF_M, ROAD_HALF_M], y = 0.
STREET_START_M, STREET_END_M, ROAD_HALF_M = -30.0, 140.0, 6.0
#: Sidewalks to z = ±SIDEWALK_OUT_M, CURB_M high; the buildings beyond, to ±BLOCK_OUT_M,
#: BUILDING_M tall.
SIDEWALK_OUT_M, CURB_M, BLOCK_OUT_M, BUILDING_M = 10.0, 0.12, 18.0, 9.0
#: The canopy over the road: x in CANOPY_X_M, z in CANOPY_Z_M, its underside CANOPY_M up,
#: SLAB_M thick, on four posts POST_M square.
CANOPY_X_M, CANOPY_Z_M, CANOPY_M, SLAB_M, POST_M = (30.0, 38.0), (-6.0, 1.0), 3.0, 0.15, 0.25
#: The bridge's deck across the whole street: x in BRIDGE_X_M, its underside BRIDGE_M up,
#: DECK_M thick, from building to building.
BRIDGE_X_M, BRIDGE_M, DECK_M = (66.0, 74.0), 5.0, 0.8
#: A car: length, height, width (x, y, z), metres; the parked one's centre (x, z).
CAR_M, PARKED_AT_M = (4.2, 1.5, 1.8), (50.0, -4.5)
#: The moving car: its centre's z, its x at t = 0 and its speed along x (m/s).
MOVING_Z_M, MOVING_X0_M, MOVING_SPEED_M_S = -2.5, 110.0, -12.0

#: SemanticKITTI classes by mesh name (lidar/labels.CLASSES).
STREET_LABELS = {"road": 40, "sidewalk": 48, "buildings": 50, "canopy": 52, "bridge": 52, "parked_car": 10,
                 "moving_car": 252}
#: Instance ids by mesh name (0: none), the upper 16 bits of a .label entry.
STREET_INSTANCES = {"parked_car": 1, "moving_car": 2}
#: Linear RGBA colours.
ASPHALT, CONCRETE, PAINT = (np.array(v + (1.0,), np.float32) for v in
                            ((0.05, 0.05, 0.055), (0.35, 0.34, 0.32), (0.30, 0.03, 0.03)))


def _slab(lo, hi, color, name) -> Mesh:
    return _flat(_span_box(lo, hi), color, name)


def _car(centre_xz, name: str) -> Mesh:
    x, z = centre_xz
    (lx, ly, lz) = CAR_M
    body = _span_box((x - lx / 2, 0.3, z - lz / 2), (x + lx / 2, ly * 0.65, z + lz / 2))
    cabin = _span_box((x - lx / 4, ly * 0.65, z - lz / 2 + 0.1), (x + lx / 5, ly, z + lz / 2 - 0.1))
    return _flat(trimesh.util.concatenate([body, cabin]), PAINT, name)


def moving_car(t_s: float) -> Mesh:
    """The moving car at ``t_s`` seconds."""
    return _car((MOVING_X0_M + MOVING_SPEED_M_S * t_s, MOVING_Z_M), "moving_car")


def street_scene(t_s: float | None = 0.0) -> Scene:
    """The street with the moving car where it is at ``t_s`` seconds (None: without it)."""
    x0, x1 = STREET_START_M, STREET_END_M
    road = Mesh(np.array([[x0, 0.0, -ROAD_HALF_M], [x1, 0.0, -ROAD_HALF_M], [x1, 0.0, ROAD_HALF_M],
                          [x0, 0.0, ROAD_HALF_M]]), [[0, 2, 1], [0, 3, 2]], colors=ASPHALT, name="road")
    walk = trimesh.util.concatenate([_span_box((x0, 0.0, -SIDEWALK_OUT_M), (x1, CURB_M, -ROAD_HALF_M)),
                                     _span_box((x0, 0.0, ROAD_HALF_M), (x1, CURB_M, SIDEWALK_OUT_M))])
    blocks = trimesh.util.concatenate([_span_box((x0, 0.0, -BLOCK_OUT_M), (x1, BUILDING_M, -SIDEWALK_OUT_M)),
                                       _span_box((x0, 0.0, SIDEWALK_OUT_M), (x1, BUILDING_M, BLOCK_OUT_M))])
    (cx0, cx1), (cz0, cz1) = CANOPY_X_M, CANOPY_Z_M
    canopy = [_span_box((cx0, CANOPY_M, cz0), (cx1, CANOPY_M + SLAB_M, cz1))]
    for px in (cx0, cx1 - POST_M):
        for pz in (cz0, cz1 - POST_M):
            canopy.append(_span_box((px, 0.0, pz), (px + POST_M, CANOPY_M, pz + POST_M)))
    bx0, bx1 = BRIDGE_X_M
    meshes = [road, _flat(walk, CONCRETE, "sidewalk"), _flat(blocks, C["wall"], "buildings"),
              _flat(trimesh.util.concatenate(canopy), C["stone"], "canopy"),
              _slab((bx0, BRIDGE_M, -SIDEWALK_OUT_M), (bx1, BRIDGE_M + DECK_M, SIDEWALK_OUT_M), C["stone"], "bridge"),
              _car(PARKED_AT_M, "parked_car")]
    if t_s is not None:
        meshes.append(moving_car(t_s))
    return Scene(meshes, source="<street>", unit=METRES)


def under_shelter(x: np.ndarray, z: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """(n,) bool: world (x, z) under the canopy or the bridge, ``margin`` metres inside their edges."""
    (cx0, cx1), (cz0, cz1), (bx0, bx1) = CANOPY_X_M, CANOPY_Z_M, BRIDGE_X_M
    canopy = (x > cx0 + margin) & (x < cx1 - margin) & (z > cz0 + margin) & (z < cz1 - margin)
    return canopy | ((x > bx0 + margin) & (x < bx1 - margin))


def open_road(x: np.ndarray, z: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """(n,) bool: world (x, z) on the road, ``margin`` metres from any shelter, car or the road's edge."""
    road = (np.abs(z) < ROAD_HALF_M - margin) & (x > STREET_START_M + margin) & (x < STREET_END_M - margin)
    px, pz = PARKED_AT_M
    car = (np.abs(x - px) < CAR_M[0] / 2 + margin + CAR_M[1]) & (np.abs(z - pz) < CAR_M[2] / 2 + margin + CAR_M[1])
    return road & ~under_shelter(x, z, -margin) & ~car
