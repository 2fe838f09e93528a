"""Cabinet opening (paper, User Study: Tasks)."""

from __future__ import annotations

import mujoco
import numpy as np

from scenes.errors import TaskOptionError
from scenes.robot import RobotIndex
from scenes.task import Task, TaskStatus

AJAR_DEG = 10.0
"""The door starts slightly ajar, so a gripper can reach into the gap."""


class CabinetTask(Task):
    name = "cabinet"
    instruction = "Open the cabinet door all the way (90 degrees or more)."
    xml_file = "cabinet.xml"

    def __init__(self, open_angle_deg: float = 90.0) -> None:
        if not AJAR_DEG < open_angle_deg <= 120.0:
            raise TaskOptionError(f"open_angle_deg must be in ({AJAR_DEG}, 120], got {open_angle_deg}")
        self.open_angle_deg = open_angle_deg
        """Door angle from closed at which the task is done (paper: 90 degrees)."""

    def bind(self, model: mujoco.MjModel, robot: RobotIndex) -> None:
        super().bind(model, robot)
        self._hinge_qpos = int(model.joint("door_hinge").qposadr[0])

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData, rng: np.random.Generator) -> None:
        data.qpos[self._hinge_qpos] = np.deg2rad(AJAR_DEG)

    def door_angle_deg(self, data: mujoco.MjData) -> float:
        """Door angle from the closed position, in degrees (positive = open)."""
        return float(np.rad2deg(data.qpos[self._hinge_qpos]))

    def observe(self, model: mujoco.MjModel, data: mujoco.MjData) -> TaskStatus:
        angle = self.door_angle_deg(data)
        return TaskStatus(success=angle >= self.open_angle_deg, progress={"door_angle_deg": angle})

    def options(self) -> dict[str, str]:
        return {"open_angle_deg": str(self.open_angle_deg)}
