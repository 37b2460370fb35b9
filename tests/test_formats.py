"""Tests for snowcover.formats: load by format, transforms, colours, textures, bad input, the registries."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
import trimesh
from PIL import Image

from snowcover import Mesh, Scene
from snowcover.errors import InputError, ParamError, SnowcoverWarning
from snowcover.formats import load
from snowcover.srgb import srgb_to_linear

SHARED_SCENES = Path(__file__).resolve().parents[2] / "shared" / "scenes"


def _box(extents=(1.0, 2.0, 3.0)):
    return trimesh.creation.box(extents=extents)


@pytest.mark.parametrize("ext", ["obj", "ply", "stl", "off", "glb"])
def test_format_round_trip(tmp_path, ext):
    path = tmp_path / f"box.{ext}"
    _box().export(path)
    scene = load(path)
    assert scene.source == str(path)
    assert scene.triangle_count == 12
    np.testing.assert_allclose(scene.bounds, [[-0.5, -1, -1.5], [0.5, 1, 1.5]], atol=1e-6)
    for m in scene.meshes:
        assert m.positions.dtype == np.float32 and m.faces.dtype == np.uint32
        np.testing.assert_allclose(np.linalg.norm(m.normals, axis=1), 1.0, atol=1e-5)


def test_gltf_text_round_trip(tmp_path):
    files = trimesh.Scene(_box()).export(file_type="gltf")
    for name, data in files.items():
        (tmp_path / name).write_bytes(data)
    scene = load(tmp_path / "model.gltf")
    assert scene.triangle_count == 12


def test_outward_normals_kept(tmp_path):
    # a box written by trimesh carries normals; they must point away from the centre
    path = tmp_path / "box.obj"
    box = _box()
    _ = box.vertex_normals
    box.export(path)
    m = load(path).meshes[0]
    assert (np.einsum("ij,ij->i", m.normals, m.positions) > 0).all()


def test_two_instances(tmp_path):
    box = _box((1, 1, 1))
    sc = trimesh.Scene()
    sc.add_geometry(box, geom_name="box", node_name="a", transform=trimesh.transformations.translation_matrix([10, 0, 0]))
    mirror = np.diag([-1.0, 1, 1, 1])
    mirror[:3, 3] = [0, 5, 0]
    sc.add_geometry(box, geom_name="box", node_name="b", transform=mirror)
    path = tmp_path / "two.glb"
    sc.export(path)
    scene = load(path)
    assert len(scene.meshes) == 2
    centers = sorted(tuple(np.round(m.bounds.mean(axis=0), 6)) for m in scene.meshes)
    assert centers == [(0.0, 5.0, 0.0), (10.0, 0.0, 0.0)]
    for m in scene.meshes:  # winding stays outward even under the mirror
        p = m.positions.astype(np.float64)
        f = m.faces
        fn = np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])
        out = p[f].mean(axis=1) - m.bounds.mean(axis=0)
        assert (np.einsum("ij,ij->i", fn, out) > 0).all()
        assert (np.einsum("ij,ij->i", m.normals, p - m.bounds.mean(axis=0)) > 0).all()


def test_vertex_colours_ply(tmp_path):
    box = _box()
    box.visual.vertex_colors = [255, 0, 0, 255]
    path = tmp_path / "red.ply"
    box.export(path)
    c = load(path).meshes[0].colors
    np.testing.assert_allclose(c, np.tile([1, 0, 0, 1], (len(c), 1)), atol=1e-6)


def test_srgb_decoding_of_uint8_colours(tmp_path):
    box = _box()
    box.visual.vertex_colors = [128, 128, 128, 255]
    path = tmp_path / "grey.ply"
    box.export(path)
    c = load(path).meshes[0].colors
    np.testing.assert_allclose(c[:, :3], srgb_to_linear(128 / 255), atol=1e-6)
    assert abs(float(srgb_to_linear(128 / 255)) - 0.2158) < 1e-3


def test_textured_glb(tmp_path):
    rgba = np.zeros((4, 8, 4), np.uint8)
    rgba[0] = [255, 0, 0, 255]  # top row red
    rgba[1:] = [0, 0, 255, 128]
    box = _box()
    uv = np.random.default_rng(0).random((len(box.vertices), 2))
    material = trimesh.visual.material.PBRMaterial(
        baseColorTexture=Image.fromarray(rgba, "RGBA"), alphaMode="MASK", alphaCutoff=0.3, doubleSided=True)
    box.visual = trimesh.visual.TextureVisuals(uv=uv, material=material)
    path = tmp_path / "tex.glb"
    box.export(path)
    m = load(path).meshes[0]
    assert m.texture.shape == (4, 8, 4) and m.texture.dtype == np.uint8
    np.testing.assert_array_equal(m.texture, rgba)
    assert m.uvs.shape == (len(m.positions), 2)
    # UVs keep the OpenGL convention trimesh uses (v up), per vertex (the box has no normals,
    # so glTF's flat shading splits its corners: each copy keeps its vertex's UV)
    assert len(m.positions) == 24
    source = np.argmin(np.linalg.norm(m.positions[:, None] - box.vertices[None].astype(np.float32), axis=-1), axis=1)
    np.testing.assert_allclose(m.uvs, uv[source], atol=1e-6)
    assert m.alpha_cutoff == pytest.approx(0.3)
    assert m.double_sided


def test_base_colour_factor_glb_is_linear(tmp_path):
    box = _box()
    box.visual = trimesh.visual.TextureVisuals(
        material=trimesh.visual.material.PBRMaterial(baseColorFactor=[0.5, 0.25, 1.0, 1.0]))
    path = tmp_path / "factor.glb"
    box.export(path)
    m = load(path).meshes[0]
    np.testing.assert_allclose(m.colors[0], [0.5, 0.25, 1.0, 1.0], atol=1 / 255)
    assert m.texture is None and m.alpha_cutoff is None


def test_up_z(tmp_path):
    path = tmp_path / "tri.obj"
    path.write_text("v 0 0 1\nv 1 0 1\nv 0 1 1\nf 1 2 3\n")
    m = load(path, up="z").meshes[0]
    np.testing.assert_allclose(m.positions[0], [0, 1, 0], atol=1e-7)
    np.testing.assert_allclose(m.normals[0], [0, 1, 0], atol=1e-6)  # +z face normal -> world +y
    m = load(path).meshes[0]
    np.testing.assert_allclose(m.positions[0], [0, 0, 1], atol=1e-7)


def test_bad_up(tmp_path):
    path = tmp_path / "box.obj"
    _box().export(path)
    with pytest.raises(ParamError, match="up"):
        load(path, up="x")


def test_nan_faces_dropped_with_warning(tmp_path):
    path = tmp_path / "nan.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv nan 0 0\nv 2 2 0\nf 1 2 3\nf 1 2 4\nf 1 2 2\nf 2 5 3\n")
    with pytest.warns(SnowcoverWarning, match=r"dropped 2 faces"):
        scene = load(path)
    m = scene.meshes[0]
    assert m.triangle_count == 2
    assert np.isfinite(m.positions).all() and len(m.positions) == 4


def test_all_nan_is_input_error(tmp_path):
    path = tmp_path / "nan.obj"
    path.write_text("v nan 0 0\nv 1 inf 0\nv 0 1 nan\nf 1 2 3\n")
    with pytest.raises(InputError, match="NaN/inf") as e:
        load(path)
    assert str(path) in str(e.value)


def test_point_cloud_is_input_error(tmp_path):
    path = tmp_path / "pc.ply"
    trimesh.PointCloud(np.random.default_rng(1).random((20, 3))).export(path)
    with pytest.raises(InputError, match="no triangles"):
        load(path)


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


def _write(path: Path, data: bytes | None) -> Path:
    if data is None:
        path.mkdir()
    else:
        path.write_bytes(data)
    return path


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


@pytest.mark.skipif(not SHARED_SCENES.is_dir(), reason="shared/scenes not present")
def test_shared_scenes():
    files = sorted(p for p in SHARED_SCENES.iterdir() if p.suffix.lower() in (".obj", ".ply", ".glb", ".stl", ".off"))
    assert files
    for path in files:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SnowcoverWarning)
            scene = load(path)
        assert scene.triangle_count > 1000, path
        assert np.isfinite(scene.bounds).all()
        for m in scene.meshes:
            assert np.isfinite(m.normals).all()
    tree = load(SHARED_SCENES / "tree_ez_ash_large.glb")
    assert tree.triangle_count == 21512
    leaves = [m for m in tree.meshes if m.alpha_cutoff is not None]
    assert len(leaves) == 1 and leaves[0].alpha_cutoff == pytest.approx(0.5)
    assert leaves[0].texture is not None and leaves[0].double_sided
    truck = load(SHARED_SCENES / "CesiumMilkTruck.glb")
    # MANIFEST's 2,856 counts each geometry once; the wheel mesh has two instances
    assert truck.triangle_count == 2856 + 768
    assert any(m.texture is not None and m.uvs is not None for m in truck.meshes)
    assert load(SHARED_SCENES / "bunny_stanford_16k.ply").triangle_count == 16301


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


def _blender_obj(path: Path, parts: dict, material: str | None = "Material", statement: str = "o"):
    """An OBJ laid out as Blender writes one: a statement per object, global 1-based
    indices, normals and UVs per corner, one shared material."""
    lines = ["# made like Blender's OBJ exporter", "mtllib scene.mtl" if material else ""]
    (path.parent / "scene.mtl").write_text(f"newmtl {material}\nKd 0.8 0.8 0.8\n" if material else "")
    base = 0
    for name, mesh in parts.items():
        lines.append(f"{statement} {name}")
        lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in mesh.vertices]
        lines += [f"vn {x:.4f} {y:.4f} {z:.4f}" for x, y, z in mesh.vertex_normals]
        lines += [f"vt {u:.4f} {v:.4f}" for u, v in mesh.vertices[:, [0, 2]] * 0.1]
        lines += ["s 1"] + ([f"usemtl {material}"] if material else [])
        lines += ["f " + " ".join(f"{i}/{i}/{i}" for i in face + base + 1) for face in mesh.faces]
        base += len(mesh.vertices)
    path.write_text("\n".join(lines) + "\n")
    return path


def _three_objects():
    ground = trimesh.Trimesh([[-3, 0, -3], [3, 0, -3], [3, 0, 3], [-3, 0, 3]], [[0, 2, 1], [0, 3, 2]])
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.5)
    sphere.apply_translation([0, 0.5, 0])
    monkey = trimesh.creation.capsule(height=0.5, radius=0.3)
    monkey.apply_translation([1.5, 0.6, 0])
    return {"Ground": ground, "Sphere": sphere, "Monkey": monkey}


@pytest.mark.parametrize("statement", ["o", "g"])
def test_obj_objects_stay_objects(tmp_path, statement):
    """A Blender OBJ of three objects in one material loads as three named meshes, in file
    order, each with its own faces: so per-mesh logic (a closed sphere, export's meshes) sees
    each. Older exporters mark objects with g; that works alike."""
    parts = _three_objects()
    scene = load(_blender_obj(tmp_path / "scene.obj", parts, statement=statement))
    assert [m.name for m in scene.meshes] == ["Ground", "Sphere", "Monkey"]
    assert [m.triangle_count for m in scene.meshes] == [len(p.faces) for p in parts.values()]
    closed = {m.name: m.closed for m in scene.meshes}
    assert closed == {"Ground": False, "Sphere": True, "Monkey": True}
    for m, part in zip(scene.meshes, parts.values()):
        np.testing.assert_allclose(m.bounds, part.bounds, atol=1e-5)


def test_obj_objects_of_several_materials(tmp_path):
    """An object drawn in two materials is two meshes named object_material; an object of
    one material keeps its plain name; a g under an o (Blender's option) does not split."""
    path = tmp_path / "multi.obj"
    (tmp_path / "multi.mtl").write_text("newmtl Grey\nKd 0.5 0.5 0.5\nnewmtl Red\nKd 1 0 0\n")
    path.write_text("mtllib multi.mtl\no Ground\ng Ground_Mesh\nv 0 0 0\nv 1 0 0\nv 1 0 1\nv 0 0 1\n"
                    "usemtl Grey\nf 1 3 2\nf 1 4 3\no Roof\ng Roof_Mesh\nv 0 1 0\nv 1 1 0\nv 1 1 1\n"
                    "usemtl Red\nf 5 7 6\nusemtl Grey\nf 6 7 5\n")
    scene = load(path)
    assert sorted(m.name for m in scene.meshes) == ["Ground", "Roof_Grey", "Roof_Red"]
    assert scene.meshes[0].name == "Ground" and scene.meshes[0].triangle_count == 2
    red = next(m for m in scene.meshes if m.name == "Roof_Red")
    np.testing.assert_allclose(red.colors[0, :3], 1.0 * np.array([1, 0, 0]), atol=1e-6)


def test_glb_meshes_keep_the_files_node_order(tmp_path):
    """Ground, Sphere, Torus in the file: in that order, named so (trimesh hands them back
    reversed); a PLY's one mesh is named after the file's stem, as Blender names it."""
    out = trimesh.Scene()
    for name, g in (("Ground", trimesh.creation.box()), ("Sphere", trimesh.creation.icosphere(1)),
                    ("Torus", trimesh.creation.cylinder(1.0, 1.0))):
        out.add_geometry(g, geom_name=name, node_name=name)
    out.export(tmp_path / "three.glb")
    assert [m.name for m in load(tmp_path / "three.glb").meshes] == ["Ground", "Sphere", "Torus"]
    trimesh.creation.box().export(tmp_path / "crate.ply")
    assert [m.name for m in load(tmp_path / "crate.ply").meshes] == ["crate"]


def test_obj_objects_export_as_their_own_meshes(tmp_path):
    from snowcover.cli import main

    src = _blender_obj(tmp_path / "scene.obj", _three_objects())
    out = tmp_path / "snowy.glb"
    assert main(["export", str(src), "-o", str(out)]) == 0
    back = trimesh.load(out, force="scene", process=False)
    assert len(back.geometry) == 3
    assert sorted(back.geometry) == ["Ground", "Monkey", "Sphere"]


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


def test_given_normals_are_kept(tmp_path):
    box = trimesh.creation.box()
    path = tmp_path / "n.obj"
    _ = box.vertex_normals  # the smooth ones trimesh computes, written as vn
    box.export(path)
    m = load(path).meshes[0]
    assert len(m.positions) == 8  # not split: the file's normals are the author's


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


# --- a file's content, whatever its name -----------------------------------------------------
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


def test_short_reprs():
    from snowcover import demo_scene

    scene = demo_scene()
    assert len(repr(scene)) < 300 and "15 meshes" in repr(scene) and "10,500 triangles" in repr(scene)
    assert all(len(repr(m)) < 200 for m in scene.meshes)
    textured = Mesh([[0, 0, 0], [1, 0, 0], [0, 0, 1]], [[0, 2, 1]], uvs=np.zeros((3, 2)),
                    texture=np.zeros((512, 256, 4), np.uint8), name="card")
    assert repr(textured) == "<Mesh 'card': 3 vertices, 1 triangles, texture 256x512, UVs>"


# --- the registries: a format is one module and one registration -------------------------------
def test_every_format_is_registered_and_listed():
    from snowcover import formats
    from snowcover.formats import sniff as sniffing

    assert {k: r.extensions for k, r in formats.READERS.items()} == {
        "obj": (".obj",), "ply": (".ply",), "stl": (".stl",), "off": (".off",), "glb": (".glb",), "gltf": (".gltf",)}
    assert {k: w.extensions for k, w in formats.WRITERS.items()} == {"obj": (".obj",), "ply": (".ply",), "glb": (".glb",)}
    assert formats.SUPPORTED == {e: k for k, r in formats.READERS.items() for e in r.extensions}
    assert formats.WRITABLE == {e: k for k, w in formats.WRITERS.items() for e in w.extensions}
    from snowcover.export import MESH_EXTENSIONS

    assert MESH_EXTENSIONS is formats.WRITABLE  # export writes what the writers write
    # every reader's kind is one its content can be told by, and its name is said in messages
    assert {kind for kind, _ in sniffing.SNIFFERS} == set(formats.READERS)
    assert all(r.name for r in formats.READERS.values())


def test_a_registered_reader_loads_through_load(tmp_path, monkeypatch):
    """A made-up format: a reader and a sniffer registered, and formats.load reads it, tells
    it by its content, and lists it among the supported types; nothing else changes."""
    from snowcover import formats
    from snowcover.formats import sniff as sniffing

    for table in ("READERS", "SUPPORTED"):
        monkeypatch.setattr(formats, table, dict(getattr(formats, table)))
    monkeypatch.setattr(sniffing, "SNIFFERS", list(sniffing.SNIFFERS))

    def read_toy(p, up, crease_deg):  # "TOY\n" then one triangle's nine coordinates
        xyz = np.array(p.read_text().split()[1:], dtype=np.float64).reshape(3, 3)
        return Scene([Mesh(xyz, [[0, 1, 2]], name=p.stem)], source="ignored")

    formats.register_reader("toy", read_toy, extensions=(".toy",), name="TOY",
                            sniff=lambda head, size: head.startswith(b"TOY\n"))
    toy = tmp_path / "tri.toy"
    toy.write_text("TOY\n0 0 0  1 0 0  0 0 1\n")
    scene = formats.load(toy)
    assert [m.name for m in scene.meshes] == ["tri"] and scene.triangle_count == 1
    assert scene.source == str(toy)  # load names the scene after the path given
    assert sniffing.sniff(toy.read_bytes(), toy.stat().st_size) == "toy"
    with pytest.raises(InputError, match=r"is a TOY file, not OBJ: rename it to \.toy"):
        load(toy.rename(tmp_path / "tri.obj"))
    with pytest.raises(InputError, match=r"supported: .*\.gltf, \.toy$"):
        load(_write(tmp_path / "x.usd", b"#usda 1.0\n"))
    with pytest.raises(ValueError, match="not a new"):  # an extension is one format's
        formats.register_reader("toy2", read_toy, extensions=(".obj",), name="TOY2")


def test_load_control_reads_grey_images(tmp_path):
    from snowcover.formats import load_control

    Image.fromarray(np.full((3, 4), 128, np.uint8)).save(tmp_path / "c.png")
    grey = load_control(tmp_path / "c.png")
    assert grey.shape == (3, 4) and grey.dtype == np.float32 and abs(float(grey.mean()) - 128 / 255) < 1e-6
    Image.fromarray(np.full((2, 2), 65535, np.uint16)).save(tmp_path / "wide.png")
    assert float(load_control(tmp_path / "wide.png").min()) == 1.0
    with pytest.raises(InputError, match="file not found"):
        load_control(tmp_path / "none.png")
