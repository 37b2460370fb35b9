"""Splats of known scenes for the splat tests: flat Gaussians sampled on a porch, an arcade
and a tree (splat/make.py), with faint floaters in the air, and their truth by rays
against the meshes they were sampled from."""

from __future__ import annotations

import numpy as np
import trimesh

from snowcover.demo.coarse import porch_scene
from snowcover.demo.parts import C, _flat
from snowcover.demo.shapes import arcade_scene
from snowcover.scene import METRES, Mesh, Scene

#: Sample spacing of the test splats, metres; share of floaters added.
SPACING_M, FLOATERS = 0.12, 0.03
#: A Gaussian is up-facing when its thin axis is within this of up (degrees).
UP_FACING_DEG = 30.0
#: Rays a Gaussian's truth is measured with; open at >= OPEN, sheltered at <= SHELTERED.
TRUTH_RAYS, OPEN, SHELTERED = 64, 0.99, 0.01


def tree_scene() -> Scene:
    """A 12 m ground of two triangles and a tree: a trunk 0.3 m square, 2 m tall, under a
    round crown 1.6 m in radius centred 3.2 m up (an icosphere)."""
    ground = trimesh.Trimesh([[-6, 0, -6], [6, 0, -6], [6, 0, 6], [-6, 0, 6]], [[0, 2, 1], [0, 3, 2]])
    trunk = trimesh.creation.box(extents=(0.3, 2.2, 0.3))
    trunk.apply_translation([0, 1.1, 0])
    crown = trimesh.creation.icosphere(subdivisions=3, radius=1.6)
    crown.apply_translation([0, 3.2, 0])
    return Scene([Mesh(ground.vertices, ground.faces, np.tile([0, 1, 0], (4, 1)), C["grass"], name="ground"),
                  _flat(trunk, C["wood"], "trunk"), _flat(crown, C["grass"], "crown")], source="<tree>",
                 unit=METRES)


SCENES = {"porch": porch_scene, "arcade": lambda: arcade_scene(4.0, 0.0), "tree": tree_scene}


def truth(scene, splat, floater, params):
    """(up-facing, open, sheltered) (n,) bool of the splat's Gaussians: up-facing surface
    Gaussians (not floaters) and, by rays to the sky against ``scene``'s meshes, those
    fully open and fully sheltered."""
    from snowcover.snow.truth import reference_exposure

    g = splat.gaussians
    up = -np.asarray(params.direction)
    normals = g.up_normals(up)
    facing = (normals @ up >= np.cos(np.radians(UP_FACING_DEG))) & ~floater
    exposure = np.full(len(g), np.nan)
    exposure[facing] = reference_exposure(scene, g.means[facing], normals[facing], params.direction,
                                          params.fall_spread_deg, TRUTH_RAYS)
    return facing, facing & (exposure >= OPEN), facing & (exposure <= SHELTERED)


def write_in_axes(splat, path, to_file) -> None:
    """``splat`` (its Gaussians in snowcover's world) written as a 3DGS PLY in other axes
    (``to_file``: (3, 3) world -> file): a z-up file with Z_UP_TO_Y_UP.T."""
    from plyfile import PlyData, PlyElement

    from snowcover.splat.axes import ply_properties
    from snowcover.splat.axes import file_encoding

    props = ply_properties(*file_encoding(splat.gaussians, to_file))
    PlyData([PlyElement.describe(props, "vertex")]).write(str(path))
