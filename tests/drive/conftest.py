"""A drive of the demo street (src/snowcover/demo/street.py) recorded with the project's own
caster (drive/record.py: a 64-beam OS1-64 at KITTI's 1.73 m, a camera on the rig), and the
same drive snowed by `snowcover drive`, made once for the tests of this folder."""

from __future__ import annotations

import pytest

from drive_helpers import DEPTH_M, FRAMES, SIZE
from snowcover import cli


@pytest.fixture(scope="session")
def street_log(tmp_path_factory):
    """The recorded street drive, in the KITTI layout."""
    from snowcover.drive.record import street_drive

    return street_drive(tmp_path_factory.mktemp("street") / "log", FRAMES, "os1-64", SIZE)


@pytest.fixture(scope="session")
def snowy_street(street_log, tmp_path_factory):
    """(the log, the snowy drive, what the command printed): `snowcover drive` with a 0.3 m snow."""
    import contextlib
    import io

    out = tmp_path_factory.mktemp("snowy") / "out"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        rc = cli.main(["drive", str(street_log), "-o", str(out), "--snow-depth", str(DEPTH_M), "--seed", "3"])
    assert rc in (0, None), printed.getvalue()
    return street_log, out, printed.getvalue()
