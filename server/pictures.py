"""Pictures of the control systems' frames on the robot, and of the view's cues, for the
docs and the tutorials."""

from __future__ import annotations

import numpy as np

from controllers import ControlSystem
from controllers.frames import UP
from scenes.render import Arrow, Rod
from server.live.cue_nodes import (
    DROP_COLOR,
    DROP_LINE_THICKNESS_M,
    DROP_MARK_LIFT_M,
    DROP_MARK_OPACITY,
    DROP_MARK_RADIUS_M,
    JAW_COLORS,
    JAW_THICKNESS_M,
    jaw_line_ends,
)
from server.live.cues import Cues

AXIS_LENGTH_M = 0.16
RED, GREEN, BLUE = (0.9, 0.15, 0.1, 1.0), (0.1, 0.75, 0.2, 1.0), (0.15, 0.35, 0.95, 1.0)


def frame_arrows(system: ControlSystem) -> list[Arrow]:
    """The frames a system's modes act in, as arrows at its current pose.

    Point and Go: x2 (red) at the pinch point, z3 (blue), where translation
    goes, and y3 (green), the vertical sweep axis through the wrist centre.
    Cartesian: the tool axes x1, y1, z1 (red, green, blue) that its rotation
    mode turns about. SCL: none (its learned map moves the whole arm, in no
    frame a picture could show).
    """
    if system.name == "scl":
        return []
    status = system.status()
    pinch = status.pinch_pos
    if system.name == "cartesian":
        return [
            Arrow(pinch, AXIS_LENGTH_M * status.tool_rot[:, i], color)
            for i, color in enumerate((RED, GREEN, BLUE))
        ]
    z3 = (
        status.z3
        if status.z3 is not None
        else status.overlays[0].vector / np.linalg.norm(status.overlays[0].vector)
    )
    return [
        Arrow(pinch, AXIS_LENGTH_M * status.x2, RED),
        Arrow(pinch, 1.6 * AXIS_LENGTH_M * z3, BLUE),
        Arrow(status.wrist_center, 1.4 * AXIS_LENGTH_M * UP, GREEN),
    ]


def cue_rods(cues: Cues) -> list[Rod]:
    """The view's cues (server/live/cue_nodes.py) as the view draws them: the drop line
    and its disc on the surface below, the jaw line (yellow and thicker while something
    is between the pads)."""
    rods = [Rod(*jaw_line_ends(cues), JAW_THICKNESS_M[cues.between] / 2, _rgba(JAW_COLORS[cues.between]))]
    if cues.drop is not None and cues.drop_normal is not None:
        rods.append(Rod(cues.pinch, cues.drop, DROP_LINE_THICKNESS_M / 2, _rgba(DROP_COLOR)))
        disc = cues.drop + DROP_MARK_LIFT_M * cues.drop_normal
        rods.append(Rod(cues.drop, disc, DROP_MARK_RADIUS_M, _rgba(DROP_COLOR, DROP_MARK_OPACITY)))
    return rods


def _rgba(rgb: tuple[int, int, int], alpha: float = 1.0) -> tuple[float, float, float, float]:
    """A viser colour (0-255) as MuJoCo's (0-1)."""
    return (rgb[0] / 255, rgb[1] / 255, rgb[2] / 255, alpha)
