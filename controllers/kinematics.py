"""Forward kinematics and frame Jacobians of the Gen3 arm, with pinocchio.

The model is parsed from the same MJCF file the MuJoCo scenes include
(:data:`scenes.robot.ROBOT_XML`), so there is no second copy of the robot's
numbers. The finger joints are locked: the controllers see joints 1-7 only.
Everything is expressed in the robot base frame.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from controllers.errors import UnknownFrameError
from scenes.robot import FINGER_JOINTS, FLANGE_SITE, PINCH_SITE, ROBOT_XML, WRIST_CENTER_SITE

FRAMES = (FLANGE_SITE, PINCH_SITE, WRIST_CENTER_SITE)
"""The frames the controllers use, named as the MJCF sites they come from."""


def build_arm_model() -> pin.Model:
    """The 7-joint pinocchio model of the arm (fingers locked open)."""
    full = pin.buildModelFromMJCF(str(ROBOT_XML))
    fingers = [full.getJointId(name) for name in FINGER_JOINTS]
    return pin.buildReducedModel(full, fingers, pin.neutral(full))


class Kinematics:
    """Frame poses and Jacobians at one joint configuration.

    Call :meth:`update` with q (7,) [rad] once per control tick, then read any
    number of poses and Jacobians at that configuration.
    """

    def __init__(self) -> None:
        self.model = build_arm_model()
        self.data = self.model.createData()
        self._frame_ids = {name: self.model.getFrameId(name) for name in FRAMES}
        self.lower_rad = self.model.lowerPositionLimit.copy()  # (7,); -inf for continuous joints
        self.upper_rad = self.model.upperPositionLimit.copy()
        self.q = np.zeros(self.model.nq)
        self.update(self.q)

    def frame_id(self, frame: str) -> int:
        try:
            return self._frame_ids[frame]
        except KeyError:
            raise UnknownFrameError(frame, FRAMES) from None

    def update(self, q: np.ndarray) -> None:
        """Compute every frame placement and joint Jacobian at q (7,) [rad]."""
        self.q = np.array(q, dtype=float)
        pin.computeJointJacobians(self.model, self.data, self.q)  # also runs forward kinematics
        pin.updateFramePlacements(self.model, self.data)

    def position(self, frame: str) -> np.ndarray:
        """Origin of ``frame`` (3,) in the base frame [m]."""
        return self.data.oMf[self.frame_id(frame)].translation.copy()

    def rotation(self, frame: str) -> np.ndarray:
        """Orientation of ``frame`` (3, 3) in the base frame; columns are its x, y, z axes."""
        return self.data.oMf[self.frame_id(frame)].rotation.copy()

    def pose(self, frame: str) -> tuple[np.ndarray, np.ndarray]:
        """Origin (3,) [m] and orientation (3, 3) of ``frame`` in the base frame, in one look-up."""
        placement = self.data.oMf[self.frame_id(frame)]
        return placement.translation.copy(), placement.rotation.copy()

    def jacobian(self, frame: str) -> np.ndarray:
        """Jacobian (6, 7) of ``frame``: rows 0-2 map qdot to the linear velocity of
        its origin, rows 3-5 to its angular velocity, both in the base frame."""
        return pin.getFrameJacobian(
            self.model, self.data, self.frame_id(frame), pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )
