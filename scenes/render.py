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


def render_scene(
    scene: Scene,
    camera: str = DEFAULT_CAMERA,
    width: int = 1280,
    height: int = 800,
    arrows: Sequence[Arrow] = (),
) -> np.ndarray:
    """An RGB picture (height, width, 3) uint8 of the scene's current state, with ``arrows``."""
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
            _add_arrow(renderer.scene, arrow)
        return renderer.render()


def _add_arrow(mjv_scene: mujoco.MjvScene, arrow: Arrow) -> None:
    if mjv_scene.ngeom >= mjv_scene.maxgeom:
        raise SceneError(f"no room for more than {mjv_scene.maxgeom} geoms in the picture")
    geom = mjv_scene.geoms[mjv_scene.ngeom]
    mujoco.mjv_initGeom(
        geom, mujoco.mjtGeom.mjGEOM_ARROW, np.zeros(3), np.zeros(3), np.eye(3).ravel(), np.array(arrow.rgba)
    )
    start = np.asarray(arrow.origin, dtype=float)
    mujoco.mjv_connector(
        geom, mujoco.mjtGeom.mjGEOM_ARROW, ARROW_WIDTH_M, start, start + np.asarray(arrow.vector)
    )
    mjv_scene.ngeom += 1


def save_png(pixels: np.ndarray, path: Path) -> None:
    """Write an RGB picture to a PNG file, creating its folder."""
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(pixels).save(path, format="PNG")
