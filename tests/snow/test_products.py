"""validate checks the products where snow can lie: the exported meshes' per-vertex snow and
the LiDAR labels against the picture from the same camera, and figures weighted by what the
slope lets lie (a wall counts nothing)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import trimesh

from snowcover import SnowParams
from snowcover.camera import Camera
from snowcover.demo.coarse import atrium_scene
from snowcover.demo.shapes import slope_scene
from snowcover.renderer import Renderer
from snowcover.scene import Mesh, Scene
from snowcover.products import products, report_lines
from snowcover.snow.counted import hold_weight
from snowcover.snow.truth import validate

pytestmark = pytest.mark.gl

UP = np.array([0.0, 1.0, 0.0])
#: A camera in the courtyard's open middle, at eye height, looking into its north-west
#: gallery: it sees the open floor, the floor under the gallery and the gallery's columns.
UNDER_THE_GALLERY = Camera(eye=(0.0, 1.7, 0.0), target=(-10.0, 0.0, -6.0), fov=70.0)


@pytest.fixture(scope="module")
def r():
    renderer = Renderer((160, 120))
    yield renderer
    renderer.release()


@pytest.mark.parametrize("deg", [30.0, 60.0])
def test_the_weight_is_what_the_slope_lets_lie(r, deg):
    scene = slope_scene(deg)
    camera = Camera(eye=(0.0, 6.0, 6.0), target=(0.0, 0.0, 0.0), fov=50.0)
    frame = r.render(scene, camera, SnowParams(inclination_noise=0.0, displacement="off"))
    w = hold_weight(frame)
    board = frame.mask & (np.nan_to_num(frame.normal) @ UP < 0.99)
    ground = frame.mask & (np.nan_to_num(frame.normal) @ UP > 0.999)
    assert board.sum() > 200 and ground.sum() > 200
    assert np.median(w[board]) == pytest.approx(math.cos(math.radians(deg)), abs=0.01)  # 60°: counts half
    assert np.median(w[ground]) == pytest.approx(1.0, abs=1e-3)
    assert (w[~frame.mask] == 0.0).all()
    steep = r.render(slope_scene(85.0), camera, SnowParams(inclination_noise=0.0, displacement="off"))
    tilted = steep.mask & (np.nan_to_num(steep.normal) @ UP < 0.99) & (np.nan_to_num(steep.normal) @ UP > 0.0)
    assert tilted.sum() > 20 and hold_weight(steep)[tilted].max() == 0.0  # past the slide limit: nothing lies


def _flat_box(extents, at, name):
    b = trimesh.creation.box(extents=extents)
    b.apply_translation(at)
    b.unmerge_vertices()  # (a vertex per face corner: walls whose normals are level)
    return Mesh(b.vertices, b.faces, name=name)


def test_a_building_seen_from_outside_is_counted_by_its_roof_and_ground_not_its_walls(r):
    # as exporters write a box: eight shared vertices, averaged normals that lean 54.7° at
    # every corner, so the walls' interpolated normals tilt up towards their tops
    house = trimesh.creation.box(extents=(10.0, 8.0, 10.0))
    house.apply_translation([0.0, 4.0, 0.0])
    scene = Scene([_flat_box((40.0, 0.2, 40.0), (0.0, -0.1, 0.0), "ground"),
                   Mesh(house.vertices, house.faces, normals=house.vertex_normals, name="house")])
    camera = Camera(eye=(12.0, 4.0, 14.0), target=(0.0, 3.0, 0.0), fov=60.0)
    v = validate(r, scene, camera, SnowParams(), rays=16)
    frame = r.render(scene, camera, SnowParams(displacement="off"))
    p = np.nan_to_num(frame.position)
    wall = frame.mask & (p[..., 1] > 0.05) & (p[..., 1] < 7.95) & (np.abs(np.abs(p[..., [0, 2]]) - 5.0) < 1e-3).any(-1)
    assert wall.mean() > 0.2
    assert (np.nan_to_num(frame.normal)[wall] @ UP).max() > 0.3  # the shading normals do lean up
    assert (v.region[wall] < 0).all()  # ... and no wall pixel is counted
    f = v.figures
    assert f["rim"]["share"] < 0.1 and f["agreement"] > 0.97
    assert "walls count nothing" in f["counted_by"]


def test_the_export_and_the_labels_follow_the_picture_under_a_gallery_on_the_adaptive_surface(r):
    scene = atrium_scene()
    adaptive = products(r, scene, UNDER_THE_GALLERY, SnowParams())
    given = products(r, scene, UNDER_THE_GALLERY, SnowParams(surface="given", crease_deg=180.0))
    # the mesh as given carries the open floor's snow metres under the gallery: the picture
    # does not, and the check says so, naming the floor
    assert given["export"]["agreement"] < 0.9
    assert next(iter(given["differ"])) == "floor"
    assert adaptive["export"]["agreement"] >= 0.97 and adaptive["lidar"]["agreement"] >= 0.97
    assert adaptive["export"]["mae"] < given["export"]["mae"] / 2
    assert adaptive["pixels"] > 0.3 * r.size[0] * r.size[1] and adaptive["elsewhere"] < 0.05
    # the depth the export carries is the picture's thickness where snow lies
    assert adaptive["depth"]["mae"] < 0.05 * adaptive["depth"]["picture_mean"]


def test_the_command_prints_the_products_and_writes_them_in_its_json(tmp_path, capsys):
    from snowcover.cli import main

    out = tmp_path / "v.json"
    assert main(["validate", "demo", "--size", "96x64", "--rays", "4", "--json", str(out)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert any("the export's per-vertex snow agrees with the picture on" in line for line in lines)
    assert any(line.strip().startswith("where they differ") for line in lines)
    p = json.loads(out.read_text())["products"]
    assert set(p) >= {"export", "lidar", "depth", "differ", "pixels", "elsewhere"}
    assert p["export"]["agreement"] > 0.97


def test_the_report_names_where_they_differ(r):
    p = products(r, atrium_scene(), UNDER_THE_GALLERY, SnowParams(surface="given", crease_deg=180.0))
    lines = report_lines(p)
    assert any(line.strip().startswith("where they differ") and "'floor'" in line for line in lines)
    assert report_lines(dict(p, differ={}))[-1].strip() == "where they differ: nowhere"
