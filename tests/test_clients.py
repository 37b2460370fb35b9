"""Exports that Blender, three.js and game engines take as they are: materials, names, the
snow amount where their importers keep it, baked textures, upright PLY, sound normals — and
checked by the real clients where they are installed (.ci/run installs both): the Khronos
glTF validator (npm gltf-validator) and Blender's own importers, run headless."""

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

from snowcover import Camera, Mesh, Renderer, Scene, SnowParams, load
from snowcover.cli import main
from snowcover.demo import table_scene
from snowcover.export import export, face_facing_normals, snow_layer, snowy_meshes
from snowcover.formats.gltf import SNOW_COLOUR_SET
from snowcover.scene import vertex_normals
from snowcover.refine import subdivide

HERE = Path(__file__).parent
VALIDATOR = Path(os.environ.get("GLTF_VALIDATOR_MODULES", HERE.parent / ".ci" / "node" / "node_modules"))
NO_VALIDATOR = ("the Khronos glTF validator is not installed, so no GLB was validated (npm install "
                "--prefix .ci/node gltf-validator; .ci/run does)")
NO_BLENDER = "Blender is not on PATH, so no export was imported into it (apt-get install blender; .ci/run does)"
SHARED = HERE.parents[1] / "shared" / "scenes"


def validate_glb(*paths) -> list:
    """The validator's report per file: {file, errors, warnings, messages}."""
    out = subprocess.run(["node", str(HERE / "clients" / "gltf_validate.mjs"), *map(str, paths)],
                         capture_output=True, text=True, timeout=120,
                         env={**os.environ, "GLTF_VALIDATOR_MODULES": str(VALIDATOR)})
    assert out.returncode == 0, out.stderr
    return [json.loads(line) for line in out.stdout.splitlines() if line.strip()]


def blender_import(path, picture=None) -> dict:
    args = ["blender", "-b", "--factory-startup", "--python", str(HERE / "clients" / "blender_import.py"), "--",
            str(path), str(path) + ".json"] + ([str(picture)] if picture else [])
    out = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0 and Path(str(path) + ".json").is_file(), out.stdout[-3000:] + out.stderr[-3000:]
    return json.loads(Path(str(path) + ".json").read_text())


def _doc(path) -> dict:
    raw = Path(path).read_bytes()
    return json.loads(raw[20:20 + struct.unpack("<I", raw[12:16])[0]])


def _textured_scene(side=64):
    """A ground with a 'logo' texture (a red disc on white) and a table over it."""
    img = np.full((side, side, 4), 255, np.uint8)
    yy, xx = np.mgrid[:side, :side]
    img[(xx - side * 0.3) ** 2 + (yy - side * 0.6) ** 2 < (side * 0.15) ** 2] = [200, 20, 20, 255]
    g = 4.0
    ground = Mesh([[-g, 0, -g], [g, 0, -g], [g, 0, g], [-g, 0, g]], [[0, 2, 1], [0, 3, 2]],
                  uvs=[[0, 1], [1, 1], [1, 0], [0, 0]], texture=img, name="ground")
    table = table_scene().meshes[1]
    return subdivide(Scene([ground, table], source="<textured>"), 0.25), img


def _leaf_texture(side=32):
    """A green disc on a transparent card: a leaf's cut-out."""
    img = np.zeros((side, side, 4), np.uint8)
    yy, xx = np.mgrid[:side, :side]
    img[(xx - side / 2) ** 2 + (yy - side / 2) ** 2 < (side * 0.4) ** 2] = [40, 140, 40, 255]
    return img


@pytest.fixture(scope="module")
def r():
    renderer = Renderer((128, 96))
    yield renderer
    renderer.release()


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
        export(with_card, files[name], r, params, **kw)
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
        export(scene, tmp_path / "out.ply", r, SnowParams(thickness=0.1, map_size=512))


def test_an_obj_export_keeps_each_mesh_as_a_named_object(exports, r, tmp_path):
    _, scene = exports
    out = tmp_path / "out.obj"
    with pytest.warns(UserWarning, match="'leaf' is cut out"):
        export(scene, out, r, SnowParams(thickness=0.1, map_size=512))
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
    raw = snow_layer(scene.meshes[0], r.inputs.vertex_snow(scene, params)[0], 0.2, params.snow_color, "branch_snow")
    p, f = raw.positions.astype(np.float64), raw.faces
    fn = np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])
    smooth = vertex_normals(raw.positions, raw.faces.astype(np.uint32))
    assert (np.einsum("fkc,fc->fk", smooth[f], fn) <= 0).sum() > 0  # the case is real
    out = tmp_path / "layer.glb"
    assert export(scene, out, r, params, snow_only=True)["meshes"] == 1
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


# --- baking the snow into the texture ----------------------------------------------------------
def test_a_baked_texture_holds_the_frames_snow_at_each_point(r, tmp_path):
    """The coverage baked into a textured ground equals, point for point within the noise,
    the f_p a frame shows there; the baked colour keeps the logo where there is no snow."""
    scene, img = _textured_scene(side=256)
    params = SnowParams(map_size=1024, displacement="off")
    out = tmp_path / "baked.glb"
    assert main(["export", "--bake", "256", "-o", str(out), str(_write(scene, tmp_path)),
                 "--params", _toml(tmp_path, 'map_size = 1024\ndisplacement = "off"\n')]) == 0
    cover = np.asarray(Image.open(tmp_path / "baked.coverage" / "ground.png"), np.float64) / 255.0
    r.resize((200, 200))
    f = r.render(load(tmp_path / "scene.glb"), Camera.orbit(scene, elevation=89.0, azimuth=0.0), params)
    on = f.mask & (np.abs(np.nan_to_num(f.position[..., 1], nan=9)) < 1e-4)
    x, z = f.position[on][:, 0], f.position[on][:, 2]
    u, v = (x + 4.0) / 8.0, 1.0 - (z + 4.0) / 8.0  # the ground's uvs: u along x, v against z
    rows = np.clip(((1.0 - v) * 256).astype(int), 0, 255)
    cols = np.clip((u * 256).astype(int), 0, 255)
    diff = np.abs(cover[rows, cols] - f.snow[on])
    assert on.sum() > 5000 and np.median(diff) < 0.02 and np.percentile(diff, 90) < 0.1
    baked = np.asarray(Image.open(_baked_texture(out, "ground")))
    under = cover < 0.05  # under the table: bare, the texture as it was
    assert under.sum() > 100
    np.testing.assert_allclose(baked[under][:, :3].astype(int), img[under][:, :3].astype(int), atol=3)


def test_the_trucks_logo_survives_a_bake_at_its_triangle_count(tmp_path):
    src = SHARED / "CesiumMilkTruck.glb"
    if not src.is_file():
        pytest.skip("../shared/scenes is not there")
    out = tmp_path / "truck.glb"
    assert main(["export", str(src), "-o", str(out), "--bake"]) == 0
    back = trimesh.load(out, force="scene", process=False)
    assert sum(len(g.faces) for g in back.geometry.values()) == load(src).triangle_count
    body = load(src).meshes[0]
    baked = np.asarray(Image.open(_baked_texture(out, "Cesium_Milk_Truck")).convert("RGB")).astype(int)
    cover = np.asarray(Image.open(tmp_path / "truck.coverage" / "Cesium_Milk_Truck.png")).astype(int)
    source = np.asarray(Image.fromarray(body.texture).convert("RGB").resize(baked.shape[1::-1])).astype(int)
    # at the middle of every face in the texture's layout (its own uvs, kept by the bake)
    uv = body.uvs[body.faces].mean(axis=1)
    rows = np.clip(((1.0 - uv[:, 1]) * baked.shape[0]).astype(int), 0, baked.shape[0] - 1)
    cols = np.clip((uv[:, 0] * baked.shape[1]).astype(int), 0, baked.shape[1] - 1)
    bare = cover[rows, cols] < 10
    assert bare.mean() > 0.2  # the sides
    close = np.abs(baked[rows, cols] - source[rows, cols]).max(axis=1) < 24
    assert np.mean(close[bare]) > 0.9  # logo and paint as they were where no snow lies


def _baked_texture(glb: Path, mesh: str) -> Path:
    """The PNG of ``mesh``'s base-colour texture in a GLB, extracted to a file."""
    doc = _doc(glb)
    raw = glb.read_bytes()
    blob = raw[20 + struct.unpack("<I", raw[12:16])[0] + 8:]
    m = next(x for x in doc["meshes"] if x["name"] == mesh)
    mat = doc["materials"][m["primitives"][0]["material"]]
    image = doc["images"][doc["textures"][mat["pbrMetallicRoughness"]["baseColorTexture"]["index"]]["source"]]
    view = doc["bufferViews"][image["bufferView"]]
    path = glb.with_name(f"{mesh}.png")
    path.write_bytes(blob[view.get("byteOffset", 0): view.get("byteOffset", 0) + view["byteLength"]])
    return path


def _write(scene: Scene, folder: Path) -> Path:
    """The scene as a GLB with its textures, uvs and names."""
    from trimesh.visual.material import PBRMaterial
    from trimesh.visual.texture import TextureVisuals

    out = trimesh.Scene()
    for m in scene.meshes:
        visual = None
        if m.texture is not None:
            visual = TextureVisuals(uv=m.uvs, material=PBRMaterial(baseColorTexture=Image.fromarray(m.texture)))
        t = trimesh.Trimesh(m.positions, m.faces, vertex_normals=m.normals, visual=visual, process=False)
        out.add_geometry(t, geom_name=m.name, node_name=m.name)
    path = folder / "scene.glb"
    out.export(path)
    return path


def _toml(folder: Path, text: str) -> str:
    p = folder / "p.toml"
    p.write_text(text)
    return str(p)


# --- normals on thin parts, PLY upright ----------------------------------------------------------
def test_no_exported_corner_normal_points_away_from_its_face(r):
    """A thin branch under snow far deeper than it is thick bends its top faces past its
    smooth normals; every exported corner still faces its face's way."""
    branch = trimesh.creation.cylinder(radius=0.01, height=1.0, sections=12)
    branch.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    branch.apply_translation([0.0, 0.5, 0.0])
    scene = subdivide(Scene([Mesh(branch.vertices, branch.faces, name="branch")]), 0.05)
    params = SnowParams(thickness=0.2, support="paper", slide="paper", map_size=1024)
    raw = snowy_meshes(scene, r, params)[0]
    p, f = raw.positions.astype(np.float64), raw.faces
    fn = np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])
    away = np.einsum("fkc,fc->fk", raw.normals[f], fn) <= 0
    assert away.sum() > 0  # the case is real: without the fix some would point away
    fixed = face_facing_normals(raw)
    p, f = fixed.positions.astype(np.float64), fixed.faces
    fn = np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])
    assert np.all(np.einsum("fkc,fc->fk", fixed.normals[f], fn) > 0)
    assert len(fixed.faces) == len(raw.faces)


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


def test_leaf_cards_sharing_one_image_bake_into_an_atlas_and_stay_cut_out(r, tmp_path):
    """Cards that all use the one leaf image overlap in texture space: each gets its own
    place in an xatlas atlas, the leaf read from its own uvs, the cut-out kept (MASK)."""
    pytest.importorskip("xatlas", reason="xatlas is the 'bake' extra (make installs it)")
    from trimesh.visual.material import PBRMaterial
    from trimesh.visual.texture import TextureVisuals

    from snowcover.passes.bake import uv_area

    leaf = np.zeros((64, 64, 4), np.uint8)
    yy, xx = np.mgrid[:64, :64]
    leaf[(xx - 32) ** 2 + (yy - 32) ** 2 < 20 ** 2] = [40, 120, 30, 255]  # a round leaf, cut out around
    cards = []
    for i in range(20):
        x, z = (i % 5) * 1.2, (i // 5) * 1.2
        cards.append(trimesh.Trimesh([[x, 1, z], [x + 1, 1, z], [x + 1, 1, z + 1], [x, 1, z + 1]],
                                     [[0, 2, 1], [0, 3, 2]], process=False))
    cards = trimesh.util.concatenate(cards)
    cards.visual = TextureVisuals(uv=np.tile([[0, 0], [1, 0], [1, 1], [0, 1]], (20, 1)),
                                  material=PBRMaterial(baseColorTexture=Image.fromarray(leaf), alphaMode="MASK",
                                                       alphaCutoff=0.5, doubleSided=True))
    src = tmp_path / "leaves.glb"
    trimesh.Scene(cards).export(src)
    out = tmp_path / "baked.glb"
    assert main(["export", str(src), "-o", str(out), "--bake", "256"]) == 0
    doc = _doc(out)
    mat = doc["materials"][0]
    assert mat["alphaMode"] == "MASK" and mat["alphaCutoff"] == pytest.approx(0.5) and mat["doubleSided"]
    back = list(trimesh.load(out, force="scene", process=False).geometry.values())[0]
    assert uv_area(np.asarray(back.visual.uv), np.asarray(back.faces)) <= 1.0  # an atlas: no overlap
    baked = np.asarray(Image.open(_baked_texture(out, doc["meshes"][0]["name"])))
    assert (baked[..., 3] == 0).mean() > 0.1 and (baked[..., 3] == 255).mean() > 0.1  # cut out, and leaf
    assert np.all(baked[baked[..., 3] == 255][:, 0] < 250)  # the baked colours, not a white stand-in


def test_bake_without_xatlas_keeps_vertex_colours_and_says_so(r, tmp_path, monkeypatch):
    """A mesh without UVs needs xatlas for its layout; without it the export still works,
    the snow in its vertex colours, with a warning naming the mesh."""
    import sys

    monkeypatch.setitem(sys.modules, "xatlas", None)  # import xatlas now fails
    box = Mesh(trimesh.creation.box().vertices, trimesh.creation.box().faces, name="crate")
    out = tmp_path / "crate.glb"
    with pytest.warns(UserWarning, match="mesh 'crate' has no texture layout to bake into"):
        export(Scene([box]), out, r, SnowParams(map_size=256), bake=64)
    doc = _doc(out)
    mat = doc["materials"][0]
    assert "baseColorTexture" not in mat["pbrMetallicRoughness"]
    assert "COLOR_0" in doc["meshes"][0]["primitives"][0]["attributes"]
