"""Everything that touches OpenGL lives under this package, passes/, engine.py and renderer.py."""
