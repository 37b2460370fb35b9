"""A spec's ``layers`` and ``png_compress_level`` (issue 25 item 3): only the files asked
for are written, each the same bytes as in a full set; the float read-back of only the
targets wanted gives the Frame's values."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from PIL import Image

from helpers import DATASET_SIZE as SIZE, dataset_spec
from snowcover import Camera, Renderer, load
from snowcover.cli import main
from snowcover.dataset import Spec
from snowcover.dataset.sample import LAYERS, SAMPLES, SRGB_BUCKET_SHIFT, _encode, _srgb, _srgb_tables
from snowcover.errors import InputError
from snowcover.passes.readback import read_layers

#: Samples in each small set of these tests.
COUNT = 2
#: The layers asked for: a float one, a PNG of the colour, one from the always-read target.
SOME = ["snowy.png", "depth.npy", "mask.png"]


def _spec(folder: Path, top: str = "") -> Path:
    """The tests' spec with ``top`` (top-level keys) before its tables."""
    path = dataset_spec(folder, count=COUNT)
    path.write_text(top + path.read_text())
    return path


def _make(folder: Path, top: str = "") -> Path:
    folder.mkdir()
    assert main(["dataset", str(_spec(folder, top))]) == 0
    return folder / "set"


@pytest.fixture(scope="module")
def full(tmp_path_factory) -> Path:
    return _make(tmp_path_factory.mktemp("lay") / "full")


@pytest.mark.gl
def test_a_spec_with_layers_gives_only_those_files_with_a_full_sets_bytes(full, tmp_path):
    part = _make(tmp_path / "part", f"layers = {json.dumps(SOME)}\n")
    for i in range(COUNT):
        folder = part / SAMPLES / f"{i:06d}"
        assert sorted(p.name for p in folder.iterdir()) == sorted([*SOME, "record.json"])
        for name in [*SOME, "record.json"]:
            assert (folder / name).read_bytes() == (full / SAMPLES / f"{i:06d}" / name).read_bytes(), name
    spec_json = json.loads((part / "spec.json").read_text())
    assert spec_json["layers"] == [n for n in LAYERS if n in SOME]  # (in the layout's order)
    assert "layers" not in json.loads((full / "spec.json").read_text())  # a full set's spec.json as before


@pytest.mark.gl
def test_no_layers_but_the_record(tmp_path):
    part = _make(tmp_path / "none", "layers = []\n")
    assert [p.name for p in (part / SAMPLES / "000000").iterdir()] == ["record.json"]
    assert "coco" in json.loads((part / SAMPLES / "000000" / "record.json").read_text())


@pytest.mark.gl
def test_png_level_changes_the_bytes_not_the_pixels(full, tmp_path):
    zero = _make(tmp_path / "zero", 'layers = ["snowy.png", "instance.png"]\npng_compress_level = 0\n')
    for name in ("snowy.png", "instance.png"):
        a, b = (d / SAMPLES / "000000" / name for d in (zero, full))
        assert a.stat().st_size > b.stat().st_size  # level 0 stores, level 1 compresses
        np.testing.assert_array_equal(np.asarray(Image.open(a)), np.asarray(Image.open(b)))
    assert json.loads((zero / "spec.json").read_text())["png_compress_level"] == 0


@pytest.mark.parametrize("top, words", [
    ('layers = ["snowy.png", "depht.npy"]\n', ["'depht.npy' is no layer", "did you mean depth.npy?"]),
    ('layers = "snowy.png"\n', ["layers must be a list"]),
    ("png_compress_level = 12\n", ["png_compress_level must be a whole number in [0, 9]"]),
])
def test_a_bad_layers_or_level_is_one_line_naming_the_file(tmp_path, top, words):
    path = _spec(tmp_path, top)
    with pytest.raises(InputError) as e:
        Spec.read(path)
    message = str(e.value)
    assert "\n" not in message and str(path) in message
    for w in words:
        assert w in message


@pytest.mark.gl
def test_read_layers_equals_the_frames_fields_and_reads_only_what_is_asked(tmp_path):
    dataset_spec(tmp_path)
    scene = load(tmp_path / "yard.ply")
    r = Renderer(tuple(SIZE))
    try:
        frame = r.render(scene, Camera.orbit(scene, 30.0, 30.0, aspect=SIZE[0] / SIZE[1]))
        assert frame.mask.any() and (~frame.mask).any()
        every = read_layers(r.targets, {"color", "depth", "normal", "thickness"})
        for name in ("mask", "snow", "instance", "color", "depth", "normal", "thickness"):
            np.testing.assert_array_equal(getattr(every, name), getattr(frame, name), err_msg=name)
        some = read_layers(r.targets, {"depth"})
        assert some.color is None and some.normal is None and some.thickness is None
        np.testing.assert_array_equal(some.depth, frame.depth)
        np.testing.assert_array_equal(_srgb(every), frame.image())  # snowy.png's pixels
    finally:
        r.release()


def test_the_srgb_table_gives_frame_images_bytes_at_every_step_and_at_random():
    """The table against the reference encoding on each bucket's threshold, the pattern
    before it, every bucket's ends, and a million random float32 bit patterns (NaN and
    inf included); a table off by one step anywhere near a threshold would fail."""
    low, high, threshold = _srgb_tables()
    first = np.arange(low.size, dtype=np.uint64) << SRGB_BUCKET_SHIFT
    steps = threshold != np.iinfo(np.uint32).max
    assert 255 <= steps.sum() <= 400  # (each of the 255 steps of [0, 1] in one bucket, and NaN's)
    random = np.random.default_rng(3).integers(0, 2**32, 10**6, dtype=np.uint64)
    bits = np.concatenate([threshold[steps], threshold[steps] - 1, first, first + (1 << SRGB_BUCKET_SHIFT) - 1,
                           random]).astype(np.uint32)
    c = bits.view(np.float32).reshape(-1, 1, 1)
    np.testing.assert_array_equal(_srgb(SimpleNamespace(color=c)), _encode(c))
