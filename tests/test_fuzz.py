"""Hypothesis: random meshes at any scale and place, and parameters at and past their
bounds. Never a crash, never NaN in a Frame's values, snow always in [0, 1]."""


import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from snowcover import Camera, Mesh, Scene, SnowParams
from snowcover.errors import ParamError
from snowcover.params import SnowParams as P

FUZZ = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@st.composite
def meshes(draw):
    n = draw(st.integers(3, 40))
    scale = 10.0 ** draw(st.floats(-4, 5))
    offset = np.array(draw(st.tuples(*[st.floats(-1e6, 1e6)] * 3))) * draw(st.sampled_from([0.0, 1e-3, 1.0]))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    pos = rng.normal(size=(n, 3)) * scale + offset
    faces = rng.integers(0, n, size=(draw(st.integers(1, 60)), 3))
    mesh = Mesh(pos, faces)
    if draw(st.booleans()):  # flipped normals
        mesh = Mesh(pos, faces, normals=-mesh.normals)
    return Scene([mesh])


def _check(frame):
    for name in ("color", "snow", "exposure", "inclination", "normal", "thickness"):
        a = getattr(frame, name)
        assert not np.isnan(a).any(), name
    assert not np.isnan(frame.depth).any()
    assert frame.snow.min() >= 0.0 and frame.snow.max() <= 1.0
    assert frame.exposure.min() >= 0.0 and frame.exposure.max() <= 1.0
    assert np.all(np.isnan(frame.position[~frame.mask]))


@FUZZ
@given(scene=meshes(), method=st.sampled_from(["method1", "method2", "off"]),
       azimuth=st.floats(-360, 360), elevation=st.floats(-89, 89))
def test_random_meshes_never_crash_or_give_nan(renderer, scene, method, azimuth, elevation):
    renderer.resize((32, 24))
    params = SnowParams(map_size=256, displacement=method)
    frame = renderer.render(scene, Camera.orbit(scene, azimuth=azimuth, elevation=elevation, aspect=32 / 24),
                            params)
    _check(frame)


def _bounded_fields():
    out = []
    for d in P.describe():
        lo, hi = d["range"]
        if d["choices"] or isinstance(d["default"], (bool, tuple)) or d["default"] is None and lo is None:
            continue
        out.append((d["name"], lo, hi, isinstance(d["default"], int)))
    return out


BOUNDED = _bounded_fields()


@FUZZ
@given(data=st.data())
def test_parameters_at_their_bounds_render_and_past_them_are_refused(renderer, data):
    name, lo, hi, whole = data.draw(st.sampled_from(BOUNDED))
    at = data.draw(st.sampled_from([v for v in (lo, hi) if v is not None]))
    if name in ("map_size",):  # keep the run small: the largest map is 8192² (256 MB)
        at = lo
    if name == "noise_size" and at == hi:
        at = 64
    value = int(at) if whole else float(at)
    params = SnowParams().replace(**{"map_size": 256, name: value})
    from snowcover.demo import table_scene

    scene = table_scene()
    renderer.resize((32, 24))
    _check(renderer.render(scene, Camera.orbit(scene, aspect=32 / 24), params))
    past = []
    if lo is not None:
        past.append(lo - (1 if whole else max(abs(lo) * 0.01, 1e-3)))
    if hi is not None:
        past.append(hi + (1 if whole else max(abs(hi) * 0.01, 1e-3)))
    for v in past:
        with pytest.raises(ParamError, match=name):
            SnowParams().replace(**{name: v})
