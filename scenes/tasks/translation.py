"""The translation experiment: pass the gripper through a goalpost (paper, Experiments)."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from scenes.contacts import body_mask, touching
from scenes.errors import TaskOptionError
from scenes.robot import RobotIndex
from scenes.task import TRANSLATION_STUDY_NOISE, Task, TaskStatus


@dataclass(frozen=True)
class GoalpostPosition:
    """Where the goalpost stands: opening centre (3,) base frame [m] and the
    heading of its channel (the way through) about the vertical [deg]."""

    center: tuple[float, float, float]
    heading_deg: float

    @property
    def quat_wxyz(self) -> np.ndarray:
        half = np.deg2rad(self.heading_deg) / 2
        return np.array([np.cos(half), 0.0, 0.0, np.sin(half)])


POSITIONS = {
    "left": GoalpostPosition((0.66, 0.16, 0.40), 30.0),
    "right": GoalpostPosition((0.66, -0.16, 0.40), -30.0),
}
"""Two goalpost positions, as the paper evaluates "two designated goalpost positions"
(it gives no places: these are this project's, docs/study.md): each needs the gripper
turned ~30 degrees from the start heading and moved sideways before it fits through."""


class TranslationTask(Task):
    name = "translation"
    instruction = "Move the gripper through the opening of the goalpost."
    xml_file = "translation.xml"
    start_noise = TRANSLATION_STUDY_NOISE

    def __init__(self, position: str | None = None) -> None:
        if position is not None and position not in POSITIONS:
            raise TaskOptionError(f"unknown goalpost position {position!r}; valid: {', '.join(POSITIONS)}")
        self._fixed_position = position
        self.position_name = position or "left"
        self._clear_history()

    def _clear_history(self) -> None:
        self._passed = False
        self._touches = 0
        self._was_touching = False
        self._last_depth: float | None = None

    def bind(self, model: mujoco.MjModel, robot: RobotIndex) -> None:
        super().bind(model, robot)
        goalpost = model.body("goalpost").id
        self._mocap = int(model.body_mocapid[goalpost])
        self._goalpost_mask = body_mask(model, [goalpost])
        self._robot_mask = body_mask(model, robot.bodies)
        # The opening, read from the posts and crossbars in translation.xml.
        self.half_width = float(model.geom("post_left").pos[1] - model.geom("post_left").size[1])
        self.half_height = float(model.geom("crossbar_top").pos[2] - model.geom("crossbar_top").size[2])

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData, rng: np.random.Generator) -> None:
        if self._fixed_position is None:
            self.position_name = str(rng.choice(list(POSITIONS)))
        position = POSITIONS[self.position_name]
        data.mocap_pos[self._mocap] = position.center
        data.mocap_quat[self._mocap] = position.quat_wxyz
        self._clear_history()

    def pinch_in_goalpost_frame(self, data: mujoco.MjData) -> np.ndarray:
        """Pinch point (3,) in the goalpost frame: x along the channel, y across, z up."""
        rotation = np.empty(9)
        mujoco.mju_quat2Mat(rotation, data.mocap_quat[self._mocap])
        offset = data.site_xpos[self.robot.pinch_site] - data.mocap_pos[self._mocap]
        return offset @ rotation.reshape(3, 3)

    def observe(self, model: mujoco.MjModel, data: mujoco.MjData) -> TaskStatus:
        """Done once the pinch point has crossed the channel's mid-plane, forward,
        inside the opening. Every new contact of the robot with the goalpost is a touch."""
        local = self.pinch_in_goalpost_frame(data)
        inside = abs(local[1]) < self.half_width and abs(local[2]) < self.half_height
        if self._last_depth is not None and self._last_depth < 0.0 <= local[0] and inside:
            self._passed = True
        self._last_depth = float(local[0])
        now_touching = touching(model, data, self._robot_mask, self._goalpost_mask)
        self._touches += int(now_touching and not self._was_touching)
        self._was_touching = now_touching
        return TaskStatus(
            success=self._passed,
            progress={
                "pinch_to_opening_m": float(np.linalg.norm(local)),
                "pinch_depth_m": float(local[0]),
                "touching_goalpost": now_touching,
                "goalpost_touches": self._touches,
            },
        )

    def trial_instruction(self) -> str:
        return f"Move the gripper through the opening of the goalpost on your {self.position_name}."

    def options(self) -> dict[str, str]:
        return {"position": self.position_name}
