"""`snowcover dataset`: the spec, the layout, the layers, resuming, processes and Ray.
(The set ``made`` is conftest.py's; bad specs and sample lists, test_bad_inputs_cli.py.)"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from helpers import DATASET_SIZE as SIZE, dataset_spec as _spec
from snowcover import Camera, Renderer, load
from snowcover.cli import main
from snowcover.dataset import Spec, load as load_set
from snowcover.dataset.sample import LAYOUT, SAMPLES
from helpers import ROOT


def _files(folder: Path) -> dict:
    """Every file of a set but run.json (timings), relative path -> bytes."""
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file() and p.name != "run.json"}


# --- the spec (a bad one: test_bad_inputs_cli.py) ------------------------------------------------
def test_draws_are_a_pure_function_of_spec_and_index(tmp_path):
    spec = Spec.read(_spec(tmp_path, count=50))
    a, b = spec.draw(17), Spec.read(tmp_path / "spec.toml").draw(17)
    assert a == b
    draws = [spec.draw(i) for i in range(50)]
    assert len({d.params.seed for d in draws}) == 50  # each its own noise
    assert all(15 <= d.elevation <= 45 and 0.05 <= d.params.ring_radius <= 0.2 for d in draws)
    tilts = [np.degrees(np.arccos(-d.params.direction[1])) for d in draws]
    assert max(tilts) <= 20 + 1e-9 and max(tilts) > 10
    assert {Path(d.scene).name for d in draws} == {"table.glb", "yard.ply"}


# --- the layout and the layers -----------------------------------------------------------------
def test_the_layout_and_the_index_match_the_docs(made):
    out, spec = made
    for i in range(spec.count):
        files = sorted(p.name for p in (out / SAMPLES / f"{i:06d}").iterdir())
        assert files == sorted(LAYOUT)
    page = (ROOT / "docs" / "datasets.md").read_text()
    for name in [*LAYOUT, "index.jsonl", "annotations.json", "spec.json", "run.json"]:
        assert f"{name}`" in page, name  # (sample files as `samples/NNNNNN/name`)
    index = [json.loads(line) for line in (out / "index.jsonl").read_text().splitlines()]
    assert [e["index"] for e in index] == list(range(6)) and all(e["status"] == "done" for e in index)
    record = json.loads((out / SAMPLES / "000000" / "record.json").read_text())
    for key in ("scene", "meshes", "camera", "snow", "renderer", "mask_threshold"):
        assert key in record
    cam = record["camera"]
    assert cam["width"] == SIZE[0] and np.asarray(cam["K"]).shape == (3, 3)
    assert np.asarray(cam["camera_to_world"]).shape == (4, 4)


def test_layers_are_the_frame_made_again(made):
    """Each layer equals what the library renders for that sample's draw: the mask is the
    coverage thresholded, the clean twin a render with snow off, the instance ids the meshes."""
    out, spec = made
    ds = load_set(out)
    assert len(ds) == 6
    renderer = Renderer(tuple(SIZE))
    for i in (0, 1):
        s = ds[i]
        draw = spec.draw(i)
        scene = load(draw.scene)
        cam = Camera.orbit(scene, draw.azimuth, draw.elevation, draw.distance, draw.fov, aspect=SIZE[0] / SIZE[1])
        frame = renderer.render(scene, cam, draw.params)
        np.testing.assert_array_equal(s["snowy"], frame.image())
        np.testing.assert_array_equal(s["mask"], frame.mask & (frame.snow.astype(np.float16) >= spec.mask_threshold))
        np.testing.assert_array_equal(s["mask"], s["coverage"] >= spec.mask_threshold)  # the file, as documented
        assert s["mask"].any() and (~s["mask"] & frame.mask).any()  # not all, not nothing
        np.testing.assert_allclose(s["coverage"], frame.snow, atol=1e-3)
        np.testing.assert_array_equal(s["clean"], renderer.image(scene, cam, draw.params, snow=False))
        assert not np.array_equal(s["clean"], s["snowy"])
        # numbered as instance.png and record.json number them: 0 background, 1 + the mesh's index
        np.testing.assert_array_equal(s["instance"], frame.instance + 1)
        png = np.asarray(Image.open(out / SAMPLES / f"{i:06d}" / "instance.png"))
        np.testing.assert_array_equal(s["instance"], png)
        assert set(np.unique(s["instance"])) == {0, *(m["instance"] for m in s["record"]["meshes"])}
        assert {m["instance"] for m in s["record"]["meshes"]} == set(range(1, len(scene.meshes) + 1))
        np.testing.assert_array_equal(s["depth"], frame.depth)
        np.testing.assert_allclose(s["normal"], frame.normal, atol=1e-3)
        assert [m["name"] for m in s["record"]["meshes"]] == [m.name for m in scene.meshes]
    renderer.release()


@pytest.mark.filterwarnings("ignore::DeprecationWarning")  # pycocotools 2.0.11 under NumPy 2
def test_coco_annotations_decode_to_the_masks(made):
    from pycocotools.coco import COCO

    out, _ = made
    coco = COCO(str(out / "annotations.json"))
    ds = load_set(out)
    assert len(coco.getImgIds()) == 6
    for i in range(6):
        ann = coco.loadAnns(coco.getAnnIds(imgIds=[i + 1]))[0]
        np.testing.assert_array_equal(coco.annToMask(ann).astype(bool), ds[i]["mask"])
        assert coco.loadImgs([i + 1])[0]["file_name"] == f"samples/{i:06d}/snowy.png"


def test_a_sample_made_alone_gives_the_same_bytes(made, tmp_path):
    out, spec = made
    again = tmp_path / "again"
    assert main(["dataset", spec.path, "--out", str(again), "--samples", "3"]) == 0
    a, b = _files(out / SAMPLES / "000003"), _files(again / SAMPLES / "000003")
    assert a == b and len(a) == len(LAYOUT)
    index = [json.loads(line) for line in (again / "index.jsonl").read_text().splitlines()]
    assert [e["status"] for e in index] == ["missing"] * 3 + ["done"] + ["missing"] * 2


def test_a_frame_shows_itself_in_a_notebook(made):
    import io

    renderer = Renderer((32, 24))
    frame = renderer.render(load(made[1].scenes[0]))
    np.testing.assert_array_equal(np.asarray(Image.open(io.BytesIO(frame._repr_png_()))), frame.image())
    renderer.release()


@pytest.mark.gl
def test_given_poses(tmp_path, capsys):
    spec = _spec(tmp_path, count=2)
    eye = np.array([4.0, 3.0, 4.0])
    cam = Camera(tuple(eye), (0.0, 0.5, 0.0), 45.0)
    poses = [{"camera_to_world": cam.to_matrix().tolist(), "fov": 45.0}] * 2
    (tmp_path / "poses.json").write_text(json.dumps(poses))
    text = spec.read_text()
    text = text[:text.index("[camera]")] + 'poses = "poses.json"\n' + text[text.index("[snow]"):]
    spec.write_text(text)
    assert main(["dataset", str(spec)]) == 0
    record = load_set(tmp_path / "set")[0]["record"]
    np.testing.assert_allclose(record["camera"]["camera_to_world"], cam.to_matrix(), atol=1e-9)
    # a camera changed under the set: refused, naming the poses (it would mix old and new)
    moved = [poses[0], {"camera_to_world": Camera((5.0, 3.0, 4.0), (0.0, 0.5, 0.0), 45.0).to_matrix().tolist(),
                        "fov": 45.0}]
    (tmp_path / "poses.json").write_text(json.dumps(moved))
    assert main(["dataset", str(spec)]) == 2
    assert "poses.sha256" in capsys.readouterr().err


# --- failures, interruptions, processes, Ray ---------------------------------------------------
@pytest.mark.gl
def test_a_corrupt_scene_fails_its_samples_and_the_rest_is_made(tmp_path, capsys):
    spec = _spec(tmp_path, count=4, scenes='["yard.ply", "broken.obj"]')
    (tmp_path / "broken.obj").write_bytes(b"v 0 0 0\nv 1 0 0\nf 1 2 7\n")
    assert main(["dataset", str(spec)]) == 2
    cap = capsys.readouterr()
    assert "2 failed" in cap.out and "broken.obj" in cap.err and "line 3 uses vertex 7" in cap.err
    index = [json.loads(line) for line in (tmp_path / "set" / "index.jsonl").read_text().splitlines()]
    assert [e["status"] for e in index] == ["done", "failed", "done", "failed"]
    assert "broken.obj" in index[1]["error"]


def _wait_for(folder: Path, n: int, proc, timeout=120):
    deadline = time.time() + timeout
    while time.time() < deadline and proc.poll() is None:
        if folder.is_dir() and len([p for p in folder.iterdir() if not p.name.startswith(".")]) >= n:
            return
        time.sleep(0.05)


@pytest.mark.gl
@pytest.mark.parametrize("how", [signal.SIGKILL, signal.SIGTERM])
def test_an_interrupted_run_finished_by_a_second_equals_an_uninterrupted_one(tmp_path, how):
    spec = _spec(tmp_path, count=12)
    whole = tmp_path / "whole"
    assert main(["dataset", str(spec), "--out", str(whole)]) == 0
    cut = tmp_path / "cut"
    proc = subprocess.Popen([sys.executable, "-m", "snowcover", "dataset", str(spec), "--out", str(cut)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _wait_for(cut / SAMPLES, 3, proc)
    os.kill(proc.pid, how)
    proc.wait(60)
    made_before = [p.name for p in (cut / SAMPLES).iterdir() if not p.name.startswith(".")]
    assert 0 < len(made_before) < 12, "the run was not cut mid-way"
    (cut / SAMPLES / ".000011.999.tmp").mkdir(exist_ok=True)  # what a killed writer leaves
    assert main(["dataset", str(spec), "--out", str(cut)]) == 0
    assert _files(cut) == _files(whole)
    assert not [p for p in cut.rglob(".*")], "a temporary file was left"


#: The issue promises a run with worker processes stops within 1 s of SIGTERM or Ctrl-C
#: (it took 5.3 s and 3.7 s); doubled here for a shared 2-core test machine.
STOP_BOUND_S = 2.0
#: Samples of the set cut mid-way by a signal, and of 640x480 px (so each takes a while).
CUT_COUNT, CUT_SIZE = 200, [640, 480]


def _as_from_a_terminal():
    """In the child: Ctrl-C's default action, as a command typed at a terminal has it. A
    shell starts background jobs with SIGINT ignored, and Python then keeps it ignored, so
    a test run started in the background (``make test &``) would see the command ignore it."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.gl
@pytest.mark.parametrize("how", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_stops_worker_processes_at_once_and_indexes_what_was_made(tmp_path, how):
    """SIGTERM to the command, or Ctrl-C to its whole process group as a terminal sends
    it: the workers are ended, not waited for, and index.jsonl and annotations.json list
    exactly the samples made."""
    spec = _spec(tmp_path, count=CUT_COUNT)
    spec.write_text(spec.read_text().replace(f"size = {SIZE}", f"size = {CUT_SIZE}"))
    out = tmp_path / "set"
    proc = subprocess.Popen([sys.executable, "-m", "snowcover", "dataset", str(spec), "--workers", "2"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True,
                            preexec_fn=_as_from_a_terminal)
    try:
        _wait_for(out / SAMPLES, 3, proc)
        assert proc.poll() is None, proc.communicate()[1].decode()
        sent = time.monotonic()
        if how == signal.SIGINT:
            os.killpg(proc.pid, how)
        else:
            os.kill(proc.pid, how)
        err = proc.communicate(timeout=60)[1].decode()
        took = time.monotonic() - sent
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == (143 if how == signal.SIGTERM else 130), err
    assert len(err.strip().splitlines()) == 1, err
    made = sorted(int(p.name) for p in (out / SAMPLES).iterdir() if not p.name.startswith("."))
    assert 3 <= len(made) < CUT_COUNT
    index = [json.loads(line) for line in (out / "index.jsonl").read_text().splitlines()]
    assert len(index) == CUT_COUNT and [e["index"] for e in index if e["status"] == "done"] == made
    coco = json.loads((out / "annotations.json").read_text())
    assert [im["id"] - 1 for im in coco["images"]] == made and len(coco["annotations"]) == len(made)
    assert not [p for p in out.rglob(".*")], "a temporary file was left"
    assert took < STOP_BOUND_S, f"stopped {took:.2f} s after the signal"


def _spawned_workers(pid: int) -> list:
    """The pids of the multiprocessing workers a process started (Linux /proc)."""
    try:
        children = Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
    except OSError:
        return []
    out = []
    for c in children:
        try:
            if b"spawn_main" in Path(f"/proc/{c}/cmdline").read_bytes():
                out.append(int(c))
        except OSError:
            pass
    return out


@pytest.mark.gl
def test_a_killed_worker_stops_the_run_in_one_line_and_a_second_run_finishes_it(tmp_path):
    if not Path("/proc/self/task").is_dir():
        pytest.skip("needs /proc to find the worker processes (Linux)")
    spec = _spec(tmp_path, count=24)
    whole = tmp_path / "whole"
    assert main(["dataset", str(spec), "--out", str(whole)]) == 0
    cut = tmp_path / "cut"
    proc = subprocess.Popen([sys.executable, "-m", "snowcover", "dataset", str(spec), "--out", str(cut),
                             "--workers", "2"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _wait_for(cut / SAMPLES, 2, proc)
    workers = _spawned_workers(proc.pid)
    assert workers, "no worker process found"
    os.kill(workers[0], signal.SIGKILL)
    err = proc.communicate(timeout=120)[1].decode()
    assert proc.returncode == 2, err
    assert err.strip().splitlines()[-1].startswith("snowcover: error: a worker process died")
    assert not [p for p in cut.rglob(".*")], "a temporary file was left"
    assert main(["dataset", str(spec), "--out", str(cut)]) == 0
    assert _files(cut) == _files(whole)


def test_worker_processes_make_the_same_set(made, tmp_path):
    out, spec = made
    assert main(["dataset", spec.path, "--out", str(tmp_path / "two"), "--workers", "2"]) == 0
    assert _files(tmp_path / "two") == _files(out)


def test_a_ray_cluster_that_is_not_there_is_one_line_and_writes_nothing(made, tmp_path, capsys, monkeypatch):
    pytest.importorskip("ray", reason="Ray is the 'cluster' extra (make installs it)")
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    _, spec = made
    out = tmp_path / "nowhere"
    assert main(["dataset", spec.path, "--out", str(out), "--ray", "auto"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("snowcover: error: cannot start or join the Ray cluster at auto: ")
    assert not out.exists()


def test_ray_makes_the_same_set_as_worker_processes(made, tmp_path):
    pytest.importorskip("ray", reason="Ray is the 'cluster' extra (make installs it)")
    out, spec = made
    assert main(["dataset", spec.path, "--out", str(tmp_path / "ray"), "--ray", "--workers", "2"]) == 0
    assert _files(tmp_path / "ray") == _files(out)


def test_a_set_from_another_spec_is_not_mixed_in(made, tmp_path, capsys):
    out, spec = made
    other = _spec(tmp_path, count=6, extra="exposure_noise = 0.1\n")
    assert main(["dataset", str(other), "--out", str(out)]) == 2
    assert "made from another spec" in capsys.readouterr().err
