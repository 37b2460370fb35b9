"""Exports that Blender, three.js and game engines take as they are: materials, names, the
snow amount where their importers keep it, cut-outs, upright PLY, sound normals — and checked
by the real clients where they are installed (.ci/run installs both): the Khronos glTF
validator (npm gltf-validator) and Blender's own importers, run headless. (Baked textures:
test_export_bake.py.)"""

from __future__ import annotations

import json
import os
import shutil
import struct
import subprocess
from pathlib import Path

import numpy as np
import pytest
import trimesh
from PIL import Image

from helpers import baked_texture as _baked_texture, glb_json as _doc, textured_scene as _textured_scene
from snowcover import Mesh, Scene, SnowParams, load
from snowcover.cli import main
from snowcover.export import export, face_facing_normals, snow_layer, snowy_meshes
from snowcover.formats.gltf import SNOW_COLOUR_SET
from snowcover.scene import vertex_normals
from snowcover.geometry.refine import subdivide


HERE = Path(__file__).parent


VALIDATOR = Path(os.environ.get("GLTF_VALIDATOR_MODULES", HERE.parent / ".ci" / "node" / "node_modules"))


NO_VALIDATOR = ("the Khronos glTF validator is not installed, so no GLB was validated (npm install "
                "--prefix .ci/node gltf-validator; .ci/run does)")


NO_BLENDER = "Blender is not on PATH, so no export was imported into it (apt-get install blender; .ci/run does)"


def validate_glb(*paths) -> list:
    """The validator's report per file: {file, errors, warnings, messages}."""
    out = subprocess.run(["node", str(HERE / "clients" / "gltf_validate.mjs"), *map(str, paths)],
                         capture_output=True, text=True, timeout=120,
                         env={**os.environ, "GLTF_VALIDATOR_MODULES": str(VALIDATOR)})
    assert out.returncode == 0, out.stderr
    return [json.loads(line) for line in out.stdout.splitlines() if line.strip()]


def blender_import(path, picture=None, way="shim") -> dict:
    """Blender's report on importing ``path``; ``way``: blender_import.py's SNOWCOVER_BLENDER_WAY."""
    args = ["blender", "-b", "--factory-startup", "--python", str(HERE / "clients" / "blender_import.py"), "--",
            str(path), str(path) + ".json"] + ([str(picture)] if picture else [])
    out = subprocess.run(args, capture_output=True, text=True, timeout=300,
                         env={**os.environ, "SNOWCOVER_BLENDER_WAY": way})
    assert out.returncode == 0 and Path(str(path) + ".json").is_file(), out.stdout[-3000:] + out.stderr[-3000:]
    return json.loads(Path(str(path) + ".json").read_text())


def _leaf_texture(side=32):
    """A green disc on a transparent card: a leaf's cut-out."""
    img = np.zeros((side, side, 4), np.uint8)
    yy, xx = np.mgrid[:side, :side]
    img[(xx - side / 2) ** 2 + (yy - side / 2) ** 2 < (side * 0.4) ** 2] = [40, 140, 40, 255]
    return img


@pytest.fixture(scope="module")
def exports(tmp_path_factory, r):
    """Every kind of GLB snowcover writes: plain, two-sided and cut-out, the snow layers, baked."""
    folder = tmp_path_factory.mktemp("exports")
    scene, _ = _textured_scene()
    card = Mesh([[-1, 2, -1], [1, 2, -1], [1, 2, 1], [-1, 2, 1]], [[0, 2, 1], [0, 3, 2]], double_sided=True,
                name="card")
    leaf = Mesh([[-1, 1.5, 2], [1, 1.5, 2], [1, 1.5, 4], [-1, 1.5, 4]], [[0, 2, 1], [0, 3, 2]],
                uvs=[[0, 0], [1, 0], [1, 1], [0, 1]], texture=_leaf_texture(), alpha_cutoff=0.5, name="leaf")
    with_card = Scene([*scene.meshes, card, subdivide(Scene([leaf]), 0.25).meshes[0]])
    params = SnowParams(thickness=0.1, map_size=512)
    files = {}
    for name, kw in (("plain", {}), ("layer", {"snow_only": True}), ("baked", {"bake": 128})):
        files[name] = folder / f"{name}.glb"
        export(r, with_card, files[name], params, **kw)
    return files, with_card


def test_every_mesh_has_a_material_that_shows_its_colours(exports):
    files, scene = exports
    doc = _doc(files["plain"])
    assert len(doc["materials"]) == len(doc["meshes"]) == len(scene.meshes)
    for mesh in doc["meshes"]:
        prim = mesh["primitives"][0]
        mat = doc["materials"][prim["material"]]
        pbr = mat["pbrMetallicRoughness"]
        assert pbr["baseColorFactor"] == [1.0, 1.0, 1.0, 1.0] and pbr["metallicFactor"] == 0.0
        assert 0.7 <= pbr["roughnessFactor"] <= 1.0
        assert "COLOR_0" in prim["attributes"] and SNOW_COLOUR_SET in prim["attributes"]
        assert mat.get("doubleSided", False) == (mesh["name"] == "card")


def test_names_are_kept_and_the_layer_is_name_snow(exports):
    files, scene = exports
    assert [n["name"] for n in _doc(files["plain"])["nodes"]] == [m.name for m in scene.meshes]
    layer = _doc(files["layer"])
    names = [n["name"] for n in layer["nodes"]]
    assert names and all(n.endswith("_snow") for n in names) and "ground_snow" in names
    mat = layer["materials"][layer["meshes"][0]["primitives"][0]["material"]]
    colour = mat["pbrMetallicRoughness"]["baseColorFactor"][:3]
    assert colour == pytest.approx(list(SnowParams().snow_color), abs=1 / 255)  # (stored as bytes)


def test_the_snow_amount_is_also_a_colour_set(exports, r):
    """COLOR_1 carries f_p as grey, equal to _snow, so importers that drop _snow keep it."""
    files, scene = exports
    back = trimesh.load(files["plain"], force="scene", process=False)
    snow = np.asarray(back.geometry["ground"].vertex_attributes["_snow"], np.float64).ravel()
    doc = _doc(files["plain"])
    raw = files["plain"].read_bytes()
    json_len = struct.unpack("<I", raw[12:16])[0]
    blob = raw[20 + json_len + 8:]
    ground = next(m for m in doc["meshes"] if m["name"] == "ground")
    acc = doc["accessors"][ground["primitives"][0]["attributes"][SNOW_COLOUR_SET]]
    view = doc["bufferViews"][acc["bufferView"]]
    grey = np.frombuffer(blob, np.float32, count=4 * acc["count"], offset=view["byteOffset"]).reshape(-1, 4)
    np.testing.assert_allclose(grey[:, 0], snow, atol=1e-6)
    np.testing.assert_allclose(grey[:, 1], grey[:, 0])
    assert snow.max() > 0.9 and snow.min() == 0.0


def _base_texture(glb: Path, mesh: str) -> np.ndarray:
    return np.asarray(Image.open(_baked_texture(glb, mesh)).convert("RGBA"))


def test_a_cut_out_stays_cut_out_in_the_export_and_its_snow_layer(exports):
    """Without --bake a leaf card keeps its outline: a white texture with the card's alpha,
    MASK at its cutoff, the colour in COLOR_0; its snow layer likewise (no solid white quad)."""
    files, scene = exports
    leaf = next(m for m in scene.meshes if m.name == "leaf")
    for kind, name in (("plain", "leaf"), ("layer", "leaf_snow")):
        doc = _doc(files[kind])
        mesh = next(m for m in doc["meshes"] if m["name"] == name)
        mat = doc["materials"][mesh["primitives"][0]["material"]]
        assert mat["alphaMode"] == "MASK" and mat["alphaCutoff"] == 0.5, kind
        assert "TEXCOORD_0" in mesh["primitives"][0]["attributes"]
        tex = _base_texture(files[kind], name)
        np.testing.assert_array_equal(tex[..., 3], leaf.texture[..., 3])
        assert np.all(tex[..., :3] == 255)
    others = [m for m in _doc(files["plain"])["materials"] if not m["name"].startswith("leaf")]
    assert all(m.get("alphaMode", "OPAQUE") == "OPAQUE" for m in others)


def test_a_ply_export_of_a_cut_out_says_it_is_lost(exports, r, tmp_path):
    _, scene = exports
    with pytest.warns(UserWarning, match=r"'leaf' is cut out by a texture's alpha.*export to \.glb"):
        export(r, scene, tmp_path / "out.ply", SnowParams(thickness=0.1, map_size=512))


def test_an_obj_export_keeps_each_mesh_as_a_named_object(exports, r, tmp_path):
    _, scene = exports
    out = tmp_path / "out.obj"
    with pytest.warns(UserWarning, match="'leaf' is cut out"):
        export(r, scene, out, SnowParams(thickness=0.1, map_size=512))
    objects = [line[2:] for line in out.read_text().splitlines() if line.startswith("o ")]
    assert objects == [m.name for m in scene.meshes]
    assert [m.name for m in load(out).meshes] == objects


def test_the_snow_layers_corners_face_their_faces(r, tmp_path):
    """--snow-only on a thin branch under deep snow: the layer's smooth normals would point
    away from its thin sides; none does in the file."""
    branch = trimesh.creation.cylinder(radius=0.01, height=1.0, sections=12)
    branch.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    branch.apply_translation([0.0, 0.5, 0.0])
    scene = subdivide(Scene([Mesh(branch.vertices, branch.faces, name="branch")]), 0.05)
    params = SnowParams(thickness=0.2, support="paper", slide="paper", map_size=1024)
    raw = snow_layer(r.engine.snow_surface(scene, params).meshes[0], r.engine.vertex_snow(scene, params)[0], 0.2,
                     params.snow_color, "branch_snow")
    p, f = raw.positions.astype(np.float64), raw.faces
    fn = np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])
    smooth = vertex_normals(raw.positions, raw.faces.astype(np.uint32))
    assert (np.einsum("fkc,fc->fk", smooth[f], fn) <= 0).sum() > 0  # the case is real
    out = tmp_path / "layer.glb"
    assert export(r, scene, out, params, snow_only=True)["meshes"] == 1
    back = trimesh.load(out, force="scene", process=False)
    g = back.geometry["branch_snow"]
    p, f = np.asarray(g.vertices, np.float64), np.asarray(g.faces)
    fn = np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])
    ok = np.linalg.norm(fn, axis=1) > 1e-12
    corners = np.einsum("fkc,fc->fk", np.asarray(g.vertex_normals)[f], fn)[ok]
    assert len(corners) > 100 and np.all(corners > 0)


def test_every_glb_passes_the_khronos_validator(exports):
    if not shutil.which("node") or not (VALIDATOR / "gltf-validator").is_dir():
        pytest.skip(NO_VALIDATOR)
    files, _ = exports
    for report in validate_glb(*files.values()):
        assert report["errors"] == 0, report


# --- normals on thin parts, PLY upright ----------------------------------------------------------
def test_no_exported_corner_normal_points_away_from_its_face(r):
    """A thin branch under snow far deeper than it is thick bends its top faces past its
    smooth normals; every exported corner still faces its face's way."""
    branch = trimesh.creation.cylinder(radius=0.01, height=1.0, sections=12)
    branch.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    branch.apply_translation([0.0, 0.5, 0.0])
    scene = subdivide(Scene([Mesh(branch.vertices, branch.faces, name="branch")]), 0.05)
    params = SnowParams(thickness=0.2, support="paper", slide="paper", map_size=1024)
    raw = snowy_meshes(r, scene, params)[0]
    p, f = raw.positions.astype(np.float64), raw.faces
    fn = np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])
    away = np.einsum("fkc,fc->fk", raw.normals[f], fn) <= 0
    assert away.sum() > 0  # the case is real: without the fix some would point away
    fixed = face_facing_normals(raw)
    p, f = fixed.positions.astype(np.float64), fixed.faces
    fn = np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])
    assert np.all(np.einsum("fkc,fc->fk", fixed.normals[f], fn) > 0)
    assert len(fixed.faces) == len(raw.faces)


@pytest.mark.gl
def test_a_ply_written_z_up_is_upright_in_z(tmp_path):
    src = tmp_path / "tall.ply"
    trimesh.creation.box(extents=(1.0, 3.0, 1.0)).export(src)  # tall along y
    out = tmp_path / "out.ply"
    assert main(["export", str(src), "-o", str(out), "--write-up", "z"]) == 0
    back = trimesh.load(out, process=False)
    ext = back.bounds[1] - back.bounds[0]
    assert ext[2] > 2.9 and ext[1] < 1.5
    data = back.metadata["_ply_raw"]["vertex"]["data"]
    np.testing.assert_allclose(data["s"], data["snow"])  # the snow, as a UV map Blender keeps


# --- the real client: Blender, headless -----------------------------------------------------------
def test_blender_imports_the_glb_with_names_material_snow_and_up(exports, tmp_path):
    if not shutil.which("blender"):
        pytest.skip(NO_BLENDER)
    files, scene = exports
    report = {o["name"]: o for o in blender_import(files["plain"])["objects"]}
    assert set(report) == {m.name for m in scene.meshes}
    ground = report["ground"]
    assert ground["material"] == "ground_material" and "VERTEX_COLOR" in ground["nodes"]
    assert "Col.001" in ground["colour_attributes"] and ground["snow_max"] > 0.9
    assert ground["z_extent"] < 0.5 and ground["y_extent"] > 7.0  # Blender's z is up: the ground lies flat
    baked = {o["name"]: o for o in blender_import(files["baked"])["objects"]}
    assert baked["ground"]["images"] and "Col.001" in baked["ground"]["colour_attributes"]
    layer = blender_import(files["layer"])["objects"]
    assert layer and all(o["name"].endswith("_snow") and o["material"] for o in layer)


def test_blender_imports_the_glb_without_the_shim_with_smooth_shading(exports):
    """docs/exports.md's second way: the importer's Shading set to Smooth never reaches the
    line that calls np.bool (its "Normals" guess does), so no shim is needed."""
    if not shutil.which("blender"):
        pytest.skip(NO_BLENDER)
    files, scene = exports
    report = {o["name"]: o for o in blender_import(files["plain"], way="smooth")["objects"]}
    assert set(report) == {m.name for m in scene.meshes} and report["ground"]["snow_max"] > 0.9


@pytest.mark.gl
def test_blender_imports_the_ply_upright_with_the_snow_as_a_uv_map(tmp_path):
    if not shutil.which("blender"):
        pytest.skip(NO_BLENDER)
    src = tmp_path / "tall.ply"
    tall = trimesh.creation.box(extents=(1.0, 3.0, 1.0))
    ground = trimesh.creation.box(extents=(6.0, 0.1, 6.0))
    ground.apply_translation([0, -1.55, 0])
    trimesh.util.concatenate([tall, ground]).export(src)
    out = tmp_path / "out.ply"
    assert main(["export", str(src), "-o", str(out), "--write-up", "z"]) == 0
    obj = blender_import(out)["objects"][0]
    assert obj["z_extent"] > 3.0 and obj["y_extent"] < 6.5  # upright: y-up input stands in Blender's z
    assert obj["uv_layers"] and obj["uv_u_max"] > 0.9  # the snow in U
