"""The kit every pass is handed: a context, its programs, the textures all passes share.

Passes are functions of (kit, explicit inputs); none is handed a renderer or an engine.
The engine (engine.py) makes one kit for its context and releases it with it.
"""

from __future__ import annotations

import functools
import time

import moderngl

from ..errors import GLError
from .programs import ProgramCache

#: The stand-in texture of meshes without one and of "no control map": one white texel, RGBA8.
WHITE_TEXEL = bytes([255, 255, 255, 255])


def current(method):
    """Make the kit's context current before ``method`` of an object with a ``kit``: several
    contexts (renderers, a window) may live in one process, and GL calls go to whichever is
    current. It stays current afterwards, so GL objects a caller holds keep working."""

    @functools.wraps(method)
    def wrapper(self, *args, **kwargs):
        self.kit.make_current()
        return method(self, *args, **kwargs)

    return wrapper


class PassClock:
    """Per-pass milliseconds, for a benchmark: while ``on``, each ``mark(name)`` finishes the
    GPU's work and books the milliseconds since the last mark as ``ms[name]`` (slower:
    the passes no longer overlap); ``start()`` begins a draw's record."""

    def __init__(self, ctx: moderngl.Context):
        self.ctx, self.on, self.ms, self._last = ctx, False, {}, 0.0

    def start(self) -> None:
        self.ms = {}
        self.mark(None)

    def mark(self, name: str | None) -> None:
        if not self.on:
            return
        self.ctx.finish()
        now = time.perf_counter()
        if name is not None:
            self.ms[name] = (now - self._last) * 1000.0
        self._last = now


class Kit:
    """ctx: the moderngl context; programs: its ProgramCache; white: a 1x1 white RGBA8
    texture. ``empty_vao(program)``: a vertex array without buffers for ``program`` (a
    full-screen pass), kept until the program is evicted; ``bound()``: a complete 1x1
    framebuffer, for draws that rasterise nothing (transform feedback needs one bound)."""

    def __init__(self, ctx: moderngl.Context):
        self.ctx = ctx
        self.released = False
        self.programs = ProgramCache(ctx)
        self.white = ctx.texture((1, 1), 4, WHITE_TEXEL)
        self.empty_vaos: dict = {}
        self._bound = None
        self.programs.on_evict(self._forget)

    @property
    def kit(self) -> "Kit":
        return self

    def _check(self) -> None:
        if self.released:
            raise GLError("this Renderer or Engine was released (release() or close()); make a new one")

    def make_current(self) -> None:
        """Make the context current (GLError once the kit is released)."""
        self._check()
        self.ctx.__enter__()  # eglMakeCurrent; deliberately not undone on return

    def bound(self) -> moderngl.Framebuffer:
        self._check()
        if self._bound is None:
            self._bound = self.ctx.framebuffer(color_attachments=[self.ctx.texture((1, 1), 4)])
        return self._bound

    def empty_vao(self, program) -> moderngl.VertexArray:
        self._check()
        vao = self.empty_vaos.get(program.glo)
        if vao is None:
            vao = self.empty_vaos[program.glo] = self.ctx.vertex_array(program, [])
        return vao

    def _forget(self, program) -> None:
        vao = self.empty_vaos.pop(program.glo, None)
        if vao is not None:
            vao.release()

    def release(self) -> None:
        """Release the empty VAOs, the textures and every program (the context stays)."""
        self.released = True
        for vao in self.empty_vaos.values():
            vao.release()
        self.empty_vaos.clear()
        if self._bound is not None:
            for tex in self._bound.color_attachments:
                tex.release()
            self._bound.release()
            self._bound = None
        self.white.release()
        self.programs.release()
