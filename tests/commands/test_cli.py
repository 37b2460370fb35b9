"""The command line as a program: exit statuses, signals, --debug, --version, what it prints;
the package's face (light to import, one version, a command a module offering the options it
honours). What render, demo and view write is in test_commands_render.py; bad input, in
test_bad_inputs_cli.py."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh
from PIL import Image

from helpers import CLI_SIZE as SIZE, assert_user_error, run, run_subprocess
from snowcover import cli
from helpers import ROOT


# --- as a program: exit status, no traceback, --debug, no GL -------------------------------------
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


@pytest.mark.gl
def test_subprocess_render_ok(box_glb, out_dir):
    out = out_dir / "o.png"
    res = run_subprocess("render", box_glb, "-o", out, *SIZE)
    assert res.returncode == 0, res.stderr
    assert res.stderr == ""
    assert f"wrote {out}" in res.stdout
    assert Image.open(out).size == (64, 48)


def test_debug_shows_the_traceback_and_keeps_status_2(capsys, tmp_path):
    rc, _, err = run(capsys, "--debug", "render", tmp_path / "missing.glb", "-o", tmp_path / "x.png")
    assert rc == 2 and "Traceback" in err and "file not found" in err.splitlines()[-1]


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


@pytest.mark.gl
def test_version_and_python_dash_m(tmp_path):
    from snowcover import __version__

    for cmd in ([sys.executable, "-m", "snowcover", "--version"], [sys.executable, "-m", "snowcover.cli", "--version"]):
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
        assert res.returncode == 0 and res.stdout.strip() == f"snowcover {__version__}"
    res = subprocess.run([sys.executable, "-m", "snowcover", "demo", "-o", tmp_path / "d.png", *SIZE],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0 and (tmp_path / "d.png").is_file()


# --- stopped or failing mid-way: one line, nothing half-written ----------------------------------
@pytest.mark.gl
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


@pytest.mark.gl
def test_ctrl_c_is_one_line_and_status_130(capsys, box_glb, tmp_path, monkeypatch):
    from snowcover import renderer as renderer_module

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(renderer_module.Renderer, "image", interrupted)
    rc, _, err = run(capsys, "render", box_glb, "-o", tmp_path / "x.png", *SIZE)
    assert rc == cli.EXIT_INTERRUPTED == 130
    assert err.strip().splitlines() == ["snowcover: interrupted; nothing half-written was kept"]
    assert not (tmp_path / "x.png").exists()


@pytest.mark.gl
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


# --- what it prints ------------------------------------------------------------------------------
@pytest.mark.gl
def test_one_mesh_is_one_mesh_and_times_are_labelled(capsys, tmp_path):
    scene = tmp_path / "box.ply"
    trimesh.creation.box().export(scene)
    rc, out, _ = run(capsys, "export", scene, "-o", tmp_path / "s.glb")
    assert rc == 0 and "(1 mesh," in out and "1 meshes" not in out
    assert "s to load and export" in out and "s in all" in out
    rc, out, _ = run(capsys, "render", scene, "-o", tmp_path / "r.png", *SIZE)
    assert rc == 0 and "s to draw on" in out and "s in all" in out


@pytest.mark.gl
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


@pytest.mark.gl
def test_progress_bars_are_quiet_off_a_terminal(tmp_path):
    res = run_subprocess("bench", "--sizes", "32x32", "--frames", "1", "--rounds", "1", "--variants", "full")
    assert res.returncode == 0, res.stderr
    assert "\r" not in res.stderr and "bench:" not in res.stderr and "it/s" not in res.stderr


# --- the package's face: light to import, one version, commands in their own modules -------------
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

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert __version__ == own == project.get("version", own)


def test_every_command_is_a_module_and_the_cli_a_short_table():
    import importlib

    from snowcover.commands import COMMANDS

    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.dest == "command").choices
    assert list(sub) == list(COMMANDS)
    for name, command in COMMANDS.items():
        module = importlib.import_module(f"snowcover.commands.{name}")
        assert command is module  # imported by name where the table is
        assert callable(module.add_arguments) and callable(module.run) and module.HELP
    assert len(Path(cli.__file__).read_text().splitlines()) <= 150
    assert not hasattr(cli, "load_control")  # the control image is read by snowcover.formats


def test_the_dispatch_tables_import_what_they_dispatch_to_by_name():
    """Commands and format families are imported by name where they are registered, so an
    import picture sees them: no import_module in a dispatch table."""
    import snowcover.commands
    import snowcover.formats

    for module in (cli, snowcover.commands, snowcover.formats):
        assert "import_module" not in Path(module.__file__).read_text(), module.__name__
    assert [r.kind for r in snowcover.formats.READERS] == ["obj", "ply", "stl", "off", "glb", "gltf", "spz"]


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
    assert snow | orbit <= offered("validate")  # --seed: the noise of the picture "as seen"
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
