"""validate measures what render draws: the control map multiplies both exposures, a
snowfall's instant is measured where it puts the meshes, and it offers no option it ignores."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from PIL import Image

from snowcover import Camera, Renderer, SnowParams
from snowcover.cli import build_parser, main
from snowcover.snow.truth import validate

pytestmark = pytest.mark.gl  # every test here draws

pytest.importorskip("embreex")

FAST = ("--size", "64x48", "--rays", "8")
BELOW = ("--elevation", "-89", "--azimuth", "0", "--fov", "50")  # the ground seen from under it


def _write_scene(path, meshes):
    out = trimesh.Scene()
    for name, m in meshes.items():
        out.add_geometry(m, geom_name=name, node_name=name)
    out.export(path)
    return path


@pytest.fixture(scope="module")
def ground(tmp_path_factory):
    """Open flat ground, 8 x 8 m: every up-facing pixel sees the whole sky."""
    folder = tmp_path_factory.mktemp("ground")
    plane = trimesh.Trimesh([[-4, 0, -4], [4, 0, -4], [4, 0, 4], [-4, 0, 4]], [[0, 2, 1], [0, 3, 2]])
    return _write_scene(folder / "ground.glb", {"ground": plane})


@pytest.fixture(scope="module")
def street(tmp_path_factory):
    """Ground 12 x 6 m and a roof 2.5 m over its middle that slides off the ground's end
    (x + 12) between 0.5 and 0.6 h of a 1 h snowfall."""
    folder = tmp_path_factory.mktemp("street")
    plane = trimesh.Trimesh([[-6, 0, -3], [6, 0, -3], [6, 0, 3], [-6, 0, 3]], [[0, 2, 1], [0, 3, 2]])
    roof = trimesh.creation.box(extents=(3, 0.1, 3))
    roof.apply_translation([0, 2.5, 0])
    scene = _write_scene(folder / "street.glb", {"ground": plane, "roof": roof})
    timeline = folder / "t.toml"
    timeline.write_text("duration_h = 1.0\nrate_m_per_h = 0.05\ncover_h = 0.5\nstep_h = 0.25\n"
                        '[[move]]\nmesh = "roof"\nkeys = [{t_h = 0.0, translate = [0, 0, 0]}, '
                        '{t_h = 0.5, translate = [0, 0, 0]}, {t_h = 0.6, translate = [12, 0, 0]}]\n')
    return scene, timeline


def _figures(capsys, tmp_path, *argv) -> dict:
    out = tmp_path / "f.json"
    out.unlink(missing_ok=True)
    rc = main(["validate", *map(str, argv), *FAST, "--json", str(out)])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    return json.loads(out.read_text())


def _grey(path, rows):
    """A control image whose rows (top = north, world -z) are ``rows`` grey levels."""
    Image.fromarray(np.repeat(np.asarray(rows, np.uint8)[:, None], 8, axis=1)).save(path)
    return path


def test_a_black_control_map_leaves_no_exposure_where_the_ground_was_open(capsys, tmp_path, ground):
    plain = _figures(capsys, tmp_path, ground)
    assert plain["open"]["share"] > 0.99 and plain["mae"] < 0.01
    black = _figures(capsys, tmp_path, ground, "--control", _grey(tmp_path / "black.png", [0] * 8))
    # the reference is multiplied by the map as the render's f_e is: none open, all agreeing
    assert black["open"]["share"] == 0.0 and black["sheltered"]["share"] > 0.99
    assert black["agreement"] > 0.99 and black["mae"] < 0.01 and black["control"] is True


def test_the_control_map_lies_where_the_render_puts_it(capsys, tmp_path, ground):
    """North (the image's top, world -z) black, south white: half the ground open, and the
    reference's half is the render's half (a map read upside down would disagree everywhere)."""
    half = _figures(capsys, tmp_path, ground, "--control", _grey(tmp_path / "half.png", [0] * 4 + [255] * 4))
    assert 0.25 < half["open"]["share"] < 0.75 and 0.25 < half["sheltered"]["share"] < 0.75
    assert half["agreement"] > 0.95 and half["outside_rim_mae"] < 0.02


def test_the_library_multiplies_both_exposures_by_the_control_map(ground):
    from snowcover.formats import load

    scene = load(ground)
    r = Renderer((64, 48))
    try:
        cam = Camera.orbit(scene, aspect=64 / 48)
        v = validate(r, scene, cam, SnowParams(), rays=8, control=np.zeros((4, 4), np.float32))
    finally:
        r.release()
    counted = ~np.isnan(v.reference)
    assert counted.sum() > 500
    np.testing.assert_array_equal(v.reference[counted], 0.0)
    assert np.abs(v.ours[counted]).max() < 1e-6


def test_validate_measures_the_instant_of_a_snowfall(capsys, tmp_path, street):
    """Under the roof at 0 h the ground is sheltered; at 1 h the roof has gone and every
    bit of ground is open, and the rays are cast at the roof where the snowfall put it."""
    scene, timeline = street
    before = _figures(capsys, tmp_path, scene, *BELOW, "--timeline", timeline, "--at", "0")
    after = _figures(capsys, tmp_path, scene, *BELOW, "--timeline", timeline, "--at", "1")
    assert before["sheltered"]["share"] > 0.05 and after["sheltered"]["share"] < 0.01
    assert before["agreement"] > 0.97 and after["agreement"] > 0.97  # the reference posed too
    assert before["at_h"] == 0.0 and after["at_h"] == 1.0
    # the default instant is the timeline's end
    end = _figures(capsys, tmp_path, scene, *BELOW, "--timeline", timeline)
    assert end["sheltered"] == after["sheltered"] and end["at_h"] == 1.0
    rc = main(["validate", str(scene), *FAST, "--at", "0.5"])
    assert rc == 2 and "--at needs --timeline" in capsys.readouterr().err


def test_the_printed_report_says_which_instant_and_map(capsys, tmp_path, street):
    scene, timeline = street
    control = _grey(tmp_path / "white.png", [255] * 8)
    assert main(["validate", str(scene), *FAST, "--timeline", str(timeline), "--at", "0.25",
                 "--control", str(control)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert "at 0.25 h of the snowfall" in out[0] and "control map" in out[0]
    assert out[1] == "  every figure weighted by f_inc, the share the slope lets lie (walls count nothing)"
    assert out[2].startswith("  agreement (snow / no snow)") and len(out) == 15
    assert out[8].startswith("  as seen (exposure noise 0.5): agreement") and "shown snowy" in out[8]
    assert out[9].startswith("  the products from this camera") and "where they differ" in out[12]
    assert out[13].startswith("snow depth ") and "timeline" in out[13]
    assert "s to simulate the snowfall (1 step)" in out[14] and out[14].endswith(" s in all")


def _offered(command: str) -> set[str]:
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command").choices[command]
    return {s for a in sub._actions for s in a.option_strings}


def test_validate_offers_only_what_it_honours(capsys, tmp_path, ground):
    offered = _offered("validate")
    assert {"--control", "--timeline", "--at", "--max-edge", "--snow-dir", "--paper", "--params", "--up",
            "--size", "--rays", "--azimuth"} <= offered
    assert "--seed" in offered  # the noise of the picture "as seen"; the method's figures ignore it
    method = ("agreement", "mae", "open", "sheltered", "rim")
    runs = []
    for seed in ("0", "3"):
        path = tmp_path / f"seed{seed}.json"
        assert main(["validate", *FAST, "--seed", seed, "--json", str(path)]) == 0
        runs.append(json.loads(path.read_text()))
    assert all(runs[0][k] == runs[1][k] for k in method)
    assert runs[0]["seen"] != runs[1]["seen"]
    assert "--at" not in _offered("animate")  # animate runs the whole timeline


def test_validate_honours_max_edge_and_snow_dir(capsys, tmp_path, ground):
    base = _figures(capsys, tmp_path, ground)
    finer = _figures(capsys, tmp_path, ground, "--max-edge", "0.5")  # the same ground, split
    assert finer["pixels"] == base["pixels"] and finer["open"]["share"] > 0.99
    tilted = _figures(capsys, tmp_path, ground, "--snow-dir", "0.3,-1,0", "--params",
                      _toml(tmp_path, "fall_spread_deg = 2.0\n"))
    assert tilted["fall_spread_deg"] == 2.0 and tilted["open"]["share"] > 0.99
    bad = main(["validate", str(ground), *FAST, "--size", "0x10"])
    assert bad == 2 and "--size 0x10" in capsys.readouterr().err


def _toml(folder, text):
    p = folder / "p.toml"
    p.write_text(text)
    return p
