"""Every uniform set from Python is declared in a shader, and every declared one is set
(issue 33 item 8): moderngl leaves a program's missing uniform alone, and the passes skip
a name the program lacks (an unused uniform is optimised out), so a misspelt name would
draw with a default without a word. No GL: the sources are read as text."""

from __future__ import annotations

import re

from helpers import ROOT

SRC = ROOT / "src" / "snowcover"
#: A uniform's name as Python sets it: a string literal "u_..." (``_set(prog, "u_x", v)``,
#: ``prog["u_x"]``, ``"u_x" in prog``, ("u_x", texture) pairs).
SET = re.compile(r"[\"'](u_[A-Za-z0-9_]+)[\"']")
#: A uniform's declaration in GLSL: ``uniform [precision] type u_name`` (arrays too).
DECLARED = re.compile(r"\buniform\s+(?:(?:lowp|mediump|highp)\s+)?\w+\s+(u_[A-Za-z0-9_]+)")


def uniforms_set(text: str) -> set:
    return set(SET.findall(text))


def uniforms_declared(text: str) -> set:
    return set(DECLARED.findall(text))


def test_the_scan_finds_a_misspelt_name():
    python = 'surface._set(prog, "u_thicknes", 1.0)\nprog["u_sky_matrix"].write(b"")\n'
    glsl = "uniform float u_thickness;\nuniform mat4 u_sky_matrix;\nuniform vec2 u_ring[8];\n"
    assert uniforms_set(python) - uniforms_declared(glsl) == {"u_thicknes"}
    assert uniforms_declared(glsl) == {"u_thickness", "u_sky_matrix", "u_ring"}


def test_every_uniform_set_from_python_is_declared_in_a_shader_and_back():
    where = {}
    for path in sorted(SRC.rglob("*.py")):
        for name in uniforms_set(path.read_text()):
            where.setdefault(name, []).append(str(path.relative_to(SRC)))
    declared = set()
    for path in sorted((SRC / "gl" / "shaders").glob("*.glsl")):
        declared |= uniforms_declared(path.read_text())
    assert len(where) > 50 and len(declared) > 50  # the scans see the passes and the shaders
    assert {n: w for n, w in where.items() if n not in declared} == {}, "set from Python, declared nowhere"
    assert sorted(declared - set(where)) == [], "declared in a shader, set from nowhere"
