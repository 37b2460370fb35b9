"""`snowcover dataset`: a set that grows with its count, and ``ds[i]`` as sample i.
(Making, layers and interruptions: test_dataset.py; the set ``made``: conftest.py.)"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from helpers import dataset_spec as _spec
from snowcover.cli import main
from snowcover.dataset import MissingSample, load as load_set
from snowcover.dataset.sample import SAMPLES

#: Samples of the small set, and of the set it grows into.
SMALL, LARGE = 8, 24


def _files(folder: Path) -> dict:
    """Every file of a set but run.json (timings), relative path -> bytes."""
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file() and p.name != "run.json"}


def _with_count(spec: Path, count: int, out: str, extra: str = "") -> Path:
    """A copy of the spec beside it with another count and out folder (and lines added)."""
    text = spec.read_text().replace(f"count = {SMALL}\n", f"count = {count}\n")
    text = text.replace('out = "set"', f'out = "{out}"') + extra
    path = spec.with_name(f"{out}.toml")
    path.write_text(text)
    return path


# --- growing a set ------------------------------------------------------------------------------
@pytest.mark.gl
def test_a_spec_that_changes_only_count_grows_the_set(tmp_path, capsys):
    small = _spec(tmp_path, count=SMALL)
    big = _with_count(small, LARGE, "big")
    assert main(["dataset", str(small)]) == 0 and main(["dataset", str(big)]) == 0
    # a sample does not depend on the count: the first 8 of 24 are the 8 of an 8-sample set
    for i in range(SMALL):
        a, b = _files(tmp_path / "set" / SAMPLES / f"{i:06d}"), _files(tmp_path / "big" / SAMPLES / f"{i:06d}")
        assert a == b and a, i
    capsys.readouterr()
    grow = _with_count(small, LARGE, "set")
    assert main(["dataset", str(grow)]) == 0
    said = capsys.readouterr().out
    assert f"made {LARGE - SMALL} now, {SMALL} were there" in said, said
    # grown, it is the 24-sample set made at once: samples, spec.json, index and COCO alike
    assert _files(tmp_path / "set") == _files(tmp_path / "big")
    assert json.loads((tmp_path / "set" / "spec.json").read_text())["count"] == LARGE
    assert len(load_set(tmp_path / "set")) == LARGE


@pytest.mark.parametrize("change, names", [
    ('exposure_noise = 0.1\n', "snow.exposure_noise (the set's: null, this spec's: 0.1)"),
    ("SEED", "seed (the set's: 7, this spec's: 8)"),
])
@pytest.mark.gl
def test_a_spec_that_changes_another_key_is_refused_naming_it(tmp_path, capsys, change, names):
    small = _spec(tmp_path, count=SMALL)
    assert main(["dataset", str(small), "--samples", "0-1"]) == 0
    before = _files(tmp_path / "set")
    other = _with_count(small, LARGE, "set", "" if change == "SEED" else change)
    if change == "SEED":
        other.write_text(other.read_text().replace("seed = 7", "seed = 8"))
    capsys.readouterr()
    assert main(["dataset", str(other)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "made from another spec" in err[0] and names in err[0], err
    assert "count" not in err[0].split("(see its")[0], err  # the count may change; it is not named
    assert _files(tmp_path / "set") == before


@pytest.mark.gl
def test_a_smaller_count_is_refused_naming_count(tmp_path, capsys):
    small = _spec(tmp_path, count=SMALL)
    assert main(["dataset", str(small), "--samples", "0"]) == 0
    before = _files(tmp_path / "set")
    capsys.readouterr()
    assert main(["dataset", str(_with_count(small, 4, "set"))]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"count = {SMALL}" in err[0] and "count = 4" in err[0], err
    assert _files(tmp_path / "set") == before


# --- ds[i] is sample i ---------------------------------------------------------------------------
def test_indexing_a_partial_set_gives_sample_i(made, tmp_path):
    whole_out, whole_spec = made
    spec = _spec(tmp_path, count=whole_spec.count)  # the same spec as the set `made`
    assert main(["dataset", str(spec), "--samples", "1,5"]) == 0
    ds, whole = load_set(tmp_path / "set"), load_set(whole_out)
    for i in (5, 1):
        s = ds[i]
        assert s["record"]["index"] == i
        for layer in ("snowy", "clean", "coverage", "depth", "instance"):
            np.testing.assert_array_equal(s[layer], whole[i][layer])
    assert not np.array_equal(ds[1]["snowy"], whole[5]["snowy"])  # the two samples differ
    np.testing.assert_array_equal(ds[-1]["snowy"], whole[5]["snowy"])  # -1: the last of the count
    assert [s["record"]["index"] for s in ds] == [1, 5]  # iterating: the samples that are there
    with pytest.raises(MissingSample, match=r"sample 0 \(samples/000000\) is not made yet"):
        ds[0]
    with pytest.raises(MissingSample, match="sample 4 "):
        ds[4]
    with pytest.raises(IndexError, match=rf"sample {whole_spec.count} is out of range \[0, 5\]"):
        ds[whole_spec.count]
    assert [s["record"]["index"] for s in whole] == list(range(whole_spec.count))
    assert len(ds) == 2 and ds.indices == [1, 5] and ds.count == whole_spec.count  # len: how many are there


@pytest.mark.gl
def test_a_failed_sample_raises_naming_it_and_its_error(tmp_path):
    spec = _spec(tmp_path, count=2, scenes='["yard.ply", "broken.obj"]')
    (tmp_path / "broken.obj").write_bytes(b"v 0 0 0\nv 1 0 0\nf 1 2 7\n")
    assert main(["dataset", str(spec)]) == 2
    ds = load_set(tmp_path / "set")
    assert len(ds) == 1 and ds[0]["record"]["index"] == 0
    with pytest.raises(MissingSample, match=r"sample 1 \(samples/000001\) failed: .*broken.obj"):
        ds[1]
