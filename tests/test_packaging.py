"""The project's own metadata: `make demo` (pip install -e .) builds without setuptools'
deprecation banner, which the TOML-table form of project.license brings up."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

#: The first setuptools that reads project.license as an SPDX expression (PEP 639).
SPDX_LICENSE_SETUPTOOLS = (77, 0)


def _pyproject() -> dict:
    return tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text())


def test_the_license_is_an_spdx_string_and_the_build_asks_for_a_setuptools_that_reads_it():
    data = _pyproject()
    assert data["project"]["license"] == "MIT"  # a string: the table form is deprecated
    floors = [re.fullmatch(r"setuptools>=([0-9]+)(?:\.([0-9]+))?", r) for r in data["build-system"]["requires"]]
    floor = next(m for m in floors if m)
    assert (int(floor.group(1)), int(floor.group(2) or 0)) >= SPDX_LICENSE_SETUPTOOLS
