"""The built-in scene by name: ``demo`` is taken wherever a scene file is (render, export,
animate, validate, view, bench --mesh), and a file really named ``demo`` in the current
folder wins over it."""

from __future__ import annotations

import re

import numpy as np
import pytest
import trimesh
from PIL import Image

from helpers import CLI_SIZE as SIZE, run

#: The demo scene's size as the commands print it (snowcover.demo.demo_scene()).
DEMO_TRIANGLES, DEMO_MESHES = "10,500 triangles", "15 meshes"


@pytest.fixture
def here(tmp_path, monkeypatch):
    """An empty current folder: ``demo`` names no file in it."""
    folder = tmp_path / "here"
    folder.mkdir()
    monkeypatch.chdir(folder)
    return folder


def _pixels(path) -> np.ndarray:
    with Image.open(path) as im:
        return np.asarray(im.convert("RGB")).astype(int)


@pytest.mark.gl
def test_render_demo_is_the_demo_command(capsys, here):
    rc, out, err = run(capsys, "render", "demo", "-o", "named.png", *SIZE)
    assert rc == 0, err
    assert "wrote named.png" in out and DEMO_TRIANGLES in out
    rc, _, err = run(capsys, "demo", "-o", "builtin.png", *SIZE)
    assert rc == 0, err
    np.testing.assert_array_equal(_pixels(here / "named.png"), _pixels(here / "builtin.png"))
    rc, out, err = run(capsys, "render", "demo", *SIZE)  # named after the scene, as any other
    assert rc == 0 and (here / "demo-snow.png").is_file(), err


@pytest.mark.gl
def test_export_animate_validate_take_demo(capsys, here):
    rc, out, err = run(capsys, "export", "demo", "-o", "snowy.ply")
    assert rc == 0, err
    assert DEMO_MESHES in out and (here / "snowy.ply").is_file()
    # the snow surface's triangles (the scene's, split where the snow changes across a face),
    # and the skirts that close the snow's steps at its creases
    written, skirts = (int(n.replace(",", "")) for n in re.search(r"([\d,]+) triangles, ([\d,]+) of them the steps", out).groups())
    given, made = (int(n.replace(",", "")) for n in re.search(r"\(([\d,]+) -> ([\d,]+)", out).groups())
    assert given == int(DEMO_TRIANGLES.split()[0].replace(",", "")) and made > given
    assert written - skirts == made and skirts > 0
    rc, out, err = run(capsys, "animate", "demo", "-o", "frames", "--frames", "2", "--turntable", *SIZE)
    assert rc == 0, err
    assert len(list((here / "frames").iterdir())) == 2
    pytest.importorskip("embreex")
    rc, out, err = run(capsys, "validate", "demo", *SIZE, "--rays", "4")
    assert rc == 0, err
    assert out.startswith("<demo>: ")


@pytest.mark.gl
def test_bench_mesh_demo(capsys, here):
    rc, out, err = run(capsys, "bench", "--mesh", "demo", "--sizes", "32x32", "--frames", "1", "--rounds", "1",
                       "--variants", "full")
    assert rc == 0, err
    assert "32x32 full" in out


@pytest.mark.gl
def test_view_demo(capsys, here, monkeypatch):
    pytest.importorskip("moderngl_window")
    monkeypatch.delenv("DISPLAY", raising=False)
    rc, out, err = run(capsys, "view", "demo", "--frames", "1", "--headless", "--no-ui", "--screenshot", "v.png",
                       "--size", "96x64")
    assert rc == 0, err
    rc, _, err = run(capsys, "view", "--frames", "1", "--headless", "--no-ui", "--screenshot", "d.png",
                       "--size", "96x64")
    assert rc == 0, err
    np.testing.assert_array_equal(_pixels(here / "v.png"), _pixels(here / "d.png"))


@pytest.mark.gl
def test_a_file_named_demo_wins(capsys, here):
    """A file called demo is read (and, having no extension a reader knows, refused with a
    line that says why it was read); a folder called demo is not a scene file."""
    (here / "demo").mkdir()
    rc, out, err = run(capsys, "render", "demo", "-o", "a.png", *SIZE)
    assert rc == 0 and DEMO_TRIANGLES in out, err
    (here / "demo").rmdir()
    trimesh.creation.box().export(here / "demo", file_type="obj")
    rc, out, err = run(capsys, "render", "demo", "-o", "b.png", *SIZE)
    assert rc == 2 and not (here / "b.png").exists()
    line, = err.splitlines()
    assert line.startswith("snowcover: error: demo: unsupported file type") and "instead of the built-in" in line


def test_is_demo_name_looks_in_the_folder_given(tmp_path):
    from snowcover.builtin import DEMO_SCENE_NAME, is_demo_name

    assert DEMO_SCENE_NAME == "demo"
    assert is_demo_name("demo", tmp_path) and not is_demo_name("demo.glb", tmp_path)
    assert not is_demo_name("./demo", tmp_path)  # a path is a file's name, never the scene's
    (tmp_path / "demo").write_text("a file")
    assert not is_demo_name("demo", tmp_path)


@pytest.mark.gl
def test_a_data_set_spec_takes_demo(capsys, tmp_path):
    """scenes = ["demo"] is the built-in scene (it used to match no scene file); a file
    named demo in the spec's folder would be read instead."""
    import json

    from helpers import dataset_spec
    from snowcover.builtin import DEMO_SCENE_NAME
    from snowcover.dataset import Spec

    spec = dataset_spec(tmp_path, count=2, scenes='["demo", "yard.ply"]')
    assert Spec.read(spec).scenes[0] == DEMO_SCENE_NAME
    rc, out, err = run(capsys, "dataset", str(spec))
    assert rc == 0, err
    records = [json.loads(line) for line in (tmp_path / "set" / "index.jsonl").read_text().splitlines()]
    assert {r["status"] for r in records} == {"done"}
    made = [json.loads((tmp_path / "set" / r["folder"] / "record.json").read_text()) for r in records]
    demo = [m for m in made if m["scene"] == "demo"]
    assert demo and len(demo[0]["meshes"]) == 15  # the demo scene's meshes, named
    (tmp_path / "demo").write_text("not a scene")
    with pytest.raises(Exception, match="read instead of the built-in scene"):
        Spec.read(spec)  # the file wins, and it is no scene file
