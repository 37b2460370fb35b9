"""A renderer's life: made in a context new enough (its own, beside other renderers'), resized
within what the GL can hold, asked to pick inside its image, released once or twice and saying
so when used after. (Memory over long runs and collection: test_memory.py.)"""

import pytest

from snowcover import Camera, Renderer
from snowcover.demo import table_scene
from snowcover.errors import GLError, ParamError
from snowcover.gl.context import create_context


def test_a_context_too_old_for_the_request_says_so():
    with pytest.raises(GLError) as e:
        create_context(require=990)  # no driver offers OpenGL 9.9
    msg = str(e.value)
    assert "OpenGL 9.9" in msg and "install" in msg


@pytest.mark.gl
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


def test_an_image_the_gl_cannot_hold_is_one_clear_error(renderer, monkeypatch, tmp_path, capsys):
    """Past the driver's limits (or its memory), one GLError naming the size; the renderer
    still works at a size it can hold, and the command line writes nothing."""
    import moderngl

    from snowcover import Renderer, cli, demo_scene
    from snowcover.snow.derive import MAX_IMAGE_SIDE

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


def test_pick_outside_the_image_is_an_error(session_renderer):
    r = session_renderer
    r.resize((64, 48))
    scene = table_scene()
    r.render(scene, Camera.orbit(scene, elevation=80))
    assert r.pick(32, 24) is not None
    for x, y in ((-1, 0), (64, 0), (0, 48), (100, 100)):
        with pytest.raises(ParamError, match="outside the 64x48 image"):
            r.pick(x, y)


@pytest.mark.gl
def test_a_released_renderer_says_so():
    r = Renderer((32, 32))
    r.render(table_scene())
    r.release()
    with pytest.raises(GLError, match="released"):
        r.render(table_scene())
    r.release()  # a second release is harmless
    with Renderer((16, 16)) as r2:
        r2.image(table_scene())
    with pytest.raises(GLError, match="released"):
        r2.image(table_scene())


@pytest.mark.gl
def test_an_engine_dropped_without_release_is_collected_with_its_context():
    """An Engine made alone (as export and lidar make one) goes when its last reference does:
    its finalizer runs and its context is released (nothing in it points back to it)."""
    import gc
    import weakref

    from snowcover import Engine, SnowParams, demo_scene

    engine = Engine()
    engine.vertex_snow(demo_scene(), SnowParams(map_size=256))  # programs, a scene, maps
    gone, finalizer = weakref.ref(engine), engine._finalizer
    del engine
    gc.collect()
    assert gone() is None and not finalizer.alive


@pytest.mark.gl
def test_a_renderer_on_a_shared_engine_is_released_alone_and_says_so():
    from snowcover import Engine, Renderer, demo_scene

    with Engine() as engine:
        a = Renderer((32, 24), engine=engine)
        b = Renderer((32, 24), engine=engine)
        a.release()
        with pytest.raises(GLError, match="released"):
            a.image(demo_scene())
        with pytest.raises(GLError, match="released"):
            a.gl_error()
        assert b.image(demo_scene()).shape == (24, 32, 3)  # the engine and the other renderer live on
        b.release()
    with pytest.raises(GLError, match="released"):
        engine.stats


@pytest.mark.gl
def test_a_resize_the_gl_cannot_hold_keeps_the_renderer_as_it_was(renderer, monkeypatch):
    from snowcover import Renderer

    size = renderer.size
    monkeypatch.setattr(Renderer, "max_image_side", property(lambda self: 16))
    with pytest.raises(GLError, match="at most 16 pixels a side"):
        renderer.resize((32, 32))
    assert renderer.size == size
