"""Offscreen pictures of scenes, for docs and checks.

MuJoCo picks its OpenGL backend when it is first imported: set MUJOCO_GL
before anything imports mujoco (the CLI sets ``egl``). EGL needs Debian's
``libegl1`` and ``libgl1-mesa-dri`` (software rendering, no GPU needed);
``osmesa`` needs ``libosmesa6``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from PIL import Image

from scenes.errors import SceneError
from scenes.scene import Scene

DEFAULT_CAMERA = "user_view"


ARROW_WIDTH_M = 0.006


class RenderUnavailableError(SceneError):
    """No OpenGL context could be made for offscreen rendering."""


@dataclass(frozen=True)
class Arrow:
    """An arrow drawn over the scene: from ``origin`` (3,) along ``vector`` (3,), base frame [m]."""

    origin: np.ndarray
    vector: np.ndarray
    rgba: tuple[float, float, float, float]


@dataclass(frozen=True)
class Rod:
    """A cylinder drawn into the scene from ``start`` (3,) to ``end`` (3,), base frame
    [m], of ``radius_m``: a line when thin, a disc when short and wide."""

    start: np.ndarray
    end: np.ndarray
    radius_m: float
    rgba: tuple[float, float, float, float]


def render_scene(
    scene: Scene,
    camera: str = DEFAULT_CAMERA,
    width: int = 1280,
    height: int = 800,
    arrows: Sequence[Arrow] = (),
    rods: Sequence[Rod] = (),
) -> np.ndarray:
    """An RGB picture (height, width, 3) uint8 of the scene's current state, with
    ``arrows`` and ``rods``."""
    model = scene.model
    cameras = [model.camera(i).name for i in range(model.ncam)]
    if camera not in cameras:
        raise SceneError(f"unknown camera {camera!r}; valid cameras: {', '.join(cameras)}")
    max_width, max_height = model.vis.global_.offwidth, model.vis.global_.offheight
    if not (0 < width <= max_width and 0 < height <= max_height):
        raise SceneError(f"picture size {width}x{height} is outside 1x1 ... {max_width}x{max_height}")
    try:
        renderer = mujoco.Renderer(model, height=height, width=width)
    except Exception as error:  # MuJoCo raises several types, depending on the backend
        raise RenderUnavailableError(
            f"offscreen rendering failed ({error}); with MUJOCO_GL=egl install Debian's "
            "libegl1 and libgl1-mesa-dri, with MUJOCO_GL=osmesa install libosmesa6"
        ) from error
    with renderer:
        renderer.update_scene(scene.data, camera=camera)
        for arrow in arrows:
            start = np.asarray(arrow.origin, dtype=float)
            end = start + np.asarray(arrow.vector)
            _add_connector(renderer.scene, mujoco.mjtGeom.mjGEOM_ARROW, start, end, ARROW_WIDTH_M, arrow.rgba)
        for rod in rods:
            start, end = np.asarray(rod.start, dtype=float), np.asarray(rod.end, dtype=float)
            _add_connector(renderer.scene, mujoco.mjtGeom.mjGEOM_CYLINDER, start, end, rod.radius_m, rod.rgba)
        return renderer.render()


def _add_connector(
    mjv_scene: mujoco.MjvScene,
    kind: mujoco.mjtGeom,
    start: np.ndarray,
    end: np.ndarray,
    width_m: float,
    rgba: tuple[float, float, float, float],
) -> None:
    if mjv_scene.ngeom >= mjv_scene.maxgeom:
        raise SceneError(f"no room for more than {mjv_scene.maxgeom} geoms in the picture")
    geom = mjv_scene.geoms[mjv_scene.ngeom]
    mujoco.mjv_initGeom(geom, kind, np.zeros(3), np.zeros(3), np.eye(3).ravel(), np.array(rgba))
    mujoco.mjv_connector(geom, kind, width_m, start, end)
    mjv_scene.ngeom += 1


def save_png(pixels: np.ndarray, path: Path, colors: int | None = None) -> None:
    """Write an RGB picture to a PNG file, creating its folder; with ``colors``, in a
    palette of that many (median cut, no dither: a picture for a web page at less than
    half the bytes)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    image = Image.fromarray(pixels)
    if colors is not None:
        image = image.quantize(colors, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    image.save(path, format="PNG")
