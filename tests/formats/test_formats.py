"""snowcover.formats: load by format, transforms, colours, textures, objects and their names,
the registries, control images. (Normals and colours a file lacks: test_formats_normals.py;
bad files: test_bad_inputs_library.py.)"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
import trimesh
from PIL import Image

import snowcover
from helpers import blender_obj as _blender_obj, box as _box, three_objects as _three_objects, write_file as _write
from snowcover import Mesh, Scene
from snowcover.errors import InputError, SnowcoverWarning
from snowcover.formats import load
from snowcover.srgb import srgb_to_linear
from helpers import SHARED_SCENES


SHARED_SCENES = SHARED_SCENES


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


def test_up_z(tmp_path):
    path = tmp_path / "tri.obj"
    path.write_text("v 0 0 1\nv 1 0 1\nv 0 1 1\nf 1 2 3\n")
    m = load(path, up="z").meshes[0]
    np.testing.assert_allclose(m.positions[0], [0, 1, 0], atol=1e-7)
    np.testing.assert_allclose(m.normals[0], [0, 1, 0], atol=1e-6)  # +z face normal -> world +y
    m = load(path).meshes[0]
    np.testing.assert_allclose(m.positions[0], [0, 0, 1], atol=1e-7)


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


def test_mtl_texture_names_with_spaces_are_found(tmp_path):
    from PIL import Image

    Image.new("RGB", (4, 4), (220, 0, 0)).save(tmp_path / "my tex é.png")
    (tmp_path / "wall.mtl").write_text("newmtl m\nKd 1 1 1\nmap_Kd my tex é.png\n")
    (tmp_path / "wall.obj").write_text("mtllib wall.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nvt 0 0\nvt 1 0\nvt 1 1\n"
                                        "usemtl m\nf 1/1 2/2 3/3\n")
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error", SnowcoverWarning)
        scene = snowcover.load(tmp_path / "wall.obj")
    assert scene.meshes[0].texture is not None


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


def test_short_reprs():
    from snowcover import demo_scene

    scene = demo_scene()
    assert len(repr(scene)) < 300 and "15 meshes" in repr(scene) and "10,500 triangles" in repr(scene)
    assert all(len(repr(m)) < 200 for m in scene.meshes)
    textured = Mesh([[0, 0, 0], [1, 0, 0], [0, 0, 1]], [[0, 2, 1]], uvs=np.zeros((3, 2)),
                    texture=np.zeros((512, 256, 4), np.uint8), name="card")
    assert repr(textured) == "<Mesh 'card': 3 vertices, 1 triangle, texture 256x512, UVs>"


# --- objects and their names ---------------------------------------------------------------------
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


# --- the registries: a format is one module and one registration -------------------------------
def test_every_format_is_registered_and_listed():
    from snowcover import formats
    from snowcover.formats import sniff as sniffing

    assert {r.kind: r.extensions for r in formats.READERS} == {
        "obj": (".obj",), "ply": (".ply",), "stl": (".stl",), "off": (".off",), "glb": (".glb",), "gltf": (".gltf",),
        "spz": (".spz",)}
    assert {k: w.extensions for k, w in formats.WRITERS.items()} == {
        "obj": (".obj",), "ply": (".ply",), "glb": (".glb",), "usd": (".usd", ".usda", ".usdc", ".usdz")}
    assert formats.SUPPORTED == {e: r.kind for r in formats.READERS for e in r.extensions}
    assert formats.WRITABLE == {e: k for k, w in formats.WRITERS.items() for e in w.extensions}
    from snowcover.export import MESH_EXTENSIONS

    assert MESH_EXTENSIONS is formats.WRITABLE  # export writes what the writers write
    # every reader's kind is one its content can be told by, and its name is said in messages
    assert {kind for kind, _ in sniffing.SNIFFERS} == set(formats.READERS.formats)
    assert all(r.name for r in formats.READERS)


def test_a_registered_reader_loads_through_load(tmp_path, monkeypatch):
    """A made-up format: a reader and a sniffer registered, and formats.load reads it, tells
    it by its content, and lists it among the supported types; nothing else changes."""
    from snowcover import formats
    from snowcover.formats import sniff as sniffing

    readers = formats.READERS.copy()  # the toy format registered here, and gone after
    monkeypatch.setattr(formats, "READERS", readers)
    monkeypatch.setattr(formats, "SUPPORTED", readers.extensions)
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
    with pytest.raises(InputError, match=r"supported: .*\.gltf, \.spz, \.toy$"):
        load(_write(tmp_path / "x.usd", b"#usda 1.0\n"))
    with pytest.raises(ValueError, match="not a new"):  # an extension is one format's
        formats.register_reader("toy2", read_toy, extensions=(".obj",), name="TOY2")


# --- control images ------------------------------------------------------------------------------
def test_load_control_reads_grey_images(tmp_path):
    from snowcover.formats import load_control

    Image.fromarray(np.full((3, 4), 128, np.uint8)).save(tmp_path / "c.png")
    grey = load_control(tmp_path / "c.png")
    assert grey.shape == (3, 4) and grey.dtype == np.float32 and abs(float(grey.mean()) - 128 / 255) < 1e-6
    Image.fromarray(np.full((2, 2), 65535, np.uint16)).save(tmp_path / "wide.png")
    assert float(load_control(tmp_path / "wide.png").min()) == 1.0
    with pytest.raises(InputError, match="file not found"):
        load_control(tmp_path / "none.png")


def test_sixteen_bit_control_maps_keep_their_grey(tmp_path):
    import numpy as np
    from PIL import Image

    from snowcover.formats import load_control

    path = tmp_path / "c16.png"
    Image.fromarray(np.full((8, 8), 32768, np.uint16)).save(path)
    assert abs(float(load_control(path).mean()) - 0.5) < 1e-3


def test_an_obj_with_a_long_comment_preamble_loads(tmp_path):
    """More than the sniffed head of comments before the first statement (exporters write
    licence texts there): still an OBJ (it was refused as truncated or corrupt)."""
    path = tmp_path / "preamble.obj"
    path.write_text("# an exporter's comment, long enough to fill lines\n" * 300
                    + "v 0 0 0\nv 1 0 0\nv 0 0 1\nf 1 2 3\n")
    scene = load(path)
    assert scene.triangle_count == 1 and repr(scene).count("1 triangle,") == 1
