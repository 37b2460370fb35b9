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
