"""Banana pick and place (paper, User Study: Tasks)."""

from __future__ import annotations

import mujoco
import numpy as np

from scenes.contacts import body_mask, touching
from scenes.kitchen import TABLE_TOP_Z
from scenes.props import Bowl
from scenes.robot import RobotIndex
from scenes.task import Task, TaskStatus

REST_SPEED_M_S = 0.02
"""Below this linear speed the banana counts as resting (it has stopped sliding)."""


class BananaTask(Task):
    name = "banana"
    instruction = "Pick up the banana from the plate and put it in the bowl."
    xml_file = "banana.xml"

    bowl = Bowl("target_bowl", center_xy=(0.46, 0.24), floor_z=TABLE_TOP_Z)

    def build(self, spec: mujoco.MjSpec) -> None:
        self.bowl.add_to(spec)

    def bind(self, model: mujoco.MjModel, robot: RobotIndex) -> None:
        super().bind(model, robot)
        self._banana = model.body("banana").id
        self._banana_dof = int(model.joint("banana").dofadr[0])
        self._banana_mask = body_mask(model, [self._banana])
        self._gripper_mask = body_mask(model, robot.gripper_bodies)

    def observe(self, model: mujoco.MjModel, data: mujoco.MjData) -> TaskStatus:
        banana_pos = data.xpos[self._banana]
        in_bowl = bool(self.bowl.contains(banana_pos[None, :])[0])
        speed = float(np.linalg.norm(data.qvel[self._banana_dof : self._banana_dof + 3]))
        held = touching(model, data, self._banana_mask, self._gripper_mask)
        distance = float(np.linalg.norm(banana_pos[:2] - np.asarray(self.bowl.center_xy)))
        return TaskStatus(
            success=in_bowl and not held and speed < REST_SPEED_M_S,
            progress={
                "banana_to_bowl_m": distance,
                "banana_height_m": float(banana_pos[2] - TABLE_TOP_Z),
                "banana_in_bowl": in_bowl,
                "banana_touched_by_gripper": held,
            },
        )
