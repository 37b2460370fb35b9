"""Normals and colours as a file gives them, or made where it gives none: outward, of unit
length on the CPU and the GPU alike, flat across hard edges and smooth across soft ones;
an uncoloured mesh grey, not snow-white."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from helpers import box as _box
from snowcover import Mesh, Scene
from snowcover.formats import load


def test_outward_normals_kept(tmp_path):
    # a box written by trimesh carries normals; they must point away from the centre
    path = tmp_path / "box.obj"
    box = _box()
    _ = box.vertex_normals
    box.export(path)
    m = load(path).meshes[0]
    assert (np.einsum("ij,ij->i", m.normals, m.positions) > 0).all()


def test_given_normals_are_kept(tmp_path):
    box = trimesh.creation.box()
    path = tmp_path / "n.obj"
    _ = box.vertex_normals  # the smooth ones trimesh computes, written as vn
    box.export(path)
    m = load(path).meshes[0]
    assert len(m.positions) == 8  # not split: the file's normals are the author's


def test_mesh_normals_are_unit_length_on_the_cpu_and_the_gpu_alike(renderer):
    """Library users may hand in unnormalised normals; the CPU mirror and the shaders then
    see the same unit vectors (a zero one is replaced by the face normal)."""
    from snowcover import Camera, SnowParams
    from snowcover.demo import table_scene

    scene = table_scene()
    scaled = Scene([Mesh(m.positions, m.faces, m.normals * 3.0, m.colors, name=m.name) for m in scene.meshes])
    for a, b in zip(scene.meshes, scaled.meshes):
        np.testing.assert_allclose(b.normals, a.normals, atol=1e-6)
    broken = np.array([[0, 0, 2.0], [0, 0, 0], [np.nan, 0, 0]])
    tri = Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]], normals=broken)
    np.testing.assert_allclose(tri.normals, [[0, 0, 1]] * 3, atol=1e-6)
    renderer.resize((96, 72))
    cam = Camera.orbit(scene, aspect=96 / 72, elevation=30)
    for vertex_snow in ("gpu", "readback"):
        p = SnowParams(vertex_snow=vertex_snow, map_size=512)
        np.testing.assert_array_equal(renderer.render(scaled, cam, p).color, renderer.render(scene, cam, p).color)


# --- files without normals or colours ------------------------------------------------------------
def _bare_box(tmp_path, ext):
    """A box written with no normals and no colour, as a minimal exporter leaves it."""
    box = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    plain = trimesh.Trimesh(box.vertices, box.faces, process=False)
    path = tmp_path / f"bare.{ext}"
    if ext == "obj":  # trimesh would write vn lines; an exporter without normals writes none
        path.write_text("".join(f"v {x} {y} {z}\n" for x, y, z in plain.vertices)
                        + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in plain.faces))
    elif ext == "ply":
        plain.export(path, vertex_normal=False, include_attributes=False)
    else:
        plain.export(path)
    return path


@pytest.mark.parametrize("ext", ["glb", "obj", "ply", "stl", "off"])
def test_a_box_without_normals_is_flat_shaded(tmp_path, ext):
    """Without normals in the file a box gets flat ones (glTF's rule; for the others, smooth
    within 30° and split across its 90° edges), from every format alike."""
    m = load(_bare_box(tmp_path, ext)).meshes[0]
    face_n = np.cross(*(m.positions[m.faces[:, k]] - m.positions[m.faces[:, 0]] for k in (1, 2)))
    face_n /= np.linalg.norm(face_n, axis=1, keepdims=True)
    for k in range(3):  # every corner's normal is its face's normal
        np.testing.assert_allclose(m.normals[m.faces[:, k]], face_n, atol=1e-6)


def test_a_box_without_normals_gets_no_snow_on_its_sides(renderer, tmp_path):
    from snowcover import Camera, Scene, SnowParams

    for ext in ("glb", "obj", "ply"):
        box = load(_bare_box(tmp_path, ext))
        renderer.resize((160, 120))
        f = renderer.render(box, Camera.orbit(box, elevation=30), SnowParams(displacement="off"))
        side = f.mask & (np.abs(f.normal[..., 1]) < 0.1)
        top = f.mask & (f.normal[..., 1] > 0.9)
        assert side.sum() > 1000 and top.sum() > 200
        assert np.mean(f.snow[side] > 0.5) == 0.0, ext
        assert f.snow[top].mean() > 0.9


def test_smooth_surfaces_stay_smooth_and_creases_split(tmp_path):
    """A cylinder without normals: its side (5.6° between facets) is one smooth surface, its
    rims (90°) are creases; the crease angle is a parameter."""
    cyl = trimesh.creation.cylinder(radius=1.0, height=1.0, sections=64)
    path = tmp_path / "cyl.ply"
    trimesh.Trimesh(cyl.vertices, cyl.faces, process=False).export(path, vertex_normal=False, include_attributes=False)
    m = load(path).meshes[0]
    side = np.abs(m.normals[:, 2]) < 1e-6  # (trimesh's cylinder runs along z)
    radial = m.positions[side][:, :2] / np.linalg.norm(m.positions[side][:, :2], axis=1, keepdims=True)
    np.testing.assert_allclose(m.normals[side][:, :2], radial, atol=1e-3)  # smooth: radial normals
    assert len(m.positions) == 4 * 64 + 2
    flat = load(path, crease_deg=0.0).meshes[0]
    assert len(flat.positions) > len(m.positions)
    rounded = load(path, crease_deg=100.0).meshes[0]
    assert len(rounded.positions) == len(cyl.vertices)


@pytest.mark.parametrize("ext", ["glb", "obj", "ply", "stl", "off"])
def test_an_uncoloured_mesh_is_grey_not_snow(tmp_path, ext):
    from snowcover.scene import DEFAULT_SURFACE_COLOR

    m = load(_bare_box(tmp_path, ext)).meshes[0]
    np.testing.assert_allclose(m.colors[:, :3], np.broadcast_to(DEFAULT_SURFACE_COLOR, (len(m.colors), 3)))
    assert max(DEFAULT_SURFACE_COLOR) < 0.7  # well apart from the snow's 0.92
    assert np.allclose(Mesh(m.positions, m.faces).colors[:, :3], DEFAULT_SURFACE_COLOR)


def test_a_coloured_mesh_keeps_its_colour(tmp_path):
    box = trimesh.creation.box()
    box.visual.face_colors = [255, 255, 255, 255]
    path = tmp_path / "white.ply"
    box.export(path)
    assert np.allclose(load(path).meshes[0].colors[:, :3], 1.0)


def test_a_files_normals_follow_the_faces_turned_to_face_the_sky(tmp_path):
    """A ground whose faces mostly run against each other, with normals made from those
    faces (pointing down where most do): loaded, its faces are turned to face the sky and
    the file's normals with them, so it is lit and holds snow from above."""
    pytest.importorskip("embreex", reason="turning open pieces by what the sky sees needs embreex")
    n = 16
    x, z = np.meshgrid(np.linspace(-2, 2, n + 1), np.linspace(-2, 2, n + 1))
    vertices = np.stack([x.ravel(), 0.02 * np.sin(7 * x.ravel()), z.ravel()], axis=1)
    quads = [(i * (n + 1) + j, (i + 1) * (n + 1) + j, (i + 1) * (n + 1) + j + 1, i * (n + 1) + j + 1)
             for i in range(n) for j in range(n)]
    faces = np.array([f for a, b, c, d in quads for f in ((a, b, c), (a, c, d))])
    flipped = faces.copy()
    turn = np.random.default_rng(4).random(len(faces)) < 0.8
    flipped[turn] = flipped[turn][:, ::-1]
    ground = trimesh.Trimesh(vertices, flipped, process=False)
    assert (ground.vertex_normals[:, 1] < 0).mean() > 0.5
    path = tmp_path / "ground.obj"
    ground.export(path, include_normals=True)
    with pytest.warns(Warning, match="by which side the sky sees"):
        mesh = load(path).meshes[0]
    up = np.cross(*(mesh.positions[mesh.faces[:, k]] - mesh.positions[mesh.faces[:, 0]] for k in (1, 2)))
    assert (up[:, 1] > 0).all()
    assert (mesh.normals[:, 1] > 0).mean() > 0.95
