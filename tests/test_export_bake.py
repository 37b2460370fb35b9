"""export --bake: the snow baked into each textured mesh's base colour, equal to the frame's
snow at each point; the texture's own layout kept, an xatlas atlas where there is none or where
cards share one image, and the vertex colours where xatlas is missing."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh
from PIL import Image

from helpers import baked_texture as _baked_texture, glb_json as _doc, textured_scene as _textured_scene
from snowcover import Camera, Mesh, Scene, SnowParams, load
from snowcover.cli import main
from snowcover.export import export

SHARED = Path(__file__).parents[2] / "shared" / "scenes"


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


@pytest.mark.gl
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
        export(r, Scene([box]), out, SnowParams(map_size=256), bake=64)
    doc = _doc(out)
    mat = doc["materials"][0]
    assert "baseColorTexture" not in mat["pbrMetallicRoughness"]
    assert "COLOR_0" in doc["meshes"][0]["primitives"][0]["attributes"]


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
