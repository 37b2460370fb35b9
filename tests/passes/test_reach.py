"""A moving snowfall's per-vertex pass is done again only where the map's change can reach
(issue 25 item 1): the movers' vertices and the still ones within reach of the rectangle the
map was redrawn in, and what it leaves is bit for bit what the whole pass leaves."""

from __future__ import annotations

import numpy as np
import pytest

from snowcover import Renderer, SnowParams
from snowcover.bench import bench_scene, standin_mesh, _moving_snowfall
from snowcover.passes import displace, per_vertex
from snowcover.passes.reach import PartialRedo, reached

STEPS = 6


def run(monkeypatch, partial: bool, params):
    done = []
    real = displace.gpu_vertex_snow

    def counted(*a, subsets=None, **k):
        done.append(subsets)
        return real(*a, subsets=subsets, **k)

    with monkeypatch.context() as m:
        m.setattr(per_vertex, "gpu_vertex_snow", counted)
        if not partial:
            m.setattr(PartialRedo, "subsets", lambda self, *a, **k: None)
        with Renderer((32, 32)) as r:
            fall = _moving_snowfall(bench_scene(standin_mesh(3000)), params)
            for _ in range(STEPS):
                fall.step(r, 1.0)
            snow = [(v.snow.copy(), v.offset.copy()) for v in r.engine.cache.peek("vertex_snow")]
    return fall, snow, done


@pytest.mark.parametrize("params", [SnowParams(), SnowParams(map_size=512, support="paper", rim="fixed")],
                         ids=["truth defaults", "no support probe"])
@pytest.mark.gl
def test_the_partial_pass_leaves_what_the_whole_pass_leaves(monkeypatch, params):
    part, part_snow, done = run(monkeypatch, True, params)
    whole, whole_snow, _ = run(monkeypatch, False, params)
    partial = [s for s in done if s is not None]
    assert len(partial) >= STEPS - 2  # the first steps draw whole maps; then only the change
    counts = [len(x) for x in partial[-1] if x is not None]
    sizes = [len(m.positions) for m, x in zip(part.scene.meshes, partial[-1]) if x is not None]
    assert sum(counts) < sum(sizes)  # some still vertices were left as they were
    for a, b in zip(part.exposure_time(), whole.exposure_time()):
        np.testing.assert_array_equal(a, b)
    for a, b in zip(part.limit, whole.limit):
        assert (a is None and b is None) or np.array_equal(a, b)
    for (s, o), (t, p) in zip(part_snow, whole_snow):
        np.testing.assert_array_equal(s, t)
        np.testing.assert_array_equal(o, p)


def test_reached_is_the_rectangle_grown_by_the_reach():
    texels = np.array([[10.0, 10.0], [4.5, 10.0], [3.9, 10.0], [10.0, 25.9], [10.0, 26.0]])
    assert reached(texels, (8, 8, 20, 20), 4).tolist() == [0, 1]
    assert reached(texels, (8, 8, 20, 22), 4).tolist() == [0, 1, 3]
    assert reached(texels, (8, 8, 8, 20), 4).tolist() == []
