"""Cached GPU resources, each keyed by what it is made from.

A resource declares what it reads (``RESOURCES``): the SnowParams fields whose metadata
name it (``reads``, params.py), the resources it is made from (``after``), and the inputs
its maker is handed (a scene, a pose, a control map). Its key is derived from those and
nothing else, so a field added to SnowParams with ``reads=("sky",)`` remakes the map
without a line here, and no key is kept by hand.

Each resource holds one entry: it is made again when its key changes (the maker is handed
the old value, to draw over or release), and a resource made from it is made again after
it, since its key holds the generation of what it was made from.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

from ..params import RESOURCES as PARAM_RESOURCES


@dataclass(frozen=True)
class Resource:
    """What one cached resource is made from besides its SnowParams fields.

    after: names of the resources it is made from (their generations enter its key).
    inputs: names of the keyword inputs its key takes (hashable values).
    fields: whose SnowParams fields it reads (a name in params.RESOURCES); None: its own
    name's, if it is one there, else none.
    """

    after: tuple = ()
    inputs: tuple = ()
    fields: str | None = None


class Key(NamedTuple):
    """What one resource was made from: ``fields``, the values of the SnowParams fields it
    reads; ``after``, ((name, generation), ...) of the resources it is made after;
    ``inputs``, ((name, value), ...) of its declared inputs."""

    fields: tuple
    after: tuple
    inputs: tuple

    def generation(self, name: str) -> int:
        """The generation of resource ``name`` this key was made after (KeyError if none)."""
        return dict(self.after)[name]

    def apart_from(self, name: str) -> "Key":
        """This key without resource ``name``'s generation: what else it was made from."""
        return self._replace(after=tuple(a for a in self.after if a[0] != name))


#: Every cached resource of an engine (engine.py makes them).
RESOURCES = {
    "scene": Resource(inputs=("scene",)),                        # GpuScene: vertex buffers, textures
    # the adaptive snow surface (snow/adapt.py: the crease-split surface ``base`` refined
    # against the occlusion map), and the GpuScene of a snow surface that is not the scene
    "surface": Resource(after=("sky",), inputs=("base", "pose")),  # (the ring's fields read "surface")
    "surface_scene": Resource(inputs=("surface",)),
    "control": Resource(inputs=("control",)),                    # the control map's texture
    "sky": Resource(after=("scene",), inputs=("pose",)),         # the occlusion map (§4.1)
    "sky_static": Resource(after=("scene",), inputs=("fit", "moving"), fields="sky"),  # still meshes
    "ring": Resource(after=("sky",), inputs=("offsets",)),       # the §6 packed ring
    "noise": Resource(),                                         # the 3D noise volume (§4.2)
    "cube": Resource(),                                          # the §4.3 cube map
    # method 1 (§4.1.1); "limits": the thickness the slope and support limits compare with,
    # None where they are off (then the thickness does not matter to it)
    "vertex_snow": Resource(after=("sky", "control", "surface"), inputs=("offsets", "limits", "surface")),
    # a melt's sun map: the sky pass along the sun (no fall cone), and each vertex's share of sun
    "sun": Resource(after=("scene",), inputs=("pose",), fields="sky"),
    "sun_static": Resource(after=("scene",), inputs=("fit", "moving"), fields="sky"),
    "sun_vertex": Resource(after=("sun", "surface"), inputs=("pose", "surface"), fields="vertex_snow"),
    # a splat's (splat/draw.py): its Gaussians' storage buffers, as read and snowy; its
    # occlusion map (and floaters); its snow, which reads every field (colour, depth, noise)
    "splat_gpu": Resource(inputs=("gaussians",)),
    "splat_snowy_gpu": Resource(after=("splat_snow",), inputs=("gaussians",)),
    "splat_sky": Resource(inputs=("splat",), fields="sky"),
    "splat_snow": Resource(after=("splat_sky",), inputs=("splat", "snow_params", "control", "unit")),
    "splat_sky_texture": Resource(after=("splat_sky",), inputs=("splat",)),
}


def release_value(value) -> None:
    """Release a GL object, or each of a list or tuple of them; anything else is left."""
    for item in (value if isinstance(value, (list, tuple)) else (value,)):
        if hasattr(item, "release"):
            item.release()


class ResourceCache:
    """One entry per resource name, made again when the key derived for it changes.

    ``made[name]``: how many times it was made; ``generation[name]``: bumped when it is
    made or ``changed`` (its contents rewritten in place), part of the keys made after it.
    """

    def __init__(self, declared: dict | None = None):
        self.declared = RESOURCES if declared is None else declared
        self._held: dict = {}   # name -> (key, value)
        self.made = {name: 0 for name in self.declared}
        self.generation = {name: 0 for name in self.declared}

    def key(self, name: str, params=None, **inputs) -> Key:
        """The key of ``name`` for these params and inputs: the values of the fields read
        by it, the generations of what it is made after, and its declared inputs."""
        decl = self.declared[name]
        if len(inputs) != len(decl.inputs) or not all(k in inputs for k in decl.inputs):
            raise TypeError(f"resource {name!r} takes inputs {decl.inputs}, not {tuple(inputs)}")
        source = decl.fields if decl.fields is not None else (name if name in PARAM_RESOURCES else None)
        if source is not None and params is None:
            raise TypeError(f"resource {name!r} reads SnowParams fields: pass params")
        fields = params.read_by(source) if source is not None else ()
        return Key(fields, tuple((a, self.generation[a]) for a in decl.after), tuple((k, inputs[k]) for k in decl.inputs))

    def get(self, name: str, make, params=None, **inputs):
        """The resource ``name``, made by ``make(old)`` (old: the value it replaces, or None;
        the maker releases or reuses it) when its key changed since it was last made. If the
        maker fails (or is interrupted), nothing is held for ``name``: the old value, maybe
        released or half drawn over, is released and never handed out again."""
        key = self.key(name, params, **inputs)
        held = self._held.get(name)
        if held is not None and held[0] == key:
            return held[1]
        try:
            value = make(None if held is None else held[1])
        except BaseException:
            dropped = self._held.pop(name, None)
            if dropped is not None:
                release_value(dropped[1])  # (releasing a released GL object does nothing)
            self.generation[name] += 1  # what was made from it is made again too
            raise
        self._held[name] = (key, value)
        self.made[name] += 1
        self.generation[name] += 1
        return value

    def holds(self, name: str, params=None, **inputs) -> bool:
        """Whether ``name`` is held for these params and inputs (``get`` would not make it)."""
        held = self._held.get(name)
        return held is not None and held[0] == self.key(name, params, **inputs)

    def peek(self, name: str):
        """The value held for ``name`` (None if none), whatever its key."""
        held = self._held.get(name)
        return None if held is None else held[1]

    def changed(self, name: str) -> None:
        """Its contents were rewritten in place: what is made after it is made again."""
        self.generation[name] += 1

    def forget(self, name: str) -> None:
        """Make ``name`` again at its next use (the old value is handed to its maker then)."""
        held = self._held.get(name)
        if held is not None:
            self._held[name] = (None, held[1])

    def release(self) -> None:
        """Release every value held (GL objects; data is dropped)."""
        for _, value in self._held.values():
            release_value(value)
        self._held.clear()
