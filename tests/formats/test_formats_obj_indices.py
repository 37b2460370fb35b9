"""OBJ face corners name a vertex, a texture coordinate and a normal (v/vt/vn), each counted
from 1. A vertex index past its array, or any index 0, is one line naming the file line and
the count. A texture coordinate or normal index past its array keeps the geometry (as
trimesh, Blender and MeshLab read it), drops what is missing and says so in a warning
naming the line (trimesh alone drops them without a word).
(The files are in tests/data/bad, made by tests/data/make_bad.py.)"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import snowcover
from helpers import assert_user_error, run
from snowcover.errors import InputError, SnowcoverWarning
from helpers import DATA

BAD = DATA / "bad"

#: file in tests/data/bad: the whole cause its one line gives.
#: file in tests/data/bad: what its warning says (its geometry is drawn).
WARNED = {
    "texture_past.obj": "texture indices past the texture coordinate array: line 9 uses texture coordinate 9, "
                        "and the file has 4 texture coordinates (OBJ counts from 1)",
    "normal_past.obj": "normal indices past the normal array: line 7 uses normal 7, and the file has 2 normals "
                       "(OBJ counts from 1)",
}
CAUSES = {
    "texture_zero.obj": "a face uses texture coordinate index 0 (line 6); OBJ counts texture coordinates from 1",
    "faces_past_vertices.obj": "face indices past the vertex array: line 5 uses vertex 9, and the file has "
                               "3 vertices (OBJ counts from 1)",
}


@pytest.mark.parametrize("name", sorted(CAUSES))
def test_the_library_names_the_line_and_the_count(name):
    with pytest.raises(InputError) as e:
        snowcover.load(BAD / name)
    assert str(e.value) == f"{BAD / name}: {CAUSES[name]}"


@pytest.mark.parametrize("name", sorted(CAUSES))
@pytest.mark.parametrize("command,out", [("render", "o.png"), ("export", "o.glb")])
def test_the_command_line_says_one_line_and_exits_2(capsys, tmp_path, name, command, out):
    target = tmp_path / out
    rc, _, err = run(capsys, command, BAD / name, "-o", target, *(["--size", "32x24"] if command == "render" else []))
    assert_user_error(rc, err, target, name, CAUSES[name])


@pytest.mark.parametrize("name", sorted(WARNED))
def test_texture_coordinates_or_normals_past_their_array_keep_the_geometry_and_are_said(name):
    with pytest.warns(SnowcoverWarning) as caught:
        scene = snowcover.load(BAD / name)
    assert any(f"{BAD / name}: {WARNED[name]}; drawing its geometry without those" in str(w.message) for w in caught)
    assert scene.triangle_count > 0


@pytest.mark.gl
@pytest.mark.parametrize("name", sorted(WARNED))
def test_the_command_line_draws_them_and_says_so(capsys, tmp_path, name):
    target = tmp_path / "o.png"
    rc, _, err = run(capsys, "render", BAD / name, "-o", target, "--size", "32x24")
    assert rc in (0, None) and target.is_file() and WARNED[name] in err


@pytest.mark.parametrize("corner,cause,error", [
    ("1/1/1 2/1/1 3/1/-3", "normal -3, and only 2 are defined above it", False),  # counted back from the last
    ("1/-2 2/1 3/1", "texture coordinate -2, and only 1 is defined above it", False),
    ("1//1 2//1 3//0", r"normal index 0 \(line 7\)", True),
    ("1/1/1 2/1/1 3/1/3", "line 7 uses normal 3, and the file has 2 normals", False),
    ("1/1/1 2/1/1 -4/1/1", "vertex -4, and only 3 are defined above it", True),
])
def test_negative_and_zero_indices_count_as_the_file_does(tmp_path, corner, cause, error):
    path = tmp_path / "bad.obj"
    path.write_text(f"v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\nvn 0 0 1\nf {corner}\n")
    if error:
        with pytest.raises(InputError, match=cause):
            snowcover.load(path)
    else:
        with pytest.warns(SnowcoverWarning, match=cause):
            assert snowcover.load(path).triangle_count == 1


def test_good_indices_load_with_their_coordinates_and_normals(tmp_path):
    """Within their arrays, counted forwards or back: every corner keeps its uv and normal."""
    path = tmp_path / "good.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nvn 0 0 1\n"
                    "f 1/1/1 2/2/1 3/3/1\nf -3/-3/-1 -1/-1/-1 -2/-2/-1\n")
    mesh = snowcover.load(path).meshes[0]
    assert mesh.uvs is not None and len(mesh.uvs) == len(mesh.positions)
    np.testing.assert_allclose(np.abs(mesh.normals[:, 2]), 1.0)
    uv_of = {tuple(p): tuple(t) for p, t in zip(np.round(mesh.positions, 6), np.round(mesh.uvs, 6))}
    assert uv_of[(1.0, 0.0, 0.0)] == (1.0, 0.0) and uv_of[(0.0, 1.0, 0.0)] == (0.0, 1.0)


def test_a_texture_coordinate_defined_further_down_is_no_error(tmp_path):
    """An object whose faces name texture coordinates written after them, beside an object
    without any: readers take the file's whole list, so it loads (it was refused as
    "only 0 are defined above it")."""
    path = tmp_path / "forward.obj"
    path.write_text("o a\nv 0 0 0\nv 1 0 0\nv 0 0 1\nf 1/1 2/2 3/3\nvt 0 0\nvt 1 0\nvt 0 1\n"
                    "o b\nv 0 1 0\nv 1 1 0\nv 0 1 1\nf 4 5 6\n")
    scene = snowcover.load(path)
    assert [m.name for m in scene.meshes] == ["a", "b"]


def test_a_bare_mtllib_line_is_passed_over(tmp_path):
    """An exporter that wrote `mtllib` without a file name: the mesh reads as if the line
    were not there (it used to fail inside the texture check)."""
    from snowcover import load

    p = tmp_path / "bare.obj"
    p.write_text("mtllib\no tri\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    scene = load(p)
    assert [m.name for m in scene.meshes] == ["tri"] and scene.triangle_count == 1
