"""The examples of README.md and of every page under docs/ (found anew each run, so a new
page is tested without a line here) run, and print what the page says (issue 27 item 3).

The conventions (docs/contributing-docs.md says the same for whoever writes a page):

- ```python blocks run, in page order, sharing one namespace per page, so a block may use
  what an earlier one made. A block that cannot run here is marked by an HTML comment on
  the line just before its fence, with its reason: ``<!-- no-run: needs a Ray cluster -->``.
  A no-run without a reason, or a skip word in the info string (```python notest), fails.
- ```sh blocks run only when marked ``<!-- run -->`` on the line before the fence. Each line
  that starts with ``snowcover `` is run as ``python -m snowcover ...`` (this venv's python,
  no DISPLAY, cwd the page's folder below) and must exit 0; comment lines, and the output
  lines a page shows, are skipped. Lines ending in a backslash continue on the next.
- A fence marked ``<!-- output -->`` (```text or a bare one) right after a block that runs
  holds what that block prints (a python block's stdout; a command's stdout and stderr):
  each of its non-blank lines must begin a printed line, in order; ``…`` (or ``...``)
  stands for any text, as for times and counts that vary from run to run.
- Every page runs in a folder of its own that holds the small files the pages name
  (INPUTS below): the blocks read those names and write anything beside them.

The runner is tests/doc_runner.py (markdown-it-py reads the fences, as a renderer would);
the tests at the bottom check the runner itself on pages made here.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import trimesh
from PIL import Image
from skimage import data as skimage_data

from doc_runner import COMMAND, DocError, command_env, missing_lines, parse, run_page, shell_commands
from snowcover.demo import table_scene
from snowcover.formats.depth import depth_from_disparity
from helpers import ROOT

#: Every page whose examples are tested: the README and each .md under docs/, recursively.
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]

#: The Middlebury motorcycle's calibration (scikit-image's 4x down-sampled copy, from
#: stereo_motorcycle's docstring): focal length and principal point, px; doffs, px; baseline, mm.
FOCAL_PX, CX_PX, CY_PX, DOFFS_PX, BASELINE_MM = 994.978, 311.193, 254.877, 31.086, 193.001
MM = 0.001                          # metres per millimetre
#: The timeline the pages' t.toml / T.toml hold: hours, metres per hour, hours, hours.
TIMELINE_TOML = "duration_h = 2.0\nrate_m_per_h = 0.03\ncover_h = 0.5\nstep_h = 0.25\n"
#: melt.toml: that snowfall, on a warm, sunny day that melts it (docs/melt.md).
MELT_TOML = (TIMELINE_TOML + "[[weather]]\nkeys = [{t_h = 0.0, air_c = 4.0, shortwave_w_m2 = 400, "
             "sun_azimuth_deg = 160, sun_elevation_deg = 25}]\n[melt]\nmodel = \"etim\"\n")
#: The snow parameters of params.toml / P.toml (SnowParams fields; ring_radius in world units).
PARAMS_TOML = "ring_samples = 8\nring_radius = 0.25\nexposure_noise = 0.3\n"
#: A data set spec.toml of two 64x48 samples of scene.glb.
SPEC_TOML = ('out = "winter_set"\nseed = 7\nsize = [64, 48]\ncount = 2\nscenes = ["scene.glb"]\n'
             "[camera]\nazimuth = [0, 360]\nelevation = [15, 45]\n[snow]\nmap_size = 256\n")
CONTROL_SIDE_PX, CONTROL_GREY = 64, 200      # control.png: side, px; its 8-bit grey level
#: The files every page's folder starts with, by what they are.
INPUTS = {"scene.glb, scene.obj": "snowcover.demo's table scene (a ground and a table top)",
          "left.png, disp.npy, depth.npy, K.json": "scikit-image's Middlebury motorcycle: the photo, its "
          "disparity (px, float32), its depth (metres, NaN where unknown) and K (fx, fy, cx, cy)",
          "t.toml, T.toml": "a two-hour snowfall timeline", "melt.toml": "that snowfall on a warm, sunny day",
          "params.toml, P.toml": "snow parameters",
          "spec.toml": "a two-sample data set of scene.glb", "control.png": "a grey control map"}


def make_inputs(folder: Path) -> Path:
    """Write INPUTS into ``folder``; returns it."""
    tm = trimesh.Scene()
    for m in table_scene().meshes:
        tm.add_geometry(trimesh.Trimesh(m.positions, m.faces, vertex_normals=m.normals, process=False),
                        geom_name=m.name, node_name=m.name)
    tm.export(folder / "scene.glb")
    tm.export(folder / "scene.obj")
    left, _, disparity = skimage_data.stereo_motorcycle()
    Image.fromarray(left).save(folder / "left.png")
    np.save(folder / "disp.npy", disparity.astype(np.float32))
    np.save(folder / "depth.npy", depth_from_disparity(disparity, FOCAL_PX, BASELINE_MM, DOFFS_PX, unit_m=MM))
    (folder / "K.json").write_text(json.dumps({"fx": FOCAL_PX, "fy": FOCAL_PX, "cx": CX_PX, "cy": CY_PX}))
    for name, text in {"t.toml": TIMELINE_TOML, "T.toml": TIMELINE_TOML, "melt.toml": MELT_TOML,
                       "params.toml": PARAMS_TOML,
                       "P.toml": PARAMS_TOML, "spec.toml": SPEC_TOML}.items():
        (folder / name).write_text(text)
    Image.new("L", (CONTROL_SIDE_PX, CONTROL_SIDE_PX), CONTROL_GREY).save(folder / "control.png")
    return folder


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> Path:
    return make_inputs(tmp_path_factory.mktemp("doc_inputs"))


@pytest.fixture
def workdir(inputs, tmp_path) -> Path:
    """A fresh folder holding INPUTS, for one page."""
    return Path(shutil.copytree(inputs, tmp_path / "work"))


def failures(outcomes) -> str:
    return "\n\n".join(o.message for o in outcomes if o.failed)


@pytest.mark.gl
@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_the_page_examples_run_and_print_what_it_says(page, workdir):
    try:
        outcomes = run_page(page, workdir)
    except DocError as e:
        pytest.fail(str(e), pytrace=False)
    bad = failures(outcomes)
    if bad:
        pytest.fail(bad, pytrace=False)
    for o in outcomes:      # every block is accounted for: it ran, or says why not
        assert o.status in ("ran", "not marked") or (o.status == "no-run" and o.message)


# --- the runner itself, on pages made here -----------------------------------------------------
def page(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "page.md"
    p.write_text(text)
    return p


def test_a_call_that_no_longer_works_fails_naming_the_page_line_and_error(tmp_path):
    p = page(tmp_path, "# A page\n\n```python\nimport snowcover\nsnowcover.no_such_call()\n```\n")
    (o,) = run_page(p, tmp_path)
    assert o.failed and o.block.line == 3
    assert f"{p}:3: python block fails (line 5): AttributeError" in o.message and "no_such_call" in o.message


def test_blocks_share_a_namespace_in_page_order_and_output_is_checked(tmp_path):
    text = "```python\nx = 6\n```\n\ntext\n\n```python\nprint('wrote', x * 7, 'files')\n```\n"
    right = run_page(page(tmp_path, text + "<!-- output -->\n```text\nwrote 42 files\n```\n"), tmp_path)
    assert [o.status for o in right] == ["ran", "ran"]
    wild = run_page(page(tmp_path, text + "<!-- output -->\n```\nwrote … files\n```\n"), tmp_path)
    assert not failures(wild)
    wrong = run_page(page(tmp_path, text + "<!-- output -->\n```text\nwrote 43 files\n```\n"), tmp_path)
    assert [o.status for o in wrong] == ["ran", "failed"]
    assert "prints other than the page says at line 11: no line like 'wrote 43 files'" in wrong[1].message
    swapped = run_page(page(tmp_path, "```python\nprint(y)\n```\n```python\ny = 1\n```\n"), tmp_path)
    assert [o.status for o in swapped] == ["failed", "ran"] and "NameError" in swapped[0].message


def test_expected_lines_begin_printed_lines_in_order_with_wildcards():
    printed = "wrote a.png (64x48; 0.12 s to draw)\nlabels: 111 snow 5 points\n"
    assert missing_lines("wrote a.png (…; … s to draw)\nlabels: 111", printed) == []
    assert missing_lines("labels: 111\nwrote a.png", printed) == ["wrote a.png"]     # out of order
    assert missing_lines("snow 5 points", printed) == ["snow 5 points"]              # not a line's start
    assert missing_lines("wrote   a.png ...", printed) == []                         # spaces, ASCII dots


def test_a_block_that_cannot_run_is_marked_with_its_reason(tmp_path):
    body = "```python\nraise SystemError('a Ray cluster')\n```\n"
    (o,) = run_page(page(tmp_path, "<!-- no-run: needs a Ray cluster -->\n" + body), tmp_path)
    assert o.status == "no-run" and o.message == "needs a Ray cluster"
    for wrong, says in [("<!-- no-run -->\n" + body, "needs its reason"),
                        ("<!-- no-run: -->\n" + body, "needs its reason"),
                        ("```python notest\nx = 1\n```\n", "notest in the info string"),
                        ("<!-- no-run: a GPU -->\n\n" + body, "must be on the line just before a fence"),
                        ("<!-- norun: a GPU -->\n" + body, "unknown mark"),
                        ("<!-- run -->\n" + body, "<!-- run --> is for sh blocks"),
                        ("```toml\na = 1\n```\n<!-- output -->\n```\na\n```\n", "must follow a block that runs")]:
        with pytest.raises(DocError, match="page.md:[0-9]+: .*" + says.replace("!", ".")):
            parse(wrong, tmp_path / "page.md")


def test_fences_in_lists_and_admonitions_are_found_at_their_lines(tmp_path):
    text = ("- a step:\n\n  ```python\n  a = 1\n  ```\n\n!!! note\n\n    <!-- no-run: needs a display -->\n"
            "    ```python\n    b = 2\n    ```\n\n````markdown\n```python\nnot run\n```\n````\n")
    blocks = parse(text, tmp_path / "page.md")
    assert [(b.line, b.lang, b.code, b.mark) for b in blocks] == [
        (3, "python", "a = 1\n", None), (10, "python", "b = 2\n", "no-run"),
        (14, "markdown", "```python\nnot run\n```\n", None)]


@pytest.mark.gl
def test_shell_blocks_run_only_when_marked_and_their_commands_must_work(tmp_path, workdir, monkeypatch):
    monkeypatch.setenv("DISPLAY", ":99")
    assert "DISPLAY" not in command_env()
    unmarked = "```sh\nsnowcover render missing.glb\n```\n"
    (o,) = run_page(page(tmp_path, unmarked), workdir)
    assert o.status == "not marked"
    good = ("<!-- run -->\n```sh\n# draw it\nsnowcover render scene.glb --size 48x32 \\\n    -o s.png   # small\n"
            "wrote s.png (48x32, ...)\n```\n<!-- output -->\n"
            "```text\nwrote s.png (48x32, … triangles; … in all)\n```\n")
    (o,) = run_page(page(tmp_path, good), workdir)
    assert o.status == "ran", o.message
    assert (workdir / "s.png").is_file()           # the commands' cwd is the page's folder
    (o,) = run_page(page(tmp_path, good.replace("48x32, …", "48x33, …")), workdir)
    assert o.failed and "no line like 'wrote s.png (48x33" in o.message
    (o,) = run_page(page(tmp_path, "<!-- run -->\n" + unmarked), workdir)
    assert o.failed and "`snowcover render missing.glb` exits 2" in o.message and "file not found" in o.message
    (o,) = run_page(page(tmp_path, "<!-- run -->\n```sh\nmake demo\n```\n"), workdir)
    assert o.failed and f"holds no line that starts with '{COMMAND} '" in o.message


def test_shell_lines_become_commands_as_a_shell_splits_them(tmp_path):
    (b,) = parse("```sh\nsnowcover a 'b c' \\\n  --d=-1,2   # note\nwrote x\n# snowcover no\nsnowcover e\n```\n",
                 tmp_path / "p.md")
    assert shell_commands(b) == [["snowcover", "a", "b c", "--d=-1,2"], ["snowcover", "e"]]


def test_a_page_without_blocks_passes(tmp_path):
    assert run_page(page(tmp_path, "# Nothing to run\n\nJust words.\n"), tmp_path) == []
