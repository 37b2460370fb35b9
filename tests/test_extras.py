"""A missing optional package is said one way (issue 33 item 7): one MissingExtra, raised by
extras.require at every site, naming the extra and what needs it, the table held to
pyproject.toml's extras."""

from __future__ import annotations

import re
import sys
import tomllib
from pathlib import Path

import pytest

from snowcover import extras
from snowcover.errors import GLError, MissingExtra, SnowcoverError

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "snowcover"


def _requirement_name(spec: str) -> str:
    """'ray[client]==2.61.0' -> 'ray' (PEP 503 normalised)."""
    return re.sub(r"[-_.]+", "-", re.match(r"[A-Za-z0-9_.-]+", spec).group(0)).lower()


def test_every_need_names_a_package_its_extra_installs():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    declared = {extra: {_requirement_name(s) for s in specs}
                for extra, specs in project["optional-dependencies"].items()}
    for name, need in extras.OPTIONAL.items():
        assert need.extra in declared, f"{name}: no extra {need.extra!r} in pyproject.toml"
        assert _requirement_name(need.package) in declared[need.extra], (
            f"{name}: snowcover[{need.extra}] does not install {need.package}")
        assert need.what and need.module


def test_every_site_asks_the_table_and_no_other_says_pip_install():
    """Each require/missing call names a row of the table; no module but the
    table's says what to install (the dataset command's --ray help excepted: a help text)."""
    called = set()
    for path in SRC.rglob("*.py"):
        text = path.read_text()
        called |= set(re.findall(r"\b(?:require|missing)\(\"(\w+)\"", text))
        if path.name not in ("extras.py", "errors.py") and path.relative_to(SRC).as_posix() != "commands/dataset.py":
            assert "pip install" not in text, path
    assert called <= set(extras.OPTIONAL), called - set(extras.OPTIONAL)
    assert called == set(extras.OPTIONAL), f"rows no site asks for: {set(extras.OPTIONAL) - called}"


def test_a_missing_package_is_one_line_naming_the_extra_and_the_file(monkeypatch):
    monkeypatch.setitem(sys.modules, "laspy", None)  # as if it were not installed
    with pytest.raises(MissingExtra) as e:
        extras.require("las", "/tmp/sweep.las")
    assert str(e.value) == "/tmp/sweep.las: writing LAS files needs laspy: pip install 'snowcover[lidar]'"
    assert (e.value.extra, e.value.package, e.value.path) == ("lidar", "laspy", "/tmp/sweep.las")
    assert isinstance(e.value, SnowcoverError) and not isinstance(e.value, GLError)


def test_an_installed_package_that_does_not_load_says_why(monkeypatch):
    """open3d installed, a library of the system missing (libusb on a bare machine): the
    message says it is installed and gives the loader's own words, not 'install it'."""
    import importlib

    real = importlib.import_module

    def broken(name, *a, **k):
        if name == "open3d":
            raise ImportError("libusb-1.0.so.0: cannot open shared object file", name="open3d.pybind")
        return real(name, *a, **k)

    monkeypatch.setattr(importlib, "import_module", broken)
    with pytest.raises(MissingExtra, match=r"TSDF fusion needs open3d-cpu: pip install 'snowcover\[capture\]' "
                                           r"\(open3d-cpu is installed but does not load: libusb-1\.0\.so\.0"):
        extras.require("tsdf")


@pytest.mark.gl
def test_the_command_line_says_it_in_one_line_and_writes_nothing(tmp_path, monkeypatch, capsys):
    from snowcover import cli

    monkeypatch.setitem(sys.modules, "pxr", None)
    out = tmp_path / "snowy.usda"
    assert cli.main(["export", "demo", "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"snowcover: error: {out}: writing USD needs usd-core: pip install 'snowcover[usd]'"]
    assert list(tmp_path.iterdir()) == []


def test_the_viewer_without_its_toolkit_is_a_missing_extra_not_a_gl_error(monkeypatch):
    from snowcover.viewer.window import check_toolkit

    monkeypatch.setitem(sys.modules, "imgui_bundle", None)
    with pytest.raises(MissingExtra, match=r"the viewer's panel needs imgui-bundle: pip install 'snowcover\[view\]'"):
        check_toolkit()
