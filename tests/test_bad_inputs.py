"""The corpus in tests/data/bad/ (made by tests/data/make_bad.py) through every entry point:
render, export and the library; and bad output paths through demo -o, render and export.

A bad input gives one line naming the file and the cause, exit status 2, no traceback,
and no output file. A partly bad input renders with a warning that counts what was dropped.
(Bad options, parameters, timelines and specs on the command line: test_bad_inputs_cli.py;
what the library refuses: test_bad_inputs_library.py.)
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

import snowcover
from snowcover.cli import main
from snowcover.errors import InputError, SnowcoverWarning


BAD = Path(__file__).parent / "data" / "bad"


FAILING = {
    "empty.obj": "empty", "empty.glb": "empty",
    **{f"random.{e}": "cannot read" for e in ("obj", "ply", "stl", "off", "glb", "gltf")},
    "truncated.glb": "truncated", "truncated.ply": "cannot read", "truncated.obj": "cannot read",
    "lying_json.glb": "lengths lie", "faces_past_vertices.obj": "past the vertex array",
    "faces_past_vertices.ply": "past the vertex array", "nan.obj": "NaN/inf",
    "inf.obj": "NaN/inf", "degenerate.obj": "zero area", "no_faces.ply": "no triangles",
    "point_cloud.ply": "no triangles", "a_directory.obj": "is a directory",
    "truncated_ascii.ply": "320 face records, and it has", "ply_named.obj": "is a PLY file, not OBJ",
    "zero_index.obj": "vertex index 0", "short_buffer.gltf": "shorter than the file says", "huge.obj": "coordinates reach 1e+20",
}


WARNING = {"partly_nan.obj": "dropped 5 faces", "texture_missing.gltf": "is missing",
           "texture_corrupt.gltf": "is corrupt"}


FINE = "välid scène ❄.glb"


def test_the_corpus_is_what_the_script_makes(tmp_path):
    names = {p.name for p in BAD.iterdir()}
    assert set(FAILING) | set(WARNING) | {FINE} <= names


def _one_error_line(err: str, *needles):
    lines = [l for l in err.strip().splitlines() if l]
    assert len(lines) == 1, err
    assert lines[0].startswith("snowcover: error:"), err
    assert "Traceback" not in err
    for n in needles:
        assert n in lines[0], (n, lines[0])


def _no_leftovers(folder: Path, name: str):
    assert not (folder / name).exists()
    assert not [p for p in folder.iterdir() if p.name.startswith(".")], list(folder.iterdir())


@pytest.mark.parametrize("name", sorted(FAILING))
@pytest.mark.parametrize("command,out", [("render", "out.png"), ("export", "out.glb")])
def test_bad_file_fails_cleanly(tmp_path, capsys, name, command, out):
    rc = main([command, str(BAD / name), "-o", str(tmp_path / out)] + (["--size", "32x24"] if command == "render" else []))
    assert rc == 2
    _one_error_line(capsys.readouterr().err, name, FAILING[name])
    _no_leftovers(tmp_path, out)


@pytest.mark.parametrize("name", sorted(FAILING))
def test_bad_file_through_the_library(name):
    with pytest.raises(InputError) as e:
        snowcover.load(BAD / name)
    assert name in str(e.value) and "\n" not in str(e.value)


@pytest.mark.gl
@pytest.mark.parametrize("name", sorted(WARNING))
def test_partly_bad_renders_with_a_warning(tmp_path, capsys, name):
    rc = main(["render", str(BAD / name), "-o", str(tmp_path / "out.png"), "--size", "32x24"])
    err = capsys.readouterr().err
    assert rc == 0 and (tmp_path / "out.png").exists()
    warnings = [l for l in err.splitlines() if l.startswith("snowcover: warning:")]
    assert len(warnings) == 1 and WARNING[name] in warnings[0], err
    with pytest.warns(SnowcoverWarning, match=WARNING[name]):
        snowcover.load(BAD / name)


@pytest.mark.gl
def test_valid_file_with_spaces_and_non_ascii_name_works(tmp_path, capsys):
    out = tmp_path / "sortie é.png"
    assert main(["render", str(BAD / FINE), "-o", str(out), "--size", "32x24"]) == 0
    assert out.stat().st_size > 0
    assert main(["export", str(BAD / FINE), "-o", str(tmp_path / "neige ❄.ply")]) == 0


@pytest.mark.gl
@pytest.mark.parametrize("command", ["demo", "render", "export"])
@pytest.mark.parametrize("where", ["missing folder", "unwritable", "is a directory"])
def test_bad_output_path(tmp_path, capsys, command, where):
    ext = "glb" if command == "export" else "png"
    target = {"missing folder": tmp_path / "nope" / f"x.{ext}",
              "unwritable": Path("/proc") / f"x.{ext}",
              "is a directory": tmp_path / f"folder.{ext}"}[where]
    if where == "is a directory":
        target.mkdir()
    args = [command] + ([] if command == "demo" else [str(BAD / FINE)]) + ["-o", str(target)]
    if command != "export":
        args += ["--size", "32x24"]
    assert main(args) == 2
    _one_error_line(capsys.readouterr().err, str(target))
    if where != "is a directory":
        assert not target.exists()


def test_debug_shows_the_traceback(tmp_path):
    r = subprocess.run([sys.executable, "-m", "snowcover.cli", "--debug", "render", str(BAD / "nan.obj"),
                        "-o", str(tmp_path / "x.png")], capture_output=True, text=True,
                       env={**os.environ, "PYTHONIOENCODING": "utf-8"})
    assert r.returncode == 2 and "Traceback" in r.stderr and "InputError" in r.stderr


@pytest.mark.parametrize("flag,value", [("--elevation", "inf"), ("--azimuth", "nan"), ("--distance", "1e300"),
                                        ("--distance", "-3"), ("--fov", "0"), ("--fov", "nan")])
@pytest.mark.parametrize("command", ["render", "demo", "view"])
def test_bad_camera_values_are_one_line(tmp_path, capsys, flag, value, command):
    out = tmp_path / "x.png"
    args = [command] + ([str(BAD / FINE)] if command != "demo" else [])
    args += ([f"{flag}={value}", "--size", "32x24"] + (["-o", str(out)] if command != "view" else ["--frames", "1"]))
    assert main(args) == 2
    _one_error_line(capsys.readouterr().err, flag.lstrip("-"))
    assert not out.exists()


def test_view_refuses_a_zero_size_before_opening_a_window(capsys):
    assert main(["view", "--frames", "1", "--size", "0x0"]) == 2
    _one_error_line(capsys.readouterr().err, "0x0", "out of range")


def test_image_and_aov_on_the_same_path_is_refused(tmp_path, capsys):
    out = tmp_path / "x.png"
    assert main(["render", str(BAD / FINE), "-o", str(out), "--aov", str(out), "--size", "32x24"]) == 2
    _one_error_line(capsys.readouterr().err, "different paths")
    assert list(tmp_path.iterdir()) == []


def test_coordinates_beyond_float32_drop_only_their_faces(tmp_path):
    f = tmp_path / "huge.obj"
    f.write_text("v 1e39 0 0\nv 0 1 0\nv 0 0 1\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 4 5 6\n")
    with pytest.warns(SnowcoverWarning, match="dropped 1 faces"):
        scene = snowcover.load(f)
    assert scene.triangle_count == 1
