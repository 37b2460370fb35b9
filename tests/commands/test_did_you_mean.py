"""A misspelt key names the nearest valid one: in a params TOML (SnowParams.from_toml and
replace), a timeline and a data-set spec; one line and exit status 2 from the CLI."""

from __future__ import annotations

import re

import pytest

from helpers import dataset_spec as _spec
from snowcover.cli import main
from snowcover.errors import InputError, ParamError
from snowcover.params import SnowParams, unknown_names
from snowcover.snowfall.timeline import Timeline

TINY = ("--size", "32x24")
#: A timeline's keys that must be there.
TIMELINE = "duration_h = 2.0\nrate_m_per_h = 0.1\ncover_h = 0.5\n"


def _one_line(capsys, *needles) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("snowcover: error:"), err
    for needle in needles:
        assert needle in err[0], (needle, err[0])
    return err[0]


def test_the_nearest_key_is_named_and_a_key_near_nothing_is_not():
    fields = [f["name"] for f in SnowParams.describe()]
    assert unknown_names({"ring_radious"}, fields) == "ring_radious (did you mean ring_radius?)"
    assert unknown_names({"zzz", "map_sise"}, fields) == "map_sise (did you mean map_size?), zzz"


def test_params_replace_and_from_toml(tmp_path):
    with pytest.raises(ParamError, match=r"ring_radious \(did you mean ring_radius\?\)"):
        SnowParams().replace(ring_radious=0.1)
    toml = tmp_path / "p.toml"
    toml.write_text("[snow]\nexposure_nosie = 0.2\n")
    with pytest.raises(InputError, match=r"p\.toml: .*exposure_nosie \(did you mean exposure_noise\?\)"):
        SnowParams.from_toml(toml)


def test_a_params_file_on_the_command_line(tmp_path, capsys):
    toml, out = tmp_path / "p.toml", tmp_path / "o.png"
    toml.write_text("ring_radious = 0.1\n")
    assert main(["demo", "-o", str(out), "--params", str(toml), *TINY]) == 2
    _one_line(capsys, "p.toml", "ring_radious", "did you mean ring_radius?")
    assert not out.exists()


@pytest.mark.parametrize("text, says", [
    (TIMELINE.replace("rate_m_per_h", "rate_m_per_hr"), "rate_m_per_hr (did you mean rate_m_per_h?)"),
    (TIMELINE + '[[move]]\nmesh = "ground"\nkey = [{t_h = 0.0}]\n',
     "move[0]: unknown key(s) key (did you mean keys?)"),
    (TIMELINE + '[[move]]\nmesh = "ground"\nkeys = [{t_h = 0.0, translat = [1, 0, 0]}]\n',
     "translat (did you mean translate?)"),
    (TIMELINE + "[[wind]]\nkeys = [{t_h = 0.0, directoin = [0, -1, 0]}]\n", "directoin (did you mean direction?)"),
])
def test_a_timeline(tmp_path, capsys, text, says):
    t, out = tmp_path / "t.toml", tmp_path / "o.png"
    t.write_text(text)
    with pytest.raises(InputError, match=re.escape(says)):
        Timeline.read(t)
    assert main(["demo", "--timeline", str(t), "-o", str(out), *TINY]) == 2
    _one_line(capsys, "t.toml", says)
    assert not out.exists()


@pytest.mark.parametrize("change, says", [
    (("scenes =", "scene ="), "scene (did you mean scenes?)"),
    (("[camera]\nazimuth", "[camera]\nazimut"), "[camera]: unknown key(s) azimut (did you mean azimuth?)"),
    (("ring_radius =", "ring_radious ="), "[snow]: unknown key 'ring_radious' (did you mean ring_radius?)"),
    (("direction_tilt_deg =", "direction_tilt ="), "'direction_tilt' (did you mean direction_tilt_deg?)"),
])
def test_a_data_set_spec(tmp_path, capsys, change, says):
    spec = _spec(tmp_path)
    spec.write_text(spec.read_text().replace(*change))
    assert main(["dataset", str(spec)]) == 2
    _one_line(capsys, "spec.toml", says)
    assert not (tmp_path / "set").exists()
