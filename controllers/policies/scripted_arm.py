"""Straight pinch paths tracked through the servo by pose IK (the scene tests' grasps).

The arm is driven the way a control system drives it (joint targets at the
control rate, physics in between), with joint targets from pose IK along a
straight line and a slerp of the orientation. Open loop and position
controlled: the task policies (:mod:`controllers.policies.policy`) are the
closed-loop, velocity-commanded counterpart.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from controllers.kinematics import Kinematics
from controllers.policies.policy import CONTROL_DT_S
from controllers.pose_ik import solve_pose
from scenes import Scene

SPEED_M_S = 0.08
"""Pinch speed along a path, below the control systems' 0.10 m/s cap."""
TURN_RAD_S = 0.5
"""Tool turn rate along a path, below the control systems' 0.6 rad/s cap."""


class ScriptedArm:
    """Moves a scene's pinch point along straight lines, with physics in the loop."""

    def __init__(self, scene: Scene) -> None:
        self.scene = scene
        self.kinematics = Kinematics()
        self.q_target = scene.arm_q
        self.substeps = round(CONTROL_DT_S / scene.dt)

    def pinch_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Commanded pinch pose: position (3,) and rotation (3, 3), base frame."""
        self.kinematics.update(self.q_target)
        return self.kinematics.position("pinch"), self.kinematics.rotation("pinch")

    def move_to(self, position: np.ndarray, rotation: np.ndarray) -> None:
        """Track a straight line to the pose, then let the servo settle for 0.3 s."""
        start_pos, start_rot = self.pinch_pose()
        turn = pin.log3(rotation @ start_rot.T)
        duration = max(
            np.linalg.norm(position - start_pos) / SPEED_M_S, np.linalg.norm(turn) / TURN_RAD_S, CONTROL_DT_S
        )
        ticks = int(np.ceil(duration / CONTROL_DT_S))
        for k in range(1, ticks + 1):
            s = k / ticks
            self.q_target = solve_pose(
                self.kinematics,
                "pinch",
                start_pos + s * (position - start_pos),
                pin.exp3(s * turn) @ start_rot,
                self.q_target,
            )
            self.scene.set_arm_targets(self.q_target)
            self.scene.step(self.substeps)
        self.wait(0.3)

    def grip(self, closed_fraction: float, settle_s: float = 0.8) -> None:
        """Command the gripper (0 open ... 1 closed) and wait ``settle_s`` [s]."""
        self.scene.set_gripper(closed_fraction)
        self.wait(settle_s)

    def wait(self, duration_s: float) -> None:
        """Let the physics run ``duration_s`` [s] with the targets held."""
        self.scene.step(round(duration_s / self.scene.dt))
