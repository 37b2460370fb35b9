"""Shared fixtures: one headless renderer for the whole session, checked for GL errors."""

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

from snowcover import Renderer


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

