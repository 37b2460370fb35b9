"""Every real scene in the shared folder loads and renders sensibly (skipped where the folder is absent)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import snowcover
from snowcover.formats import SUPPORTED

SCENES = Path(__file__).resolve().parents[2] / "shared" / "scenes"
if not SCENES.is_dir():
    pytest.skip(f"no shared scene folder at {SCENES}", allow_module_level=True)

SIZE = (128, 96)
PARAMS = snowcover.SnowParams(map_size=1024)
SCENE_FILES = sorted(p.name for p in SCENES.iterdir() if p.is_file() and p.suffix.lower() in SUPPORTED)
#: Scenes with plenty of upward-facing surface: snow must lie somewhere on them.
UPWARD = ["bunny_stanford_16k.ply", "bunny_stanford_69k.obj", "CesiumMilkTruck.glb", "terrain_mountain.obj",
          "teapot_newell.obj"]
TRUCK = "CesiumMilkTruck.glb"
TREE = "tree_ez_ash_large.glb"


@pytest.fixture(scope="module")
def renderer():
    return snowcover.Renderer(SIZE)


@pytest.fixture(scope="module")
def scenes():
    """Loaded scenes by file name, each loaded once."""
    cache = {}

    def get(name):
        path = SCENES / name
        if not path.is_file():
            pytest.fail(f"{path} is missing from the shared scene folder")
        if name not in cache:
            cache[name] = snowcover.load(path)
        return cache[name]

    return get


def render(renderer, scene, params=PARAMS):
    return renderer.render(scene, snowcover.Camera.orbit(scene, aspect=SIZE[0] / SIZE[1]), params)


@pytest.fixture(scope="module")
def frames(renderer, scenes):
    cache = {}

    def get(name):
        if name not in cache:
            cache[name] = render(renderer, scenes(name))
        return cache[name]

    return get


def test_folder_has_scenes():
    assert len(SCENE_FILES) >= 4, SCENE_FILES
    for name in (TRUCK, TREE, "terrain_mountain.obj"):
        assert name in SCENE_FILES


@pytest.mark.parametrize("name", SCENE_FILES)
def test_scene_loads_and_renders(scenes, frames, name):
    scene = scenes(name)
    assert scene.triangle_count > 0
    assert np.isfinite(scene.bounds).all()
    f = frames(name)
    h, w = SIZE[1], SIZE[0]
    assert f.size == SIZE
    assert f.mask.shape == (h, w) and f.color.shape == (h, w, 3)
    assert f.mask.any(), "nothing covered"
    assert not f.mask.all(), "the scene should be framed with background around it"
    for attr in ("snow", "exposure", "inclination", "color"):
        a = getattr(f, attr)
        assert a.dtype == np.float32, attr
        assert not np.isnan(a).any(), f"NaN in {attr}"
    assert f.snow.min() >= 0.0 and f.snow.max() <= 1.0
    assert f.exposure.min() >= 0.0 and f.exposure.max() <= 1.0
    assert f.inclination.min() >= 0.0 and f.inclination.max() <= 1.0 + PARAMS.inclination_noise + 1e-6
    assert f.color.min() >= 0.0 and f.color.max() <= 1.0
    background = ~f.mask
    assert (f.snow[background] == 0).all()
    assert np.isnan(f.position[background]).all()
    assert np.isfinite(f.position[f.mask]).all()
    np.testing.assert_allclose(f.color[background], np.broadcast_to(PARAMS.background, f.color[background].shape),
                               atol=1e-6)


@pytest.mark.parametrize("name", UPWARD)
def test_snow_lies_on_upward_surfaces(frames, name):
    f = frames(name)
    assert (f.snow[f.mask] > 0).any()
    up = f.mask & (f.normal[..., 1] > 0.7)
    assert up.any()
    assert (f.snow[up] > 0).mean() > 0.25, "most of the upward-facing surface should hold some snow"


def _saturation(c):
    return (c.max(axis=-1) - c.min(axis=-1)) / np.maximum(c.max(axis=-1), 1e-6)


def test_truck_texture_shows(renderer, scenes, frames):
    scene, f = scenes(TRUCK), frames(TRUCK)
    assert any(m.texture is not None for m in scene.meshes)
    bare_ground = f.mask & (f.snow == 0)
    assert bare_ground.sum() > 100
    c = f.color[bare_ground]
    # not all white or grey: the logo and paint of the texture show where no snow lies
    assert (_saturation(c) > 0.3).mean() > 0.05
    assert c.std(axis=0).max() > 0.05

    # the same truck without its textures looks different where there is no snow
    bare = snowcover.Scene([dataclasses.replace(m, texture=None, uvs=None) for m in scene.meshes])
    g = render(renderer, bare)
    both = bare_ground & g.mask & (g.snow == 0)
    assert both.sum() > 100
    diff = np.abs(f.color[both] - g.color[both]).max(axis=-1)
    assert (diff > 0.05).mean() > 0.2


def test_tree_with_alpha_masked_leaves_renders(scenes, frames):
    scene, f = scenes(TREE), frames(TREE)
    masked = [m for m in scene.meshes if m.alpha_cutoff is not None]
    assert masked and all(m.texture is not None and m.uvs is not None for m in masked)
    assert f.mask.sum() > 50
    assert not np.isnan(f.color).any()
    assert (f.snow[f.mask] > 0).any()


def _leaf_coverage(scenes, size):
    scene = scenes(TREE)
    leaves = snowcover.Scene([m for m in scene.meshes if m.alpha_cutoff is not None])
    r = snowcover.Renderer(size)
    # frame the whole tree, draw only the leaves
    f = r.render(leaves, snowcover.Camera.orbit(scene, aspect=size[0] / size[1]), PARAMS)
    return float(f.mask.mean())


@pytest.mark.gl
def test_leaf_coverage_does_not_depend_on_image_size(scenes):
    small, large = _leaf_coverage(scenes, SIZE), _leaf_coverage(scenes, (512, 384))
    assert large > 0.02
    assert small > 0.5 * large, f"leaves cover {small:.4f} of a {SIZE} image but {large:.4f} of a 512x384 one"


@pytest.mark.gl
def test_snow_only_layer_of_the_armadillo_is_watertight(tmp_path, capsys):
    """A closed, edge-manifold real mesh: its snow layer must be a closed solid too
    (snowy patches touching at one vertex are trimmed so the rim does not pinch)."""
    import trimesh

    from snowcover.cli import main

    src = SCENES / "armadillo_29k.obj"
    if not src.exists():
        pytest.skip("armadillo_29k.obj is not in ../shared/scenes")
    out = tmp_path / "layer.glb"
    assert main(["export", str(src), "-o", str(out), "--snow-only"]) == 0
    t = trimesh.load(out, force="mesh", process=False)
    # closed where it lies: corners whose smooth normal would point away from their face have
    # vertices of their own (as a hard edge has in glTF); joined by position, it is watertight
    t.merge_vertices(merge_tex=True, merge_norm=True)
    assert t.is_watertight and t.is_winding_consistent and t.volume > 0
