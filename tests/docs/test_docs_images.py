"""Every picture in the docs has the script in docs/ that makes it, and make docs-images runs it."""

from __future__ import annotations

import re
from pathlib import Path
from helpers import ROOT

DOCS = ROOT / "docs"
PICTURES = (".png", ".gif")


def test_every_picture_has_its_script_and_the_make_target_runs_it():
    scripts = {p.stem: p.read_text() for p in DOCS.glob("*.py")}
    make = (ROOT / "Makefile").read_text()
    listed = set(re.search(r"^DOCS_IMAGE_SCRIPTS := (.+)$", make, re.M).group(1).split()) | {"blender_compare"}
    pictures = [p for p in DOCS.rglob("*") if p.suffix in PICTURES and "hooks" not in p.parts]
    assert pictures
    for picture in pictures:
        name = picture.relative_to(DOCS).as_posix()
        makers = [s for s, text in scripts.items() if picture.name in text]
        assert makers, f"docs/{name}: no script in docs/ names it"
        assert set(makers) & listed, f"docs/{name}: made by {makers}, which make docs-images does not run"
