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


class MissingExtra(SnowcoverError):
    """An optional package that is not installed, or does not load: what needs it, and the
    extra that installs it (raised by extras.require, the one place that says so).

    what: what needs it ("writing USD"); package: the distribution ("usd-core"); extra:
    the extra ("usd"); path: the file being read or written, if any; cause: why an
    installed package did not load; instead: what to do without it."""

    def __init__(self, what: str, package: str, extra: str, path=None, cause: str | None = None,
                 instead: str | None = None):
        self.what, self.package, self.extra = what, package, extra
        self.path = None if path is None else str(path)
        text = f"{what} needs {package}: pip install 'snowcover[{extra}]'"
        if cause:
            text += f" ({package} is installed but does not load: {cause})"
        if instead:
            text += f" ({instead})"
        super().__init__(text if self.path is None else f"{self.path}: {text}")


class ClusterError(SnowcoverError):
    """A Ray cluster that cannot be reached or joined (dataset --ray)."""


class WorkerError(SnowcoverError):
    """A worker process that died in the middle of a run (killed, out of memory)."""


class SnowcoverWarning(UserWarning):
    """Something in an input was repaired or dropped; the result is still usable."""
