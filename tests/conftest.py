"""Shared fixtures: one headless renderer for the whole session, checked for GL errors; the
scenes and files several test files use; the ``gl`` marker. (Shared helper functions are in
helpers.py.)

A test that draws is marked ``gl`` (a module's ``pytestmark``, the test's own mark, or by
asking for a fixture of GL_FIXTURES). Where no OpenGL context can be made through EGL, the
marked tests are skipped, and the summary says so, while the GL-free ones run. A test not
marked that makes a context fails, in this process (create_context refuses) or in a
command it starts (EGL is hidden from its children), so the mark cannot go stale.
"""

import functools
import re
import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest
import trimesh

from helpers import dataset_spec, make_timeline
from snowcover import Mesh, Renderer, Scene
from snowcover.demo import table_scene
from snowcover.geometry.refine import subdivide


# --- the gl marker -------------------------------------------------------------------------------
#: Fixtures that hand a test a GL context, something made with one, or a real window's X
#: server: asking for one marks the test gl.
GL_FIXTURES = {"session_renderer", "renderer", "r", "made", "display"}
#: libglvnd's list of EGL vendor libraries, pointed at nothing: a child process finds no EGL.
NO_EGL_ENV = ("__EGL_VENDOR_LIBRARY_FILENAMES", str(Path(os.devnull) / "no-egl-vendor.json"))


def pytest_configure(config):
    config.addinivalue_line("markers", "gl: draws, so needs an OpenGL context through EGL (skipped, and said "
                                       "so, where there is none)")


@functools.cache
def gl_missing() -> str | None:
    """Why no OpenGL context can be made here, or None when one can (tried once)."""
    from snowcover.errors import GLError
    from snowcover.gl.context import create_context

    try:
        create_context().release()
    except GLError as e:
        return str(e)
    return None


@pytest.hookimpl(tryfirst=True)  # before -m selects by it
def pytest_itemcollected(item):
    if GL_FIXTURES & set(item.fixturenames):
        item.add_marker(pytest.mark.gl)


#: Tests that start a local Ray (their names say so): with pytest-xdist's ``--dist
#: loadgroup`` (make test runs two workers) they share one worker, so two Rays never start
#: at once on the machine.
RAY_TEST = re.compile(r"(^|_)ray(_|$)")


@pytest.hookimpl(trylast=True)  # after -m has deselected what it deselects
def pytest_collection_modifyitems(config, items):
    for item in items:
        if RAY_TEST.search(item.name):
            item.add_marker(pytest.mark.xdist_group("ray"))
    drawing = [item for item in items if item.get_closest_marker("gl")]
    why = gl_missing() if drawing else None
    if why:
        skip = pytest.mark.skip(reason=f"no OpenGL here, so the tests that draw did not run (the GL-free ones "
                                       f"did): {why}")
        for item in drawing:
            item.add_marker(skip)
    config._gl_skipped = len(drawing) if why else 0


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    skipped = getattr(config, "_gl_skipped", 0)
    if skipped:
        terminalreporter.write_line(f"{skipped} tests that draw were skipped: no OpenGL context through EGL "
                                    f"on this machine ({gl_missing()})")


@pytest.fixture(autouse=True)
def _gl_only_where_marked(request, monkeypatch):
    """A test not marked gl may not make a GL context, nor may a command it starts."""
    if request.node.get_closest_marker("gl"):
        return

    def refuse(*args, **kwargs):
        raise AssertionError(f"{request.node.nodeid} made a GL context but is not marked gl (pytest.mark.gl)")

    monkeypatch.setattr("moderngl.create_context", refuse)  # snowcover's contexts and the viewer's windows'
    monkeypatch.setenv(*NO_EGL_ENV)


# --- renderers -----------------------------------------------------------------------------------
@pytest.fixture(scope="session")
def session_renderer():
    r = Renderer((96, 64))
    yield r
    r.release()


@pytest.fixture
def renderer(session_renderer):
    """The session renderer; the test fails if it leaves a GL error behind."""
    assert session_renderer.gl_error() == "GL_NO_ERROR"
    yield session_renderer
    assert session_renderer.gl_error() == "GL_NO_ERROR"


@pytest.fixture(scope="module")
def r():
    """A 128x96 renderer of the module's own (the export and client tests; test_snowfall.py
    and test_truth.py make theirs at their image size)."""
    renderer = Renderer((128, 96))
    yield renderer
    renderer.release()


# --- scenes ------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def tables():
    return table_scene()


@pytest.fixture(scope="module")
def fine_tables():
    return subdivide(table_scene(), 0.2)


@pytest.fixture(scope="module")
def street():
    """A ground, a box that stands in the open at x = -3 for the first hour and then slides
    under a roof at x = +3 (from 1.0 to 1.1 h), and the roof, 2.5 m up."""
    ground = trimesh.Trimesh([[-6, 0, -3], [6, 0, -3], [6, 0, 3], [-6, 0, 3]], [[0, 2, 1], [0, 3, 2]])
    box = trimesh.creation.box(extents=(1, 1, 1))
    box.apply_translation([-3, 0.5, 0])
    roof = trimesh.creation.box(extents=(3, 0.1, 3))
    roof.apply_translation([3, 2.5, 0])
    scene = subdivide(Scene([Mesh(ground.vertices, ground.faces, name="ground"),
                             Mesh(box.vertices, box.faces, name="box"),
                             Mesh(roof.vertices, roof.faces, name="roof")], source="<street>"), 0.2)
    moves = [{"mesh": "box", "keys": [{"t_h": 0.0, "translate": [0, 0, 0]}, {"t_h": 1.0, "translate": [0, 0, 0]},
                                      {"t_h": 1.1, "translate": [6, 0, 0]}]}]
    return scene, make_timeline(move=moves)


# --- files -------------------------------------------------------------------------------------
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


@pytest.fixture(scope="session")
def made(tmp_path_factory):
    """One data set of six samples made in this process, shared by the tests that only read it."""
    from snowcover.cli import main
    from snowcover.dataset import Spec

    folder = tmp_path_factory.mktemp("ds")
    spec = dataset_spec(folder)
    assert main(["dataset", str(spec)]) == 0
    return folder / "set", Spec.read(spec)


# --- every GLB written is valid ------------------------------------------------------------------
#: The Khronos glTF validator, where .ci/run installed it (npm gltf-validator).
_VALIDATOR = Path(os.environ.get("GLTF_VALIDATOR_MODULES", Path(__file__).parents[1] / ".ci" / "node" / "node_modules"))


@pytest.fixture(autouse=True)
def _every_glb_snowcover_writes_is_valid(request):
    """After each test that had a tmp_path: every GLB snowcover wrote there passes the Khronos
    validator with no error (where node and the validator are installed; test_clients.py
    says so when they are not)."""
    folder = request.getfixturevalue("tmp_path") if "tmp_path" in request.fixturenames else None
    yield
    if folder is None or not shutil.which("node") or not (_VALIDATOR / "gltf-validator").is_dir():
        return
    ours = []
    for path in folder.rglob("*.glb"):
        if not path.is_file():
            continue
        raw = path.read_bytes()
        if raw[:4] == b"glTF" and b'"generator":"snowcover' in raw[:4096]:
            ours.append(path)
    if not ours:
        return
    out = subprocess.run(["node", str(Path(__file__).parent / "clients" / "gltf_validate.mjs"), *map(str, ours)],
                         capture_output=True, text=True, timeout=120,
                         env={**os.environ, "GLTF_VALIDATOR_MODULES": str(_VALIDATOR)})
    reports = [json.loads(line) for line in out.stdout.splitlines() if line.strip()]
    bad = [r for r in reports if [m for m in r["messages"] if m.startswith("error") and not _splat_attribute(m)]]
    assert out.returncode == 0 and not bad, bad or out.stderr


def _splat_attribute(message: str) -> bool:
    """An error the validator (2.0.0-dev.3.10, 2022, the last release) gives every
    KHR_gaussian_splatting file: it knows no attribute named after an extension
    ("KHR_gaussian_splatting:ROTATION"), the naming the extension (2025) brought. Such
    files are read by their own client in tests/splat (PlayCanvas' splat-transform)."""
    return "MESH_PRIMITIVE_INVALID_ATTRIBUTE" in message and "/attributes/KHR_gaussian_splatting:" in message

