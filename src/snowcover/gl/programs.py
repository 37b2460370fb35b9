"""Shader programs from ``shaders/*.glsl``.

One file per program. Its first line is ``#version``; the stages are chosen with
``#if defined VERTEX_SHADER`` / ``FRAGMENT_SHADER``; shared code comes in through
``#include "name.glsl"``; tunables are ``#define NAME default`` inside ``#ifndef NAME``
so callers can override them. Each piece of text is given its own GLSL source-string
number with ``#line``, so a compiler message is rewritten to name the right file and line.
"""

from __future__ import annotations

import re
from collections import OrderedDict
from functools import lru_cache
from importlib import resources

import moderngl

from ..errors import GLError

SHADER_PACKAGE = "snowcover.gl.shaders"
_INCLUDE = re.compile(r'^\s*#include\s+"([^"]+)"\s*$')
#: Compiler messages: Mesa writes "0:12(5): error", NVIDIA "0(12) : error".
_MESSAGE_LOCATION = re.compile(r"\b(\d+)(?::(\d+)\(\d+\)|\((\d+)\))")
#: Most programs a ProgramCache keeps, programs: the least recently used one beyond this is
#: released. One draw needs at most about 21 (sky 2, ring pack 1, vertex snow 1, 8 per-mesh
#: variants of each of method 2's two layers, resolve 1), usually under 8; on llvmpipe a
#: program takes 1 to 1.6 MB of process memory, so the cache stays under about 200 MB. A
#: working set beyond it compiles again (a few ms through Mesa's shader cache).
MAX_PROGRAMS = 128


@lru_cache(maxsize=None)
def _read(name: str) -> str:
    try:
        return resources.files(SHADER_PACKAGE).joinpath(name).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise GLError(f"shader file {name} is missing from the snowcover package") from None


def _expand(name: str, files: list[str], depth: int = 0) -> list[str]:
    """The lines of ``name`` with includes inlined and ``#line`` markers around them."""
    if depth > 8:
        raise GLError(f"shader include nesting too deep at {name}")
    files.append(name)
    index = len(files) - 1
    out = []
    for lineno, line in enumerate(_read(name).splitlines(), start=1):
        if line.startswith("#version"):
            out.append("")  # the version line is emitted first by compose()
            continue
        m = _INCLUDE.match(line)
        if m:
            out.append(f"#line 1 {len(files)}")
            out.extend(_expand(m.group(1), files, depth + 1))
            out.append(f"#line {lineno + 1} {index}")
        else:
            out.append(line)
    return out


def compose(name: str, stage: str, defines: dict) -> tuple[str, list[str]]:
    """Full source of one stage of program ``name``; also the list of files by index."""
    first = _read(name).splitlines()[0]
    if not first.startswith("#version"):
        raise GLError(f"shader {name} must start with a #version line")
    files: list[str] = []
    body = _expand(name, files)
    head = [first, f"#define {stage}"]
    head += [f"#define {k} {int(v) if isinstance(v, bool) else v}" for k, v in sorted(defines.items())]
    head.append("#line 2 0")
    return "\n".join(head + body[1:]) + "\n", files


def _rewrite_log(log: str, files: list[str]) -> str:
    def sub(m):
        idx = int(m.group(1))
        line = m.group(2) or m.group(3)
        return f"{files[idx]}:{line}" if idx < len(files) else m.group(0)

    return _MESSAGE_LOCATION.sub(sub, log)


class ProgramCache:
    """Programs of one context, cached by (file, defines): the ``max_programs`` most
    recently used (MAX_PROGRAMS), the least recently used released beyond that. Pinned
    programs (``get(..., pin=True)``, for a caller that keeps one) are never released
    before ``release()``. ``on_evict(fn)``: ``fn(program)`` is called before an evicted
    program is released, so VAOs made for it can be released with it."""

    def __init__(self, ctx: moderngl.Context, max_programs: int = MAX_PROGRAMS):
        if max_programs < 1:
            raise ValueError(f"max_programs must be at least 1, not {max_programs}")
        self.ctx = ctx
        self.max_programs = int(max_programs)
        self._cache: OrderedDict = OrderedDict()
        self._pinned: set = set()
        self._evict_listeners: list = []
        #: How many programs were compiled and how many released to stay within the bound.
        self.compiled = 0
        self.evicted = 0

    def __len__(self) -> int:
        return len(self._cache)

    def on_evict(self, fn) -> None:
        self._evict_listeners.append(fn)

    def get(self, name: str, varyings: tuple = (), *, pin: bool = False, **defines) -> moderngl.Program:
        """The program of file ``name``; with ``varyings``, a vertex-only program whose
        outputs of those names are captured by transform feedback."""
        key = (name, tuple(varyings), tuple(sorted(defines.items())))
        prog = self._cache.get(key)
        if prog is None:
            vs, files = compose(name, "VERTEX_SHADER", defines)
            fs = None if varyings else compose(name, "FRAGMENT_SHADER", defines)[0]
            try:
                prog = self.ctx.program(vertex_shader=vs, fragment_shader=fs, varyings=tuple(varyings))
            except moderngl.Error as e:
                raise GLError(f"shader {name} failed to compile:\n{_rewrite_log(str(e), files)}") from None
            self.compiled += 1
            self._cache[key] = prog
            self._evict(keep=key)
        else:
            self._cache.move_to_end(key)
        if pin:
            self._pinned.add(key)
        return prog

    def _evict(self, keep):
        """Release least recently used unpinned programs (never ``keep``, the one just
        made) until at most ``max_programs`` remain."""
        excess = len(self._cache) - self.max_programs
        if excess <= 0:
            return
        for key in [k for k in self._cache if k not in self._pinned and k != keep][:excess]:
            prog = self._cache.pop(key)
            for fn in self._evict_listeners:
                fn(prog)
            prog.release()
            self.evicted += 1

    def release(self):
        for p in self._cache.values():
            p.release()
        self._cache.clear()
        self._pinned.clear()
