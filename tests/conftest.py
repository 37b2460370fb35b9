"""Shared fixtures: one headless renderer for the whole session, checked for GL errors; the
scenes and files several test files use. (Shared helper functions are in helpers.py.)"""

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
    bad = [r for r in reports if r["errors"]]
    assert out.returncode == 0 and not bad, bad or out.stderr

