"""The CHANGELOG and the version move together."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import snowcover
from helpers import ROOT



def test_the_newest_changelog_entry_is_the_packages_version():
    text = (ROOT / "CHANGELOG.md").read_text()
    versions = re.findall(r"^## (\d+\.\d+\.\d+) — \d{4}-\d\d-\d\d$", text, flags=re.M)
    assert versions, "no '## X.Y.Z — YYYY-MM-DD' entry"
    assert versions[0] == snowcover.__version__
    assert tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"] == snowcover.__version__
    # newest first, each version once
    key = [tuple(map(int, v.split("."))) for v in versions]
    assert key == sorted(key, reverse=True) and len(set(key)) == len(key)
