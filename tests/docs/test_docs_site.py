"""The docs site: ``mkdocs build --strict`` passes, the command-line reference holds every
command's real ``--help``, the API reference resolved its names, and the figures are served."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path

from snowcover.cli import build_parser
from snowcover.commands import COMMANDS
from helpers import ROOT

HOOK = ROOT / "docs" / "hooks" / "cli_reference.py"
#: Wall-clock limit of one site build, seconds (it takes a few; this only stops a hang).
BUILD_TIMEOUT_S = 120
#: Names the API reference documents: each must come out as an anchor of its own.
API_NAMES = ("snowcover.load", "snowcover.Scene", "snowcover.Mesh", "snowcover.Camera", "snowcover.SnowParams",
             "snowcover.Renderer", "snowcover.Engine", "snowcover.Frame", "snowcover.photo.shot.load",
             "snowcover.photo.camera.PhotoCamera", "snowcover.photo.composite.snowy_photo",
             "snowcover.photo.composite.fill_seams", "snowcover.Snowfall", "snowcover.Timeline",
             "snowcover.dataset.load", "snowcover.dataset.DataSet", "snowcover.export.export",
             "snowcover.lidar.sweep", "snowcover.lidar.Sensor", "snowcover.lidar.Target",
             "snowcover.lidar.write_sweep", "snowcover.snow.truth.validate")


class _Page(HTMLParser):
    """A built page's text (tags dropped, entities decoded) and its element ids."""

    def __init__(self, path: Path):
        super().__init__()
        self.parts, self.ids = [], set()
        self.feed(path.read_text(encoding="utf-8"))
        self.text = "".join(self.parts)

    def handle_starttag(self, tag, attrs):
        self.ids.update(v for k, v in attrs if k == "id" and v)

    def handle_data(self, data):
        self.parts.append(data)


def _subcommands() -> dict:
    """Command name -> its argparse parser, as the CLI builds them."""
    parser = build_parser()
    action = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    return action.choices


def test_strict_build_has_every_command_and_api_name(tmp_path):
    site = tmp_path / "site"
    done = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(site)],
                          cwd=ROOT, capture_output=True, text=True, timeout=BUILD_TIMEOUT_S,
                          env={**os.environ, "NO_MKDOCS_2_WARNING": "1"})
    assert done.returncode == 0, done.stdout + done.stderr

    cli = _Page(site / "reference" / "cli" / "index.html").text
    assert "snowcover-cli-reference" not in cli  # the marker was replaced
    subcommands = _subcommands()
    assert set(subcommands) == set(COMMANDS)
    starts = [cli.index(f"usage: snowcover {name} ") for name in COMMANDS]
    assert starts == sorted(starts)  # in COMMANDS' order, each once at least
    for (name, sub), start, end in zip(subcommands.items(), starts, starts[1:] + [len(cli)]):
        section = cli[start:end]
        for action in sub._actions:  # every option of the command, in its own section
            for option in action.option_strings:
                assert option in section, f"{name}: {option} missing from the CLI page"

    api = _Page(site / "reference" / "api" / "index.html")
    assert [n for n in API_NAMES if n not in api.ids] == []
    # the figures are served, the build machinery is not
    for image in [*ROOT.glob("docs/*.png"), *ROOT.glob("docs/images/*.png")]:
        assert (site / image.relative_to(ROOT / "docs")).is_file(), image
    assert not (site / "hooks").exists()


def test_cli_reference_needs_no_gl():
    # in a fresh interpreter: the hook writes the reference without importing GL or meshes
    code = ("import importlib.util, sys\n"
            f"spec = importlib.util.spec_from_file_location('cli_reference', {str(HOOK)!r})\n"
            "hook = importlib.util.module_from_spec(spec); spec.loader.exec_module(hook)\n"
            "text = hook.reference()\n"
            "print(sorted(m for m in ('moderngl', 'glcontext', 'trimesh') if m in sys.modules))\n"
            "print(text.count('```text'))\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                          timeout=BUILD_TIMEOUT_S)
    loaded, blocks = done.stdout.split("\n")[:2]
    assert loaded == "[]"
    assert int(blocks) == 1 + len(COMMANDS)  # snowcover --help and one per command


def test_hook_leaves_other_pages_and_flags_a_missing_marker(caplog):
    spec = importlib.util.spec_from_file_location("cli_reference", HOOK)
    hook = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(hook)

    class Page:
        def __init__(self, src_uri):
            self.file = type("File", (), {"src_uri": src_uri})()

    text = f"# x\n\n{hook.MARKER}\n"
    assert hook.on_page_markdown(text, Page("index.md"), None, None) == text
    out = hook.on_page_markdown(text, Page(hook.PAGE), None, None)
    assert hook.MARKER not in out and "usage: snowcover render " in out
    with caplog.at_level("WARNING"):
        assert hook.on_page_markdown("# no marker\n", Page(hook.PAGE), None, None) == "# no marker\n"
    assert any(hook.MARKER in r.getMessage() for r in caplog.records)
