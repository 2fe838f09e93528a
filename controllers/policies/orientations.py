"""Tool orientations the scripted motions use, and the gripper's half-turn symmetry.

A rotation's columns are the tool frame's axes x1, y1, z1 in the base frame
(z1 the pointing axis, y1 the axis the fingers close along).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

POINT_DOWN = np.column_stack([[1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]])
"""z1 down, fingers closing along the base y axis."""
POINT_FORWARD = np.column_stack([[0, 0, -1.0], [0, 1.0, 0], [1.0, 0, 0]])
"""z1 along the base x axis, fingers closing along the base y axis."""
UP = np.array([0.0, 0.0, 1.0])
"""The base z axis, against gravity."""
HALF_TURN_Z1 = np.diag([-1.0, -1.0, 1.0])
"""A half turn of the tool about its own z1: the two fingers swap places."""


def about_z(angle_rad: float) -> np.ndarray:
    """Rotation (3, 3) by ``angle_rad`` about the base z axis."""
    return np.asarray(pin.exp3(np.array([0.0, 0.0, angle_rad])))


def grip_turned_with(body_rot: np.ndarray, grip: np.ndarray, current: np.ndarray) -> np.ndarray:
    """``grip`` (3, 3) turned about the base z axis by the yaw of a body's rotation
    ``body_rot`` (3, 3), as :func:`nearest_grip` to ``current``: the grasp of a prop
    that stands upright or lies flat, whichever way it is turned on the table."""
    yaw = float(np.arctan2(body_rot[1, 0], body_rot[0, 0]))
    return nearest_grip(about_z(yaw) @ grip, current)


def nearest_grip(rotation: np.ndarray, current: np.ndarray) -> np.ndarray:
    """``rotation`` (3, 3) or the same grip turned half about z1, whichever is nearer
    ``current`` (3, 3): the parallel gripper's two fingers are alike, so either
    closes the same way, and the nearer one never needs more than a quarter turn
    of roll (joint 7 starts at any angle)."""
    flipped = rotation @ HALF_TURN_Z1
    angle = np.linalg.norm(pin.log3(rotation @ current.T))
    angle_flipped = np.linalg.norm(pin.log3(flipped @ current.T))
    return flipped if angle_flipped < angle else rotation
