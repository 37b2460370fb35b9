"""The command line: every bad input is one error line and exit status 2, nothing written;
good input writes the image (and the AOVs) it was asked for."""

from __future__ import annotations

import os
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh
from PIL import Image

from snowcover import cli
from snowcover.formats import SUPPORTED

SIZE = ("--size", "64x48")
AOV_ARRAYS = {"snow": (48, 64), "exposure": (48, 64), "inclination": (48, 64),
              "position": (48, 64, 3), "normal": (48, 64, 3), "depth": (48, 64),
              "thickness": (48, 64)}
AOV_PREVIEWS = ("color", "snow", "exposure", "inclination", "depth", "thickness")


# --- helpers -----------------------------------------------------------------------------------
def run(capsys, *argv):
    """Run the CLI in-process -> (exit status, stdout, stderr)."""
    rc = cli.main([str(a) for a in argv])
    captured = capsys.readouterr()
    return rc, captured.out, captured.err


def run_subprocess(*argv, env=None, cwd=None):
    full_env = dict(os.environ)
    full_env.update(env or {})
    return subprocess.run([sys.executable, "-m", "snowcover.cli", *map(str, argv)], capture_output=True,
                          text=True, env=full_env, cwd=cwd, timeout=120)


def assert_user_error(rc, err, output: Path, *needles):
    """Exit 2, one 'snowcover: error:' line naming every needle, no traceback, nothing written."""
    assert rc == cli.EXIT_USER_ERROR, err
    assert "Traceback" not in err
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("snowcover: error:"), err
    for needle in needles:
        assert str(needle) in lines[0], (needle, err)
    assert not output.exists()
    folder = output.parent
    if folder.is_dir():
        stray = [p.name for p in folder.iterdir() if p.name.startswith(".")]
        assert not stray, f"temporary files left behind: {stray}"


def write_obj(path: Path, vertices, faces) -> Path:
    """An OBJ written by hand (faces 0-based here, 1-based in the file); ``nan``/``inf`` allowed."""
    lines = [f"v {x} {y} {z}" for x, y, z in vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture
def out_dir(tmp_path) -> Path:
    """An empty folder that only outputs go into, so leftovers are easy to see."""
    d = tmp_path / "out"
    d.mkdir()
    return d


@pytest.fixture
def box_glb(tmp_path) -> Path:
    path = tmp_path / "box.glb"
    trimesh.creation.box(extents=(1.0, 1.0, 1.0)).export(path)
    return path


def _box_arrays():
    box = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    return np.asarray(box.vertices), np.asarray(box.faces)


# --- bad input: the scene file -----------------------------------------------------------------
def test_missing_scene(capsys, tmp_path, out_dir):
    scene, out = tmp_path / "nothere.obj", out_dir / "o.png"
    rc, _, err = run(capsys, "render", scene, "-o", out, *SIZE)
    assert_user_error(rc, err, out, scene, "not found")


def test_directory_as_scene(capsys, tmp_path, out_dir):
    scene, out = tmp_path / "folder.obj", out_dir / "o.png"
    scene.mkdir()
    rc, _, err = run(capsys, "render", scene, "-o", out, *SIZE)
    assert_user_error(rc, err, out, scene, "directory")


@pytest.mark.parametrize("ext", [".obj", ".glb"])
def test_empty_scene_file(capsys, tmp_path, out_dir, ext):
    scene, out = tmp_path / f"empty{ext}", out_dir / "o.png"
    scene.write_bytes(b"")
    rc, _, err = run(capsys, "render", scene, "-o", out, *SIZE)
    assert_user_error(rc, err, out, scene, "empty")


@pytest.mark.parametrize("ext", [".obj", ".ply", ".stl", ".off", ".glb", ".gltf"])
@pytest.mark.parametrize("seed", [0, 1])
def test_random_bytes(capsys, tmp_path, out_dir, ext, seed):
    assert ext in SUPPORTED
    scene, out = tmp_path / f"noise{ext}", out_dir / "o.png"
    scene.write_bytes(np.random.default_rng(seed).bytes(4096))
    rc, _, err = run(capsys, "render", scene, "-o", out, *SIZE)
    assert_user_error(rc, err, out, scene, "cannot read")


def test_all_vertices_nan_or_inf(capsys, tmp_path, out_dir):
    v, f = _box_arrays()
    bad = np.where(np.arange(len(v))[:, None] % 2 == 0, np.nan, np.inf) * np.ones_like(v)
    bad[1, 1] = -np.inf
    scene, out = write_obj(tmp_path / "nan.obj", bad, f), out_dir / "o.png"
    rc, _, err = run(capsys, "render", scene, "-o", out, *SIZE)
    assert_user_error(rc, err, out, scene, "NaN/inf")


def test_face_index_past_vertices_obj(capsys, tmp_path, out_dir):
    scene = write_obj(tmp_path / "past.obj", [(0, 0, 0), (1, 0, 0), (0, 1, 0)], [(0, 1, 2), (0, 1, 6)])
    out = out_dir / "o.png"
    rc, _, err = run(capsys, "render", scene, "-o", out, *SIZE)
    assert_user_error(rc, err, out, scene, "face indices past the vertex array")


def test_face_index_past_vertices_ply(capsys, tmp_path, out_dir):
    scene, out = tmp_path / "past.ply", out_dir / "o.png"
    scene.write_text("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                     "property float z\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n"
                     "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 1 9\n")
    rc, _, err = run(capsys, "render", scene, "-o", out, *SIZE)
    assert_user_error(rc, err, out, scene, "face indices past the vertex array")


def test_unsupported_scene_format(capsys, tmp_path, out_dir):
    scene, out = tmp_path / "points.xyz", out_dir / "o.png"
    scene.write_text("0 0 0\n1 0 0\n0 1 0\n")
    rc, _, err = run(capsys, "render", scene, "-o", out, *SIZE)
    assert_user_error(rc, err, out, scene, "unsupported file type", ".xyz")


# --- bad input: the output ---------------------------------------------------------------------
def test_output_in_missing_folder(capsys, box_glb, tmp_path):
    out = tmp_path / "no" / "such" / "folder" / "o.png"
    rc, _, err = run(capsys, "render", box_glb, "-o", out, *SIZE)
    assert_user_error(rc, err, out, out, "does not exist")
    assert not (tmp_path / "no").exists()


def test_output_unsupported_extension(capsys, box_glb, out_dir):
    out = out_dir / "o.xyz"
    rc, _, err = run(capsys, "render", box_glb, "-o", out, *SIZE)
    assert_user_error(rc, err, out, out, "unsupported output type", ".png")
    assert list(out_dir.iterdir()) == []


# --- bad input: parameters ---------------------------------------------------------------------
def test_params_missing(capsys, box_glb, tmp_path, out_dir):
    toml, out = tmp_path / "nothere.toml", out_dir / "o.png"
    rc, _, err = run(capsys, "render", box_glb, "-o", out, "--params", toml, *SIZE)
    assert_user_error(rc, err, out, toml, "not found")


@pytest.mark.parametrize("text, cause", [
    ("map_size = [\n", "not valid TOML"),
    ("this is not toml\n", "not valid TOML"),
    ("map_size = 1024\nsnow_depth = 3\n", "unknown parameter(s): snow_depth"),
    ("map_size = 3\n", "map_size = 3 is out of range"),
    ("[snow]\nexposure_noise = 2.0\n", "exposure_noise = 2.0 is out of range"),
    ("map_size = \"big\"\n", "map_size must be a number"),
])
def test_params_bad_toml(capsys, box_glb, tmp_path, out_dir, text, cause):
    toml, out = tmp_path / "params.toml", out_dir / "o.png"
    toml.write_text(text)
    rc, _, err = run(capsys, "render", box_glb, "-o", out, "--params", toml, *SIZE)
    assert_user_error(rc, err, out, toml, cause)


def test_params_not_utf8(capsys, box_glb, tmp_path, out_dir):
    toml, out = tmp_path / "params.toml", out_dir / "o.png"
    toml.write_bytes(b"seed = 1 # \xff\xfe\n")
    rc, _, err = run(capsys, "render", box_glb, "-o", out, "--params", toml, *SIZE)
    assert_user_error(rc, err, out, toml, "not valid TOML")


@pytest.mark.parametrize("vector, cause", [("0,1,0", "downwards"), ("0,0,0", "zero vector"),
                                           ("1,0,0", "downwards")])
def test_snow_dir_not_down(capsys, box_glb, out_dir, vector, cause):
    out = out_dir / "o.png"
    rc, _, err = run(capsys, "render", box_glb, "-o", out, "--snow-dir", vector, *SIZE)
    assert_user_error(rc, err, out, "--snow-dir", cause)


@pytest.mark.parametrize("size", ["0x10", "10x0", "0x0", "-5x10", "99999x10"])
def test_size_out_of_range(capsys, box_glb, out_dir, size):
    out = out_dir / "o.png"
    rc, _, err = run(capsys, "render", box_glb, "-o", out, f"--size={size}")
    assert_user_error(rc, err, out, "--size", size)


@pytest.mark.parametrize("option, value, cause", [("--distance", "0", "--distance"),
                                                  ("--fov", "0", "--fov"), ("--seed", "-1", "seed")])
def test_camera_and_seed_out_of_range(capsys, box_glb, out_dir, option, value, cause):
    out = out_dir / "o.png"
    rc, _, err = run(capsys, "render", box_glb, "-o", out, f"{option}={value}", *SIZE)
    assert_user_error(rc, err, out, cause)


# --- bad input: the control image --------------------------------------------------------------
def test_control_random_bytes(capsys, box_glb, tmp_path, out_dir):
    control, out = tmp_path / "control.png", out_dir / "o.png"
    control.write_bytes(np.random.default_rng(0).bytes(2000))
    rc, _, err = run(capsys, "render", box_glb, "-o", out, "--control", control, *SIZE)
    assert_user_error(rc, err, out, control, "cannot read the control image")


def test_control_truncated_png(capsys, box_glb, tmp_path, out_dir):
    control, out = tmp_path / "control.png", out_dir / "o.png"
    grey = (np.random.default_rng(0).random((64, 64)) * 255).astype(np.uint8)
    Image.fromarray(grey).save(control)
    data = control.read_bytes()
    control.write_bytes(data[: len(data) // 2])
    rc, _, err = run(capsys, "render", box_glb, "-o", out, "--control", control, *SIZE)
    assert_user_error(rc, err, out, control, "cannot read the control image")


def test_control_missing(capsys, box_glb, tmp_path, out_dir):
    control, out = tmp_path / "nothere.png", out_dir / "o.png"
    rc, _, err = run(capsys, "render", box_glb, "-o", out, "--control", control, *SIZE)
    assert_user_error(rc, err, out, control, "not found")


# --- as a program: exit status, no traceback, --debug, no GL -----------------------------------
def test_subprocess_bad_scene_exit_status(tmp_path, out_dir):
    scene, out = tmp_path / "noise.glb", out_dir / "o.png"
    scene.write_bytes(np.random.default_rng(0).bytes(4096))
    res = run_subprocess("render", scene, "-o", out, *SIZE)
    assert_user_error(res.returncode, res.stderr, out, scene, "cannot read")
    assert res.stdout == ""


def test_subprocess_debug_shows_traceback(tmp_path, out_dir):
    scene, out = tmp_path / "nothere.obj", out_dir / "o.png"
    res = run_subprocess("--debug", "render", scene, "-o", out, *SIZE)
    assert res.returncode == 2
    assert "Traceback" in res.stderr
    assert "InputError" in res.stderr and str(scene) in res.stderr
    assert not out.exists() and list(out_dir.iterdir()) == []


NO_EGL_ENV = {"__EGL_VENDOR_LIBRARY_FILENAMES": "/nonexistent.json", "EGL_PLATFORM": "surfaceless"}


def test_subprocess_no_gl(box_glb, out_dir):
    out = out_dir / "o.png"
    res = run_subprocess("render", box_glb, "-o", out, *SIZE, env=NO_EGL_ENV)
    assert_user_error(res.returncode, res.stderr, out, "EGL", "install")
    assert "libegl1" in res.stderr and "mesa" in res.stderr.lower()


def test_subprocess_no_gl_demo(out_dir):
    out = out_dir / "demo.png"
    res = run_subprocess("demo", "-o", out, "--size", "96x64", env=NO_EGL_ENV)
    assert_user_error(res.returncode, res.stderr, out, "EGL", "install")


def test_subprocess_render_ok(box_glb, out_dir):
    out = out_dir / "o.png"
    res = run_subprocess("render", box_glb, "-o", out, *SIZE)
    assert res.returncode == 0, res.stderr
    assert res.stderr == ""
    assert f"wrote {out}" in res.stdout
    assert Image.open(out).size == (64, 48)


# --- good input --------------------------------------------------------------------------------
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


def test_failed_render_keeps_existing_output(capsys, tmp_path, out_dir):
    out = out_dir / "out.png"
    out.write_bytes(b"old")
    scene = tmp_path / "empty.obj"
    scene.write_bytes(b"")
    rc, _, err = run(capsys, "render", scene, "-o", out, *SIZE)
    assert rc == 2 and "empty" in err
    assert out.read_bytes() == b"old"
    assert sorted(p.name for p in out_dir.iterdir()) == ["out.png"]


@pytest.mark.parametrize("ext, fmt", [(".jpg", "JPEG"), (".tif", "TIFF"), (".webp", "WEBP")])
def test_other_image_formats(capsys, box_glb, out_dir, ext, fmt):
    out = out_dir / f"out{ext}"
    rc, _, err = run(capsys, "render", box_glb, "-o", out, *SIZE)
    assert rc == 0, err
    with Image.open(out) as im:
        assert im.format == fmt and im.size == (64, 48)


def test_partly_bad_mesh_warns_and_renders(capsys, tmp_path, out_dir):
    v, f = _box_arrays()
    n = len(v)
    nan_v = [(np.nan, 0.0, 0.0), (0.0, np.inf, 0.0), (0.0, 0.0, np.nan)]
    extra_faces = [(0, n, 1), (n + 1, n + 2, 2)]
    scene = write_obj(tmp_path / "partly bad.obj", list(map(tuple, v)) + nan_v, list(map(tuple, f)) + extra_faces)
    out = out_dir / "o.png"
    rc, stdout, err = run(capsys, "render", scene, "-o", out, *SIZE)
    assert rc == 0, err
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("snowcover: warning:") and str(scene) in lines[0]
    assert "dropped 2 faces" in lines[0] and "NaN/inf" in lines[0]
    assert "12 triangles" in stdout
    assert Image.open(out).size == (64, 48)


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
    up = a["normal"][..., 1] > 0.9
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


def test_demo(capsys, out_dir):
    out = out_dir / "x.png"
    rc, stdout, err = run(capsys, "demo", "-o", out, "--size", "96x64")
    assert rc == 0, err
    assert err == ""
    with Image.open(out) as im:
        assert im.size == (96, 64)
        pixels = np.asarray(im)
    assert pixels.std() > 5  # not a flat image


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
                       'map_size = 512\n')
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


def test_non_ascii_path_in_error(capsys, tmp_path, out_dir):
    scene, out = tmp_path / "früh schnee.obj", out_dir / "o.png"
    rc, _, err = run(capsys, "render", scene, "-o", out, *SIZE)
    assert_user_error(rc, err, out, scene, "not found")


def test_subprocess_non_ascii_path(tmp_path):
    folder = tmp_path / "dossier é"
    folder.mkdir()
    scene = folder / "boîte.glb"
    trimesh.creation.box().export(scene)
    out = folder / "sortie.png"
    res = run_subprocess("render", scene, "-o", out, *SIZE)
    assert res.returncode == 0, res.stderr
    assert Image.open(out).size == (64, 48)


@pytest.mark.parametrize("kind", ["file", "missing parent"])
def test_aov_bad_folder(capsys, box_glb, tmp_path, out_dir, kind):
    if kind == "file":
        aov = tmp_path / "aov"
        aov.write_text("not a folder")
        cause = "not a folder"
    else:
        aov = tmp_path / "no" / "aov"
        cause = "does not exist"
    out = out_dir / "o.png"
    rc, _, err = run(capsys, "render", box_glb, "-o", out, "--aov", aov, *SIZE)
    assert_user_error(rc, err, out, aov, cause)
    assert not [p.name for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_sigterm_while_writing_leaves_nothing_half_written(tmp_path):
    """SIGTERM (a timeout, a cancelled job) unwinds like Ctrl-C: one line, status 143, and
    the staging folder of the AOVs is removed."""
    import signal
    import time

    aov, out = tmp_path / "aov", tmp_path / "big.png"
    # each array written takes a while, so the signal surely lands mid-way, however busy the machine
    slow = ("import sys, time, numpy as np\nsave = np.save\n"
            "np.save = lambda *a, **k: (save(*a, **k), time.sleep(0.5))\n"
            "from snowcover import cli\nsys.exit(cli.main(sys.argv[1:]))\n")
    proc = subprocess.Popen([sys.executable, "-c", slow, "demo", "-o", str(out), "--size", "160x120",
                             "--aov", str(aov)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not list(tmp_path.glob(".aov.*")) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    assert proc.poll() is None, "finished before it could be stopped"
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == cli.EXIT_TERMINATED, err
    assert err.strip().splitlines() == ["snowcover: stopped by SIGTERM; nothing half-written was kept"]
    assert not list(tmp_path.glob(".*")) and not aov.exists() and not out.exists()


def test_negative_vector_values_and_bad_bench_options(capsys, box_glb, out_dir):
    # a wind towards -x, written as a user would
    rc, _, err = run(capsys, "render", box_glb, "-o", out_dir / "w.png", "--snow-dir", "-1,-1,0", *SIZE)
    assert rc == 0, err
    rc, _, err = run(capsys, "render", box_glb, "-o", out_dir / "n.png", "--size", "-10x10")
    assert rc == 2 and "--size -10x10" in err and len(err.strip().splitlines()) == 1
    for argv, cause in ((("--sizes", "64"), "--sizes 64"), (("--sizes", "64x64,abc"), "'abc'"),
                        (("--sizes", "64x64", "--variants", "full,nope"), "unknown nope")):
        rc, _, err = run(capsys, "bench", "--frames", "1", *argv)
        assert rc == 2 and cause in err and len(err.strip().splitlines()) == 1, err


def test_debug_shows_the_traceback_and_keeps_status_2(capsys, tmp_path):
    rc, _, err = run(capsys, "--debug", "render", tmp_path / "missing.glb", "-o", tmp_path / "x.png")
    assert rc == 2 and "Traceback" in err and "file not found" in err.splitlines()[-1]


def test_empty_output_name_and_a_short_write_say_what_happened(capsys, box_glb):
    from snowcover.outputs import os_cause

    rc, _, err = run(capsys, "render", box_glb, "-o", "", *SIZE)
    assert rc == 2 and err.strip() == "snowcover: error: -o '': an empty output name; give a file such as out.png"
    # numpy reports a full disk (or a file-size limit) only as a short write, without errno
    assert "disk is full" in os_cause(OSError("480000 requested and 5088 written"))
    assert os_cause(OSError(28, "No space left on device")) == "no space left on the device"


def test_a_write_that_fails_midway_leaves_the_old_file_and_no_part(capsys, box_glb, tmp_path, monkeypatch):
    """Outputs are written to a temporary file beside the target and renamed only when
    complete: a failure mid-write keeps what was there and leaves no partial file."""
    from PIL import Image as PILImage

    out = tmp_path / "keep.png"
    out.write_bytes(b"the old picture")

    def half_then_fail(self, fp, *args, **kwargs):
        with open(fp, "wb") as f:
            f.write(b"\x89PNG half")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(PILImage.Image, "save", half_then_fail)
    rc, _, err = run(capsys, "render", box_glb, "-o", out, *SIZE)
    assert rc == 2 and "keep.png: no space left on the device" in err
    assert out.read_bytes() == b"the old picture"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_ctrl_c_is_one_line_and_status_130(capsys, box_glb, tmp_path, monkeypatch):
    from snowcover import renderer as renderer_module

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(renderer_module.Renderer, "image", interrupted)
    rc, _, err = run(capsys, "render", box_glb, "-o", tmp_path / "x.png", *SIZE)
    assert rc == cli.EXIT_INTERRUPTED == 130
    assert err.strip().splitlines() == ["snowcover: interrupted; nothing half-written was kept"]
    assert not (tmp_path / "x.png").exists()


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


def test_bench_sizes_are_all_checked_before_any_run(capsys):
    rc, out, err = run(capsys, "bench", "--frames", "1", "--sizes", "64x48,-1x3", "--variants", "full")
    assert rc == 2 and "--sizes -1x3" in err and "full" not in out


# --- the first hour: conveniences a new user reaches for ------------------------------------------
def test_debug_after_the_command_shows_the_cause(capsys, tmp_path):
    """--debug works after the command too, and its traceback reaches trimesh's own error."""
    bad = tmp_path / "bad.ply"
    bad.write_bytes(b"ply\nformat ascii 1.0\nelement vertex many\nend_header\n")  # trimesh's parser fails
    res = run_subprocess("render", bad, "-o", tmp_path / "x.png", *SIZE, "--debug")
    assert res.returncode == 2
    assert "Traceback" in res.stderr and "trimesh" in res.stderr and "direct cause" in res.stderr
    assert res.stderr.strip().splitlines()[-1].startswith("snowcover: error:")
    quiet = run_subprocess("render", bad, "-o", tmp_path / "x.png", *SIZE)
    assert quiet.returncode == 2 and "Traceback" not in quiet.stderr


def test_version_and_python_dash_m(tmp_path):
    from snowcover import __version__

    for cmd in ([sys.executable, "-m", "snowcover", "--version"], [sys.executable, "-m", "snowcover.cli", "--version"]):
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
        assert res.returncode == 0 and res.stdout.strip() == f"snowcover {__version__}"
    res = subprocess.run([sys.executable, "-m", "snowcover", "demo", "-o", tmp_path / "d.png", *SIZE],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0 and (tmp_path / "d.png").is_file()


def test_render_without_o_names_the_image_after_the_scene(tmp_path):
    scene = tmp_path / "garden.ply"
    trimesh.creation.box().export(scene)
    res = run_subprocess("render", scene, *SIZE, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "garden-snow.png").is_file() and "wrote garden-snow.png" in res.stdout


def test_one_mesh_is_one_mesh_and_times_are_labelled(capsys, tmp_path):
    scene = tmp_path / "box.ply"
    trimesh.creation.box().export(scene)
    rc, out, _ = run(capsys, "export", scene, "-o", tmp_path / "s.glb")
    assert rc == 0 and "(1 mesh," in out and "1 meshes" not in out
    assert "s to load and export" in out and "s in all" in out
    rc, out, _ = run(capsys, "render", scene, "-o", tmp_path / "r.png", *SIZE)
    assert rc == 0 and "s to draw on" in out and "s in all" in out


def test_the_time_in_all_is_the_commands_own(tmp_path):
    """The "in all" figure covers start-up, loading and writing: about the process's wall time."""
    import time

    t0 = time.perf_counter()
    res = run_subprocess("demo", "-o", tmp_path / "d.png", "--size", "256x256")
    wall = time.perf_counter() - t0
    assert res.returncode == 0
    in_all = float(res.stdout.split(" s in all")[0].rsplit(" ", 1)[1])
    drawn = float(res.stdout.split(" s to draw")[0].rsplit(" ", 1)[1])
    assert drawn < in_all <= wall and in_all > 0.6 * wall


def test_progress_bars_are_quiet_off_a_terminal(tmp_path):
    res = run_subprocess("bench", "--sizes", "32x32", "--frames", "1", "--rounds", "1", "--variants", "full")
    assert res.returncode == 0, res.stderr
    assert "\r" not in res.stderr and "bench:" not in res.stderr and "it/s" not in res.stderr


def test_view_screenshot_says_what_it_wrote_and_no_ui_decides_the_panel(tmp_path):
    env = {"DISPLAY": "", "WAYLAND_DISPLAY": ""}
    shots = {}
    for flag in ([], ["--no-ui"]):
        shot = tmp_path / f"shot{len(flag)}.png"
        res = run_subprocess("view", "--frames", "2", "--screenshot", shot, "--size", "320x240", *flag, env=env)
        assert res.returncode == 0, res.stderr
        assert f"wrote {shot}" in res.stdout and ("without the panel" in res.stdout) == bool(flag)
        shots[bool(flag)] = np.asarray(Image.open(shot).convert("RGB")).astype(int)
    # the panel covers the top left corner of the picture when it is shown
    corner = np.abs(shots[False][:100, :100] - shots[True][:100, :100]).max(axis=-1)
    assert np.mean(corner > 30) > 0.3


def test_snow_only_says_when_the_solid_is_not_closed(capsys, tmp_path):
    """A scan-like flaw: a triangle stored twice, so its edges have three or four faces; the
    layer cannot be closed there, and the export says so (and still writes it)."""
    x = np.linspace(-2, 2, 9)
    gx, gz = np.meshgrid(x, x, indexing="ij")
    v = np.column_stack([gx.ravel(), np.zeros(gx.size), gz.ravel()])
    i = (np.arange(8)[:, None] * 9 + np.arange(8)[None, :]).ravel()
    faces = np.concatenate([np.stack([i, i + 1, i + 9], 1), np.stack([i + 1, i + 10, i + 9], 1)])
    faces = np.concatenate([faces, faces[20:21]])
    scene = tmp_path / "scan.ply"
    trimesh.Trimesh(v, faces, process=False).export(scene)
    rc, out, err = run(capsys, "export", scene, "-o", tmp_path / "layer.glb", "--snow-only")
    assert rc == 0 and (tmp_path / "layer.glb").is_file()
    # the doubled triangle's three edges, on the layer's top and on its bottom
    assert "snow layer of mesh 'scan_snow' is not a closed solid: 6 open edges" in err
    box = tmp_path / "box.ply"
    trimesh.creation.box().subdivide().subdivide().export(box)
    rc, out, err = run(capsys, "export", box, "-o", tmp_path / "closed.glb", "--snow-only")
    assert rc == 0 and "not a closed solid" not in err


# --- the package's face: light to import, one version, commands in their own modules ------------
def test_import_snowcover_loads_neither_moderngl_nor_trimesh():
    code = ("import sys, snowcover\n"
            "heavy = lambda: sorted(m for m in ('moderngl', 'trimesh') if m in sys.modules)\n"
            "assert heavy() == [], heavy()\n"
            "snowcover.SnowParams(), snowcover.Scene, snowcover.Mesh, snowcover.Camera, snowcover.Frame\n"
            "assert heavy() == [], heavy()\n"
            "print(snowcover.__version__)\n"
            "snowcover.Renderer\n"
            "assert 'moderngl' in sys.modules\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    from snowcover import __version__

    assert res.stdout.strip() == __version__
    import snowcover

    assert set(snowcover.__all__) <= set(dir(snowcover))
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        snowcover.nothing


def test_help_works_without_trimesh_or_moderngl():
    """Building the parser imports no command's heavy parts: --help of every command works
    where trimesh and moderngl cannot be imported."""
    from snowcover.commands import COMMANDS

    code = ("import sys\nsys.modules['trimesh'] = None\nsys.modules['moderngl'] = None\n"
            "from snowcover import cli\n"
            "for argv in [['--help'], ['--version']] + [[c, '--help'] for c in sys.argv[1:]]:\n"
            "    try:\n        cli.main(argv)\n    except SystemExit as e:\n        assert e.code == 0, (argv, e.code)\n"
            "    else:\n        raise AssertionError(argv)\n")
    res = subprocess.run([sys.executable, "-c", code, *COMMANDS], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    for name in COMMANDS:
        assert f"usage: snowcover {name}" in res.stdout
    assert "usage: snowcover [-h] [--version] [--debug]" in res.stdout


def test_the_version_is_the_projects():
    import tomllib

    from snowcover import __version__
    from snowcover._version import __version__ as own

    project = tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text())["project"]
    assert __version__ == own == project.get("version", own)


def test_every_command_is_a_module_and_the_cli_a_short_table():
    import importlib

    from snowcover.commands import COMMANDS

    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.dest == "command").choices
    assert list(sub) == list(COMMANDS)
    for name in COMMANDS:
        module = importlib.import_module(f"snowcover.commands.{name}")
        assert callable(module.add_arguments) and callable(module.run) and module.HELP
    assert len(Path(cli.__file__).read_text().splitlines()) <= 150
    assert not hasattr(cli, "load_control")  # the control image is read by snowcover.formats


def test_commands_offer_the_shared_options_they_honour():
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.dest == "command").choices

    def offered(name):
        return {s for a in sub[name]._actions for s in a.option_strings}

    snow = {"--seed", "--params", "--paper", "--snow-dir", "--control", "--max-edge", "--timeline", "--at"}
    orbit = {"--azimuth", "--elevation", "--distance", "--fov"}
    assert snow | orbit | {"--up", "--size", "--aov", "-o"} <= offered("render")
    assert snow | orbit | {"--size", "--aov", "-o"} <= offered("demo") and "--up" not in offered("demo")
    assert snow | {"--up", "-o"} <= offered("export") and not orbit & offered("export")
    assert snow | orbit | {"--up", "--size"} <= offered("view")
    assert (snow - {"--at"}) | orbit <= offered("animate") and "--at" not in offered("animate")
    assert (snow - {"--seed"}) | orbit <= offered("validate") and "--seed" not in offered("validate")
    assert offered("bench") & (snow | orbit) == {"--params"}
    assert not offered("dataset") & (snow | orbit | {"--size"})


def test_a_scene_merged_is_one_mesh_with_every_triangle():
    from snowcover import Mesh, Scene

    a = Mesh(np.float32([[0, 0, 0], [1, 0, 0], [0, 0, 1]]), [[0, 2, 1]], name="a")
    b = Mesh(np.float32([[0, 1, 0], [1, 1, 0], [0, 1, 1], [1, 1, 1]]), [[0, 2, 1], [1, 2, 3]], name="b")
    scene = Scene([a, b], source="two.glb")
    one = scene.merged()
    assert len(one.meshes) == 1 and one.source == "two.glb"
    m = one.meshes[0]
    assert m.triangle_count == 3 and len(m.positions) == 7
    np.testing.assert_array_equal(m.positions[m.faces], np.concatenate([a.positions[a.faces], b.positions[b.faces]]))
    single = Scene([a])
    assert single.merged() is single
