"""The Point and Go frames (paper, Methods), from the tool frame [x1 y1 z1].

- Frame 2: frame 1 rotated about z1 by theta_align, so z2 = z1.
- z3: z2 projected onto the base's horizontal plane, normalised: the
  direction Point and Go translates in ("where the gripper points").
- y3: vertical, through the wrist centre: the axis of the sweep.
"""

from __future__ import annotations

import math

import numpy as np

UP = np.array([0.0, 0.0, 1.0])
"""The base's z axis; also y3."""


def frame2_axes(tool_rot: np.ndarray, theta_align_rad: float) -> tuple[np.ndarray, np.ndarray]:
    """x2 and y2 (3,), base frame, of the tool rotation (3, 3) turned about z1 by theta_align."""
    c, s = math.cos(theta_align_rad), math.sin(theta_align_rad)
    (r00, r01, _), (r10, r11, _), (r20, r21, _) = tool_rot.tolist()
    x2 = np.array([c * r00 + s * r01, c * r10 + s * r11, c * r20 + s * r21])  # c x1 + s y1
    y2 = np.array([c * r01 - s * r00, c * r11 - s * r10, c * r21 - s * r20])  # c y1 - s x1
    return x2, y2


def level_theta_align(tool_rot: np.ndarray) -> float:
    """The theta_align [rad] that makes x2 horizontal with y2 pointing up (y2_z >= 0).

    x2_z = cos(t) x1_z + sin(t) y1_z = 0 has two solutions; this one gives
    y2_z = sqrt(x1_z^2 + y1_z^2). When z1 is vertical every x2 is
    horizontal and this returns 0.
    """
    x1z, y1z = tool_rot[2, 0], tool_rot[2, 1]
    return math.atan2(-x1z, y1z) if math.hypot(x1z, y1z) > 1e-12 else 0.0


def horizontal_direction(vector: np.ndarray, min_length: float) -> np.ndarray | None:
    """``vector`` projected onto the horizontal plane and normalised, or None when the
    projection is shorter than ``min_length`` (the vector is nearly vertical)."""
    x, y, _ = vector.tolist()
    length = math.hypot(x, y)
    if length < min_length:
        return None
    return np.array([x / length, y / length, 0.0])
