"""The built-in scenes: deterministic, sane normals, and the numbers tests rely on."""

import numpy as np
import pytest
import trimesh

from snowcover import demo


def _by_name(scene):
    return {m.name: m for m in scene.meshes}


def test_demo_is_deterministic():
    a, b = demo.demo_scene(), demo.demo_scene()
    assert [m.name for m in a.meshes] == [m.name for m in b.meshes]
    for ma, mb in zip(a.meshes, b.meshes):
        for attr in ("positions", "faces", "normals", "colors"):
            np.testing.assert_array_equal(getattr(ma, attr), getattr(mb, attr))


def test_demo_size_and_extent():
    s = demo.demo_scene()
    assert s.source == "<demo>"
    assert 2_000 <= s.triangle_count <= 60_000
    extent = s.bounds[1] - s.bounds[0]
    assert 20.0 <= extent[0] <= 30.0 and 20.0 <= extent[2] <= 30.0
    assert 0.5 < extent[1] < 15.0


@pytest.mark.parametrize("scene", [demo.demo_scene(), demo.table_scene(), demo.slope_scene(45.0)])
def test_normals_unit_finite_and_colours_valid(scene):
    for m in scene.meshes:
        assert np.isfinite(m.positions).all(), m.name
        assert np.isfinite(m.normals).all(), m.name
        np.testing.assert_allclose(np.linalg.norm(m.normals, axis=1), 1.0, atol=1e-5, err_msg=m.name)
        assert ((m.colors >= 0) & (m.colors <= 1)).all(), m.name
        used = np.zeros(len(m.positions), bool)
        used[m.faces.ravel()] = True
        assert used.all(), f"{m.name} has unused vertices"


def test_closed_objects_face_outward():
    """Every piece except the terrain is closed and wound so its normals point outward."""
    for m in demo.demo_scene().meshes:
        if m.name == "terrain":
            continue
        tm = trimesh.Trimesh(m.positions, m.faces, process=True)
        for part in tm.split(only_watertight=False):
            assert part.is_watertight, m.name
            assert part.volume > 0, m.name
        # the stored normals agree with the winding
        p = m.positions.astype(np.float64)[m.faces]
        face_n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        ok = np.linalg.norm(face_n, axis=1) > 1e-9
        vert_n = m.normals[m.faces].mean(axis=1)
        assert (np.einsum("ij,ij->i", face_n[ok], vert_n[ok]) > 0).all(), m.name


def test_terrain_normals_up_and_heights_match():
    terrain = _by_name(demo.demo_scene())["terrain"]
    assert (terrain.normals[:, 1] > 0.5).all()
    for x, y, z in terrain.positions[::97]:
        assert demo.ground_height(float(x), float(z)) == pytest.approx(float(y), abs=1e-5)


def test_house_pad_flat_and_objects_reach_ground():
    s = _by_name(demo.demo_scene())
    hx, hz = demo.HOUSE_XZ
    lx, _, lz = demo.HOUSE_SIZE_M
    for x in np.linspace(hx - lx / 2, hx + lx / 2, 7):
        for z in np.linspace(hz - lz / 2, hz + lz / 2 + 1.0, 7):
            assert demo.ground_height(x, z) == pytest.approx(demo.HOUSE_GROUND_M, abs=1e-6)
    assert s["house_walls"].bounds[0, 1] < demo.HOUSE_GROUND_M
    # every table leg foot is below the ground right there, so no gap
    table = s["table"]
    cx, cz = demo.TABLE_XZ
    feet = table.positions[table.positions[:, 1] < table.bounds[0, 1] + demo.EMBED_M + 0.5]
    for sx in (-1, 1):
        for sz in (-1, 1):
            leg = feet[(np.sign(feet[:, 0] - cx) == sx) & (np.sign(feet[:, 2] - cz) == sz)]
            low = leg[np.argmin(leg[:, 1])]
            assert low[1] < demo.ground_height(float(low[0]), float(low[2]))
    # the top is 0.8 m above the highest foot
    top = table.bounds[1, 1]
    assert 0.7 < top - demo.ground_height(cx, cz) < 0.9


def test_table_scene_numbers():
    s = _by_name(demo.table_scene())
    ground, top = s["ground"], s["table_top"]
    np.testing.assert_allclose(ground.positions[:, 1], 0.0)
    np.testing.assert_allclose(ground.normals, np.tile([0, 1, 0], (len(ground.normals), 1)))
    assert ground.triangle_count == 2 * demo.GROUND_CELLS**2
    np.testing.assert_allclose(ground.bounds, [[-5, 0, -5], [5, 0, 5]])
    h, u, t = demo.TABLE_HALF_SIZE_M, demo.TABLE_UNDERSIDE_M, demo.TABLE_THICK_M
    assert (h, u, t) == (1.0, 1.0, 0.1)
    np.testing.assert_allclose(top.bounds, [[-h, u, -h], [h, u + t, h]], atol=1e-6)
    assert trimesh.Trimesh(top.positions, top.faces, process=True).is_watertight


@pytest.mark.parametrize("angle", [0.0, 30.0, 45.0, 60.0, 85.0])
def test_slope_scene_board_angle(angle):
    board = _by_name(demo.slope_scene(angle))["board"]
    np.testing.assert_allclose(board.positions.mean(axis=0), demo.BOARD_CENTER, atol=1e-5)
    a = np.radians(angle)
    expected = np.array([0.0, np.cos(a), np.sin(a)])
    upper = board.normals[board.normals @ expected > 0.999]
    assert len(upper) == 6  # two triangles, three split vertices each
    np.testing.assert_allclose(upper, np.tile(expected, (6, 1)), atol=1e-5)
    tilt = np.degrees(np.arccos(np.clip(upper[:, 1], -1, 1)))
    np.testing.assert_allclose(tilt, angle, atol=1e-3)
    # board area and thickness
    areas = trimesh.Trimesh(board.positions, board.faces, process=True).area
    s, t = demo.BOARD_SIZE_M, demo.BOARD_THICK_M
    assert areas == pytest.approx(2 * s * s + 4 * s * t, rel=1e-5)
