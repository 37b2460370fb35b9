"""The default depth does not depend on how much ground was modelled: 0.25 m in the scene's
unit (glTF: metres; OBJ/PLY/STL: metres assumed, or --unit), capped for a model of unknown
scale, and every command that makes snow says what it was and where it came from."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from snowcover import SnowParams, load
from snowcover.cli import main
from snowcover.errors import ParamError
from snowcover.params import DEFAULT_SNOW_DEPTH_M
from snowcover.scene import Unit
from snowcover.snow import derive


def _yard(path, size_m: float):
    """A flat ground ``size_m`` square (two triangles) with a 1 m box on it, written to ``path``."""
    s = size_m / 2.0
    ground = trimesh.Trimesh([[-s, 0, -s], [s, 0, -s], [s, 0, s], [-s, 0, s]], [[0, 2, 1], [0, 3, 2]])
    box = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    box.apply_translation([0.0, 0.5, 0.0])
    trimesh.util.concatenate([ground, box]).export(path)
    return path


def _depth_line(out: str) -> str:
    return next(line for line in out.splitlines() if line.startswith("snow depth "))


@pytest.mark.gl
def test_a_40_m_street_and_a_4_m_yard_get_the_same_depth(tmp_path, capsys):
    street, yard = _yard(tmp_path / "street.glb", 40.0), _yard(tmp_path / "yard.glb", 4.0)
    depths = [derive.thickness(load(p), SnowParams()) for p in (street, yard)]
    assert depths == [DEFAULT_SNOW_DEPTH_M, DEFAULT_SNOW_DEPTH_M]
    for p in (street, yard):
        assert main(["export", str(p), "-o", str(tmp_path / f"{p.stem}.ply")]) == 0
        assert _depth_line(capsys.readouterr().out) == \
            "snow depth 0.25 m (the default; glTF is in metres by its specification)"
    # and the exported open ground stands 0.25 m up on both
    for p in (street, yard):
        lifted = trimesh.load(tmp_path / f"{p.stem}.ply", process=False).vertices
        corner = lifted[np.abs(np.abs(lifted[:, 0]) - np.abs(lifted[:, 0]).max()) < 1e-6]
        assert np.median(corner[:, 1]) == pytest.approx(DEFAULT_SNOW_DEPTH_M, abs=0.01)


@pytest.mark.gl
def test_an_obj_is_in_metres_unless_told_and_unit_turns_the_default_into_its_units(tmp_path, capsys):
    obj = _yard(tmp_path / "yard.obj", 8.0)
    assert derive.thickness(load(obj), SnowParams()) == DEFAULT_SNOW_DEPTH_M
    cm = load(obj, unit="cm")
    assert cm.unit.metres == 0.01 and cm.unit.known
    assert derive.thickness(cm, SnowParams()) == pytest.approx(25.0)
    assert derive.thickness(load(obj, unit="0.3048"), SnowParams()) == pytest.approx(0.25 / 0.3048)
    assert main(["render", str(obj), "--unit", "cm", "-o", str(tmp_path / "y.png"), "--size", "32x24"]) == 0
    assert _depth_line(capsys.readouterr().out) == "snow depth 0.25 m = 25 world units (the default; --unit cm)"
    # a depth given is in world units, and said so
    given = SnowParams(thickness=0.4)
    assert derive.depth_line(load(obj), given) == "snow depth 0.4 world units (SnowParams.thickness)"
    assert derive.depth_line(cm, given) == "snow depth 0.4 world units = 0.004 m (SnowParams.thickness)"


def test_a_model_of_unknown_scale_is_not_buried(tmp_path):
    bunny_sized = tmp_path / "small.ply"
    trimesh.creation.icosphere(3, radius=0.08).export(bunny_sized)
    scene = load(bunny_sized)
    assert not scene.unit.known
    depth = derive.thickness(scene, SnowParams())
    assert depth == pytest.approx(0.05 * 2.0 * scene.radius)  # 5 % of its diagonal, not 0.25
    line = derive.depth_line(scene, SnowParams())
    assert "capped at 5% of the scene's" in line and "say --unit" in line
    # told its unit, it is believed
    assert derive.thickness(load(bunny_sized, unit="m"), SnowParams()) == DEFAULT_SNOW_DEPTH_M


@pytest.mark.parametrize("text", ["furlong", "0", "-1", "nan"])
def test_a_bad_unit_is_one_line_and_status_2(tmp_path, capsys, text):
    obj = _yard(tmp_path / "yard.obj", 8.0)
    with pytest.raises(ParamError, match="a unit is one of m, km, cm, mm, ft, in"):
        Unit.named(text, f"--unit {text}")
    out = tmp_path / "y.png"
    assert main(["render", str(obj), "--unit", text, "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"--unit {text}" in err[0]
    assert not out.exists()


def test_the_demo_is_in_metres_and_refuses_a_unit(capsys):
    assert main(["render", "demo", "--unit", "cm", "-o", "never.png"]) == 2
    assert "the built-in scene is in metres" in capsys.readouterr().err


@pytest.mark.gl
def test_a_data_sets_record_keeps_the_depth_and_the_unit(tmp_path, capsys):
    _yard(tmp_path / "yard.obj", 8.0)
    spec = tmp_path / "spec.toml"
    spec.write_text('out = "set"\nseed = 1\nsize = [32, 24]\ncount = 1\nscenes = ["yard.obj"]\nunit = "cm"\n')
    assert main(["dataset", str(spec)]) == 0
    assert "snow depth 0.25 m = 25 world units (the default; the spec's unit cm)" in capsys.readouterr().out
    record = json.loads(next((tmp_path / "set").glob("samples/*/record.json")).read_text())
    assert record["resolved"]["thickness"] == pytest.approx(25.0)
    assert record["resolved"]["depth"] == "snow depth 0.25 m = 25 world units (the default; the spec's unit cm)"
    assert record["resolved"]["unit"] == {"metres": 0.01, "said": "the spec's unit cm"}
    spec.write_text(spec.read_text().replace('unit = "cm"', 'unit = "parsec-ish"'))
    assert main(["dataset", str(spec), "--out", str(tmp_path / "other")]) == 2


@pytest.mark.gl
def test_a_slopes_holding_depth_is_metres_in_a_scene_of_centimetres():
    """A 45° board holds about 1.1 m before its snow slides: under 2 m of snow (f_p about
    0.7 there) it keeps its hold, and in the same scene drawn in centimetres 110 world
    units, not 1.1."""
    from snowcover.demo.shapes import slope_scene
    from snowcover.engine import Engine
    from snowcover.scene import Mesh, Scene

    metres = slope_scene(45.0)
    cm = Scene([Mesh(m.positions * 100.0, m.faces, m.normals, m.colors, name=m.name) for m in metres.meshes],
               unit=Unit(0.01, "centimetres, as a test says", True))
    depths = []
    with Engine() as engine:
        for scene, deep in ((metres, 2.0), (cm, 200.0)):
            params = SnowParams(exposure_noise=0.0, inclination_noise=0.0, thickness=deep)
            board_snow = engine.vertex_snow(scene, params)[1]
            board = engine.snow_surface(scene, params).meshes[1]
            up = board.normals_for_snow[:, 1] > 0.5  # the board's upper face
            depths.append(np.median(deep * np.linalg.norm(board_snow.offset, axis=1)[up]))
    assert depths[0] == pytest.approx(1.1, abs=0.1)  # the hold at 45°, under the 1.4 m that fell
    assert depths[1] == pytest.approx(100.0 * depths[0], rel=0.02)
