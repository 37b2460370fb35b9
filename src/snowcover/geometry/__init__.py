"""The mesh repairs, no GL: normals smooth within a crease angle (normals.py), faces wound
alike (orient.py, by volume or by what the sky sees: visibility.py), and conforming
refinement to a longest edge (refine.py)."""
