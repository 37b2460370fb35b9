"""Creases: a vertex shared by faces that meet at a sharp angle carries one snow value per
side (geometry/creases.py), so a bare slope is not lifted by its ridge and a box of eight
vertices takes its top's inclination from the top; the file's shading normals stay."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from snowcover import Engine, SnowParams, Snowfall, Timeline
from snowcover.demo.coarse import PITCH_DEG, box8, boxes_scene, gable_roof, gable_scene
from snowcover.export import snowy_meshes
from snowcover.geometry.creases import snow_split, snow_surface
from snowcover.geometry.refine import refine_mesh
from snowcover.scene import Mesh

#: The tests' map: coarser than the default, as fine as the shapes need.
PARAMS = SnowParams(map_size=512, inclination_noise=0.0, exposure_noise=0.0)
#: What _melted_gable's night lets fall, metres (20 mm/h for 4 h).
FALLEN_M = 0.08


def test_a_ridge_both_slopes_share_splits_into_a_side_for_each_slope():
    roof = gable_roof()
    split = snow_split(roof, 30.0)
    n = len(roof.positions)
    ridge = np.flatnonzero(np.isclose(roof.positions[:, 1], roof.positions[:, 1].max()))
    assert len(ridge) == 2 and len(split.positions) == n + 2  # a copy of each ridge vertex
    np.testing.assert_array_equal(split.positions[:n], roof.positions)
    np.testing.assert_array_equal(split.normals[:n], roof.normals)  # the file's shading normals stay
    np.testing.assert_array_equal(split.normals[n:], roof.normals[ridge])
    # each side's snow normal is its slope's, not the averaged straight up the file gives the ridge
    sides = split.snow_normals[np.r_[ridge, n, n + 1]]
    assert np.all(np.abs(sides[:, 2]) > 0.5) and set(np.sign(sides[:, 2]).tolist()) == {-1.0, 1.0}
    assert len(split.skirts) == 2  # one quad along the ridge
    p = split.positions[split.skirts.astype(np.int64)].astype(np.float64)
    assert np.abs(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])).max() == 0.0  # no area undisplaced


def test_the_papers_way_and_smooth_meshes_are_left_as_they_are():
    roof = gable_roof()
    assert snow_split(roof, 180.0) is roof
    ball = trimesh.creation.icosphere(subdivisions=3)
    mesh = Mesh(ball.vertices, ball.faces, ball.vertex_normals)
    assert snow_split(mesh, 30.0) is mesh  # nothing sharper than 30 degrees: nothing to split
    scene = gable_scene()
    assert snow_surface(scene, 30.0) is snow_surface(scene, 30.0)  # made once
    assert snow_surface(scene, 180.0) is scene


@pytest.mark.gl
@pytest.mark.parametrize("crease, top_share", [(30.0, (0.97, 1.01)), (180.0, (0.0, 0.85))])
def test_a_box_of_eight_vertices_holds_the_open_grounds_depth_on_its_top(crease, top_share):
    """The averaged corner normals lean 55 degrees: the paper's way (the mesh as given)
    reads its inclination from them, so its top holds less than open ground."""
    scene = boxes_scene()
    params = PARAMS.replace(crease_deg=crease)
    with Engine() as engine:
        meshes = snowy_meshes(engine, scene, params)
    ground = float(meshes[0].depth.max())
    for m, given in zip(meshes[1:], scene.meshes[1:]):
        top = m.positions[:, 1] > given.positions[:, 1].max() + 0.01  # risen above the box
        assert top.sum() >= 4
        share = float(m.depth[top].min()) / ground
        assert top_share[0] <= share <= top_share[1], (m.name, share)
        if crease < 180:  # the step from the top's snow down to its walls' none is closed
            assert m.skirts > 0
            layer = trimesh.Trimesh(m.positions, m.faces, process=False)
            layer.merge_vertices(merge_tex=True, merge_norm=True)
            assert layer.is_watertight


def _melted_gable(params):
    """The gable snowed 80 mm in 4 h from a still night, then a sunny afternoon from the south."""
    sun = {"air_c": -2.0, "shortwave_w_m2": 0.0, "sun_azimuth_deg": 180.0, "sun_elevation_deg": 35.0}
    timeline = Timeline.from_dict({
        "duration_h": 12.0, "cover_h": 1.0, "step_h": 1.0,
        "snowfall": {"keys": [{"t_h": 0.0, "rate_m_per_h": 0.02}, {"t_h": 4.0, "rate_m_per_h": 0.02},
                              {"t_h": 4.01, "rate_m_per_h": 0.0}]},
        "weather": {"keys": [{"t_h": 0.0, **sun}, {"t_h": 4.0, **sun},
                             {"t_h": 4.01, **sun, "air_c": 1.2, "shortwave_w_m2": 800.0}]},
        "melt": {}})
    scene = gable_scene()
    with Engine() as engine:
        fall = Snowfall(scene, timeline, params)
        fall.run(engine, timeline.duration_h)
        meshes = snowy_meshes(engine, scene, params, instant=fall.instant())
    return next(m for m in meshes if m.name == "roof")


@pytest.mark.gl
def test_after_a_sunny_melt_the_bare_south_slope_is_not_lifted_by_the_ridge():
    roof = _melted_gable(PARAMS)
    z = roof.positions[:, 2]
    south, north = z > 0.05, z < -0.05
    ridge = np.abs(z) <= 0.05
    assert roof.depth[south].max() <= 0.003  # at most 3 mm on the bare slope, ridge copies included
    slope = FALLEN_M * np.cos(np.radians(PITCH_DEG))  # what the 35 degree north slope holds
    assert roof.depth[north].min() >= 0.9 * slope  # it keeps it, to the ridge
    assert roof.depth[ridge].max() >= 0.9 * slope and roof.depth[ridge].min() <= 0.003  # one of each
    paper = _melted_gable(PARAMS.replace(crease_deg=180.0))  # as given: one value at the ridge
    assert paper.depth[np.abs(paper.positions[:, 2]) <= 0.05].max() < 0.9 * slope


def test_refining_keeps_the_sides_apart_and_finds_the_steps_again():
    split = snow_split(gable_roof(), 30.0)
    fine = refine_mesh(split, 1.0)
    assert fine.snow_normals is not None and len(fine.faces) > 4 * len(split.faces)
    ridge = np.isclose(fine.positions[:, 1], fine.positions[:, 1].max())
    # every ridge position holds two vertices, one per slope, their snow normals the slopes'
    _, count = np.unique(fine.weld_group[ridge], return_counts=True)
    assert np.all(count == 2)
    assert np.all(np.abs(fine.snow_normals[ridge][:, 2]) > 0.5)
    ridge_edges = int(ridge.sum()) // 2 - 1
    assert len(fine.skirts) == 2 * ridge_edges


def test_a_box_as_exporters_write_it_is_split_at_all_twelve_edges():
    box = box8((0.0, 0.5, 0.0), (1.0, 1.0, 1.0))
    assert len(box.positions) == 8
    split = snow_split(box, 30.0)
    assert len(split.positions) == 24  # three sides at each corner
    up = split.snow_normals[:, 1] > 0.99
    assert up.sum() == 4 and np.all(split.positions[up][:, 1] == 1.0)  # the top's own four
    assert len(split.skirts) == 12 * 2 + 8  # a quad per edge, a triangle capping each corner
