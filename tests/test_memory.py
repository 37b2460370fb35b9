"""Long runs stay flat: the process's memory does not grow with the number of frames, the
parameters drawn or the renderers made and dropped (issue 13, item 8).

Each test uses its own renderers (not the session one) and the built-in demo scene, at
small sizes so the whole file takes about 20 s on llvmpipe. Memory is the resident set
(VmRSS of /proc/self/status), measured after a warm-up that reaches the steady state:
every cache filled to its bound once, the driver's one-time set-up done.
"""

import gc

import moderngl
import numpy as np
import pytest

from snowcover import Renderer, SnowParams, demo_scene
from snowcover.gl.context import egl_current
from snowcover.gl.programs import MAX_PROGRAMS

pytestmark = pytest.mark.gl  # every test here draws

#: Most the resident set may grow over the measured frames of the long run, MB. Measured
#: on llvmpipe: +2 to +9 MB once warm (programs of other sizes replacing the evicted
#: ones, heap noise). The code before the fix grew by 100 to 160 MB over the same frames
#: (1 to 1.6 MB for each of the 72 programs compiled for the fresh shader defines, never
#: released), and at 320x240 by up to 1 MB a frame with seeds alone (230 MB to 1.2 GB
#: in 1,200 frames: glibc's heap keeping freed frames, see snowcover/gl/heap.py).
RUN_GROWTH_LIMIT_MB = 30
#: Most the resident set may grow over twelve renderers made, drawn with and dropped
#: without release(), MB. Measured: under 1 MB. Before the fix each kept its EGL context
#: and everything in it, about 17 MB at this size (+200 MB for twelve; 25 to 35 MB each
#: at 320x240).
RENDERERS_GROWTH_LIMIT_MB = 30
#: Renderers made and dropped in that test.
RENDERERS = 12

SIZES = ((64, 48), (48, 64), (80, 40))
#: Parameter sets that recur, each with its own shader defines.
VARIANTS = ({}, {"packed_ring": True}, {"cube_map_normalize": True}, {"shading": "forward"},
            {"displacement": "method2"}, {"displacement": "off"})
#: Frames of the warm-up and of the measured run; fresh shader defines (ring samples and
#: octaves never drawn before) every FRESH_EVERY frames.
WARM_FRAMES, RUN_FRAMES, FRESH_EVERY = 150, 240, 10


def rss_mb() -> float:
    gc.collect()
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    pytest.skip("needs /proc/self/status (Linux) to read the resident set")


@pytest.fixture(scope="module")
def scene():
    return demo_scene()


def _fresh_defines(k: int) -> dict:
    """The k-th (ring samples, octaves) pair, each a program set not drawn before."""
    # ring samples in a scattered order, so the warm-up and the run draw programs of
    # every size alike (more samples, more shader code)
    # every eighth on the adaptive snow surface, made again for its new ring (about 0.7 s
    # on the demo, and as much for the next frame's own), so surfaces are made and evicted;
    # the others on the mesh as given
    return {"ring_samples": 1 + (7 * k) % 32, "noise_octaves": 1 + (k // 32) % 8,
            "surface": "adaptive" if k % 8 == 0 else "given"}


def _run(renderer, scene, first: int, frames: int, fresh_first: int) -> int:
    """Draw ``frames`` frames numbered from ``first``: seeds recurring (0..6) and fresh,
    every variant, a resize every 20 frames, control maps recurring and new, render() and
    image() in turn. Returns the next unused fresh-defines index."""
    recurring_control = np.linspace(0.0, 1.0, 32 * 32, dtype=np.float32).reshape(32, 32)
    fresh = fresh_first
    for i in range(first, first + frames):
        if i % 20 == 0:
            renderer.resize(SIZES[(i // 20) % len(SIZES)])
        seed = i % 7 if i % 2 else 100_000 + i
        changes = dict(VARIANTS[i % len(VARIANTS)])
        if i % FRESH_EVERY == FRESH_EVERY - 1:
            changes = _fresh_defines(fresh)
            fresh += 1
        params = SnowParams(seed=seed, **changes)
        if i % 4 == 0:
            control = np.full((16, 24), (i % 9) / 8.0, np.float32)  # a new map each time
        else:
            control = recurring_control if i % 4 == 1 else None
        if i % 2:
            frame = renderer.render(scene, None, params, control)
            assert frame.mask.any()
        else:
            assert renderer.image(scene, None, params, control).any()
    return fresh


def _check_caches_bounded(renderer):
    programs = renderer.programs
    assert len(programs) <= MAX_PROGRAMS
    live = {p.glo for p in programs._cache.values()}
    # every cached VAO belongs to a live program: none left behind for evicted ones
    assert {key[0] for key in renderer.engine.cache.peek("scene")._vaos} <= live
    assert set(renderer.kit.empty_vaos) <= live


def test_a_long_run_stays_flat(scene):
    """Frames with recurring and fresh seeds, every variant of the shader defines, sizes
    and control maps: once warm, the resident set stays within RUN_GROWTH_LIMIT_MB."""
    with Renderer(SIZES[0]) as r:
        fresh = _run(r, scene, 0, WARM_FRAMES, 0)
        # the warm-up fills the program cache to its bound, then runs one whole round of the
        # measured pattern (programs of every size replacing evicted ones once: the first
        # such round grew by about 32 MB, the next ones by 2 to 5): growth after it is a leak
        while len(r.programs) < MAX_PROGRAMS:
            r.image(scene, None, SnowParams(**_fresh_defines(fresh)))
            fresh += 1
        fresh = _run(r, scene, WARM_FRAMES, RUN_FRAMES, fresh)
        before = rss_mb()
        evicted = r.programs.evicted
        _run(r, scene, WARM_FRAMES + RUN_FRAMES, RUN_FRAMES, fresh)
        growth = rss_mb() - before
        assert r.programs.evicted > evicted  # the run did need programs beyond the bound
        _check_caches_bounded(r)
        assert r.gl_error() == "GL_NO_ERROR"
    assert growth < RUN_GROWTH_LIMIT_MB, (
        f"{RUN_FRAMES} frames grew the resident set by {growth:.0f} MB "
        f"(limit {RUN_GROWTH_LIMIT_MB} MB)")


def test_renderers_dropped_without_release_give_their_memory_back(scene):
    def draw_and_drop(i):
        r = Renderer((64, 48))
        assert r.render(scene, None, SnowParams(seed=i)).mask.any()
        return r._finalizer  # the renderer itself goes out of scope here

    draw_and_drop(0)  # the driver's one-time set-up
    before = rss_mb()
    finalizers = [draw_and_drop(i) for i in range(1, RENDERERS + 1)]
    growth = rss_mb() - before
    assert not any(f.alive for f in finalizers)  # each was released when it was collected
    assert growth < RENDERERS_GROWTH_LIMIT_MB, (
        f"{RENDERERS} renderers made and dropped grew the resident set by {growth:.0f} MB "
        f"(limit {RENDERERS_GROWTH_LIMIT_MB} MB)")


def test_release_twice_and_collection_after_release_are_harmless(scene):
    r = Renderer((32, 24))
    r.image(scene, None, SnowParams(map_size=256))
    finalizer = r._finalizer
    r.release()
    assert not finalizer.alive and r.ctx is None
    r.release()
    r.close()
    del r
    gc.collect()


def test_a_handed_in_context_is_never_released(scene):
    from snowcover.gl.context import create_context

    ctx = create_context()
    try:
        params = SnowParams(map_size=256)
        r = Renderer((32, 24), ctx=ctx)
        want = r.image(scene, None, params)
        r.release()
        r = Renderer((32, 24), ctx=ctx)
        r.image(scene, None, params)
        white = r.kit.white
        del r  # dropped while its context is current: its GL objects go, the context stays
        gc.collect()
        assert isinstance(white.mglo, moderngl.InvalidObject)
        ctx.__enter__()
        assert ctx.texture((2, 2), 4).glo > 0 and ctx.error == "GL_NO_ERROR"
        # dropped while another context is current: the collector does not switch to the
        # host's context (its window may be gone); the objects go with that context
        r = Renderer((32, 24), ctx=ctx)
        white = r.kit.white
        with Renderer((8, 8)) as other:
            other.gl_error()  # other's context is current
            del r
            gc.collect()
            assert egl_current()[3] == other._egl_context
        assert not isinstance(white.mglo, moderngl.InvalidObject)
        with Renderer((32, 24), ctx=ctx) as again:
            np.testing.assert_array_equal(again.image(scene, None, params), want)
    finally:
        ctx.release()


def test_collecting_a_renderer_leaves_the_others_alone(scene):
    """A renderer collected while another's context is current (as when the garbage
    collector runs in the middle of the other's work) gives that context back current and
    deletes nothing of it."""
    params = SnowParams(map_size=256)
    a = Renderer((32, 24))
    try:
        want = a.image(scene, None, params)
        b = Renderer((32, 24))
        b.image(scene, None, params)
        a.image(scene, None, params)  # a's context is current
        del b
        gc.collect()
        assert egl_current()[3] == a._egl_context
        np.testing.assert_array_equal(a.image(scene, None, params), want)
        frame = a.render(scene, None, params)
        assert frame.mask.any() and a.gl_error() == "GL_NO_ERROR"
    finally:
        a.release()


def test_evicted_programs_take_their_vertex_arrays_with_them(scene):
    """With a small bound every frame evicts: the programs made again draw the same
    pictures, and no VAO of an evicted program is left (or reused by a later program
    given the same GL name)."""
    variants = [SnowParams(map_size=256, **v) for v in VARIANTS]
    with Renderer((32, 24)) as r:
        want = [r.image(scene, None, p) for p in variants]
        r.programs.max_programs = 8  # above what one frame uses, below all six
        pinned = r.programs.get("display.glsl", pin=True)
        for _ in range(2):
            for p, w in zip(variants, want):
                np.testing.assert_array_equal(r.image(scene, None, p), w)
                _check_caches_bounded(r)
                assert len(r.programs) <= 8
        assert r.programs.evicted > 0
        assert r.programs.get("display.glsl") is pinned  # a pinned program is never evicted
        assert r.gl_error() == "GL_NO_ERROR"


def test_the_mmap_threshold_is_pinned_once_unless_the_user_chose():
    import os
    import platform

    from snowcover.gl import heap

    Renderer((8, 8)).release()
    assert heap._state["done"]  # the first renderer did it; later calls change nothing
    chose = (any(v in os.environ for v in heap.GLIBC_MALLOC_ENV) or os.environ.get(heap.OPT_OUT_ENV) == "system"
             or "malloc" in os.environ.get("GLIBC_TUNABLES", ""))
    if platform.libc_ver()[0] == "glibc" and not chose:
        assert heap.fix_mmap_threshold()
