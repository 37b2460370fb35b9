"""SnowParams: the paper's defaults, validation, TOML, and the table of docs/how-it-works.md."""

from pathlib import Path

import pytest

from snowcover import SnowParams
from snowcover.errors import InputError


def test_paper_defaults():
    p = SnowParams()
    assert p.direction == (0.0, -1.0, 0.0)
    assert p.ring_samples + 1 == 9            # §4.1: 5 or 9 samples
    assert p.exposure_noise == 0.5            # §4.1: noise in [0, 0.5]
    assert p.inclination_noise == 0.4         # §3.1: n in [0, 0.4]
    assert p.noise_octaves == 3               # §4.2
    assert (p.diffuse_distortion, p.specular_distortion) == (0.4, 0.8)   # §3.2
    assert p.snow_color[2] > p.snow_color[0] == p.snow_color[1]  # §3.2: white, blue slightly raised
    assert p.map_size == 2048 and p.cube_map_size in (64, 128)
    assert p.displacement == "method1"


def test_the_papers_own_set_up_is_one_call_away(tmp_path):
    """SnowParams() departs from the paper in four measured choices of speed and five of
    truth (the rim, the slide, the support, the noise's shape, the creases' sides, the
    adaptive surface);
    paper() undoes them."""
    ours, paper = SnowParams(), SnowParams.paper()
    differ = {k for k, v in ours.to_dict().items() if paper.to_dict()[k] != v}
    assert differ == {"ring_samples", "cube_map_normalize", "shading", "vertex_snow", "rim", "slide", "support",
                      "exposure_noise_shape", "crease_deg", "surface"}
    assert (paper.rim, paper.slide, paper.support) == ("fixed", "paper", "paper")
    assert paper.ring_samples + 1 == 5 and paper.cube_map_normalize  # fig. 4, §4.3
    assert (paper.shading, paper.vertex_snow, paper.displacement) == ("forward", "readback", "method1")
    assert SnowParams.paper(seed=3).seed == 3
    f = tmp_path / "p.toml"
    f.write_text("ring_samples = 16\n")
    p = SnowParams.from_toml(f, SnowParams.paper())
    assert p.ring_samples == 16 and p.cube_map_normalize  # the file applies over the base


def test_direction_is_normalised_and_numbers_coerced():
    p = SnowParams(direction=(1, -1, 0), map_size=1024.0)
    assert p.direction == pytest.approx((2 ** -0.5, -(2 ** -0.5), 0.0))
    assert isinstance(p.map_size, int)


def test_toml(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text('ring_samples = 16\ndirection = [0.3, -1.0, 0.0]\n[extra]\n')
    with pytest.raises(InputError):
        SnowParams.from_toml(f)
    f.write_text('[snow]\nring_samples = 16\nthickness = 0.25\n')
    p = SnowParams.from_toml(f)
    assert p.ring_samples == 16 and p.thickness == 0.25


def test_the_docs_list_every_parameter():
    page = (Path(__file__).resolve().parents[1] / "docs" / "how-it-works.md").read_text()
    for d in SnowParams.describe():
        assert f"| `{d['name']}` |" in page, d["name"]


def test_the_docs_table_gives_each_fields_real_default_and_range():
    page = (Path(__file__).resolve().parents[1] / "docs" / "how-it-works.md").read_text()
    for d in SnowParams.describe():
        row = next(line for line in page.splitlines() if line.startswith(f"| `{d['name']}` |"))
        cells = [c.strip() for c in row.strip("|").split("|")]
        assert cells[1] == str(d["default"]), (d["name"], cells[1])
        lo, hi = d["range"]
        if d["choices"]:
            assert cells[3] == ", ".join(d["choices"]), d["name"]
        elif lo is not None:
            shown = [float(v) for v in cells[3].strip("[]").split(",")]
            assert shown == [lo, hi], (d["name"], cells[3])
