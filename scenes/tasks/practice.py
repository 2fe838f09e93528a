"""Free practice for the tutorials: things on the table to move, and no goal."""

from __future__ import annotations

import mujoco
import numpy as np

from scenes.kitchen import TABLE_TOP_Z
from scenes.robot import RobotIndex
from scenes.task import Task, TaskStatus

PROPS = ("block_red", "block_blue", "mug")
"""The free bodies of practice.xml."""
LIFTED_M = 0.02
"""A prop this far above where it stands at the start counts as lifted."""


class PracticeTask(Task):
    """The participant tries a system's modes and the gripper for as long as they like:
    the task never succeeds, and its progress only describes what is happening."""

    name = "practice"
    instruction = "Free practice: try the stick, the buttons and the gripper. Continue when you are ready."
    xml_file = "practice.xml"

    def bind(self, model: mujoco.MjModel, robot: RobotIndex) -> None:
        super().bind(model, robot)
        self._props = np.array([model.body(name).id for name in PROPS])
        self._rest_z = model.body_pos[self._props, 2].copy()  # (n,) base frame [m]

    def observe(self, model: mujoco.MjModel, data: mujoco.MjData) -> TaskStatus:
        lifted = data.xpos[self._props, 2] - self._rest_z > LIFTED_M
        return TaskStatus(
            success=False,
            progress={
                "pinch_height_m": float(data.site_xpos[self.robot.pinch_site][2] - TABLE_TOP_Z),
                "props_lifted": int(np.count_nonzero(lifted)),
            },
        )
