"""Bad input handed to the library: a scene file load refuses in one line naming the file and
the cause, or reads in part with a warning that counts what it dropped; parameters, control
maps and memory the renderer refuses before any work. (The corpus in tests/data/bad/ is
test_bad_inputs.py; the command line's one-line errors, test_bad_inputs_cli.py.)"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from helpers import box as _box, write_file as _write
from snowcover import Camera, SnowParams
from snowcover.errors import InputError, ParamError, SnowcoverWarning
from snowcover.formats import load


# --- scene files ---------------------------------------------------------------------------------
NOISE = np.random.default_rng(512).bytes(512)  # fixed bytes: no run can draw a lucky header


@pytest.mark.parametrize("name,data,cause", [
    ("missing.obj", "absent", "file not found"),
    ("folder.glb", None, "is a directory"),
    ("scene.fbx", b"x", "unsupported file type"),
    ("noise.glb", NOISE, "cannot read GLB file"),
    ("noise.ply", NOISE, "cannot read PLY file"),
    ("brace.ply", b"{" + NOISE, "cannot read PLY file"),  # a brace alone does not make JSON
    ("noise.obj", bytes(range(128, 256)) * 4, "cannot read OBJ file"),
    ("broken.gltf", b"{not json", "cannot read GLTF file: invalid JSON"),
    ("empty.glb", b"", "empty"),
    ("empty.stl", b"", "empty"),
])
def test_bad_input(tmp_path, name, data, cause):
    path = tmp_path / name
    if data != "absent":
        _write(path, data)
    with pytest.raises(InputError) as e:
        load(path)
    msg = str(e.value)
    assert str(path) in msg and cause in msg
    assert "\n" not in msg


def test_unsupported_lists_formats(tmp_path):
    path = _write(tmp_path / "a.dae", b"x")
    with pytest.raises(InputError, match=r"\.obj.*\.gltf"):
        load(path)


def test_obj_without_faces(tmp_path):
    path = _write(tmp_path / "pts.obj", b"v 0 0 0\nv 1 0 0\n")
    with pytest.raises(InputError, match="no triangles"):
        load(path)


def test_point_cloud_is_input_error(tmp_path):
    path = tmp_path / "pc.ply"
    trimesh.PointCloud(np.random.default_rng(1).random((20, 3))).export(path)
    with pytest.raises(InputError, match="no triangles"):
        load(path)


def test_all_nan_is_input_error(tmp_path):
    path = tmp_path / "nan.obj"
    path.write_text("v nan 0 0\nv 1 inf 0\nv 0 1 nan\nf 1 2 3\n")
    with pytest.raises(InputError, match="NaN/inf") as e:
        load(path)
    assert str(path) in str(e.value)


def test_nan_faces_dropped_with_warning(tmp_path):
    path = tmp_path / "nan.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv nan 0 0\nv 2 2 0\nf 1 2 3\nf 1 2 4\nf 1 2 2\nf 2 5 3\n")
    with pytest.warns(SnowcoverWarning, match=r"dropped 2 faces"):
        scene = load(path)
    m = scene.meshes[0]
    assert m.triangle_count == 2
    assert np.isfinite(m.positions).all() and len(m.positions) == 4


def test_out_of_range_faces(tmp_path):
    box = trimesh.Trimesh(_box().vertices, _box().faces, process=False)
    box.faces[0, 0] = 50
    path = tmp_path / "oob.ply"
    box.export(path)
    with pytest.raises(InputError, match="face indices past the vertex array"):
        load(path)


def test_out_of_range_faces_obj(tmp_path):
    path = tmp_path / "oob.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 5\n")
    with pytest.raises(InputError, match="face indices past the vertex array"):
        load(path)


def test_face_index_errors_count_as_the_file_does(tmp_path):
    obj = tmp_path / "past.obj"
    obj.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 9\n")
    with pytest.raises(InputError, match=r"line 5 uses vertex 9, and the file has 3 vertices \(OBJ counts from 1\)"):
        load(obj)
    ply = tmp_path / "past.ply"
    ply.write_text("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                   "property float z\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n"
                   "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 1 9\n")
    with pytest.raises(InputError, match=r"uses vertex 9, and it has 3 vertices \(PLY counts vertices from 0\)"):
        load(ply)
    off = tmp_path / "past.off"
    off.write_text("OFF\n# a comment\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 1 9\n")
    with pytest.raises(InputError, match=r"line 8 uses vertex 9, and the file has 3 vertices \(OFF counts from 0\)"):
        load(off)


def test_coordinates_too_large_for_float32_drawing_are_one_clear_error(tmp_path):
    from snowcover.formats.common import MAX_COORDINATE

    path = tmp_path / "huge.obj"
    for scale, ok in ((1e20, False), (MAX_COORDINATE / 10, True)):
        trimesh.creation.box(extents=(2 * scale, scale, scale)).export(path)
        if ok:
            assert load(path).meshes
        else:
            with pytest.raises(InputError, match=r"huge.obj: coordinates reach 1e\+20 world units"):
                load(path)


def test_ply_headers_are_read_as_headers(tmp_path):
    """A comment that mentions an element, and a polygon of two corners (dropped), are no
    reason to call a whole file truncated."""
    path = tmp_path / "odd.ply"
    path.write_text("ply\nformat ascii 1.0\ncomment element face 99\nelement vertex 3\nproperty float x\n"
                    "property float y\nproperty float z\nelement face 2\nproperty list uchar int vertex_indices\n"
                    "end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n2 0 1\n")
    assert load(path).triangle_count == 1
    path.write_text(path.read_text().rsplit("3 0 1 2", 1)[0])  # cut before the faces
    with pytest.raises(InputError, match="truncated: its header promises 3 vertex and 2 face records"):
        load(path)


# --- a file's content, whatever its name ---------------------------------------------------------
@pytest.mark.parametrize("real, named", [("obj", "stl"), ("stl", "obj"), ("off", "ply"), ("ply", "off"),
                                         ("glb", "obj"), ("obj", "ply"), ("stl", "off"), ("off", "obj"),
                                         ("glb", "gltf")])
def test_every_wrong_extension_is_named(tmp_path, real, named):
    box = trimesh.creation.box()
    src = tmp_path / f"box.{real}"
    box.export(src)  # trimesh writes binary STL
    wrong = tmp_path / f"box_as.{named}"
    wrong.write_bytes(src.read_bytes())
    label = {"obj": "OBJ", "ply": "PLY", "stl": "STL", "off": "OFF", "glb": "GLB"}[real]
    with pytest.raises(InputError, match=rf"box_as\.{named}: is an? {label} file, not .*rename it to \.{real}"):
        load(wrong)


def test_an_ascii_stl_is_told_apart_from_a_binary_one(tmp_path):
    path = tmp_path / "tri.obj"
    path.write_text("solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\n"
                    "endloop\nendfacet\nendsolid t\n")
    with pytest.raises(InputError, match="is an STL file, not OBJ"):
        load(path)


# --- parameters, control maps, memory ------------------------------------------------------------
def test_bad_up(tmp_path):
    path = tmp_path / "box.obj"
    _box().export(path)
    with pytest.raises(ParamError, match="up"):
        load(path, up="x")


@pytest.mark.parametrize("change", [dict(map_size=3), dict(ring_samples=-1), dict(exposure_noise=1.5),
                                    dict(direction=(0, 1, 0)), dict(direction=(0, 0, 0)),
                                    dict(seed=1.5), dict(slope_bias="magic"), dict(thickness=-1.0),
                                    dict(packed_ring="yes"), dict(snow_color=(1, 1)),
                                    dict(ring_radius=float("nan")), dict(nonsense=1)])
def test_out_of_range_is_a_clear_error(change):
    with pytest.raises(ParamError) as e:
        SnowParams().replace(**change)
    assert next(iter(change)) in str(e.value)


@pytest.mark.parametrize("vertex_snow", ["gpu", "readback"])
def test_a_control_map_outside_0_1_is_refused_not_clipped(renderer, tables, vertex_snow):
    from snowcover.errors import ParamError

    renderer.resize((64, 48))
    cam = Camera.orbit(tables, aspect=64 / 48)
    for bad, shown in ((np.full((8, 8), 255.0), "255"), (np.full((8, 8), -0.5), "-0.5")):
        with pytest.raises(ParamError, match=rf"control map must lie in \[0, 1\], not \[{shown}"):
            renderer.render(tables, cam, SnowParams(vertex_snow=vertex_snow, map_size=256), control=bad)
    renderer.render(tables, cam, SnowParams(vertex_snow=vertex_snow, map_size=256), control=np.ones((8, 8)))


def test_too_much_packed_ring_memory_is_refused_before_any_work(renderer):
    from snowcover import SnowParams
    from snowcover.demo import table_scene
    from snowcover.errors import ParamError

    before = renderer.stats["sky"]
    with pytest.raises(ParamError, match="packed_ring"):
        renderer.render(table_scene(), None, SnowParams(map_size=8192, ring_samples=32, packed_ring=True))
    assert renderer.stats["sky"] == before
