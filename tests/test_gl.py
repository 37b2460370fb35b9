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


def test_every_shipped_program_compiles(renderer):
    from snowcover import SnowParams
    from snowcover.passes.surface import defines

    cache = gl_programs.ProgramCache(renderer.ctx)
    for snow in (0, 1):
        for displace, layer in ((0, 0), (1, 0), (2, 2), (0, 1)):
            for p in (SnowParams(), SnowParams(cube_map_normalize=True, packed_ring=True, slope_bias="normal")):
                for aovs, control in ((True, True), (False, False)):
                    for mesh in itertools.product((0, 1), repeat=3):
                        per_mesh = dict(zip(("HAS_TEXTURE", "ALPHA_CUTOUT", "VERTEX_COLORS"), mesh))
                        d = defines(p, aovs, snow, displace, layer, control)
                        cache.get("surface.glsl", **d, **per_mesh)
                        if snow and layer == 0 and displace < 2:  # deferred shading's two passes
                            cache.get("gbuffer.glsl", **d, **per_mesh)
                            cache.get("resolve.glsl", **{k: v for k, v in d.items()
                                                         if k not in ("SNOW", "DISPLACE", "LAYER")})
    cache.get("sky.glsl", ALPHA_CUTOUT=0)
    cache.get("sky.glsl", ALPHA_CUTOUT=1)
    cache.get("ring_pack.glsl", RING_SAMPLES=5)
    cache.get("vertex_snow.glsl", varyings=("out_snow",), RING_SAMPLES=8, NOISE_OCTAVES=3, PACKED_RING=1)
    assert len(cache) == cache.max_programs and cache.evicted > 0  # bounded while it compiled them all
    cache.release()  # the session renderer's context keeps no programs of this cache
