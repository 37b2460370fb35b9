"""Scenes by name: ``demo`` is the built-in scene wherever a scene file is accepted
(commands, data-set specs), unless a file of that name is there (a file really named
``demo`` wins). No GL, no trimesh until a file is read."""

from __future__ import annotations

from pathlib import Path

#: The name that means the built-in demo scene (demo.demo_scene).
DEMO_SCENE_NAME = "demo"


def is_demo_name(text, folder=".") -> bool:
    """Whether the scene name ``text`` means the built-in demo scene: it is DEMO_SCENE_NAME
    and no file of that name lies in ``folder`` (a file really named so wins)."""
    return str(text) == DEMO_SCENE_NAME and not (Path(folder) / DEMO_SCENE_NAME).is_file()


def load_scene(name, up: str = "y", unit=None):
    """The Scene of a scene argument: the built-in demo scene for ``demo`` (see
    is_demo_name; ``up`` does not turn it: it is made y-up, in metres, and a ``unit`` is a
    ParamError), else the file read with the ``up`` axis and the ``unit`` (formats.load)."""
    if is_demo_name(name):
        from .demo import demo_scene

        if unit is not None:
            from .errors import ParamError

            raise ParamError(f"--unit {unit}: the built-in scene is in metres; --unit tells a file's unit")
        return demo_scene()
    from .errors import InputError
    from .formats import load

    try:
        return load(name, up=up, unit=unit)
    except InputError as e:
        if str(name) != DEMO_SCENE_NAME:
            raise
        raise InputError(e.path, f"{e.cause} (this file is read instead of the built-in scene: rename it, "
                                 "or run from another folder)") from e
