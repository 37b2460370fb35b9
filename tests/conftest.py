"""Shared fixtures: one headless renderer for the whole session, checked for GL errors."""

import pytest

from snowcover import Renderer


@pytest.fixture(scope="session")
def session_renderer():
    r = Renderer((96, 64))
    yield r
    r.release()


@pytest.fixture
def renderer(session_renderer):
    """The session renderer; the test fails if it leaves a GL error behind."""
    assert session_renderer.gl_error() == "GL_NO_ERROR"
    yield session_renderer
    assert session_renderer.gl_error() == "GL_NO_ERROR"
