"""Bad input on the command line: a bad scene file, output, option, parameter file, control
image, timeline or data-set spec is one error line and exit status 2, with nothing written; a
partly bad mesh renders with one warning. (The corpus in tests/data/bad/ through every entry
point is test_bad_inputs.py; what the library refuses, test_bad_inputs_library.py.)"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh
from PIL import Image

from helpers import CLI_SIZE as SIZE, assert_user_error, dataset_spec as _spec, run, run_subprocess
from snowcover.cli import main
from snowcover.formats import SUPPORTED


def write_obj(path: Path, vertices, faces) -> Path:
    """An OBJ written by hand (faces 0-based here, 1-based in the file); ``nan``/``inf`` allowed."""
    lines = [f"v {x} {y} {z}" for x, y, z in vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")
    return path


def _box_arrays():
    box = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    return np.asarray(box.vertices), np.asarray(box.faces)


# --- the scene file ------------------------------------------------------------------------------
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


def test_non_ascii_path_in_error(capsys, tmp_path, out_dir):
    scene, out = tmp_path / "früh schnee.obj", out_dir / "o.png"
    rc, _, err = run(capsys, "render", scene, "-o", out, *SIZE)
    assert_user_error(rc, err, out, scene, "not found")


def test_subprocess_bad_scene_exit_status(tmp_path, out_dir):
    scene, out = tmp_path / "noise.glb", out_dir / "o.png"
    scene.write_bytes(np.random.default_rng(0).bytes(4096))
    res = run_subprocess("render", scene, "-o", out, *SIZE)
    assert_user_error(res.returncode, res.stderr, out, scene, "cannot read")
    assert res.stdout == ""


def test_failed_render_keeps_existing_output(capsys, tmp_path, out_dir):
    out = out_dir / "out.png"
    out.write_bytes(b"old")
    scene = tmp_path / "empty.obj"
    scene.write_bytes(b"")
    rc, _, err = run(capsys, "render", scene, "-o", out, *SIZE)
    assert rc == 2 and "empty" in err
    assert out.read_bytes() == b"old"
    assert sorted(p.name for p in out_dir.iterdir()) == ["out.png"]


@pytest.mark.gl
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


# --- the output ----------------------------------------------------------------------------------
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


def test_empty_output_name_and_a_short_write_say_what_happened(capsys, box_glb):
    from snowcover.outputs import os_cause

    rc, _, err = run(capsys, "render", box_glb, "-o", "", *SIZE)
    assert rc == 2 and err.strip() == "snowcover: error: -o '': an empty output name; give a file such as out.png"
    # numpy reports a full disk (or a file-size limit) only as a short write, without errno
    assert "disk is full" in os_cause(OSError("480000 requested and 5088 written"))
    assert os_cause(OSError(28, "No space left on device")) == "no space left on the device"


# --- options and parameters ----------------------------------------------------------------------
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


@pytest.mark.gl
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


def test_bench_sizes_are_all_checked_before_any_run(capsys):
    rc, out, err = run(capsys, "bench", "--frames", "1", "--sizes", "64x48,-1x3", "--variants", "full")
    assert rc == 2 and "--sizes -1x3" in err and "full" not in out


def test_bench_refuses_bad_arguments(tmp_path, capsys):
    assert main(["bench", "--frames", "0"]) == 2
    assert main(["bench", "--rounds", "0", "--frames", "1"]) == 2
    assert main(["bench", "--json", str(tmp_path / "nope" / "x.json"), "--frames", "1"]) == 2


# --- the control image ---------------------------------------------------------------------------
def test_control_missing(capsys, box_glb, tmp_path, out_dir):
    control, out = tmp_path / "nothere.png", out_dir / "o.png"
    rc, _, err = run(capsys, "render", box_glb, "-o", out, "--control", control, *SIZE)
    assert_user_error(rc, err, out, control, "not found")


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


# --- the timeline and the data-set spec ----------------------------------------------------------
@pytest.mark.parametrize("text, says", [
    ('duration_h = 2.0\nrate_m_per_h = -0.1\ncover_h = 0.5\n', "rate_m_per_h = -0.1 is out of range"),
    ('duration_h = nan\nrate_m_per_h = 0.1\ncover_h = 0.5\n', "duration_h must be a finite number"),
    ('duration_h = 2.0\nrate_m_per_h = 0.1\ncover_h = 0.5\n[[move]]\nmesh = "car"\n'
     'keys = [{t_h = 1.0, translate = [0, 0, 0]}, {t_h = 0.5, translate = [1, 0, 0]}]\n', "keys out of order"),
    ('duration_h = 2.0\nrate_m_per_h = 0.1\ncover_h = 0.5\n[[move]]\nmesh = "Car"\n'
     'keys = [{t_h = 0.0, translate = [0, 0, 0]}]\n', "no mesh named 'Car'"),
    ('duration_h = 2.0\nrate_m_per_h = 0.1\ncover_h = 0.5\nsnow = 3\n', "unknown key(s) snow"),
    ('duration_h = 2.0\nrate_m_per_h = 0.1\ncover_h = 0.5\n[[camera]]\nkeys = [{t_h = 0.0, fov = -5}]\n',
     "camera: key 0 fov = -5 is out of range [1, 170]"),
    ('duration_h = 2.0\nrate_m_per_h = 0.1\ncover_h = 0.5\n[[camera]]\nkeys = [{t_h = 0.0, elevation = 95}]\n',
     "camera: key 0 elevation = 95 is out of range [-89, 89]"),
    ('duration_h = 2.0\nrate_m_per_h = 0.1\ncover_h = 0.5\n[[wind]]\nkeys = [{t_h = 0.0, direction = [0, 1, 0]}]\n',
     "wind: direction [0, 1, 0] must point downwards"),
])
def test_a_bad_timeline_is_one_line(tmp_path, capsys, text, says):
    t = tmp_path / "t.toml"
    t.write_text(text)
    out = tmp_path / "o.png"
    assert main(["demo", "--timeline", str(t), "-o", str(out), "--size", "32x24"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "t.toml" in err[0] and says in err[0], err
    assert not out.exists()


@pytest.mark.parametrize("extra, says", [
    ("colour = 3\n", "unknown key 'colour'"),
    ("ring_samples = [0, 64]\n", "ring_samples = 64 is out of range"),
    ("exposure_noise = [0.8, 0.2]\n", "runs backwards"),
    ("direction = [0, -1, 0]\n", "direction or direction_tilt_deg"),
])
def test_a_bad_spec_is_one_line_before_any_rendering(tmp_path, capsys, extra, says):
    spec = _spec(tmp_path, extra=extra)
    assert main(["dataset", str(spec)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "spec.toml" in err[0] and says in err[0], err
    assert not (tmp_path / "set").exists()


def test_an_empty_glob_and_an_unknown_top_key_are_named(tmp_path, capsys):
    spec = _spec(tmp_path, scenes='["nothing/*.obj"]')
    assert main(["dataset", str(spec)]) == 2
    assert "'nothing/*.obj' matches no scene file" in capsys.readouterr().err
    spec.write_text(spec.read_text().replace("count = 6", "count = 6\nworkers = 3"))
    assert main(["dataset", str(spec)]) == 2
    assert "unknown key(s) workers" in capsys.readouterr().err


@pytest.mark.parametrize("given, says", [("5-2", "the range 5-2 runs backwards (write 2-5)"),
                                         (",", "no index given"), ("a-b", "give indices and ranges")])
def test_a_bad_samples_list_is_one_line(made, tmp_path, capsys, given, says):
    _, spec = made
    out = tmp_path / "none"
    assert main(["dataset", spec.path, "--out", str(out), "--samples", given]) == 2
    assert says in capsys.readouterr().err and not out.exists()


def test_bake_with_snow_only_is_refused_before_any_work(capsys, tmp_path, monkeypatch):
    """--bake and --snow-only together: one line before the scene is drawn (it used to come
    after the renderer was made and the snowfall simulated)."""
    import snowcover.renderer

    def no_renderer(*a, **k):
        raise AssertionError("a renderer was made before the options were checked")

    monkeypatch.setattr(snowcover.renderer.Renderer, "__init__", no_renderer)
    out = tmp_path / "s.glb"
    rc, _, err = run(capsys, "export", "demo", "-o", out, "--bake", "--snow-only")
    assert_user_error(rc, err, out, "--bake and --snow-only")
