"""Every failure a user can cause is a :class:`SnowcoverError`.

The command line turns these into one line on stderr and exit status 2; anything
else is a bug and keeps its traceback.
"""

from __future__ import annotations


class SnowcoverError(Exception):
    """Base class: a failure with a message meant for a person, not a traceback."""


class InputError(SnowcoverError):
    """A scene, image or parameter file that is missing, unreadable, corrupt or empty."""

    def __init__(self, path, cause: str):
        self.path = str(path)
        self.cause = cause
        super().__init__(f"{self.path}: {cause}")


class ParamError(SnowcoverError):
    """A parameter outside its documented range, of the wrong type, or unknown."""


class OutputError(SnowcoverError):
    """An output path that cannot be written."""

    def __init__(self, path, cause: str):
        self.path = str(path)
        self.cause = cause
        super().__init__(f"{self.path}: {cause}")


class GLError(SnowcoverError):
    """No usable OpenGL: no EGL, too old a context, or a shader that does not compile."""


class ClusterError(SnowcoverError):
    """A Ray cluster that cannot be reached or joined (dataset --ray)."""


class WorkerError(SnowcoverError):
    """A worker process that died in the middle of a run (killed, out of memory)."""


class SnowcoverWarning(UserWarning):
    """Something in an input was repaired or dropped; the result is still usable."""
