"""The method without GL: what the shaders compute, in numpy, and what a draw is made of.

    derive.py   the values the params leave to the scene (thickness, ring reach, noise tile)
    vertex.py   method 1's per-vertex snow on the CPU (§4.1.1, the paper's read-back way)
    support.py  the width of what holds the snow (thin parts carry a thin load)
    skydata.py  the occlusion map as the CPU reads it
    noise.py    the seeded 3D noise (§4.2), the GPU's volume and its numpy mirror
    truth.py    the snow's exposure measured against rays to the sky (``validate``)
    legend.py   a colour key beside a false-colour picture
"""
