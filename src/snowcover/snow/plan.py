"""What one draw does, decided without a GPU: the draw plan.

A draw is asked for with the params, whether to draw snow at all, whether a snowfall's
instant is drawn, whether the intermediates (AOVs) are written, and how deep the snow is
where f_p = 1 (the derived thickness; a snowfall's deepest snow). From those alone follow
the displacement method that runs, the shading, and the forward layers in their order;
``Renderer.draw`` reads the plan as its order of passes, and the surface pass turns each
layer's named fields into its shader switches. The whole choice is ``plan`` below, a
truth table that tests/snow/test_plan.py walks without GL.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import ParamError

#: How a layer's vertices move: not at all, by method 1's per-vertex snow (§4.1.1), or as
#: method 2's snow layer, along the normals by f_inc (§4.1.2).
DISPLACEMENTS = ("none", "method1", "layer")


#: What a forward layer draws: the surfaces and their snow in one pass; method 2's first
#: pass, the surfaces under its snow layer; or that layer, alpha-blended over them.
LAYER_KINDS = ("surface", "under", "layer")


@dataclass(frozen=True)
class Layer:
    """One forward pass over the scene's meshes: kind, one of LAYER_KINDS; displacement,
    one of DISPLACEMENTS; aovs: whether it writes the intermediates."""

    kind: str = "surface"
    displacement: str = "none"
    aovs: bool = False

    @property
    def blended(self) -> bool:
        """Drawn over what is there by its alpha, where its depth is not behind it (``<=``)."""
        return self.kind == "layer"


@dataclass(frozen=True)
class Plan:
    """What a draw does, as named fields.

    method: the displacement method that runs: "method1", "method2" or "off" (the params'
    own where snow with depth is drawn, else "off"); shading: "deferred" (a geometry pass,
    then one resolve a pixel) or "forward" (``layers``, in order); snow: whether the
    paper's snow is drawn at all (False: the plain scene, the clean twin); timeline:
    whether a snowfall's accumulated state is shaded; write_aovs: the intermediates are
    written (else the 8-bit sRGB image alone); displacement: how the geometry pass
    (deferred) or the single forward layer moves the vertices; layers: the forward passes,
    in order (() when deferred).
    """

    method: str
    shading: str
    snow: bool
    timeline: bool
    write_aovs: bool
    displacement: str
    layers: tuple = ()


def check_instant(params, instant: bool) -> None:
    """Refuse, before any work, what a snowfall's instant cannot be drawn with."""
    if instant and params.displacement == "method2":
        raise ParamError("a snowfall draws its depth with method 1 (or displacement off), "
                         "not method 2, whose layer follows f_inc alone")


def plan(params, *, snow: bool = True, instant: bool = False, write_aovs: bool = True,
         thickness: float = 0.0) -> Plan:
    """The Plan of a draw. params: SnowParams (its displacement and shading);
    snow: draw the snow; instant: a snowfall's instant is drawn; write_aovs: write the
    intermediates; thickness: the snow's depth where f_p = 1, world units (a snowfall's
    deepest snow): no depth, no displacement. Raises ParamError for an instant drawn
    with method 2."""
    check_instant(params, instant)
    timeline = instant and snow
    method = params.displacement if snow and thickness > 0.0 else "off"
    displacement = "method1" if method == "method1" else "none"
    if snow and method != "method2" and params.shading == "deferred":
        return Plan(method, "deferred", snow, timeline, write_aovs, displacement)
    if method == "method2":  # §4.1.2: the surfaces first, then the snow layer blended over them
        layers = (Layer("under", "none", write_aovs), Layer("layer", "layer", False))
    else:
        layers = (Layer("surface", displacement, write_aovs),)
    return Plan(method, "forward", snow, timeline, write_aovs, displacement, layers)
