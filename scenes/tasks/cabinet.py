"""Cabinet opening (paper, User Study: Tasks)."""

from __future__ import annotations

import mujoco
import numpy as np

from scenes.errors import TaskOptionError
from scenes.robot import RobotIndex
from scenes.task import Task, TaskStatus

CLOSED_DEG = 0.0
"""The door starts closed: the paper's task is to open it "90 degrees or greater with
respect to the closed position", and its participants had to open it far enough for
the gripper to fit in the gap. The handle stands 35 mm proud of the panel, so a
closed door is opened by it (cabinet.xml)."""
OPEN_ANGLE_DEG = 90.0
"""The paper's success: the door open 90 degrees or more."""
MAX_ANGLE_DEG = 120.0
"""The largest done angle a trial may ask for: well inside the hinge's range (132 degrees)."""


class CabinetTask(Task):
    name = "cabinet"
    instruction = "Open the cabinet door all the way (90 degrees or more)."
    xml_file = "cabinet.xml"

    def __init__(self, open_angle_deg: float = OPEN_ANGLE_DEG, start_angle_deg: float = CLOSED_DEG) -> None:
        if not 0.0 <= start_angle_deg < MAX_ANGLE_DEG:
            raise TaskOptionError(f"start_angle_deg must be in [0, {MAX_ANGLE_DEG:g}), got {start_angle_deg}")
        if not start_angle_deg < open_angle_deg <= MAX_ANGLE_DEG:
            raise TaskOptionError(
                f"open_angle_deg must be in (start_angle_deg, {MAX_ANGLE_DEG:g}] = "
                f"({start_angle_deg:g}, {MAX_ANGLE_DEG:g}], got {open_angle_deg}"
            )
        self.open_angle_deg = open_angle_deg
        """Door angle from closed at which the task is done (paper: 90 degrees)."""
        self.start_angle_deg = start_angle_deg
        """Door angle from closed at the start (the study's: closed; trials recorded
        before the door started closed ran at 10 degrees and say so in their options)."""

    def bind(self, model: mujoco.MjModel, robot: RobotIndex) -> None:
        super().bind(model, robot)
        self._hinge_qpos = int(model.joint("door_hinge").qposadr[0])

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData, rng: np.random.Generator) -> None:
        data.qpos[self._hinge_qpos] = np.deg2rad(self.start_angle_deg)

    def door_angle_deg(self, data: mujoco.MjData) -> float:
        """Door angle from the closed position, in degrees (positive = open)."""
        return float(np.rad2deg(data.qpos[self._hinge_qpos]))

    def observe(self, model: mujoco.MjModel, data: mujoco.MjData) -> TaskStatus:
        angle = self.door_angle_deg(data)
        return TaskStatus(success=angle >= self.open_angle_deg, progress={"door_angle_deg": angle})

    def options(self) -> dict[str, str]:
        return {"open_angle_deg": str(self.open_angle_deg), "start_angle_deg": str(self.start_angle_deg)}
