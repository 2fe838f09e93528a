"""Cereal pick and pour: a side grasp of the box in the overhead cabinet, poured over the bowl."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from controllers.policies.orientations import POINT_FORWARD, UP, grip_turned_with
from controllers.policies.policy import Observation, PhasedPolicy, Pose, Step, body_pose
from scenes import Scene
from scenes.tasks.cereal import BOX_HALF_SIZE, CerealTask

GRASP_IN_BOX = np.array([-0.04, 0.0, 0.01])
"""The pinch's grasp point in the box's frame [m]: the fingers close on its side walls
3 cm in from its front (x, toward the robot), at mid-height."""
APPROACH_IN_BOX = np.array([-0.16, 0.0, 0.01])
"""Line up 12 cm in front of the grasp, outside the cabinet, then reach straight in."""
LIFT_M = 0.04
"""Lift the box off the cabinet's floor before drawing it out."""
WITHDRAW_X_M = 0.46
"""Draw the pinch back to this x: the box (its back 11 cm beyond the pinch) is then
out of the overhead cabinet, whose open front is at x = 0.62 m."""
OPENING_FROM_BOWL_M = np.array([0.0, -0.045])
"""Where the box's open top ends up, from the bowl's centre (x, y) [m], once tipped:
just short of the centre, so the cereal pours in toward the middle."""
OPENING_Z_M = 0.35
"""Height of the open top once tipped, 19 cm above the bowl's rim (0.16 m): high
enough that the pinch, 11 cm above it, keeps the elbow off its joint-4 limit
(the pinch is then 0.5 m ahead of the shoulder, pointing straight ahead)."""
POUR_TURN = np.asarray(pin.exp3(np.array([-np.deg2rad(145.0), 0.0, 0.0])))
"""The pour: 145 degrees about the base x axis (the pointing axis), which tips the
open top toward +y, over the bowl. The side wall the cereal runs out along is then
55 degrees steep; at 130 degrees (40 degrees steep) the grains (friction 0.8 on
the box, tan 40 = 0.84) hardly slide, and short of it they stick."""
GRIP_SETTLE_S = 0.8
"""The fingers close on the 6 cm box within about 0.6 s."""
POUR_HOLD_S = 4.0
"""Hold the box tipped while the cereal runs out (the demonstration ends sooner, on success)."""
VIA_TOLERANCE_M = 0.01
"""Via points need not be met closer than 1 cm."""


class CerealPolicy(PhasedPolicy):
    """Line up in front of the box, reach in, grasp, lift, draw it out, carry it beside the
    bowl, tip it over the bowl about the pointing axis, and hold it there."""

    task = "cereal"

    def _plan(self, scene: Scene) -> list[Step]:
        task = scene.task
        assert isinstance(task, CerealTask)  # reset checked the scene's name
        self._box = scene.model.body("cereal_box").id
        self._bowl_xy = np.asarray(task.bowl.center_xy)
        via = dict(tolerance_m=VIA_TOLERANCE_M, tolerance_rad=np.deg2rad(3.0))
        return [
            Step("approach", self._in_front, 0.0, **via),
            Step("reach", self._grasp, 0.0, on_done=self._freeze),
            Step("grasp", self._frozen, 1.0, 0.01, np.deg2rad(5.0), GRIP_SETTLE_S),
            Step("lift", self._lifted, 1.0, tolerance_m=0.005),
            Step("withdraw", self._withdrawn, 1.0, **via),
            Step("carry", self._beside_bowl, 1.0, on_done=self._freeze),
            Step("pour", self._tipped, 1.0, 0.005, np.deg2rad(3.0), POUR_HOLD_S),
        ]

    def _at_box(self, observation: Observation, point_in_box: np.ndarray) -> Pose:
        box = body_pose(observation.scene, self._box)
        rot = grip_turned_with(box.rot, POINT_FORWARD, observation.pinch.rot)
        return Pose(box.pos + box.rot @ point_in_box, rot)

    def _in_front(self, observation: Observation) -> Pose:
        return self._at_box(observation, APPROACH_IN_BOX)

    def _grasp(self, observation: Observation) -> Pose:
        return self._at_box(observation, GRASP_IN_BOX)

    def _lifted(self, observation: Observation) -> Pose:
        grasp = self._frozen(observation)
        return Pose(grasp.pos + LIFT_M * UP, grasp.rot)

    def _withdrawn(self, observation: Observation) -> Pose:
        lifted = self._lifted(observation)
        return Pose(np.array([WITHDRAW_X_M, *lifted.pos[1:]]), lifted.rot)

    def _beside_bowl(self, observation: Observation) -> Pose:
        """The pinch, box upright, from where the pour puts the box's open top over the bowl."""
        box = body_pose(observation.scene, self._box)
        top = box.pos + box.rot @ (BOX_HALF_SIZE[2] * UP)
        opening = np.array([*(self._bowl_xy + OPENING_FROM_BOWL_M), OPENING_Z_M])
        return Pose(opening - POUR_TURN @ (top - observation.pinch.pos), self._frozen(observation).rot)

    def _tipped(self, observation: Observation) -> Pose:
        carried = self._frozen(observation)
        return Pose(carried.pos, POUR_TURN @ carried.rot)
