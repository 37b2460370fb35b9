"""Meshes wound inconsistently (scans, CAD exports) load wound one way and get the same snow."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import trimesh

from snowcover import Camera, SnowParams
from snowcover.errors import SnowcoverWarning
from snowcover.formats import load
from snowcover.orient import orient

SIZE = (160, 120)


def _terrain(cells=24, size=6.0):
    """An open heightfield patch: rolling hills, every face wound up (+y)."""
    x = np.linspace(-size / 2, size / 2, cells + 1)
    gx, gz = np.meshgrid(x, x, indexing="ij")
    gy = 0.4 * np.sin(gx * 1.3) * np.cos(gz * 0.9)
    v = np.column_stack([gx.ravel(), gy.ravel(), gz.ravel()])
    i = np.arange(cells)[:, None] * (cells + 1) + np.arange(cells)[None, :]
    a, b, c, d = i, i + cells + 1, i + cells + 2, i + 1
    faces = np.concatenate([np.stack([a, d, b], -1).reshape(-1, 3), np.stack([b, d, c], -1).reshape(-1, 3)])
    return trimesh.Trimesh(v, faces, process=False)


def _box_on_ground():
    box = trimesh.creation.box(extents=(1.0, 0.6, 1.4))
    box = box.subdivide().subdivide()
    box.apply_translation([0.0, 0.3, 0.0])
    ground = trimesh.Trimesh([[-3, 0, -3], [3, 0, -3], [3, 0, 3], [-3, 0, 3]], [[0, 2, 1], [0, 3, 2]])
    return box, ground


def _flip_a_third(mesh: trimesh.Trimesh, seed=1) -> trimesh.Trimesh:
    f = mesh.faces.copy()
    turn = np.random.default_rng(seed).permutation(len(f))[: len(f) // 3]
    f[turn] = f[turn][:, ::-1]
    return trimesh.Trimesh(mesh.vertices, f, process=False)


def _write(path, *meshes):
    """A PLY of the meshes, without normals (so the faces alone decide them)."""
    trimesh.util.concatenate(list(meshes)).export(path, include_attributes=False, vertex_normal=False)
    return path


def _frame(renderer, scene, **orbit):
    renderer.resize(SIZE)
    cam = Camera.orbit(scene, aspect=SIZE[0] / SIZE[1], **orbit)
    return renderer.render(scene, cam, SnowParams(displacement="off"))


@pytest.mark.parametrize("name", ["box", "terrain"])
def test_a_third_of_the_faces_flipped_gets_the_same_snow(renderer, tmp_path, name):
    if name == "box":
        parts = _box_on_ground()
        clean = _write(tmp_path / "clean.ply", *parts)
        flipped = _write(tmp_path / "flipped.ply", _flip_a_third(parts[0]), parts[1])
        turned_expected = len(parts[0].faces) // 3
    else:
        t = _terrain()
        clean = _write(tmp_path / "clean.ply", t)
        flipped = _write(tmp_path / "flipped.ply", _flip_a_third(t))
        turned_expected = len(t.faces) // 3
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        a = load(clean)  # a clean mesh: no warning
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        b = load(flipped)
    said = [str(w.message) for w in caught if issubclass(w.category, SnowcoverWarning)]
    assert len(said) == 1 and f"turned {turned_expected} of" in said[0] and "flipped.ply" in said[0]
    np.testing.assert_array_equal(a.meshes[0].normals, b.meshes[0].normals)
    assert a.meshes[0].closed == b.meshes[0].closed
    fa, fb = _frame(renderer, a, elevation=35), _frame(renderer, b, elevation=35)
    assert np.array_equal(fa.mask, fb.mask)
    up = fa.mask & (fa.normal[..., 1] > 0.5)
    assert up.sum() > 2000 and fa.snow[up].mean() > 0.5  # the check is about real snow
    diff = np.abs(fa.snow - fb.snow)
    assert diff.max() < 0.02 and diff.mean() < 1e-3


def test_the_flipped_mesh_without_the_fix_would_lose_its_snow(renderer, tmp_path):
    """What the fix is for: the same flipped faces taken as they are leave the box's top dark."""
    from snowcover import Mesh, Scene

    box, ground = _box_on_ground()
    bad = _flip_a_third(box)
    raw = Scene([Mesh(bad.vertices, bad.faces), Mesh(ground.vertices, ground.faces)])
    with pytest.warns(SnowcoverWarning, match="turned"):
        fixed = load(_write(tmp_path / "f.ply", bad, ground))
    fr, ff = _frame(renderer, raw, elevation=60), _frame(renderer, fixed, elevation=60)
    top = ff.mask & (np.abs(ff.position[..., 1] - 0.6) < 1e-3)
    assert top.sum() > 150
    assert ff.snow[top].mean() > 0.8 and fr.snow[top].mean() < ff.snow[top].mean() - 0.15


def test_a_clean_mesh_is_untouched_bit_for_bit():
    t = _terrain()
    o = orient(t.vertices, t.faces)
    assert o.turned == 0 and not o.two_sided and np.array_equal(o.faces, t.faces)
    box = trimesh.creation.box()
    assert orient(box.vertices, box.faces).turned == 0


def test_closed_pieces_wind_outward_open_pieces_follow_their_normals_or_majority():
    box = trimesh.creation.box()
    inward = orient(box.vertices, box.faces[:, ::-1])  # consistent, but inside out
    assert inward.turned == 12 and np.array_equal(inward.faces, box.faces)
    # two pieces in one mesh, one of them flipped as a whole and a third of the other
    sphere = trimesh.creation.icosphere(2)
    sphere.apply_translation([3, 0, 0])
    both = trimesh.util.concatenate([box, sphere])
    f = both.faces.copy()
    f[:12] = f[:12, ::-1]
    f[12::3] = f[12::3, ::-1]
    o = orient(both.vertices, f)
    np.testing.assert_array_equal(o.faces, both.faces)
    # an open patch wound all down: with upward normals given, it turns to them; without,
    # the majority (all of it) stays
    t = _terrain(cells=6)
    down = t.faces[:, ::-1]
    ups = np.tile([0.0, 1.0, 0.0], (len(t.vertices), 1))
    assert orient(t.vertices, down, ups).turned == len(down)
    assert orient(t.vertices, down).turned == 0


def test_a_mobius_band_is_shaded_from_both_sides(tmp_path):
    n = 24
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    rows = []
    for w in (-0.3, 0.3):
        rows.append(np.column_stack([(1 + w * np.cos(t / 2)) * np.cos(t), w * np.sin(t / 2) + 1.0,
                                     (1 + w * np.cos(t / 2)) * np.sin(t)]))
    v = np.concatenate(rows)
    faces = []
    for i in range(n):
        j = (i + 1) % n
        a, b = i, n + i
        c, d = (j, n + j) if j else (n + j, j)  # the half twist joins the strip's ends swapped
        faces += [[a, c, b], [b, c, d]]
    path = tmp_path / "mobius.ply"
    trimesh.Trimesh(v, faces, process=False).export(path, include_attributes=False, vertex_normal=False)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        scene = load(path)
    assert scene.meshes[0].double_sided
    assert any("both sides" in str(w.message) for w in caught)


def test_big_meshes_orient_in_bulk():
    """No loop over faces: a 330k-face sphere with a third flipped comes back exactly."""
    s = trimesh.creation.icosphere(7)
    o = orient(s.vertices, _flip_a_third(s).faces)
    np.testing.assert_array_equal(o.faces, s.faces)
