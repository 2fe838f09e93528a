"""The cues (server/live/cues.py) as nodes of a viser scene, the same for every system.

- ``/cues/drop_line``: a thin dark line from the pinch point straight down to
  the surface below it, and ``/cues/drop_mark``, a dark disc lying on that
  surface: the pinch's shadow under a lamp overhead.
- ``/cues/jaw_line``: the line along which the fingers close, through the
  pinch point, from pad to pad and on through both fingers, so that its ends
  stand out of the fingers' backs as marks even while a held object hides
  its middle; thin and light blue while nothing is between the pads, twice as
  thick and yellow while something is (width and brightness both change, so
  that it does not rest on telling colours apart).

The nodes are made once and then only moved; a frame that changes none of them
sends nothing for them, and none of their properties is set again unchanged (viser
compares each it is given: a frame's largest cost after the poses). Call :meth:`show`
inside the viewer's ``atomic()`` block.
"""

from __future__ import annotations

import mujoco
import numpy as np
import viser

from server.live.cues import Cues

DROP_COLOR = (45, 45, 50)
DROP_LINE_THICKNESS_M = 0.002
DROP_MARK_RADIUS_M = 0.012
"""About the size of the pads' footprint seen from above (2 x 2 cm)."""
DROP_MARK_OPACITY = 0.6
DROP_MARK_LIFT_M = 0.0015
"""The disc floats this far above its surface, so the two never flicker into each other."""
JAW_COLORS = {False: (110, 200, 235), True: (255, 205, 0)}
"""Light blue while the jaws are empty (seen on the black gripper, the wall and the
table alike), yellow while something is between them."""
JAW_THICKNESS_M = {False: 0.004, True: 0.008}
JAW_OVERHANG_M = 0.025
"""How far the jaw line goes on past each pad's face: through the finger (15 mm of
pad and finger, scenes/assets/gen3.xml) and 10 mm out of its back."""
MOVED_M = 1e-4
"""A node that moved less than this is not sent again (a tenth of a millimetre)."""
RESHAPED_M = 5e-4
"""A line whose length changed less than this keeps its shape (half a millimetre): an
arm that moves sends the lines' poses, and their points only when a length changes."""


class CueNodes:
    """The cue nodes of one viser scene. Each line is drawn in a frame of its own, along
    its z axis from the pinch point: moving it is a pose (cheap for the page), and its
    points are sent again only when its length changes (the pinch's height, the
    gripper's opening)."""

    def __init__(self, scene: viser.SceneApi) -> None:
        no_segment = np.zeros((1, 2, 3), dtype=np.float32)
        self.drop_line = scene.add_line_segments(
            "/cues/drop_line", no_segment, DROP_COLOR, thickness=DROP_LINE_THICKNESS_M, visible=False
        )
        self.drop_mark = scene.add_cylinder(
            "/cues/drop_mark",
            radius=DROP_MARK_RADIUS_M,
            height=0.001,
            color=DROP_COLOR,
            opacity=DROP_MARK_OPACITY,
            cast_shadow=False,
            receive_shadow=False,
            visible=False,
        )
        self.jaw_line = scene.add_line_segments(
            "/cues/jaw_line", no_segment, JAW_COLORS[False], thickness=JAW_THICKNESS_M[False], visible=False
        )
        self._drop_sent: Cues | None = None
        """The cues when the drop line and mark were last moved (None: never)."""
        self._jaw_sent: Cues | None = None
        """The cues when the jaw line was last moved (None: never)."""
        self._between_sent: bool | None = None  # the jaw line's look, as last sent
        self._drop_length_m = -1.0  # the drop line's points, as last sent
        self._jaw_reach_m = np.full(2, np.nan)  # the jaw line's ends along its z, as last sent

    def show(self, cues: Cues) -> None:
        """Move the nodes to ``cues``: those that have moved since they were last sent
        (against that, not the last frame: a pinch that creeps moves its lines too)."""
        drop = self._drop_sent
        if drop is None or any(
            _moved(before, now)
            for before, now in (
                (drop.pinch, cues.pinch),
                (drop.drop, cues.drop),
                (drop.drop_normal, cues.drop_normal),
            )
        ):
            self._show_drop(cues, drop)
            self._drop_sent = cues
        jaw = self._jaw_sent
        if jaw is None or _moved(jaw.pinch, cues.pinch) or _moved(jaw.closing, cues.closing):
            self.jaw_line.position = cues.pinch
            self.jaw_line.wxyz = _turn_z_to(cues.closing)
            self._jaw_sent = cues
        left, right = jaw_line_ends(cues)
        reach = np.array([(left - cues.pinch) @ cues.closing, (right - cues.pinch) @ cues.closing])
        if np.isnan(self._jaw_reach_m).any() or np.abs(reach - self._jaw_reach_m).max() > RESHAPED_M:
            self.jaw_line.points = _along_z(*reach)
            self._jaw_reach_m = reach
        if self._between_sent != cues.between:
            self.jaw_line.visible = True
            self.jaw_line.colors = np.full((1, 2, 3), JAW_COLORS[cues.between], dtype=np.uint8)
            self.jaw_line.thickness = JAW_THICKNESS_M[cues.between]
            self._between_sent = cues.between

    def _show_drop(self, cues: Cues, before: Cues | None) -> None:
        """The drop line and mark at ``cues``, from where they were at ``before``."""
        if cues.drop is None or cues.drop_normal is None:
            if self.drop_line.visible:
                self.drop_line.visible = self.drop_mark.visible = False
            return
        self.drop_line.position = cues.pinch
        length = float(cues.pinch[2] - cues.drop[2])
        if abs(length - self._drop_length_m) > RESHAPED_M:
            self.drop_line.points = _along_z(0.0, -length)
            self._drop_length_m = length
        self.drop_mark.position = cues.drop + DROP_MARK_LIFT_M * cues.drop_normal
        if before is None or before.drop_normal is None or _moved(before.drop_normal, cues.drop_normal):
            self.drop_mark.wxyz = _turn_z_to(cues.drop_normal)  # the surface's tilt: seldom
        if not self.drop_line.visible:
            self.drop_line.visible = self.drop_mark.visible = True


def jaw_line_ends(cues: Cues) -> tuple[np.ndarray, np.ndarray]:
    """The drawn jaw line's ends (3,) each, base frame [m]: the pads' faces, each moved
    JAW_OVERHANG_M outward, away from the other."""
    left, right = cues.jaw_ends
    return left - JAW_OVERHANG_M * cues.closing, right + JAW_OVERHANG_M * cues.closing


def _along_z(start_m: float, end_m: float) -> np.ndarray:
    """One line segment (1, 2, 3) on a node's z axis, as viser takes it."""
    return np.array([[[0.0, 0.0, start_m], [0.0, 0.0, end_m]]], dtype=np.float32)


def _turn_z_to(direction: np.ndarray) -> np.ndarray:
    """The wxyz turn (4,) that takes +z to the unit vector ``direction``."""
    turn = np.empty(4)
    mujoco.mju_quatZ2Vec(turn, direction)
    return turn


def _moved(before: np.ndarray | None, now: np.ndarray | None) -> bool:
    if before is None or now is None:
        return before is not now
    return bool(np.abs(now - before).max() > MOVED_M)
