"""The same scene, parameters and seed give byte-identical files across runs and processes."""

import hashlib
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.gl  # every test here draws


def _run(out: Path):
    cmd = [sys.executable, "-m", "snowcover.cli", "demo", "-o", str(out / "demo.png"), "--size", "96x64",
           "--seed", "5", "--aov", str(out / "aov")]
    subprocess.run(cmd, check=True, capture_output=True)
    files = sorted([out / "demo.png"] + sorted((out / "aov").iterdir()))
    return {f.name: hashlib.sha256(f.read_bytes()).hexdigest() for f in files}


def test_two_processes_write_identical_bytes(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir(), b.mkdir()
    ha, hb = _run(a), _run(b)
    assert len(ha) == 14 and ha == hb  # demo.png, 7 arrays, 6 previews


def test_export_is_byte_identical(tmp_path):
    outs = []
    for k in range(2):
        out = tmp_path / f"snowy{k}.ply"
        subprocess.run([sys.executable, "-m", "snowcover.cli", "export", str(Path(__file__).parent / "data" / "bad" / "välid scène ❄.glb"),
                        "-o", str(out), "--max-edge", "0.2"], check=True, capture_output=True)
        outs.append(out.read_bytes())
    assert outs[0] == outs[1]
