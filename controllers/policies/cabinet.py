"""Cabinet opening: grasp the door's handle and pull it round the hinge to 90 degrees."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from controllers.policies.orientations import POINT_FORWARD, nearest_grip
from controllers.policies.policy import Observation, PhasedPolicy, Pose, Step, body_pose
from scenes import Scene
from scenes.tasks.cabinet import CabinetTask

STANDOFF_M = 0.08
"""Line up this far back from the handle's bar along the pointing axis, then reach
straight in: the open fingers (85 mm) straddle the 16 mm bar."""
PITCH_DOWN_RAD = np.deg2rad(45.0)
"""The tool points into the door and 45 degrees down, fingers along the panel: the
wrist then stays up and out, where the arm reaches the bar (the door closed, 0.64 m
ahead at shoulder height) without folding its elbow to the joint-4 limit, as
pointing level into the door would need."""
LEAD_RAD = np.deg2rad(5.0)
"""The pull's target runs this far ahead of the door's angle (closed loop: the target
follows the door, so a door that lags is not torn at)."""
OVERSHOOT_RAD = np.deg2rad(5.0)
"""Pull to the task's angle and 5 degrees more, so the door passes it."""
PITCHED_DOWN = np.asarray(pin.exp3(np.array([0.0, PITCH_DOWN_RAD, 0.0])))
"""The turn about the door's (closed: the base's) y axis that tips a level tool down."""
TURN_WITH_DOOR = 0.75
"""The tool turns about the bar by this fraction of the door's turn (the pads slide
round the round bar for the rest): turning fully with the door bends the wrist
to the joint-6 limit just short of 90 degrees."""
GRIP_SETTLE_S = 0.6
"""The fingers close on the bar within about 0.4 s."""
VIA_TOLERANCE_M = 0.01


class CabinetPolicy(PhasedPolicy):
    """Line up in front of the handle, reach in, grasp the bar, and pull it along the
    door's arc about the hinge (read from the model), turning the tool with the door."""

    task = "cabinet"

    def _plan(self, scene: Scene) -> list[Step]:
        task = scene.task
        assert isinstance(task, CabinetTask)  # reset checked the scene's name
        model = scene.model
        self._door = model.body("door").id
        self._hinge = model.joint("door_hinge").id
        self._hinge_qpos = int(model.jnt_qposadr[self._hinge])
        self._handle = model.geom("door_handle").id
        self._goal_rad = np.deg2rad(task.open_angle_deg) + OVERSHOOT_RAD
        self._grip_in_door: np.ndarray | None = None  # (3,) the grasp in the door's frame
        self._grip = Pose(np.zeros(3), np.eye(3))  # the pinch when it closed on the bar
        self._grip_angle_rad = 0.0
        return [
            Step("approach", self._in_front, 0.0, VIA_TOLERANCE_M, np.deg2rad(3.0)),
            Step("reach", self._grasp, 0.0, on_done=self._hold),
            Step("grasp", self._held, 1.0, 0.01, np.deg2rad(5.0), GRIP_SETTLE_S),
            Step("pull", self._pulled, 1.0, 0.005, np.deg2rad(2.0)),
        ]

    def _grasp(self, observation: Observation) -> Pose:
        """The pinch on the bar's middle, pointing into the door, fingers along the panel."""
        door = body_pose(observation.scene, self._door)
        bar = observation.scene.data.geom_xpos[self._handle].copy()
        return Pose(bar, nearest_grip(door.rot @ PITCHED_DOWN @ POINT_FORWARD, observation.pinch.rot))

    def _in_front(self, observation: Observation) -> Pose:
        grasp = self._grasp(observation)
        return Pose(grasp.pos - STANDOFF_M * grasp.rot[:, 2], grasp.rot)

    def _hold(self, observation: Observation) -> None:
        """Keep the grasp in the door's frame: the pull moves it with the door."""
        door = body_pose(observation.scene, self._door)
        pinch = observation.pinch
        self._grip_in_door = door.rot.T @ (pinch.pos - door.pos)
        self._grip = pinch
        self._grip_angle_rad = float(observation.scene.data.qpos[self._hinge_qpos])

    def _with_door(self, observation: Observation, turn_rad: float) -> Pose:
        """The held grasp on the door turned by ``turn_rad`` further about its hinge: the
        pinch on the bar's arc, the tool turned about the bar (parallel to the hinge)
        by TURN_WITH_DOOR of the door's turn since the grasp."""
        if self._grip_in_door is None:
            return observation.pinch
        data = observation.scene.data
        anchor, axis = data.xanchor[self._hinge], data.xaxis[self._hinge]
        turn = np.asarray(pin.exp3(turn_rad * axis))
        door = body_pose(observation.scene, self._door)
        grip_pos = door.pos + door.rot @ self._grip_in_door
        door_turn_rad = float(data.qpos[self._hinge_qpos]) - self._grip_angle_rad + turn_rad
        tool_turn = np.asarray(pin.exp3(TURN_WITH_DOOR * door_turn_rad * axis))
        return Pose(anchor + turn @ (grip_pos - anchor), tool_turn @ self._grip.rot)

    def _held(self, observation: Observation) -> Pose:
        return self._with_door(observation, 0.0)

    def _pulled(self, observation: Observation) -> Pose:
        angle = float(observation.scene.data.qpos[self._hinge_qpos])
        return self._with_door(observation, min(LEAD_RAD, self._goal_rad - angle))
