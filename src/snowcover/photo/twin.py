"""A capture's snowy twins: one world, one occlusion map, every photo at its own pose.

A multi-view capture (``capture.read_capture``) and the scene's mesh, in the capture's
world, are turned together so that up is +y (``level``); each view is then drawn by its
PhotoCamera at its own (undistorted) size, its mesh drawn unlit and black, so that the
frame's colour is the snow's own light f_p C_s alone, and ``snow_over`` lays it over the
photo by the paper's blend C = f_p C_s + (1 - f_p) C_photo (§3.3). The snow is the same
in every view: the scene, its map and the noise (in the mesh's space) do not depend on
the camera. No GL here: the renderer is handed in.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError, ParamError
from ..scene import Mesh, Scene
from ..srgb import linear_to_srgb, srgb_to_linear, to_uint8
from .camera import PhotoCamera

#: Shortest up vector accepted (unitless).
MIN_UP_LENGTH = 1e-9
#: The cameras' right axes must spread over headings at least this much (second singular
#: value over the first, unitless) for the plane they span to tell up; else the mean up.
HEADINGS_SPREAD = 0.1
#: A camera within this many degrees (roll) of level about an up counts as level about it;
#: this share (ratio) of the cameras must be, for the cameras to say where up is.
LEVEL_ROLL_DEG, CAMERAS_LEVEL_SHARE = 10.0, 0.8
#: Cameras facing one way can only tell up from their up axes' mean, which leans with their
#: pitch: a convention's up within this many degrees of that mean is taken, else the mean.
MAX_MEAN_PITCH_DEG = 45.0
#: Vertices looked at per mesh to tell whether a camera sees the scene at all (count).
FRONT_CHECK_POINTS = 20_000
#: Black: an unlit black surface adds nothing to the frame's colour but its snow.
BLACK = (0.0, 0.0, 0.0, 1.0)


def cameras_up(capture) -> tuple[np.ndarray, float] | None:
    """The up the cameras say, and how far (degrees) the most rolled of them leans from it;
    None where they cannot say.

    People hold cameras without roll, so every camera's right axis (+x of its OpenCV axes)
    is level whatever its pitch: up is the direction they are all perpendicular to (the
    smallest singular vector of the right axes), signed as the mean of the cameras' up axes
    (-y). It is said where the right axes spread over headings (HEADINGS_SPREAD) and
    CAMERAS_LEVEL_SHARE of them lie within LEVEL_ROLL_DEG of level about it. With one
    heading the right axes leave up free about them: None."""
    poses = [np.asarray(v.camera_to_world, dtype=np.float64) for v in capture.views]
    mean = np.mean([-m[:3, 1] for m in poses], axis=0)
    rights = np.array([m[:3, 0] for m in poses])
    if len(rights) < 2 or np.linalg.norm(mean) < MIN_UP_LENGTH:
        return None
    _, sv, vt = np.linalg.svd(rights, full_matrices=True)
    if sv[1] < HEADINGS_SPREAD * sv[0]:
        return None
    up = vt[2] if vt[2] @ mean > 0 else -vt[2]
    roll = np.degrees(np.arcsin(np.clip(np.abs(rights @ up), 0.0, 1.0)))
    if np.mean(roll <= LEVEL_ROLL_DEG) < CAMERAS_LEVEL_SHARE:
        return None
    return up / np.linalg.norm(up), float(np.quantile(roll, CAMERAS_LEVEL_SHARE))


def choose_up(capture, given=None) -> tuple[np.ndarray, str]:
    """(up, said): the capture's world up, (3,) unit, and where it came from, in this order:
    ``given`` (--up); the file's own "up"; the cameras' (``cameras_up``); the convention of
    the file's tool (transforms.json: +z) where the cameras are level about it and their
    mean up axis within MAX_MEAN_PITCH_DEG of it; the cameras' mean up axis. ParamError
    where nothing is left (the cameras' up axes cancel out)."""
    if given is not None:
        u = np.asarray(given, dtype=np.float64).reshape(3)
        return u / max(np.linalg.norm(u), MIN_UP_LENGTH), "--up"
    if capture.up is not None:
        return np.asarray(capture.up, dtype=np.float64), "the file's \"up\""
    level = cameras_up(capture)
    if level is not None:
        return level[0], f"the cameras' (their right axes level about it within {level[1]:.1f}°)"
    poses = [np.asarray(v.camera_to_world, dtype=np.float64) for v in capture.views]
    mean = np.mean([-m[:3, 1] for m in poses], axis=0)
    if capture.convention is not None:
        c = np.asarray(capture.convention, dtype=np.float64)
        roll = np.degrees(np.arcsin(np.clip(np.abs(np.array([m[:3, 0] for m in poses]) @ c), 0.0, 1.0)))
        pitch = np.degrees(np.arccos(np.clip(c @ mean / max(np.linalg.norm(mean), MIN_UP_LENGTH), -1.0, 1.0)))
        if np.mean(roll <= LEVEL_ROLL_DEG) >= CAMERAS_LEVEL_SHARE and pitch <= MAX_MEAN_PITCH_DEG:
            return c, "transforms.json's convention, +z (the cameras are level about it but cannot say more)"
    if np.linalg.norm(mean) < MIN_UP_LENGTH:
        raise ParamError(f"{capture.root}: the cameras' up directions cancel out; give --up X,Y,Z")
    return mean / np.linalg.norm(mean), ("the cameras' mean up axis (they face one way"
                                         + (", and the convention's +z is not up for them)" if capture.convention
                                            is not None else ")"))


def rotation_to_y(up) -> np.ndarray:
    """(3, 3) float64, the shortest rotation taking the unit ``up`` to +y (Rodrigues)."""
    u = np.asarray(up, dtype=np.float64).reshape(3)
    if not np.all(np.isfinite(u)) or np.linalg.norm(u) < MIN_UP_LENGTH:
        raise ParamError(f"up must be a finite, non-zero X,Y,Z, not {tuple(u)}")
    u = u / np.linalg.norm(u)
    y = np.array([0.0, 1.0, 0.0])
    v, c = np.cross(u, y), float(u @ y)
    if c < -1.0 + 1e-12:  # upside down: half a turn about x
        return np.diag([1.0, -1.0, -1.0])
    vx = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return np.eye(3) + vx + vx @ vx / (1.0 + c)


@dataclass
class Twin:
    """What every view of a capture is drawn with.

    scene: the mesh turned y up, drawn unlit and black; rotation: (3, 3) capture world ->
    snowcover world; up: (3,) the capture's up that was turned to +y; views: the capture's;
    up_said: where up came from (``choose_up``), for the output and capture.json.
    """

    scene: Scene
    rotation: np.ndarray
    up: np.ndarray
    views: tuple
    up_said: str = "--up"

    def camera(self, view, K, size) -> PhotoCamera:
        """The PhotoCamera of ``view`` for an image of ``size`` (w, h) with intrinsics K
        (the undistorted image's)."""
        pose = np.eye(4)
        pose[:3, :3] = self.rotation @ np.asarray(view.camera_to_world)[:3, :3]
        pose[:3, 3] = self.rotation @ np.asarray(view.camera_to_world)[:3, 3]
        return PhotoCamera.from_pose(K, size, pose)


def level(capture, scene, up=None) -> Twin:
    """The Twin of ``capture`` and its ``scene`` (in the capture's world): up (3,) in that
    world, or None for ``choose_up``'s. Each mesh is copied unlit and black, turned y up.
    InputError when the scene lies behind every camera (poses world-to-camera where
    camera-to-world was meant, or a mesh in another frame)."""
    from ..splat.gaussians import is_splat_scene

    u, said = choose_up(capture, up)
    r = rotation_to_y(u)
    if is_splat_scene(scene):  # a splat: its Gaussians turned, black
        twin = Twin(scene.turned(r, dark=True), r, u / np.linalg.norm(u), tuple(capture.views), said)
        check_in_front(twin, capture.root)
        return twin
    meshes = []
    for m in scene.meshes:
        dark = Mesh(np.asarray(m.positions, np.float64) @ r.T, m.faces, np.asarray(m.normals, np.float64) @ r.T,
                    colors=BLACK, uvs=m.uvs, texture=m.texture, alpha_cutoff=m.alpha_cutoff,  # (cut-outs kept)
                    double_sided=m.double_sided, unlit=True, name=m.name)
        meshes.append(dark)
    shelter = tuple(Mesh(np.asarray(m.positions, np.float64) @ r.T, m.faces, name=m.name) for m in scene.shelter)
    level_scene = Scene(meshes, source=scene.source, unit=scene.unit, shelter=shelter)
    twin = Twin(level_scene, r, u / np.linalg.norm(u), tuple(capture.views), said)
    check_in_front(twin, capture.root)
    return twin


def check_in_front(twin: Twin, source) -> None:
    """InputError naming ``source`` unless some camera has some of the scene in front of
    it (z > 0 in its OpenCV axes)."""
    every = twin.scene.all_positions()
    pts = every[:: max(1, len(every) // FRONT_CHECK_POINTS)]
    for v in twin.views:
        c2w = np.asarray(v.camera_to_world, dtype=np.float64)
        rot, eye = twin.rotation @ c2w[:3, :3], twin.rotation @ c2w[:3, 3]
        if np.any((pts - eye) @ rot[:, 2] > 0):
            return
    raise InputError(source, f"the mesh lies behind every one of the {len(twin.views)} cameras: are the poses "
                             "world-to-camera where camera-to-world is meant, or is the mesh in another frame?")


def snow_over(frame, image) -> np.ndarray:
    """(h, w, 3) uint8 sRGB: the photo with the snow of ``frame`` over it.

    frame: drawn by the view's PhotoCamera of a Twin's scene (black, unlit), so its colour
    is f_p C_s; image: (h, w, 3) uint8 sRGB, the (undistorted) photo. Where f_p = 0 the
    photo's bytes are kept; elsewhere C = f_p C_s + (1 - f_p) C_photo, in linear light.
    """
    img = np.asarray(image)[..., :3]
    if img.shape[:2] != frame.color.shape[:2]:
        raise ParamError(f"snow_over: frame {frame.size} and photo {img.shape[1]}×{img.shape[0]} differ in size")
    snowy = frame.snow > 0.0
    out = img.copy()
    fp = frame.snow[snowy][:, None].astype(np.float32)
    photo = srgb_to_linear(img[snowy].astype(np.float32) / np.float32(255.0))
    out[snowy] = to_uint8(linear_to_srgb(frame.color[snowy] + (1.0 - fp) * photo))
    return out
