"""Shaders: every program shipped compiles, and one that does not names its file and line.
(A context too old, an image too large: test_lifecycle.py.)"""

import itertools

import pytest

from snowcover.errors import GLError
from snowcover.gl import programs as gl_programs


BROKEN = """#version 330 core
// a program with a mistake on line 7 of this file
#include "helper.glsl"
#if defined VERTEX_SHADER
void main() { gl_Position = vec4(helper(), 1.0); }
#elif defined FRAGMENT_SHADER
out vec4 c; void main() { c = vec4(undefined_name, 1.0); }
#endif
"""


HELPER = """// helper with a mistake on line 3 when BREAK_HELPER is set
#if BREAK_HELPER
vec3 helper() { return not_declared; }
#else
vec3 helper() { return vec3(0.0); }
#endif
"""


@pytest.fixture
def fake_shaders(monkeypatch):
    real = gl_programs._read

    def read(name):
        return {"broken.glsl": BROKEN, "helper.glsl": HELPER}.get(name) or real(name)

    monkeypatch.setattr(gl_programs, "_read", read)


def test_compile_error_names_the_file_and_line(renderer, fake_shaders):
    cache = gl_programs.ProgramCache(renderer.ctx)
    with pytest.raises(GLError) as e:
        cache.get("broken.glsl", BREAK_HELPER=0)
    assert "broken.glsl:7" in str(e.value)
    with pytest.raises(GLError) as e:
        cache.get("broken.glsl", BREAK_HELPER=1)
    assert "helper.glsl:3" in str(e.value)


def test_every_program_a_draw_plan_asks_for_compiles(renderer):
    """Every plan (snow.plan) of every displacement, shading, snow, instant, AOV and control
    choice, for each mesh variant: its forward layers, or deferred's geometry and resolve."""
    from types import SimpleNamespace

    from snowcover import SnowParams
    from snowcover.demo import table_scene
    from snowcover.passes import surface
    from snowcover.snow.derive import derive
    from snowcover.snow.plan import Layer, plan

    cache = gl_programs.ProgramCache(renderer.ctx)
    scene = table_scene()
    for p in (SnowParams(), SnowParams(cube_map_normalize=True, packed_ring=True, rim="fixed", slope_bias="normal")):
        for displacement, shading in itertools.product(("method1", "method2", "off"), ("deferred", "forward")):
            q = p.replace(displacement=displacement, shading=shading)
            for snow, instant, aovs, control in itertools.product((False, True), repeat=4):
                if instant and displacement == "method2":
                    continue  # refused (tests/snow/test_plan.py)
                drawn = plan(q, snow=snow, instant=instant, write_aovs=aovs, thickness=0.1)
                inputs = SimpleNamespace(derived=derive(scene, q), has_control=control)
                for mesh in itertools.product((0, 1), repeat=3):
                    per_mesh = dict(zip(("HAS_TEXTURE", "ALPHA_CUTOUT", "VERTEX_COLORS"), mesh))
                    if drawn.shading == "deferred":
                        geometry = Layer("surface", drawn.displacement, aovs)
                        cache.get("gbuffer.glsl", **surface.layer_switches(q, inputs, drawn, geometry), **per_mesh)
                        cache.get("resolve.glsl", **surface.pixel_switches(q, inputs, drawn))
                    for layer in drawn.layers:
                        cache.get("surface.glsl", **surface.layer_switches(q, inputs, drawn, layer), **per_mesh)
            cache.get("vertex_snow.glsl", varyings=("out_snow",), **surface.snow_switches(q, inputs))
            cache.get("bake.glsl", HAS_TEXTURE=1, **surface.shading_switches(q, inputs))
    cache.get("sky.glsl", ALPHA_CUTOUT=0)
    cache.get("sky.glsl", ALPHA_CUTOUT=1)
    cache.get("ring_pack.glsl", RING_SAMPLES=5)
    assert len(cache) == cache.max_programs and cache.evicted > 0  # bounded while it compiled them all
    cache.release()  # the session renderer's context keeps no programs of this cache
