"""Shader programs from ``shaders/*.glsl``.

One file per program. Its first line is ``#version``; the stages are chosen with
``#if defined VERTEX_SHADER`` / ``FRAGMENT_SHADER``; shared code comes in through
``#include "name.glsl"``; tunables are ``#define NAME default`` inside ``#ifndef NAME``
so callers can override them. Each piece of text is given its own GLSL source-string
number with ``#line``, so a compiler message is rewritten to name the right file and line.
"""

from __future__ import annotations

import re
from functools import lru_cache
from importlib import resources

import moderngl

from ..errors import GLError

SHADER_PACKAGE = "snowcover.gl.shaders"
_INCLUDE = re.compile(r'^\s*#include\s+"([^"]+)"\s*$')
#: Compiler messages: Mesa writes "0:12(5): error", NVIDIA "0(12) : error".
_MESSAGE_LOCATION = re.compile(r"\b(\d+)(?::(\d+)\(\d+\)|\((\d+)\))")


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
    """Programs of one context, cached by (file, defines)."""

    def __init__(self, ctx: moderngl.Context):
        self.ctx = ctx
        self._cache: dict = {}

    def get(self, name: str, varyings: tuple = (), **defines) -> moderngl.Program:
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
            self._cache[key] = prog
        return prog

    def release(self):
        for p in self._cache.values():
            p.release()
        self._cache.clear()
