"""GL problems are clear errors: too old a context, a shader that does not compile."""

import itertools

import pytest

from snowcover.errors import GLError
from snowcover.gl import programs as gl_programs
from snowcover.gl.context import create_context


def test_a_context_too_old_for_the_request_says_so():
    with pytest.raises(GLError) as e:
        create_context(require=990)  # no driver offers OpenGL 9.9
    msg = str(e.value)
    assert "OpenGL 9.9" in msg and "install" in msg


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


def test_too_much_packed_ring_memory_is_refused_before_any_work(renderer):
    from snowcover import SnowParams
    from snowcover.demo import table_scene
    from snowcover.errors import ParamError

    before = renderer.stats["sky"]
    with pytest.raises(ParamError, match="packed_ring"):
        renderer.render(table_scene(), None, SnowParams(map_size=8192, ring_samples=32, packed_ring=True))
    assert renderer.stats["sky"] == before


def test_an_image_the_gl_cannot_hold_is_one_clear_error(renderer, monkeypatch, tmp_path, capsys):
    """Past the driver's limits (or its memory), one GLError naming the size; the renderer
    still works at a size it can hold, and the command line writes nothing."""
    import moderngl

    from snowcover import Renderer, cli, demo_scene
    from snowcover.resolve import MAX_IMAGE_SIDE

    assert 1024 <= renderer.max_image_side <= MAX_IMAGE_SIDE
    monkeypatch.setattr(Renderer, "max_image_side", property(lambda self: 64))
    with pytest.raises(GLError, match="at most 64 pixels a side, not 65x10"):
        renderer.resize((65, 10))
    out = tmp_path / "x.png"
    assert cli.main(["demo", "-o", str(out), "--size", "100x100"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "at most 64 pixels a side" in err[0] and not out.exists()
    monkeypatch.undo()

    real = moderngl.Context.texture

    def refuse_big(ctx, size, *args, **kwargs):
        if size[0] * size[1] > 50_000:
            raise moderngl.Error("the framebuffer is not complete (INCOMPLETE_ATTACHMENT)")
        return real(ctx, size, *args, **kwargs)

    scene = demo_scene()
    monkeypatch.setattr(moderngl.Context, "texture", refuse_big)
    with pytest.raises(GLError, match="cannot make the image at 400x300 pixels .*INCOMPLETE_ATTACHMENT"):
        renderer.resize((400, 300))
    with pytest.raises(GLError, match="its last resize failed"):
        renderer.image(scene)  # one clear error, not a TypeError, until it is resized
    renderer.resize((160, 120))  # a size it can hold still works
    assert renderer.image(scene).shape == (120, 160, 3)
    monkeypatch.setattr(moderngl.Context, "texture", real)

    # the float targets failing keeps the picture alone working at that size, and whatever
    # of them was made is released, not leaked
    made, released = [], []

    def third_float_fails(ctx, size, *args, **kwargs):
        if kwargs.get("dtype") == "f4":
            if len(made) == 2:
                raise moderngl.Error("out of memory")
            tex = real(ctx, size, *args, **kwargs)
            made.append(tex)
            return tex
        return real(ctx, size, *args, **kwargs)

    monkeypatch.setattr(moderngl.Context, "texture", third_float_fails)
    monkeypatch.setattr(moderngl.Texture, "release", lambda self, _r=moderngl.Texture.release: (released.append(self), _r(self)))
    renderer.resize((150, 110))
    with pytest.raises(GLError, match="intermediate arrays .* at 150x110 pixels .*out of memory"):
        renderer.render(scene)
    assert all(t in released for t in made[:2])
    monkeypatch.undo()
    assert renderer.image(scene).shape == (110, 150, 3)
    assert renderer.render(scene).color.shape == (110, 150, 3)


def test_targets_are_made_in_their_renderers_own_context():
    """Two renderers in one process: asking one for its targets must not make them in the
    other's context (the one last current)."""
    from snowcover import Camera, Renderer, SnowParams, demo_scene

    scene = demo_scene()
    a, b = Renderer((64, 48)), Renderer((64, 48))
    try:
        cam = Camera.orbit(scene, aspect=64 / 48)
        params = SnowParams(map_size=256)
        want = a.render(scene, cam, params).mask.sum()
        a.resize((48, 36)), a.resize((64, 48))  # drop the float targets
        a.image(scene, cam, params)
        b.image(scene, cam, params)  # b's context is current now
        assert set(a.targets) == {"color", "snow", "position", "normal"}
        assert a.render(scene, cam, params).mask.sum() == want and a.gl_error() == "GL_NO_ERROR"
    finally:
        a.release()
        b.release()
