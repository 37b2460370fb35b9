"""The adaptive snow surface (snow/adapt.py): faces split where the snow changes across
them, so every product made per vertex follows the shelter on coarse meshes."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from snowcover import Engine, SnowParams, Snowfall
from snowcover.demo.coarse import atrium_scene, carport_scene, gable_scene
from snowcover.export import snowy_meshes
from snowcover.geometry.bisect import edge_lengths
from snowcover.snow import adapt
from snowcover.snow.truth import reference_exposure

pytestmark = pytest.mark.gl

#: Floor points of the courtyard judged against rays, every FLOOR_STEP_M metres.
FLOOR_STEP_M = 0.25
#: Sheltered: no ray of the fall cone gets through; open: all of them do.
SHELTERED, OPEN = 0.05, 0.95


def _floor_points(mesh):
    lo, hi = mesh.bounds
    x, z = np.meshgrid(np.arange(lo[0] + 0.125, hi[0], FLOOR_STEP_M), np.arange(lo[2] + 0.125, hi[2], FLOOR_STEP_M),
                       indexing="ij")
    return np.stack([x.ravel(), np.full(x.size, lo[1]), z.ravel()], axis=1)


def _snow_where_rays_fall(mesh, points):
    """The exported per-vertex snow where vertical rays meet ``mesh`` (a SnowyMesh) above
    ``points``, interpolated on its triangles."""
    from trimesh.ray.ray_pyembree import RayMeshIntersector

    tm = trimesh.Trimesh(mesh.positions, mesh.faces, process=False)
    tri, ray, loc = RayMeshIntersector(tm).intersects_id(points + [0.0, 50.0, 0.0], np.tile([0.0, -1.0, 0.0], (len(points), 1)),
                                                        multiple_hits=False, return_locations=True)
    bary = trimesh.triangles.points_to_barycentric(tm.triangles[tri], loc)
    out = np.full(len(points), np.nan)
    out[ray] = np.einsum("ij,ij->i", bary, mesh.snow.astype(np.float64)[mesh.faces[tri]])
    return out


@pytest.mark.parametrize("surface", ["adaptive", "given"])
def test_the_export_under_a_gallery_follows_the_shelter_not_the_floors_twelve_triangles(surface):
    pytest.importorskip("embreex")
    scene = atrium_scene()
    params = SnowParams(surface=surface)
    points = _floor_points(scene.meshes[0])
    truth = reference_exposure(scene, points, np.tile([0.0, 1.0, 0.0], (len(points), 1)), params.direction,
                               params.fall_spread_deg, 32)
    with Engine() as engine:
        floor = snowy_meshes(engine, scene, params)[0]
    snowy = _snow_where_rays_fall(floor, points) > 0.5
    sheltered, open_ = snowy[truth <= SHELTERED].mean(), snowy[truth >= OPEN].mean()
    if surface == "adaptive":
        assert sheltered <= 0.03 and open_ >= 0.97
        assert len(floor.faces) <= 100 * len(scene.meshes[0].faces)
    else:  # the mesh as given smears the open snow metres under the galleries
        assert sheltered > 0.3


def test_a_sweep_from_the_courtyard_labels_snow_where_the_sky_falls():
    pytest.importorskip("embreex")
    from snowcover.lidar import SENSORS, Target, sensor_pose, sweep

    scene = atrium_scene()
    params = SnowParams()
    with Engine() as engine:
        meshes = snowy_meshes(engine, scene, params)
    s = sweep(Target(meshes), SENSORS["vlp16"], sensor_pose((0.0, 1.8, 0.0)), seed=0)
    on = s.mesh == 0
    xz = s.points[on][:, [0, 2]]
    at = np.c_[xz[:, 0], np.zeros(len(xz)), xz[:, 1]]
    truth = reference_exposure(scene, at, np.tile([0.0, 1.0, 0.0], (len(at), 1)), params.direction,
                               params.fall_spread_deg, 32)
    snow = s.label[on] == 111
    assert (truth <= SHELTERED).sum() > 200 and (truth >= OPEN).sum() > 200
    assert snow[truth <= SHELTERED].mean() <= 0.03 and snow[truth >= OPEN].mean() >= 0.97


def test_the_refined_surface_is_conforming_keeps_the_files_vertices_and_splits_only_where_snow_lies():
    scene = gable_scene()  # a ground of two triangles round a house whose walls hold no snow
    with Engine() as engine:
        params = SnowParams()
        surface = engine.snow_surface(scene, params)
        report = engine.refinement
        split = engine.snow_surface(scene, params.replace(surface="given"))
    for given, made in zip(split.meshes, surface.meshes):
        n = len(given.positions)
        np.testing.assert_array_equal(made.positions[:n], given.positions)
        np.testing.assert_array_equal(made.normals[:n], given.normals)
        # conforming: each edge (by position) has at most two faces, and the open border is
        # as long as it was (no T-junction opens a crack)
        f = made.weld_group[made.faces.astype(np.int64)]
        edges = np.sort(np.stack([f, np.roll(f, -1, axis=1)], -1).reshape(-1, 2), axis=1)
        _, count = np.unique(edges, axis=0, return_counts=True)
        assert count.max() <= 2
        assert _border_length(made) == pytest.approx(_border_length(given), rel=1e-6)
    ground, walls = surface.meshes[0], surface.meshes[1]
    assert len(ground.faces) > 50 * len(split.meshes[0].faces)  # the house's shelter line crosses it
    assert len(walls.faces) == len(split.meshes[1].faces)  # vertical: no snow to follow
    longest = edge_lengths(ground.positions, ground.faces.astype(np.int64)).max(axis=1)
    assert longest.min() > report.floor / 2  # a face is split only while longer than the floor
    assert report.before[0] == 2 and report.after[0] == len(ground.faces)
    assert "triangles added where the snow changes across a face" in report.summary()


def test_the_surface_is_made_once_per_map_and_not_for_what_it_does_not_read():
    scene = carport_scene()
    with Engine() as engine:
        params = SnowParams(map_size=512)
        first = engine.snow_surface(scene, params)
        assert engine.snow_surface(scene, params.replace(seed=7, exposure_noise=0.1)) is first
        snowy_meshes(engine, scene, params)
        assert engine.cache.made["surface"] == 1
        assert engine.snow_surface(scene, params.replace(ring_radius=0.5)) is not first  # the rim's width
        assert engine.snow_surface(scene, params.replace(surface="given")) is not first
        assert engine.cache.made["surface"] == 2
        # how the ring is fetched (packed four at a time) is not what it samples
        fixed = engine.snow_surface(scene, params.replace(rim="fixed"))
        assert engine.snow_surface(scene, params.replace(rim="fixed", packed_ring=True)) is fixed
        assert engine.cache.made["surface"] == 3


def test_a_cap_on_the_triangles_stops_it_and_says_so(monkeypatch):
    monkeypatch.setattr(adapt, "MAX_ADAPTED_TRIANGLES", 300)
    scene = atrium_scene()
    with Engine() as engine:
        surface = engine.snow_surface(scene, SnowParams())
        report = engine.refinement
    assert report.capped and scene.triangle_count < surface.triangle_count <= 300
    assert "stopped at 300 triangles" in report.summary()


def test_a_snowfall_keeps_its_state_on_a_surface_refined_where_its_moving_box_stood(tmp_path):
    """Refined against the maps of its start and of each key of the move (conftest's street
    on a ground of two triangles: the box in the open until 1 h, under the roof from 1.1 h);
    saved and loaded, the same surface."""
    from helpers import make_timeline
    from snowcover import Mesh, Scene
    from snowcover.snowfall.surface import shape_times

    ground = Mesh([[-6, 0, -3], [6, 0, -3], [6, 0, 3], [-6, 0, 3]], [[0, 2, 1], [0, 3, 2]], name="ground")
    box, roof = trimesh.creation.box(extents=(1, 1, 1)), trimesh.creation.box(extents=(3, 0.1, 3))
    box.apply_translation([-3, 0.5, 0])
    roof.apply_translation([3, 2.5, 0])
    scene = Scene([ground, Mesh(box.vertices, box.faces, name="box"), Mesh(roof.vertices, roof.faces, name="roof")])
    tl = make_timeline(move=[{"mesh": "box", "keys": [{"t_h": 0.0, "translate": [0, 0, 0]},
                                                     {"t_h": 1.0, "translate": [0, 0, 0]},
                                                     {"t_h": 1.1, "translate": [6, 0, 0]}]}])
    params = SnowParams(map_size=512, inclination_noise=0.0, exposure_noise=0.0)
    with Engine() as engine:
        fall = Snowfall(scene, tl, params)
        assert shape_times(fall) == [0.0, 1.1]  # (the key at 1.0 h: where it stood from 0)
        fall.run(engine, 1.2)
        assert fall.refinement is not None and fall.refinement.added > 0
        ground = fall.surface.meshes[0]
        assert len(fall.fp[0]) == len(ground.positions) > len(scene.meshes[0].positions)
        fall.save(tmp_path / "fall.npz")
    again = Snowfall.load(tmp_path / "fall.npz", scene, tl)
    for a, b in zip(again.surface.meshes, fall.surface.meshes):
        np.testing.assert_array_equal(a.positions, b.positions)
        np.testing.assert_array_equal(a.faces, b.faces)
    np.testing.assert_array_equal(again.exposure_time()[0], fall.exposure_time()[0])


def _border_length(mesh) -> float:
    f = mesh.weld_group[mesh.faces.astype(np.int64)]
    e = np.stack([f, np.roll(f, -1, axis=1)], -1).reshape(-1, 2)
    key = np.sort(e, axis=1)
    _, inverse, count = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    border = count[inverse.ravel()] == 1
    first = np.zeros(int(f.max()) + 1, np.int64)
    first[mesh.weld_group] = np.arange(len(mesh.positions))
    p = mesh.positions.astype(np.float64)[first]
    return float(np.linalg.norm(p[e[border, 0]] - p[e[border, 1]], axis=1).sum())
