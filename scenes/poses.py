"""Body poses against their parents' and back, many at once (numpy, wxyz quaternions).

The 3D view sends each body of the arm in its parent's frame (server/live/viewer.py):
there a hinge link's position never changes and the gripper's whole pose only when its
fingers move, so a moving arm sends one orientation per link. A simulated participant
puts the world poses back together from them (server/bot/mirror.py).
"""

from __future__ import annotations

import numpy as np


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The products a b of (n, 4) wxyz quaternions, row by row."""
    aw, ax, ay, az = a.T
    bw, bx, by, bz = b.T
    return np.stack(
        (
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ),
        axis=-1,
    )


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    """The inverse turns of (n, 4) unit wxyz quaternions."""
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(n, 3) vectors turned by (n, 4) unit wxyz quaternions, row by row."""
    w, u = q[:, :1], q[:, 1:]
    t = 2.0 * _cross(u, v)
    return v + w * t + _cross(u, t)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row by row, as np.cross (which costs several times more on a handful of rows)."""
    ax, ay, az = a.T
    bx, by, bz = b.T
    return np.stack((ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx), axis=-1)


def relative(
    positions: np.ndarray, wxyzs: np.ndarray, parent_positions: np.ndarray, parent_wxyzs: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The poses (n, 3) and (n, 4) of bodies in their parents' frames, from all of them
    in one frame."""
    inverse = quat_conjugate(parent_wxyzs)
    return rotate(inverse, positions - parent_positions), quat_multiply(inverse, wxyzs)


def composed(
    parent_positions: np.ndarray, parent_wxyzs: np.ndarray, positions: np.ndarray, wxyzs: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The poses of bodies given in their parents' frames, in the frame the parents' poses
    are given in (the inverse of :func:`relative`)."""
    return parent_positions + rotate(parent_wxyzs, positions), quat_multiply(parent_wxyzs, wxyzs)
