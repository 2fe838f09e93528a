"""Offscreen pictures of scenes, for docs and checks.

MuJoCo picks its OpenGL backend when it is first imported: set MUJOCO_GL
before anything imports mujoco (the CLI sets ``egl``). EGL needs Debian's
``libegl1`` and ``libgl1-mesa-dri`` (software rendering, no GPU needed);
``osmesa`` needs ``libosmesa6``.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
from PIL import Image

from scenes.errors import SceneError
from scenes.scene import Scene

DEFAULT_CAMERA = "user_view"


class RenderUnavailableError(SceneError):
    """No OpenGL context could be made for offscreen rendering."""


def render_scene(
    scene: Scene, camera: str = DEFAULT_CAMERA, width: int = 1280, height: int = 800
) -> np.ndarray:
    """An RGB picture (height, width, 3) uint8 of the scene's current state."""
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
        return renderer.render()


def save_png(pixels: np.ndarray, path: Path) -> None:
    """Write an RGB picture to a PNG file, creating its folder."""
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(pixels).save(path, format="PNG")
