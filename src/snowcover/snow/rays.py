"""Rays to the sky through a cone, cast with a real ray engine: what truth.py measures with.

``cone_directions`` spreads directions evenly over the cone of the snow's fall; a
:class:`Sky` says whether a ray meets the scene before it leaves: the opaque meshes, and a
cut-out mesh (a leaf card) only where its coverage reaches the mesh's alpha cutoff, as the
renderer's occlusion map sees it. Embree through trimesh's ray module (``embreex``). No GL.
"""

from __future__ import annotations

import math

import numpy as np

#: A ray starts this far above its surface point, along the normal and up, in scene radii,
#: so it does not hit the face it starts on.
RAY_OFFSET_RADII = 2e-5
#: Most cut-out texels (a leaf card's transparent part) one ray goes on through; a ray
#: still crossing them after that many counts as blocked (``Sky.cut_short`` counts them).
MAX_CUTOUT_CROSSINGS = 64


def cone_directions(up, spread_deg: float, count: int) -> np.ndarray:
    """(count, 3) float64 unit directions spread evenly over the cone of half-angle
    ``spread_deg`` round ``up`` (uniform in solid angle: a Fibonacci spiral on the cap);
    one direction, ``up``, when the spread is 0."""
    up = np.asarray(up, dtype=np.float64)
    up = up / np.linalg.norm(up)
    if spread_deg <= 0.0 or count <= 1:
        return up[None, :]
    k = np.arange(count) + 0.5
    cos_max = math.cos(math.radians(spread_deg))
    z = 1.0 - (1.0 - cos_max) * k / count
    phi = k * math.pi * (3.0 - math.sqrt(5.0))
    r = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    local = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)
    a = np.array([1.0, 0.0, 0.0]) if abs(up[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(up, a)
    x /= np.linalg.norm(x)
    y = np.cross(up, x)
    return local @ np.stack([x, y, up])


def _embree(parts):
    """A trimesh ray intersector (Embree) over the (positions, faces) pairs ``parts``."""
    import trimesh

    from ..extras import require

    RayMeshIntersector = require("validate").RayMeshIntersector
    return RayMeshIntersector(trimesh.util.concatenate([trimesh.Trimesh(p, f, process=False) for p, f in parts]))


class Sky:
    """What blocks a ray to the sky: the opaque meshes, and the cut-out meshes (leaf cards,
    ``Mesh.alpha_cutoff`` set) hit only where their coverage (colour alpha times the
    texture's alpha, bilinear at full resolution with wrapping, as the renderer's cut-out
    test) reaches the cutoff. A ray that meets a cut-out texel goes on from just past it,
    up to MAX_CUTOUT_CROSSINGS times; one still crossing then counts as blocked, and
    ``cut_short`` counts it. No GL here."""

    def __init__(self, scene, transforms=None):
        """``transforms``: per mesh of ``scene`` a (4, 4) rigid object-to-world matrix or
        None (a snowfall's Pose.transforms); None: the meshes as they lie."""
        transforms = transforms or [None] * len(scene.meshes)
        opaque, cards = [], []
        for m, t in zip(scene.meshes, transforms):
            p = np.asarray(m.positions, np.float64)
            if t is not None:
                t = np.asarray(t, np.float64)
                p = p @ t[:3, :3].T + t[:3, 3]
            (opaque if m.alpha_cutoff is None else cards).append((m, p))
        self.opaque = _embree([(p, m.faces) for m, p in opaque]) if opaque else None
        self.cards = _embree([(p, m.faces) for m, p in cards]) if cards else None
        self.step = RAY_OFFSET_RADII * scene.radius  # how far past a cut-out texel a ray goes on
        self.cut_short = 0  # rays stopped after MAX_CUTOUT_CROSSINGS cut-out texels
        if cards:  # per card face: its corners (F, 3, 3), uvs (F, 3, 2), colour alphas (F, 3), mesh
            f = [m.faces.astype(np.int64) for m, _ in cards]
            self._corners = np.concatenate([p[fi] for (_, p), fi in zip(cards, f)])
            self._uv = np.concatenate([(m.uvs if m.uvs is not None and m.texture is not None
                                        else np.zeros((len(p), 2), np.float32))[fi] for (m, p), fi in zip(cards, f)])
            self._alpha = np.concatenate([m.colors[fi, 3] for (m, _), fi in zip(cards, f)]).astype(np.float64)
            self._mesh = np.concatenate([np.full(len(fi), i) for i, fi in enumerate(f)])
            self._cutoff = np.array([m.alpha_cutoff for m, _ in cards], np.float64)
            self._maps = [m.texture[..., 3].astype(np.float32) / 255.0 if m.texture is not None and m.uvs is not None
                          else None for m, _ in cards]

    def blocked(self, origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """(k,) bool: whether each ray from ``origins`` (k, 3) along unit ``directions``
        (k, 3), float64 world, meets something before it leaves the scene."""
        k = len(origins)
        out = self.opaque.intersects_any(origins, directions) if self.opaque is not None else np.zeros(k, bool)
        if self.cards is None:
            return out
        ray = np.flatnonzero(~out)  # the order along a ray to the sky does not matter: any solid hit blocks
        o, d = origins[ray], directions[ray]
        for _ in range(MAX_CUTOUT_CROSSINGS + 1):
            tri = self.cards.intersects_first(o, d)
            hit = tri >= 0
            ray, o, d, tri = ray[hit], o[hit], d[hit], tri[hit]
            if not len(ray):
                return out
            t, bary = _barycentric(self._corners[tri], o, d)
            solid = self.coverage(tri, bary) >= self._cutoff[self._mesh[tri]]
            out[ray[solid]] = True
            ray, o, d, t = ray[~solid], o[~solid], d[~solid], t[~solid]
            o = o + (np.maximum(t, 0.0) + self.step)[:, None] * d
        out[ray] = True  # still crossing cut-outs after the bound: counted as blocked
        self.cut_short += len(ray)
        return out

    def coverage(self, tri: np.ndarray, bary: np.ndarray) -> np.ndarray:
        """(k,) float64: the cut-out coverage at barycentric ``bary`` (k, 3) of card faces
        ``tri`` (k,): colour alpha times texture alpha, as ``surface_common.glsl``'s
        ``material()`` and ``sky.glsl`` test it."""
        cover = np.einsum("ij,ij->i", bary, self._alpha[tri])
        uv = np.einsum("ij,ijk->ik", bary, self._uv[tri])
        mesh = self._mesh[tri]
        for i, alpha in enumerate(self._maps):
            sel = mesh == i
            if alpha is not None and sel.any():
                cover[sel] *= texture_alpha(alpha, uv[sel])
        return cover


def _barycentric(corners: np.ndarray, o: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ray parameter t (k,) and barycentrics (k, 3), clipped to the triangle, where rays
    ``o`` + t ``d`` (k, 3) meet the planes of triangles ``corners`` (k, 3, 3) (Moeller and
    Trumbore, float64)."""
    a, e1, e2 = corners[:, 0], corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
    pv = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, pv)
    inv = 1.0 / np.where(np.abs(det) > 0.0, det, 1.0)
    tv = o - a
    u = np.einsum("ij,ij->i", tv, pv) * inv
    qv = np.cross(tv, e1)
    v = np.einsum("ij,ij->i", d, qv) * inv
    t = np.einsum("ij,ij->i", e2, qv) * inv
    bary = np.clip(np.stack([1.0 - u - v, u, v], axis=1), 0.0, 1.0)  # Embree's hit, a float32 ulp off
    return t, bary / bary.sum(axis=1, keepdims=True)  # one of three summing to 1 is >= 1/3: never 0


def texture_alpha(alpha: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """(k,) float64 in [0, 1]: ``alpha`` (h, w) float32, top row first, at texture
    coordinates ``uv`` (k, 2) (OpenGL's: v up), bilinear between texel centres and
    wrapping, as the renderer samples a mesh's texture at level 0."""
    h, w = alpha.shape
    x = np.asarray(uv[:, 0], np.float64) * w - 0.5
    y = (1.0 - np.asarray(uv[:, 1], np.float64)) * h - 0.5  # the image's rows run down, v up
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = x - x0, y - y0
    x0, y0 = x0.astype(np.int64) % w, y0.astype(np.int64) % h
    x1, y1 = (x0 + 1) % w, (y0 + 1) % h
    top = alpha[y0, x0] * (1.0 - fx) + alpha[y0, x1] * fx
    bottom = alpha[y1, x0] * (1.0 - fx) + alpha[y1, x1] * fx
    return top * (1.0 - fy) + bottom * fy
