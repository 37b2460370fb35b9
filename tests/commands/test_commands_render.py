"""What render, demo and view write: the image in the format asked, the AOVs, and what each
option does to them; paths with spaces and accents."""

from __future__ import annotations

import os
import stat

import numpy as np
import pytest
import trimesh
from PIL import Image

from helpers import CLI_SIZE as SIZE, run, run_subprocess

pytestmark = pytest.mark.gl  # every test here draws


AOV_ARRAYS = {"snow": (48, 64), "exposure": (48, 64), "inclination": (48, 64),
              "position": (48, 64, 3), "normal": (48, 64, 3), "depth": (48, 64),
              "thickness": (48, 64)}


AOV_PREVIEWS = ("color", "snow", "exposure", "inclination", "depth", "thickness")


# --- the image -----------------------------------------------------------------------------------
def test_render_writes_png(capsys, box_glb, out_dir):
    out = out_dir / "out.png"
    rc, stdout, err = run(capsys, "render", box_glb, "-o", out, *SIZE)
    assert rc == 0, err
    assert err == ""
    assert "wrote" in stdout and "64x48" in stdout
    with Image.open(out) as im:
        assert im.format == "PNG" and im.size == (64, 48) and im.mode == "RGB"
    assert sorted(p.name for p in out_dir.iterdir()) == ["out.png"]


def test_output_has_ordinary_file_mode(capsys, box_glb, out_dir):
    out = out_dir / "out.png"
    rc, _, err = run(capsys, "render", box_glb, "-o", out, *SIZE)
    assert rc == 0, err
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(out.stat().st_mode) == 0o666 & ~mask


def test_overwrites_existing_output(capsys, box_glb, out_dir):
    out = out_dir / "out.png"
    out.write_bytes(b"old")
    rc, _, err = run(capsys, "render", box_glb, "-o", out, *SIZE)
    assert rc == 0, err
    assert Image.open(out).size == (64, 48)


@pytest.mark.parametrize("ext, fmt", [(".jpg", "JPEG"), (".tif", "TIFF"), (".webp", "WEBP")])
def test_other_image_formats(capsys, box_glb, out_dir, ext, fmt):
    out = out_dir / f"out{ext}"
    rc, _, err = run(capsys, "render", box_glb, "-o", out, *SIZE)
    assert rc == 0, err
    with Image.open(out) as im:
        assert im.format == fmt and im.size == (64, 48)


def test_render_without_o_names_the_image_after_the_scene(tmp_path):
    scene = tmp_path / "garden.ply"
    trimesh.creation.box().export(scene)
    res = run_subprocess("render", scene, *SIZE, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "garden-snow.png").is_file() and "wrote garden-snow.png" in res.stdout


def test_demo(capsys, out_dir):
    out = out_dir / "x.png"
    rc, stdout, err = run(capsys, "demo", "-o", out, "--size", "96x64")
    assert rc == 0, err
    assert err == ""
    with Image.open(out) as im:
        assert im.size == (96, 64)
        pixels = np.asarray(im)
    assert pixels.std() > 5  # not a flat image


def test_view_screenshot_says_what_it_wrote_and_no_ui_decides_the_panel(tmp_path):
    env = {"DISPLAY": "", "WAYLAND_DISPLAY": ""}
    shots = {}
    for flag in ([], ["--no-ui"]):
        shot = tmp_path / f"shot{len(flag)}.png"
        # (--panel open: at 320x240 the panel would start collapsed, its title bar only)
        res = run_subprocess("view", "--frames", "2", "--screenshot", shot, "--size", "320x240", "--panel", "open",
                             *flag, env=env)
        assert res.returncode == 0, res.stderr
        assert f"wrote {shot}" in res.stdout and ("without the panel" in res.stdout) == bool(flag)
        shots[bool(flag)] = np.asarray(Image.open(shot).convert("RGB")).astype(int)
    # the panel covers the top left corner of the picture when it is shown
    corner = np.abs(shots[False][:100, :100] - shots[True][:100, :100]).max(axis=-1)
    assert np.mean(corner > 30) > 0.3


# --- the AOVs ------------------------------------------------------------------------------------
def test_aov_folder(capsys, box_glb, tmp_path, out_dir):
    out, aov = out_dir / "o.png", tmp_path / "aov"
    rc, _, err = run(capsys, "render", box_glb, "-o", out, "--aov", aov, *SIZE)
    assert rc == 0, err
    expected = {f"{n}.npy" for n in AOV_ARRAYS} | {f"{n}.png" for n in AOV_PREVIEWS}
    assert {p.name for p in aov.iterdir()} == expected
    assert not [p.name for p in tmp_path.iterdir() if p.name.startswith(".")], "staging folder left behind"

    a = {}
    for name, shape in AOV_ARRAYS.items():
        a[name] = np.load(aov / f"{name}.npy")
        assert a[name].dtype == np.float32, name
        assert a[name].shape == shape, name
    for name in AOV_PREVIEWS:
        with Image.open(aov / f"{name}.png") as im:
            assert im.size == (64, 48), name

    background = np.isnan(a["position"]).any(axis=-1)
    hit = ~background
    assert np.isnan(a["position"][background]).all()
    assert np.isfinite(a["position"][hit]).all()
    assert 0 < hit.sum() < hit.size  # the box is framed with background around it
    snow = a["snow"]
    assert np.isfinite(snow).all() and snow.min() >= 0.0 and snow.max() <= 1.0
    assert (snow[background] == 0).all()
    assert snow[hit].max() > 0.0  # the box's top is open to the sky
    assert (a["exposure"][background] == 0).all()
    assert np.isinf(a["depth"][background]).all()
    assert (np.isfinite(a["depth"][hit]) & (a["depth"][hit] > 0)).all()
    assert (a["normal"][background] == 0).all()
    np.testing.assert_allclose(np.linalg.norm(a["normal"][hit], axis=-1), 1.0, atol=1e-3)

    # top row first: the camera looks down on the box, so the upper image rows show the
    # higher (and farther) parts of it, and the box's snowy top is in its upper part
    rows = np.nonzero(hit.any(axis=1))[0]
    third = max(1, len(rows) // 3)
    top, bottom = rows[:third], rows[-third:]
    y = a["position"][..., 1]
    assert np.nanmean(y[top]) > np.nanmean(y[bottom])
    up = a["normal"][..., 1] > 0.5  # (the top's snow, a quarter metre on a metre box, is a mound)
    assert up.any()
    assert np.mean(np.nonzero(up)[0]) < np.mean(np.nonzero(hit & ~up)[0])

    # color.png is the image written to -o
    np.testing.assert_array_equal(np.asarray(Image.open(aov / "color.png")), np.asarray(Image.open(out)))


def test_aov_into_existing_folder(capsys, box_glb, tmp_path, out_dir):
    aov = tmp_path / "aov"
    aov.mkdir()
    (aov / "keep.txt").write_text("mine")
    rc, _, err = run(capsys, "render", box_glb, "-o", out_dir / "o.png", "--aov", aov, *SIZE)
    assert rc == 0, err
    assert (aov / "keep.txt").read_text() == "mine" and (aov / "snow.npy").is_file()


# --- options -------------------------------------------------------------------------------------
def test_params_change_the_image(capsys, box_glb, tmp_path, out_dir):
    toml = tmp_path / "params.toml"
    toml.write_text("exposure_noise = 0\n")
    default, flat = out_dir / "default.png", out_dir / "flat.png"
    assert run(capsys, "render", box_glb, "-o", default, *SIZE)[0] == 0
    assert run(capsys, "render", box_glb, "-o", flat, "--params", toml, *SIZE)[0] == 0
    assert not np.array_equal(np.asarray(Image.open(default)), np.asarray(Image.open(flat)))


def test_paper_flag_is_the_papers_set_up_with_params_on_top(capsys, box_glb, tmp_path, out_dir):
    spelled = tmp_path / "paper.toml"
    spelled.write_text('ring_samples = 4\ncube_map_normalize = true\nshading = "forward"\n'
                       'vertex_snow = "readback"\nrim = "fixed"\nslide = "paper"\nsupport = "paper"\n'
                       'exposure_noise_shape = "paper"\ncrease_deg = 180.0\nmap_size = 512\n')
    small = tmp_path / "small.toml"
    small.write_text("map_size = 512\n")
    paper, by_hand, ours = out_dir / "paper.png", out_dir / "by_hand.png", out_dir / "ours.png"
    assert run(capsys, "render", box_glb, "-o", paper, "--paper", "--params", small, *SIZE)[0] == 0
    assert run(capsys, "render", box_glb, "-o", by_hand, "--params", spelled, *SIZE)[0] == 0
    assert run(capsys, "render", box_glb, "-o", ours, "--params", small, *SIZE)[0] == 0
    assert paper.read_bytes() == by_hand.read_bytes()
    assert not np.array_equal(np.asarray(Image.open(paper)), np.asarray(Image.open(ours)))


def test_params_valid_toml_in_snow_table(capsys, box_glb, tmp_path, out_dir):
    toml = tmp_path / "params.toml"
    toml.write_text("[snow]\nexposure_noise = 0\nmap_size = 512\n")
    flat_top, flat_table = out_dir / "a.png", out_dir / "b.png"
    (tmp_path / "top.toml").write_text("exposure_noise = 0\nmap_size = 512\n")
    assert run(capsys, "render", box_glb, "-o", flat_top, "--params", tmp_path / "top.toml", *SIZE)[0] == 0
    assert run(capsys, "render", box_glb, "-o", flat_table, "--params", toml, *SIZE)[0] == 0
    assert flat_top.read_bytes() == flat_table.read_bytes()


def test_seed(capsys, box_glb, out_dir):
    paths = {name: out_dir / f"{name}.png" for name in ("one", "one_again", "two")}
    for name, seed in (("one", 1), ("one_again", 1), ("two", 2)):
        rc, _, err = run(capsys, "render", box_glb, "-o", paths[name], "--seed", seed, *SIZE)
        assert rc == 0, err
    assert paths["one"].read_bytes() == paths["one_again"].read_bytes()
    assert not np.array_equal(np.asarray(Image.open(paths["one"])), np.asarray(Image.open(paths["two"])))


def test_snow_dir_tilted_changes_the_image(capsys, box_glb, out_dir):
    a, b = out_dir / "a.png", out_dir / "b.png"
    assert run(capsys, "render", box_glb, "-o", a, *SIZE)[0] == 0
    rc, _, err = run(capsys, "render", box_glb, "-o", b, "--snow-dir", "0.8,-1,0", *SIZE)
    assert rc == 0, err
    assert not np.array_equal(np.asarray(Image.open(a)), np.asarray(Image.open(b)))


def test_control_image_ok(capsys, box_glb, tmp_path, out_dir):
    control = tmp_path / "control.png"
    Image.fromarray(np.zeros((16, 16), np.uint8)).save(control)  # no snow anywhere
    out, aov = out_dir / "o.png", tmp_path / "aov"
    rc, _, err = run(capsys, "render", box_glb, "-o", out, "--control", control, "--aov", aov, *SIZE)
    assert rc == 0, err
    assert np.load(aov / "exposure.npy").max() == 0.0


def test_camera_and_geometry_options_do_what_they_say(capsys, box_glb, tmp_path, out_dir):
    """--azimuth and friends give the library's Camera.orbit image; --max-edge splits the
    faces (more triangles in the export); export --control presses the snow away."""
    from snowcover import Camera, Renderer, SnowParams, load

    scene = load(box_glb)
    path = out_dir / "az.png"
    assert run(capsys, "render", box_glb, "-o", path, "--azimuth", "120", "--elevation", "40",
               "--fov", "30", "--size", "64x48")[0] == 0
    r = Renderer((64, 48))
    try:
        want = r.image(scene, Camera.orbit(scene, azimuth=120, elevation=40, fov=30, aspect=64 / 48), SnowParams())
    finally:
        r.release()
    np.testing.assert_array_equal(np.asarray(Image.open(path)), want)
    coarse, fine = out_dir / "coarse.ply", out_dir / "fine.ply"
    assert run(capsys, "export", box_glb, "-o", coarse)[0] == 0
    assert run(capsys, "export", box_glb, "-o", fine, "--max-edge", "0.2")[0] == 0
    n_coarse = len(trimesh.load(coarse, process=False).faces)
    n_fine = len(trimesh.load(fine, process=False).faces)
    assert n_fine >= 16 * n_coarse
    bare = tmp_path / "zero.png"
    Image.fromarray(np.zeros((8, 8), np.uint8)).save(bare)
    snowy = out_dir / "snowy.ply"
    assert run(capsys, "export", box_glb, "-o", snowy, "--control", bare)[0] == 0
    snow = trimesh.load(snowy, process=False).metadata["_ply_raw"]["vertex"]["data"]["snow"]
    plain = trimesh.load(coarse, process=False).metadata["_ply_raw"]["vertex"]["data"]["snow"]
    assert np.max(plain) > 0.5 and np.max(snow) == 0.0


# --- paths with spaces and accents ---------------------------------------------------------------
def test_path_with_spaces_and_non_ascii(capsys, tmp_path):
    folder = tmp_path / "my scènes ü"
    folder.mkdir()
    scene = folder / "Schneebox größe 1.glb"
    trimesh.creation.box().export(scene)
    out = folder / "Bild mit Schnee é.png"
    rc, stdout, err = run(capsys, "render", scene, "-o", out, *SIZE)
    assert rc == 0, err
    assert Image.open(out).size == (64, 48)
    assert str(out) in stdout


def test_subprocess_non_ascii_path(tmp_path):
    folder = tmp_path / "dossier é"
    folder.mkdir()
    scene = folder / "boîte.glb"
    trimesh.creation.box().export(scene)
    out = folder / "sortie.png"
    res = run_subprocess("render", scene, "-o", out, *SIZE)
    assert res.returncode == 0, res.stderr
    assert Image.open(out).size == (64, 48)
