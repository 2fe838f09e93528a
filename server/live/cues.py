"""What a person beside the table sees and a flat picture loses: the cues the view adds.

Two cues, found by ray casts in the physics (``mujoco.mj_ray``) of the process
that steps it, the same for every control system:

- the **drop**: the point on the first surface straight below the pinch point
  (the table, a plate, a prop, the floor), where the pinch's shadow would fall
  under a lamp overhead. The robot is not a surface here, nor is what the jaws
  hold: the drop says where the held object would go.
- the **jaws**: the segment across the pinch point along which the fingers
  close, from one pad's face to the other's, and whether something of the
  world (a prop, the furniture) lies between the pads: a grid of rays from one
  pad's face to the other's. The robot is not something: the rotation task's
  laser pointer is modelled as part of the gripper (welded to it; the fingers
  pass through it), so it does not count, and in that task nothing is grasped.

Rays cost tens of microseconds each on a loaded machine, so the jaw rays are
cast only when some geom of the world comes within reach of the pads (their
bounding spheres, checked in one numpy expression).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from scenes.robot import PINCH_SITE
from server.live.scene_meshes import VISIBLE_GROUPS

PADS = ("pad_left", "pad_right")
"""The finger pads' geoms (scenes/assets/gen3.xml): boxes whose faces meet when closed."""
ROBOT_GROUP = 2
"""The robot's geom group (scenes/assets/gen3.xml), which the rays pass through."""
DOWN = np.array([0.0, 0.0, -1.0])
PAD_RAYS_PER_SIDE = 3
"""Rays across each of the pad face's two sides: a 3 x 3 grid, so that a thin
object between the pads' edges (the cabinet's handle, a banana held at its tip)
is found, not only one at the pad's middle."""
PAD_EDGE_MARGIN = 0.85
"""The grid spans this fraction of the pad face (a ray exactly at an edge grazes)."""
RAY_BACKSET_M = 0.001
"""Jaw rays start this far inside their pad (1.5 mm thick), so that an object
pressed into the pad's face is still in front of the ray."""


@dataclass(frozen=True)
class Cues:
    """The cues at one tick, base frame [m].

    ``pinch`` (3,); ``drop`` (3,) the surface point straight below it and
    ``drop_normal`` (3,) that surface's normal, both None when nothing is below;
    ``jaw_ends`` (2, 3) the closing segment across the pinch, from the left
    pad's face to the right's (one point when they touch); ``closing`` (3,) the
    unit vector from the left pad toward the right; ``between``: something of the
    world lies between the pads; ``held_body``: the body found there (-1: none)."""

    pinch: np.ndarray
    drop: np.ndarray | None
    drop_normal: np.ndarray | None
    jaw_ends: np.ndarray
    closing: np.ndarray
    between: bool
    held_body: int


class CueFinder:
    """Finds the cues in one compiled scene (its model's pinch site and pads)."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = model
        self._pinch = model.site(PINCH_SITE).id
        self._pads = tuple(model.geom(name).id for name in PADS)
        world = [group in VISIBLE_GROUPS and group != ROBOT_GROUP for group in range(6)]
        self._world_groups = np.array(world, dtype=np.uint8)  # mj_ray's geom groups
        # The geoms the jaw rays can meet, with their bounding spheres (planes, whose
        # radius is 0 for infinite, are left out: no plane fits between the pads)
        seen = np.array(world)[model.geom_group] & (model.geom_rgba[:, 3] > 0) & (model.geom_rbound > 0)
        self._world_geoms = np.flatnonzero(seen)
        self._world_rbound = model.geom_rbound[self._world_geoms]
        self._geom_hit = np.zeros(1, dtype=np.int32)
        self._normal = np.zeros(3)

    def find(self, data: mujoco.MjData) -> Cues:
        """The cues in ``data``, whose geom poses must be current (after mj_kinematics,
        mj_forward or Scene.step)."""
        pinch = data.site_xpos[self._pinch].copy()
        jaw_ends, closing, held_body = self._jaws(data, pinch)
        drop, normal = self._drop(data, pinch, held_body)
        return Cues(pinch, drop, normal, jaw_ends, closing, held_body >= 0, held_body)

    def _drop(
        self, data: mujoco.MjData, pinch: np.ndarray, held_body: int
    ) -> tuple[np.ndarray | None, np.ndarray | None]:
        distance = mujoco.mj_ray(
            self.model, data, pinch, DOWN, self._world_groups, 1, held_body, self._geom_hit, self._normal
        )
        if distance < 0:
            return None, None
        return pinch + distance * DOWN, self._normal.copy()

    def _jaws(self, data: mujoco.MjData, pinch: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
        """The closing segment across ``pinch`` (2, 3), the closing direction (3,) and
        the body between the pads that the most rays hit (-1: none)."""
        left, right = self._pads
        across = data.geom_xpos[right] - data.geom_xpos[left]  # the centres, never closer than 3 mm
        closing = across / float(np.linalg.norm(across))
        frame = data.geom_xmat[left].reshape(3, 3)
        axis = int(np.argmax(np.abs(frame.T @ closing)))  # the pad's axis normal to its face
        half = self.model.geom_size[left]
        face_left = data.geom_xpos[left] + half[axis] * closing
        face_right = data.geom_xpos[right] - self.model.geom_size[right][axis] * closing
        ends = np.array([pinch + closing * ((face - pinch) @ closing) for face in (face_left, face_right)])
        gap = float((face_right - face_left) @ closing)
        middle, reach = (face_left + face_right) / 2, gap / 2 + float(np.linalg.norm(half))
        apart = np.linalg.norm(data.geom_xpos[self._world_geoms] - middle, axis=1)
        if gap <= 0.0 or not (apart < reach + self._world_rbound).any():
            return ends, closing, -1
        hits: dict[int, int] = {}
        sides = [i for i in range(3) if i != axis]
        steps = np.linspace(-PAD_EDGE_MARGIN, PAD_EDGE_MARGIN, PAD_RAYS_PER_SIDE)
        corner = face_left - RAY_BACKSET_M * closing
        across_face = frame[:, sides] * half[sides]  # (3, 2) the face's two half-sides
        for a in steps:
            for b in steps:
                body = self._between(data, corner + across_face @ (a, b), closing, gap + RAY_BACKSET_M)
                if body >= 0:
                    hits[body] = hits.get(body, 0) + 1
        return ends, closing, max(hits, key=lambda body: hits[body]) if hits else -1

    def _between(self, data: mujoco.MjData, start: np.ndarray, closing: np.ndarray, reach_m: float) -> int:
        """The body whose geom of the world a ray from ``start`` along ``closing``
        meets before ``reach_m`` (-1: none)."""
        distance = mujoco.mj_ray(
            self.model, data, start, closing, self._world_groups, 1, -1, self._geom_hit, None
        )
        if distance < 0 or distance >= reach_m:
            return -1
        return int(self.model.geom_bodyid[self._geom_hit[0]])
