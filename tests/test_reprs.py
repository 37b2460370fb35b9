"""Objects people print (issue 26 item 8): Renderer, Snowfall, DataSet and Timeline show as
one informative line, as Scene, Mesh and Frame do. (The data set ``made`` and the street
are conftest.py's.)"""

from __future__ import annotations

import json
import shutil
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest

from helpers import RATE, TAU, make_timeline
from snowcover import Frame, Renderer, SnowParams
from snowcover.dataset import DataSet, Spec
from snowcover.dataset.run import INDEX, write_index
from snowcover.demo import table_scene
from snowcover.snowfall.fall import Snowfall

#: The paper's terms without their noise, so the tables' exposures are exact.
QUIET = SnowParams(inclination_noise=0.0, exposure_noise=0.0, displacement="off", map_size=512)


def _one_line(text: str) -> str:
    assert "\n" not in text and "object at 0x" not in text
    return text


@pytest.mark.gl
def test_a_renderer_shows_its_size_and_backend_and_when_it_was_released():
    renderer = Renderer((40, 30))
    shown = _one_line(repr(renderer))
    assert shown == f"<Renderer 40x30, {renderer.info['renderer']} through headless EGL>"
    renderer.resize((24, 18))
    assert repr(renderer).startswith("<Renderer 24x18, ")
    renderer.release()
    assert repr(renderer) == "<Renderer 24x18, released>"


def test_a_snowfall_shows_its_time_and_its_snow(r):
    scene = table_scene()
    tl = make_timeline(step_h=0.25)
    fall = Snowfall(scene, tl, QUIET)
    assert _one_line(repr(fall)) == ("<Snowfall of '<table>' at 0 h of 2 h (0 steps): deepest snow 0 world units, "
                                     f"full cover on 0% of {sum(len(m.positions) for m in scene.meshes):,} vertices>")
    fall.run(r, 1.0)
    a = np.concatenate(fall.exposure_time())
    # open flat ground gathers the whole hour: the deepest snow is r · 1 h; full cover is A >= τ
    assert abs(a.max() - 1.0) < 1e-6 and 0.0 < (a >= TAU).mean() < 1.0
    assert repr(fall) == (f"<Snowfall of '<table>' at 1 h of 2 h (4 steps): deepest snow {RATE * a.max():.3g} "
                          f"world units, full cover on {(a >= TAU).mean():.0%} of {a.size:,} vertices>")


def test_a_timeline_shows_its_duration_rate_and_movers(street):
    _, tl = street
    assert _one_line(repr(tl)) == (f"<Timeline '<timeline>': 2 h of snow at {RATE:g} world units/h, full cover "
                                   f"after {TAU:g} h, 100 steps of 0.02 h; moves 'box'>")
    windy = make_timeline(step_h=0.5, wind={"keys": [{"t_h": 0.0, "direction": [0, -1, 0]},
                                                     {"t_h": 2.0, "direction": [0.3, -1, 0]}]},
                          camera={"keys": [{"t_h": 0.0, "azimuth": 20}]})
    assert repr(windy).endswith("4 steps of 0.5 h; nothing moves, wind 2 keys, camera 1 key>")


def test_a_data_set_shows_its_count_and_folder(made, tmp_path):
    out, _ = made
    assert _one_line(repr(DataSet(out))) == f"<DataSet {str(out)!r}: 6 of 6 samples made, from 2 scenes>"
    # a partial set: one sample's folder gone, the index written again
    copy = tmp_path / "copy"
    shutil.copytree(out.parent, copy)
    spec = Spec.read(copy / "spec.toml")
    shutil.rmtree(copy / "set" / json.loads((copy / "set" / INDEX).read_text().splitlines()[2])["folder"])
    write_index(spec)
    shown = repr(DataSet(copy / "set"))
    assert shown == f"<DataSet {str(copy / 'set')!r}: 5 of 6 samples made, 1 missing, from 2 scenes>"


def test_the_docs_list_every_field_of_a_frame():
    """Getting started's "A `Frame` carries ..." (docs/index.md) names each field
    (exposure_time and instance were missing)."""
    page = (Path(__file__).resolve().parents[1] / "docs" / "index.md").read_text()
    listed = page[page.index("A `Frame` carries"):]
    listed = listed[:listed.index("all top row first")]
    assert [f.name for f in fields(Frame) if f"`{f.name}`" not in listed] == []
