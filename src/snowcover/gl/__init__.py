"""Everything that touches OpenGL lives under this package, passes/ and renderer.py."""
