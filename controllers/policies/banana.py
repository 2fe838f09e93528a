"""Banana pick and place: a top-down grasp of the banana's free end, into the bowl."""

from __future__ import annotations

import numpy as np

from controllers.policies.orientations import POINT_DOWN, UP, grip_turned_with
from controllers.policies.policy import Observation, PhasedPolicy, Pose, Step, body_pose
from scenes import Scene
from scenes.tasks.banana import BananaTask

GRASP_IN_BANANA = np.array([0.07, 0.012, 0.004])
"""The pinch's grasp point in the banana's frame [m]: on the axis of its free front
end (the apple and orange flank its middle), 6 mm above it, so the pads reach 1 cm
below the fruit's equator (a grasp above it squeezes the banana out downward) and
the fingertips stay 6 mm above the plate."""
ABOVE_M = 0.12
"""Approach from this far above the grasp point, then descend straight down."""
LIFT_Z_M = 0.30
"""Carry height of the pinch: the banana clears the bowl's rim (0.16 m) by far."""
DROP_ABOVE_RIM_M = 0.02
"""The banana's centre is lowered to this height above the bowl's rim before the
release. The banana (20 cm) is longer than the bowl is wide (18 cm): let go with
its underside at the rim, it drops in and comes to rest tilted against the wall."""
CARRY_TOLERANCE_M = 0.01
"""Via points (approach, over the bowl) need not be met closer than 1 cm."""
GRIP_SETTLE_S = 0.7
"""The fingers close on the banana within about 0.5 s (40 N pads)."""
RELEASE_SETTLE_S = 0.5
"""Open (85 mm) within 0.3 s of the command (measured in tests/scenes/test_grasp.py)."""


class BananaPolicy(PhasedPolicy):
    """Approach above the banana's free end, descend, grasp, lift, carry the banana over
    the bowl's centre, lower it, release, and rise clear of it."""

    task = "banana"

    def _plan(self, scene: Scene) -> list[Step]:
        task = scene.task
        assert isinstance(task, BananaTask)  # reset checked the scene's name
        self._banana = scene.model.body("banana").id
        self._bowl_xy = np.asarray(task.bowl.center_xy)
        self._drop_z = task.bowl.rim_z + DROP_ABOVE_RIM_M
        self._grip_rot = np.eye(3)
        self._held = np.zeros(3)  # the banana's centre from the pinch while held
        return [
            Step("approach", self._above_grasp, 0.0, CARRY_TOLERANCE_M, np.deg2rad(3.0)),
            Step("descend", self._grasp, 0.0, on_done=self._freeze),
            Step("grasp", self._frozen, 1.0, 0.01, np.deg2rad(5.0), GRIP_SETTLE_S, on_done=self._hold),
            Step("lift", self._lifted, 1.0, CARRY_TOLERANCE_M, np.deg2rad(3.0)),
            Step("carry", self._over_bowl, 1.0, CARRY_TOLERANCE_M, np.deg2rad(3.0)),
            Step("lower", self._in_bowl, 1.0, on_done=self._freeze),
            Step("release", self._frozen, 0.0, 0.01, np.deg2rad(5.0), RELEASE_SETTLE_S),
            Step("retreat", self._clear, 0.0, CARRY_TOLERANCE_M, np.deg2rad(3.0)),
        ]

    def _grasp(self, observation: Observation) -> Pose:
        """The grasp on the banana where it lies now: fingers across its length."""
        banana = body_pose(observation.scene, self._banana)
        rot = grip_turned_with(banana.rot, POINT_DOWN, observation.pinch.rot)
        self._grip_rot = rot
        return Pose(banana.pos + banana.rot @ GRASP_IN_BANANA, rot)

    def _above_grasp(self, observation: Observation) -> Pose:
        grasp = self._grasp(observation)
        return Pose(grasp.pos + ABOVE_M * UP, grasp.rot)

    def _hold(self, observation: Observation) -> None:
        self._held = body_pose(observation.scene, self._banana).pos - observation.pinch.pos

    def _lifted(self, observation: Observation) -> Pose:
        grasp = self._frozen(observation)
        return Pose(np.array([*grasp.pos[:2], LIFT_Z_M]), grasp.rot)

    def _over_bowl(self, observation: Observation) -> Pose:
        """The pinch where the banana's centre is over the bowl's centre."""
        self._held = body_pose(observation.scene, self._banana).pos - observation.pinch.pos
        return Pose(np.array([*(self._bowl_xy - self._held[:2]), LIFT_Z_M]), self._grip_rot)

    def _in_bowl(self, observation: Observation) -> Pose:
        above = self._over_bowl(observation)
        return Pose(np.array([*above.pos[:2], self._drop_z - self._held[2]]), self._grip_rot)

    def _clear(self, observation: Observation) -> Pose:
        release = self._frozen(observation)
        return Pose(np.array([*release.pos[:2], LIFT_Z_M]), release.rot)
