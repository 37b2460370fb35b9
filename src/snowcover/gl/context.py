"""The one place a GL context is created.

Headless rendering goes through EGL (Mesa's llvmpipe on a machine without a GPU, the
vendor driver on one with). A window hands in its own context instead.
"""

from __future__ import annotations

import functools

import moderngl

from ..errors import GLError

#: Lowest OpenGL version the shaders need (textureGather and layout qualifiers: 4.0
#: features are guarded; 3.3 core is the floor).
REQUIRED_GL = 330

NO_GL_HINT = (
    "install an OpenGL driver with EGL (Debian/Ubuntu: apt-get install libegl1 "
    "libgl1-mesa-dri; it gives Mesa's llvmpipe on machines without a GPU)"
)


def create_context(require: int = REQUIRED_GL) -> moderngl.Context:
    """A standalone, headless OpenGL core context through EGL.

    Raises GLError with what to install when none can be had.
    """
    try:
        ctx = moderngl.create_context(standalone=True, backend="egl", require=require)
    except Exception as e:  # glcontext raises plain Exceptions with the loader's message
        raise GLError(f"no OpenGL {require // 100}.{require % 100 // 10} context through EGL "
                      f"({str(e).strip() or type(e).__name__}): {NO_GL_HINT}") from e
    return ctx


def describe(ctx: moderngl.Context) -> dict:
    """Renderer and version strings, for reports and window titles."""
    return {"renderer": ctx.info.get("GL_RENDERER", "?"),
            "vendor": ctx.info.get("GL_VENDOR", "?"),
            "gl_version": ctx.info.get("GL_VERSION", "?")}


def max_image_side(ctx: moderngl.Context) -> int:
    """The largest image side ``ctx`` draws: its texture, renderbuffer and viewport limits,
    and snow.derive.MAX_IMAGE_SIDE."""
    from ..snow.derive import MAX_IMAGE_SIDE

    info = ctx.info
    dims = info.get("GL_MAX_VIEWPORT_DIMS", (MAX_IMAGE_SIDE, MAX_IMAGE_SIDE))
    return int(min(MAX_IMAGE_SIDE, info.get("GL_MAX_TEXTURE_SIZE", MAX_IMAGE_SIDE),
                   info.get("GL_MAX_RENDERBUFFER_SIZE", MAX_IMAGE_SIDE), *dims))


#: eglGetCurrentSurface's readdraw argument.
EGL_DRAW, EGL_READ = 0x3059, 0x305A


@functools.lru_cache(maxsize=1)
def _egl():
    """libEGL through ctypes (the library glcontext draws with), or None."""
    import ctypes

    try:
        egl = ctypes.CDLL("libEGL.so.1")
    except OSError:
        return None
    for name in ("eglGetCurrentDisplay", "eglGetCurrentContext", "eglGetCurrentSurface"):
        getattr(egl, name).restype = ctypes.c_void_p
    egl.eglGetCurrentSurface.argtypes = [ctypes.c_int]
    egl.eglMakeCurrent.argtypes = [ctypes.c_void_p] * 4
    egl.eglMakeCurrent.restype = ctypes.c_uint
    return egl


def egl_current():
    """(display, draw, read, context) of the EGL context current in this thread, or None
    when none is (or EGL cannot be loaded)."""
    egl = _egl()
    if egl is None or not egl.eglGetCurrentContext():
        return None
    return (egl.eglGetCurrentDisplay(), egl.eglGetCurrentSurface(EGL_DRAW),
            egl.eglGetCurrentSurface(EGL_READ), egl.eglGetCurrentContext())


def egl_make_current(state) -> None:
    """Make ``state`` (from egl_current) current again in this thread; None: make no EGL
    context current."""
    egl = _egl()
    if egl is None:
        return
    if state is None:
        display = egl.eglGetCurrentDisplay()
        if display:
            egl.eglMakeCurrent(display, None, None, None)
        return
    egl.eglMakeCurrent(*state)


def release_headless_current() -> None:
    """Make no EGL context current in this thread.

    A window toolkit creating a GLX context finds nothing while an EGL context is current
    (libglvnd keeps one API current per thread); headless renderers make theirs current
    again on their next call, so releasing it here costs nothing.
    """
    import ctypes

    try:
        egl = ctypes.CDLL("libEGL.so.1")
    except OSError:
        return
    egl.eglGetCurrentDisplay.restype = ctypes.c_void_p
    egl.eglGetCurrentContext.restype = ctypes.c_void_p
    egl.eglMakeCurrent.argtypes = [ctypes.c_void_p] * 4
    display = egl.eglGetCurrentDisplay()
    if display and egl.eglGetCurrentContext():
        egl.eglMakeCurrent(display, None, None, None)


class Released:
    """Stands in for the GL parts of a released renderer: any use is one GLError."""

    def __getattr__(self, name):
        raise GLError("this Renderer or Engine was released (release() or close()); make a new one")

    def __bool__(self) -> bool:
        return False


RELEASED = Released()


def release_with_context(state: dict, names: tuple, collected: bool = False) -> None:
    """Free the GL objects ``state[name]`` (each with ``release()``) of an object, given its
    attribute dict, and the context it made.

    ``state`` holds ``ctx``, ``_owns_ctx`` (whether the object made it) and ``_egl_context``
    (its EGL handle, None for a window's GLX context). Run once, by a ``release()`` or when
    a dropped object is collected (``collected``: at any moment, maybe in the middle of
    another renderer's work): the EGL context current before is current again afterwards
    (unless it was this one), and the objects are deleted only when this context did become
    current, so no other context loses objects of the same names. A context handed in (a
    window's) is never released, and never made current by the collector (its window may be
    gone by then: its objects are freed here only if it is current anyway, else with it).
    """
    ctx = state.get("ctx")
    if ctx is None:
        return
    state["ctx"] = None  # from here on the object is released, whatever happens below
    owned = state.get("_owns_ctx", False)
    mine = state.get("_egl_context")
    before = egl_current()
    try:
        usable = False
        if collected and not owned and (mine is None or before is None or before[3] != mine):
            pass  # the host's context, not current: leave it alone
        elif not isinstance(ctx.mglo, moderngl.InvalidObject):  # a window may have gone first
            ctx.__enter__()
            now = egl_current()
            # did this context become current? (its handle, for an EGL one; no EGL context
            # at all, for a window's GLX one)
            usable = (now is not None and now[3] == mine) if mine is not None else now is None
        if usable:
            for name in names:
                if state.get(name) is not None:
                    state[name].release()
    finally:
        for name in names:  # keep no GPU wrappers or data alive; a use is one clear error
            state[name] = RELEASED
        if before is not None and before[3] != mine:
            egl_make_current(before)  # another renderer's context: current again
        elif owned:
            egl_make_current(None)  # this one: not current, so destroying it frees it now
        if owned:
            ctx.release()
