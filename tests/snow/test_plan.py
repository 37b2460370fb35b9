"""The draw plan (snow/plan.py): which method, shading and layers a draw runs, as a truth
table over everything a draw is asked with, without GL."""

from __future__ import annotations

import itertools

import pytest

from snowcover import SnowParams
from snowcover.errors import ParamError
from snowcover.snow.plan import DISPLACEMENTS, LAYER_KINDS, Layer, plan

#: (displacement asked, snow drawn, snow with depth, shading asked) -> (method that runs,
#: shading, the forward layers as (kind, displacement)); the rows the issue's table names.
TABLE = {
    ("method1", True, True, "deferred"): ("method1", "deferred", ()),
    ("method1", True, True, "forward"): ("method1", "forward", (("surface", "method1"),)),
    ("method1", True, False, "deferred"): ("off", "deferred", ()),
    ("method1", True, False, "forward"): ("off", "forward", (("surface", "none"),)),
    # §4.1.2: method 2 is forward whatever the shading asked: the surfaces, then its layer
    ("method2", True, True, "deferred"): ("method2", "forward", (("under", "none"), ("layer", "layer"))),
    ("method2", True, True, "forward"): ("method2", "forward", (("under", "none"), ("layer", "layer"))),
    ("method2", True, False, "deferred"): ("off", "deferred", ()),
    ("method2", True, False, "forward"): ("off", "forward", (("surface", "none"),)),
    ("off", True, True, "deferred"): ("off", "deferred", ()),
    ("off", True, True, "forward"): ("off", "forward", (("surface", "none"),)),
    ("off", True, False, "deferred"): ("off", "deferred", ()),
    ("off", True, False, "forward"): ("off", "forward", (("surface", "none"),)),
}
# without snow (the clean twin): the plain scene, one forward layer, nothing displaced
for displacement, depth, shading in itertools.product(("method1", "method2", "off"), (True, False),
                                                      ("deferred", "forward")):
    TABLE[(displacement, False, depth, shading)] = ("off", "forward", (("surface", "none"),))


@pytest.mark.parametrize("row", sorted(TABLE), ids=lambda r: "-".join(map(str, r)))
@pytest.mark.parametrize("write_aovs", [True, False], ids=["aovs", "image"])
@pytest.mark.parametrize("instant", [False, True], ids=["still", "instant"])
def test_the_plan_is_the_table(row, write_aovs, instant):
    displacement, snow, depth, shading = row
    params = SnowParams(displacement=displacement, shading=shading)
    if instant and displacement == "method2":
        with pytest.raises(ParamError, match="a snowfall draws its depth with method 1"):
            plan(params, snow=snow, instant=True, write_aovs=write_aovs, thickness=0.1 if depth else 0.0)
        return
    p = plan(params, snow=snow, instant=instant, write_aovs=write_aovs, thickness=0.1 if depth else 0.0)
    method, shade, layers = TABLE[row]
    assert (p.method, p.shading) == (method, shade)
    assert [(layer.kind, layer.displacement) for layer in p.layers] == list(layers)
    assert p.snow == snow and p.write_aovs == write_aovs
    assert p.timeline == (instant and snow)  # a snowfall's state is shaded only where snow is drawn
    # the geometry pass (deferred) or the one forward layer moves vertices by method 1 alone
    assert p.displacement == ("method1" if method == "method1" else "none")
    # the intermediates: written by the first layer; method 2's snow layer blends colour only
    assert [layer.aovs for layer in p.layers] == [write_aovs and k == 0 for k in range(len(layers))]
    assert [layer.blended for layer in p.layers] == [kind == "layer" for kind, _ in layers]


def test_a_negative_depth_is_no_depth():
    """A snowfall whose deepest snow is nothing (all melted) draws no displacement."""
    p = plan(SnowParams(), instant=True, thickness=-0.0)
    assert p.method == "off" and p.displacement == "none"


def test_layers_and_plans_name_only_known_kinds():
    for row in TABLE:
        displacement, snow, depth, shading = row
        p = plan(SnowParams(displacement=displacement, shading=shading), snow=snow, thickness=float(depth))
        assert all(layer.kind in LAYER_KINDS and layer.displacement in DISPLACEMENTS for layer in p.layers)
    assert Layer().kind == "surface" and not Layer().blended
