"""``snowcover demo``: ``render`` of the built-in demo scene."""

from __future__ import annotations

from . import render

HELP = "render the built-in demo scene"


def add_arguments(p) -> None:
    render.add_image_options(p)
    p.set_defaults(output="demo.png", scene=None)


def run(args) -> None:
    render.run(args)
