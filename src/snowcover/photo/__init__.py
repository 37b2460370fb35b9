"""Snow on photographs: RGB-D photos turned into geometry the renderer can draw.

``rgbd``: a depth map back-projected to a mesh on its pixel grid, cut at depth
discontinuities; ``gravity``: the up direction found as the normal of the dominant plane
below the camera. Pure numpy (and scikit-image for RANSAC); no GL. Import the submodules
directly: this package imports nothing heavy.
"""
